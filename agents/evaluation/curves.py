"""Learning curves of a task's training seeds, and the steps each needs to reach its plateau.

Every run keeps its training evaluations in ``eval/evaluations.npz`` (agents/runs.py
``EvalState``: the step and each evaluation episode's return). This module reads them for every
run folder of a shipped task folder (or any run folders), plots the mean evaluation return of
each seed and of all seeds against the step, and reports the **steps to plateau**: the first
evaluation from which the mean return over the seeds stays within ``PLATEAU_FRACTION`` (10 %) of
the whole improvement from its first evaluation to its final level (the mean of the last
``FINAL_EVALS`` evaluations). When every return is negative (a cost, as on every Aerobat task)
the improvement is measured in decades of the cost, -log10(-return): the costs fall from
thousands to tens, and 10 % of the plain difference would call a curve flat at ten times its
final cost. A curve that is still rising at the end has its plateau at its last
evaluations, and the report says so (``still_rising``)::

    python -m agents.evaluation.curves agents/trained/PitchHold-v2 --out curves.png
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.runs import EvalState

#: The plateau band: within this fraction of the total improvement from the final level.
PLATEAU_FRACTION = 0.10
#: Evaluations averaged for the final level.
FINAL_EVALS = 3


def read_curve(run: Path) -> tuple[np.ndarray, np.ndarray]:
    """(steps (E,), mean evaluation return (E,)) of a run folder.

    Raises:
        ValueError: the run has no evaluation history.
    """
    path = Path(run) / "eval" / "evaluations.npz"
    if not path.is_file():
        raise ValueError(f"{run} has no training evaluations ({path} is missing)")
    state = EvalState.from_npz(path)
    if not state.timesteps:
        raise ValueError(f"{path} holds no evaluation")
    return np.asarray(state.timesteps), np.asarray([np.mean(r) for r in state.results])


def plateau(steps: np.ndarray, returns: np.ndarray) -> dict[str, Any]:
    """The steps to plateau of one curve (see the module docstring).

    Args:
        steps: (E,) evaluation steps, increasing.
        returns: (E,) mean evaluation returns there.

    Returns:
        ``{"step", "final", "first", "still_rising"}``: the plateau's first step, the final
        level, the first evaluation's return, and whether the curve is still climbing: a line
        fitted to its last third (at least 4 evaluations) rises by more than the band over it.
    """
    returns = np.asarray(returns, dtype=float)
    # all costs (negative returns) spanning decades: judged on the decades of the cost,
    # -log10(-return), so that 10 % means a factor (10 % of 2 decades: x1.6), not 10 % of the
    # first evaluation's huge cost
    y = -np.log10(-returns) if np.all(returns < 0) else returns
    final = float(np.mean(y[-FINAL_EVALS:]))
    first = float(y[0])
    band = PLATEAU_FRACTION * abs(final - first)
    inside = y >= final - band
    # the first index from which every later evaluation is inside the band
    outside = np.flatnonzero(~inside)
    k = int(outside[-1] + 1) if outside.size else 0
    k = min(k, len(steps) - 1)
    tail = max(4, len(steps) // 3)
    rising = False
    if len(steps) >= tail:
        slope = np.polyfit(steps[-tail:], y[-tail:], 1)[0]
        rising = bool(slope * (steps[-1] - steps[-tail]) > band)
    return {
        "step": int(steps[k]),
        "final": float(np.mean(returns[-FINAL_EVALS:])),
        "first": float(returns[0]),
        "still_rising": rising,
    }


def curves_report(runs: Sequence[Path]) -> dict[str, Any]:
    """Per run and over all runs (on the steps they share): the curves and their plateaus."""
    per_run = {}
    for run in runs:
        steps, returns = read_curve(run)
        per_run[Path(run).name] = {
            "steps": steps.tolist(),
            "returns": returns.tolist(),
            "plateau": plateau(steps, returns),
        }
    n = min(len(r["steps"]) for r in per_run.values())
    steps = np.asarray(next(iter(per_run.values()))["steps"][:n])
    mean = np.mean([r["returns"][:n] for r in per_run.values()], axis=0)
    return {
        "runs": per_run,
        "mean": {
            "steps": steps.tolist(),
            "returns": mean.tolist(),
            "plateau": plateau(steps, mean),
        },
        "plateau_rule": (
            f"the first evaluation from which the mean return stays within "
            f"{PLATEAU_FRACTION:.0%} of the improvement from the first evaluation to the final "
            f"level (mean of the last {FINAL_EVALS}), in decades of the cost when every "
            "return is negative"
        ),
    }


def plot_curves(report: dict[str, Any], title: str, out: Path) -> Path:
    """The curves as a PNG: every run thin, the mean thick, the mean's plateau marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, r in report["runs"].items():
        ax.plot(np.asarray(r["steps"]) / 1e6, r["returns"], lw=0.8, alpha=0.7, label=name)
    m = report["mean"]
    ax.plot(np.asarray(m["steps"]) / 1e6, m["returns"], "k", lw=2.0, label="mean")
    ax.axvline(m["plateau"]["step"] / 1e6, color="k", ls="--", lw=0.8)
    ax.set_yscale("symlog", linthresh=100.0)
    ax.set_xlabel("environment steps (millions)")
    ax.set_ylabel("mean evaluation return (8 episodes)")
    ax.set_title(f"{title}: plateau at {m['plateau']['step'] / 1e6:.2f}M steps (dashed)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Learning curves and steps to plateau of runs.")
    ap.add_argument("folder", type=Path, help="a task folder of run folders (seed0, seed1, ...)")
    ap.add_argument("--out", type=Path, default=None, help="PNG to write (default: none)")
    ap.add_argument("--json", type=Path, default=None, help="JSON to write (default: none)")
    args = ap.parse_args(argv)
    runs = sorted(p for p in args.folder.iterdir() if (p / "eval" / "evaluations.npz").is_file())
    if not runs:
        print(f"error: no run folders with eval/evaluations.npz in {args.folder}", file=sys.stderr)
        return 2
    report = curves_report(runs)
    for name, r in report["runs"].items():
        p = r["plateau"]
        print(
            f"{name}: plateau at {p['step']:,} steps (final {p['final']:.1f}, first "
            f"{p['first']:.1f}{', still rising' if p['still_rising'] else ''})"
        )
    p = report["mean"]["plateau"]
    print(
        f"mean of {len(runs)}: plateau at {p['step']:,} steps (final {p['final']:.1f}"
        f"{', still rising' if p['still_rising'] else ''})"
    )
    if args.out:
        print(f"wrote {plot_curves(report, args.folder.name, args.out)}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
