"""Command line of the calibration (``python -m aerobat_gym.studies.calibration``): the grid,
the chosen point, its sensitivity; results to a new folder."""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from aerobat_gym._files import load_json
from aerobat_gym.studies import _io

from .grid import (
    CALIBRATION_BUDGETS,
    GRIDS,
    MODELS,
    PUBLISHED_VALUES,
    TINY_CALIBRATION_BUDGET,
    TINY_CALIBRATION_BUDGETS,
    TINY_GRIDS,
    CalibrationGrid,
    PointResult,
    axis_label,
    axis_value,
    grade_robustness,
    point_label,
    run_grid,
)
from .sensitivity import PERTURBATIONS, SensitivityRow, sensitivity

OUTPUT_FILES = ("calibration.json", "calibration.md", "calibration.png")
#: One line per finished grid point, appended as each finishes: what ``--resume`` reads back.
POINTS_FILE = "points.jsonl"
EXIT_REFUSED = 2
#: The tiny budget's grid of the paper model (``grid.TINY_GRIDS`` has every model's).
TINY_GRID = TINY_GRIDS["paper_2021"]


def edge_line(grid: CalibrationGrid, best: PointResult) -> str | None:
    """The report's warning when the chosen point sits on the grid's edge (None when not)."""
    point = best.point or {}
    edges = grid.edges(point)
    if not edges:
        return None
    parts = []
    for key in edges:
        vs = grid.axes[key]
        which = "lowest" if math.isclose(point[key], min(vs), abs_tol=1e-12) else "highest"
        parts.append(f"{point_label({key: point[key]})} (the {which} tried)")
    return (
        "On the grid's edge: " + ", ".join(parts) + ". A value beyond it might rank higher; "
        "extend that axis before taking this value as calibrated."
    )


def markdown(
    results: list[PointResult],
    best: PointResult,
    sens: list[SensitivityRow],
    grid: CalibrationGrid,
    command: str,
    wall: float,
    model: str = "paper_2021",
) -> str:
    """The report: the grid's points ranked (a column per axis), the chosen point, the
    grid-edge warning, the chosen point's sensitivity."""
    keys = list(grid.axes)
    n_pert = len(PERTURBATIONS[model])
    n_targets = len(best.targets)
    published = point_label(PUBLISHED_VALUES[model]) or "none"
    tied = "".join(
        f" {key} follows {src} x {factor:g}." for key, (src, factor) in grid.tied.items()
    )
    lines = [
        "# Calibration of the unpublished parameters",
        "",
        f"Model: `{model}`.{tied}",
        "",
        f"Ranked by targets met; then robustness (of the {n_pert} one-at-a-time perturbations of "
        "the sensitivity table below, how many the hold survives with the point's own zero path "
        "and gains; graded for the points meeting the most targets); then departures from the "
        f"published values ({published}: a value is changed only if needed); then violation.",
        "",
        "| "
        + " | ".join(axis_label(k) for k in keys)
        + " | targets met | robust to | departures | violation | "
        "hold range (deg) | transient (s) | final change | swing (deg) | sink, forward (m/s) | "
        "open loop max pitch 2 s (deg) | hover lift / weight |",
        "| " + " | ".join("---" for _ in range(len(keys) + 11)) + " |",
    ]
    for r in sorted(results, key=PointResult.rank_key):
        pt, s = r.point or {}, r.summary
        lo, hi = s["hold_window_range_deg"]
        tr = s["transient_s"]
        n_graded = len(r.robust_to or []) + len(r.fragile_to or [])
        robust = "—" if r.robust_to is None else f"{r.perturbations_held}/{n_graded}"
        cells = " | ".join(axis_value(k, pt[k]) if k in pt else "—" for k in keys)
        lines.append(
            f"| {cells} | {r.targets_met}/{len(r.targets)} | {robust} | {r.departures} | "
            f"{r.violation:.2f} | "
            f"{lo:.1f} – {hi:.1f} | {'—' if tr is None else f'{tr:.2f}'} | "
            f"{100 * s['final_change']:.2g} % | {s['swing_deg']:.1f} | "
            f"{s['sink_rate_m_s']:.2f}, {s['forward_speed_m_s']:+.2f} | "
            f"{s['open_loop_max_pitch_2s_deg']:.0f} | {s['hover_lift_to_weight']:.3f} |"
        )
    bp = best.point or {}
    chosen = point_label({k: bp[k] for k in keys if k in bp})
    lines += [
        "",
        f"Chosen: {chosen} ({best.targets_met}/{n_targets} targets); l_ref_zp = "
        + ", ".join(f"{v * 1e3:.3f}" for v in best.l_ref_zp)
        + " mm, K_c = "
        + ", ".join(f"{v:+.4f}" for v in best.K_c)
        + " m/rad.",
    ]
    edge = edge_line(grid, best)
    if edge is not None:
        lines += ["", edge]
    lines += [
        "",
        "## Sensitivity (zero path and gains fixed)",
        "",
        "| perturbation | held | hold range (deg) | transient (s) | final change | swing (deg) | "
        "sink, forward (m/s) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in sens:
        lo, hi = row.hold_window_range_deg
        tr = row.transient_s
        lines.append(
            f"| {row.label} | {'yes' if row.held else 'no'} | {lo:.1f} – {hi:.1f} | "
            f"{'—' if tr is None else f'{tr:.2f}'} | {100 * row.final_change:.2g} % | "
            f"{row.swing_deg:.1f} | {row.sink_rate_m_s:.2f}, {row.forward_speed_m_s:+.2f} |"
        )
    lines += ["", f"Command: `{command}`; wall time {wall:.0f} s.", ""]
    return "\n".join(lines)


def plot(results: list[PointResult], grid: CalibrationGrid, path: Path) -> Path:
    """Targets met and violation over the grid: the first axis across, the second up (one row
    when there is one axis), one panel per value of the third; each combination of further
    axes is a row of panels, named in the panels' titles. Returns ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(grid.axes)
    kx = keys[0]
    ky = keys[1] if len(keys) > 1 else None
    kp = keys[2] if len(keys) > 2 else None
    rest = keys[3:]
    xs = grid.axes[kx]
    ys = grid.axes[ky] if ky is not None else (None,)
    panels = grid.axes[kp] if kp is not None else (None,)
    rows = list(itertools.product(*(grid.axes[k] for k in rest))) or [()]
    n_targets = max((len(r.targets) for r in results), default=6)
    fig, axes = plt.subplots(len(rows), len(panels), figsize=(5.5 * len(panels), 4.5 * len(rows)),
                             constrained_layout=True, squeeze=False)  # fmt: skip

    def same(a: float | None, b: float | None) -> bool:
        return a is None or b is None or math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)

    for i_row, fixed in enumerate(rows):
        for k, c in enumerate(panels):
            ax = axes[i_row, k]
            met = np.full((len(ys), len(xs)), np.nan)
            vio = np.full((len(ys), len(xs)), np.nan)
            for r in results:
                pt = r.point or {}
                if kp is not None and not same(pt.get(kp), c):
                    continue
                if not all(same(pt.get(key), v) for key, v in zip(rest, fixed, strict=True)):
                    continue
                j = next((j for j, v in enumerate(xs) if same(pt.get(kx), v)), None)
                i = next((i for i, v in enumerate(ys) if same(pt.get(ky) if ky else None, v)), None)
                if i is None or j is None:
                    continue
                met[i, j], vio[i, j] = r.targets_met, r.violation
            extent = (-0.5, len(xs) - 0.5, -0.5, len(ys) - 0.5)
            im = ax.imshow(met, origin="lower", cmap="viridis", vmin=0, vmax=n_targets,
                           aspect="auto", extent=extent)  # fmt: skip
            for i in range(len(ys)):
                for j in range(len(xs)):
                    if np.isfinite(met[i, j]):
                        ax.text(j, i, f"{met[i, j]:.0f}/{n_targets}\n{vio[i, j]:.2f}",
                                ha="center", va="center", color="w", fontsize=8)  # fmt: skip
            ax.set_xticks(range(len(xs)), [axis_value(kx, v) for v in xs])
            ax.set_xlabel(axis_label(kx))
            if ky is not None:
                ax.set_yticks(range(len(ys)), [axis_value(ky, v) for v in ys if v is not None])
                ax.set_ylabel(axis_label(ky))
            else:
                ax.set_yticks([])
            title = []
            if kp is not None and c is not None:
                title.append(f"{axis_label(kp)} {axis_value(kp, c)}")
            title += [
                f"{axis_label(key)} {axis_value(key, v)}"
                for key, v in zip(rest, fixed, strict=True)
            ]
            ax.set_title(", ".join([*title, "targets met / violation"]), fontsize=10)
            fig.colorbar(im, ax=ax, shrink=0.9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def load_calibration(path: Path) -> dict[str, Any]:
    """A finished ``calibration.json`` read back: ``grid`` (:class:`CalibrationGrid`),
    ``results`` (list of :class:`PointResult`), ``budget`` (``"tiny"`` or ``"full"``),
    ``seed``, ``model`` (``"paper_2021"`` when the file predates the models) and ``data`` (the
    raw JSON).

    Raises:
        OSError, ValueError, KeyError, TypeError: not a readable calibration.json.
    """
    data = load_json(path, what="calibration")
    model = str(data.get("model", "paper_2021"))
    if model not in MODELS:
        raise ValueError(f"model {model!r}; valid: one of {list(MODELS)}")
    return {
        "grid": CalibrationGrid.from_dict(data["grid"]),
        "results": [PointResult.from_dict(d, model=model) for d in data["points"]],
        "budget": "tiny" if data["budget"] == TINY_CALIBRATION_BUDGET.name else "full",
        "seed": int(data["seed"]),
        "model": model,
        "data": data,
    }


def read_points(path: Path, model: str, budget: str, seed: int) -> list[PointResult]:
    """The finished points of an interrupted run (its ``points.jsonl``).

    Raises:
        ValueError: a line that is not a point, or a point of another model, budget or seed
            (named with its line number).
    """
    out = []
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
            r = PointResult.from_dict(d)
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}:{n}: not a calibration point ({exc})") from exc
        run = (d.get("model"), d.get("budget"), d.get("seed"))
        if run != (model, budget, seed):
            raise ValueError(
                f"{path}:{n}: a point of model {run[0]!r}, budget {run[1]!r}, seed {run[2]!r}; "
                f"this run is model {model!r}, budget {budget!r}, seed {seed!r}"
            )
        out.append(r)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m aerobat_gym.studies.calibration",
        description="Calibrate the unpublished parameters of a model (paper_2021: balance, body "
        "length and plate chord; as_built: balance and feathering stiffness) against the "
        "paper's published behaviour (the reproduction's targets) on a grid.",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default results/calibration-YYYYmmdd-HHMMSS)",
    )
    parser.add_argument(
        "--budget",
        choices=("tiny", "full"),
        default="full",
        help="tiny: two points, one generation per search; full: the grid",
    )
    parser.add_argument(
        "--model",
        choices=tuple(MODELS),
        default="paper_2021",
        help="the model to calibrate: paper_2021 (the paper's v1 robot, default) or as_built "
        "(plates behind the bones, feathering, inflow, body drag, micro-servo FDCs)",
    )
    parser.add_argument("--seed", type=int, default=0, help="optimizer seed (default 0)")
    parser.add_argument(
        "--regrade",
        type=Path,
        default=None,
        metavar="CALIBRATION_JSON",
        help="rank the points of a finished calibration.json again (the current ranking rule) "
        "and redo only the robustness grading and the sensitivity; --budget, --seed and "
        "--model are taken from it",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help=f"continue an interrupted run in --out: the points in its {POINTS_FILE} are kept, "
        "the others flown",
    )
    args = parser.parse_args(argv)  # fmt: skip
    if args.resume and (args.out is None or args.regrade is not None):
        print("error: --resume needs the interrupted run's --out, and no --regrade",
              file=sys.stderr)  # fmt: skip
        return EXIT_REFUSED
    out = args.out if args.out is not None else _io.default_out_dir("calibration")
    clash = _io.existing_outputs(out, OUTPUT_FILES if args.resume else (*OUTPUT_FILES, POINTS_FILE))
    if clash:
        hint = "" if args.resume or clash != [POINTS_FILE] else " or --resume to continue it"
        print(f"error: output folder {out} already holds a calibration ({', '.join(clash)}); "
              f"pass a new --out{hint}", file=sys.stderr)  # fmt: skip
        return EXIT_REFUSED
    from tqdm import tqdm

    previous = None
    if args.regrade is not None:
        try:
            previous = load_calibration(args.regrade)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            print(f"error: --regrade {args.regrade}: not a readable calibration.json ({exc})",
                  file=sys.stderr)  # fmt: skip
            return EXIT_REFUSED
        results, grid = previous["results"], previous["grid"]
        args.budget, args.seed, args.model = previous["budget"], previous["seed"], previous["model"]
        if not results:
            print(f"error: --regrade {args.regrade} holds no grid points", file=sys.stderr)
            return EXIT_REFUSED
    else:
        grid = (TINY_GRIDS if args.budget == "tiny" else GRIDS)[args.model]
    budget = (TINY_CALIBRATION_BUDGETS if args.budget == "tiny" else CALIBRATION_BUDGETS)[
        args.model
    ]
    done: list[PointResult] = []
    points_path = out / POINTS_FILE
    if args.resume and points_path.exists():
        try:
            done = read_points(points_path, args.model, budget.name, args.seed)
        except (OSError, ValueError) as exc:
            print(f"error: --resume: {exc}", file=sys.stderr)
            return EXIT_REFUSED
        print(f"resuming {out}: {len(done)} of {len(grid.points())} points done")

    def save_point(r: PointResult) -> None:
        out.mkdir(parents=True, exist_ok=True)
        line = json.dumps({**r.to_dict(), "budget": budget.name, "seed": args.seed})
        with points_path.open("a", encoding="utf-8") as f:
            f.write(line + "\n")

    t0 = time.perf_counter()
    n_points = 0 if previous is not None else len(grid.points())
    bar = tqdm(total=n_points + 2, desc=f"calibration ({args.model}, {args.budget})",
               unit="point")  # fmt: skip

    def progress(label: str) -> None:
        bar.set_postfix_str(label)
        bar.update()

    if previous is None:
        results = run_grid(grid, budget, seed=args.seed, model=args.model, progress=progress,
                           done=done, on_point=save_point)  # fmt: skip
    duration = 1.0 if args.budget == "tiny" else 5.0
    grade_robustness(results, duration=duration, progress=bar.set_postfix_str)
    bar.update()
    best = min(results, key=PointResult.rank_key)
    sens = sensitivity(best.params(), best.l_ref_zp, best.K_c, duration=duration,
                       perturbations=PERTURBATIONS[args.model])  # fmt: skip
    bar.set_postfix_str("sensitivity")
    bar.update()
    bar.close()
    wall = time.perf_counter() - t0
    command = " ".join([parser.prog, *(sys.argv[1:] if argv is None else argv)])
    out.mkdir(parents=True, exist_ok=True)
    data = {
        "model": args.model,
        "grid": grid.to_dict(),
        "budget": budget.name,
        "kc_bound_m_per_rad": budget.kc_bound,
        "kc_swing_deg": budget.kc_swing_deg,
        "zp_margin": budget.zp_margin,
        "seed": args.seed,
        "points": [r.to_dict() for r in results],
        "chosen": best.to_dict(),
        "on_grid_edge": grid.edges(best.point or {}),
        "sensitivity": [row.to_dict() for row in sens],
        "meta": _io.provenance(command, wall),
    }
    if previous is not None:
        data["regraded_from"] = {"path": str(args.regrade), "meta": previous["data"].get("meta")}
    (out / "calibration.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    md = markdown(results, best, sens, grid, command, wall, model=args.model)
    (out / "calibration.md").write_text(md, encoding="utf-8")
    plot(results, grid, out / "calibration.png")
    print(md)
    print(f"wrote {out}/" + ", ".join(OUTPUT_FILES))
    return 0 if math.isfinite(best.violation) else 1


if __name__ == "__main__":
    sys.exit(main())
