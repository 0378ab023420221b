"""Model cards: the ``README.md`` of a shipped task folder, written from what the folder and an
evaluation hold, so a card never says what the files do not.

A card covers what the agents were trained on (env id, version, physics model, git hash), their
budget, seeds and hyperparameters, their held-out scores with intervals (from the main job's
``report.json``; on held-out physics from ``robustness.json`` when given), the failure modes
the held-out episodes show (terminations, the worst episodes, the conditions that miss the
target), notes written by hand, and how to load the shipped agent without unpickling::

    python -m agents.evaluation.cards agents/trained/PitchHold-v2 --report results/main \\
        [--robustness results/robustness] [--notes notes.md]
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import yaml

from aerobat_gym._files import load_json
from agents.errors import ConfigError
from agents.evaluation.report import REPORT_JSON, seeds_text
from agents.evaluation.shipped import read_shipped

CARD = "README.md"
#: The metrics of the card's score table: (report key, column title).
CARD_METRICS = (
    ("pitch_rmse_settled_deg", "pitch RMSE, settled window (deg)"),
    ("pitch_rmse_wingbeat_deg", "pitch RMSE, wingbeat mean (deg)"),
    ("survived", "survival"),
    ("return", "return"),
)


def _cell(metric: dict[str, Any], key: str) -> str:
    stat = metric.get("mean" if key == "survived" else "iqm", {})
    v, (lo, hi) = stat.get("value"), stat.get("ci", (None, None))
    if v is None:
        return "n/a"
    if key == "survived":
        return f"{100 * v:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"
    return f"{v:.2f} [{lo:.2f}, {hi:.2f}]"


def _shown(path: Path) -> str:
    """``path`` relative to the working folder when inside it (a clone's ``results/...``)."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _run_facts(run: Path) -> dict[str, Any]:
    config = yaml.safe_load((run / "config.yaml").read_text())
    meta = load_json(run / "meta.json", what="run metadata")
    try:
        best = load_json(run / "best" / "best.json", what="best model record")
    except (OSError, ValueError):
        best = {}
    return {"config": config, "meta": meta, "best": best}


def _episodes(report_dir: Path, env_id: str) -> list[dict[str, str]]:
    path = report_dir / "episodes.csv"
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return [row for row in csv.DictReader(f) if row["task"] == env_id]


def _failure_modes(rows: list[dict[str, str]], policies: list[str]) -> list[str]:
    out = []
    for policy in policies:
        mine = [r for r in rows if r["policy"] == policy]
        if not mine:
            continue
        ended = [r for r in mine if r["survived"] != "True"]
        reasons = Counter(r["termination_reason"] or "?" for r in ended)
        worst = sorted(mine, key=lambda r: -float(r["pitch_rmse_settled_deg"] or "nan"))[:3]
        worst_text = ", ".join(
            f"seed {r['seed']} ({float(r['pitch_rmse_settled_deg']):.2f} deg"
            + ("" if r["survived"] == "True" else f", ended at {float(r['duration_s']):.2f} s")
            + ")"
            for r in worst
        )
        ended_text = (
            f"{len(ended)} of {len(mine)} episodes ended early ("
            + ", ".join(f"{n} {k}" for k, n in reasons.most_common())
            + ")"
            if ended
            else f"all {len(mine)} episodes flew to the time limit"
        )
        out.append(f"- **{policy}**: {ended_text}; worst settled RMSE: {worst_text}.")
    return out


def _short(commit: str) -> str:
    """A commit's first 12 digits, and ``-dirty`` when the tree had uncommitted changes."""
    dirty = commit.endswith("-dirty")
    return commit.removesuffix("-dirty")[:12] + ("-dirty" if dirty else "")


def _commits(metas) -> list[str]:
    """The git commits the runs trained at, sorted: each run's last session and, for a resumed
    run, the earlier sessions of its ``history`` ("?" where a session recorded none)."""
    found = set()
    for meta in metas:
        for session in (*meta.get("history", []), meta):
            found.add(session.get("git") or "?")
    return sorted(found)


def write_card(
    folder: Path,
    report_dir: Path,
    robustness_dir: Path | None = None,
    notes: str = "",
) -> Path:
    """Write ``folder/README.md``, the model card of a shipped task folder.

    Args:
        folder: the task folder (with ``shipped.json``, agents/evaluation/shipped.py).
        report_dir: an evaluation of it (``evaluate.py --shipped``), with ``report.json`` and
            ``episodes.csv``.
        robustness_dir: an evaluation with ``--physics`` (its ``robustness.json``), or None.
        notes: Markdown written by hand, put under "Known failure modes" (may be empty).

    Returns:
        The card's path.

    Raises:
        ConfigError: the folder is not a shipped task, or the report does not evaluate it.
    """
    task = read_shipped(folder)
    report = load_json(report_dir / REPORT_JSON, what="evaluation report")
    if task.env_id not in report.get("tasks", {}):
        raise ConfigError(
            f"{report_dir / REPORT_JSON} does not evaluate {task.env_id}; it has "
            f"{sorted(report.get('tasks', {}))}"
        )
    scores = report["tasks"][task.env_id]
    facts = {run.name: _run_facts(run) for run in task.runs}
    shipped = facts[task.best]
    hp = shipped["config"]["hyperparams"]
    version = task.env_id.rsplit("-", 1)[1]
    import gymnasium as gym

    env = gym.make(task.env_id, **hp.get("env_kwargs", {}))
    physics = getattr(env.unwrapped, "model", "?")
    env.close()

    lines = [
        f"# {task.env_id}: PPO, {len(task.runs)} training seeds (model card)",
        "",
        "Written by `python -m agents.evaluation.cards` from this folder's run files and the",
        f"evaluation in `{_shown(report_dir)}`; regenerate it after retraining.",
        "",
        "## Trained on",
        "",
        f"- env id `{task.env_id}` (task version {version}), physics model `{physics}` "
        "(`aerobat_gym.params.MODELS`; docs/envs.md), env_kwargs "
        f"`{hp.get('env_kwargs', {})}`",
        "- training robots: "
        + (
            f"train_env_kwargs `{hp['train_env_kwargs']}` on top (sensor noise and domain "
            "randomization to train on; the training evaluations and the scores below fly "
            "env_kwargs alone)"
            if hp.get("train_env_kwargs")
            else "the task as registered (no train_env_kwargs)"
        ),
        "- code: git "
        + ", ".join(f"`{_short(g)}`" for g in _commits(f["meta"] for f in facts.values()))
        + f"; aerobat_gym {shipped['meta'].get('aerobat_gym')}, stable-baselines3 "
        f"{shipped['meta'].get('stable_baselines3')}, torch {shipped['meta'].get('torch')}",
        "",
        "## Budget, seeds, hyperparameters",
        "",
        "| run | seed | steps | wall time (s) | steps/s | best training evaluation "
        "(return, step) |",
        "|---|---|---|---|---|---|",
    ]
    for name, f in facts.items():
        meta, best = f["meta"], f["best"]
        wall = meta.get("wall_seconds_this_session", 0.0) + sum(
            h.get("wall_seconds_this_session", 0.0) for h in meta.get("history", [])
        )
        steps = meta.get("num_timesteps", 0)
        mark = " (shipped)" if name == task.best else ""
        best_text = (
            f"{best['mean_reward']:.2f} at {best.get('num_timesteps', '?'):,}" if best else "n/a"
        )
        lines.append(
            f"| {name}{mark} | {f['config']['seed']} | {steps:,} | {wall:.0f} | "
            f"{steps / wall if wall else 0:.0f} | {best_text} |"
        )
    differ = [n for n, f in facts.items() if f["config"]["hyperparams"] != hp]
    lines += [
        "",
        "The shipped run was chosen by its best training evaluation (its evaluation episodes,",
        "seeds 10000 + seed), never by the held-out episodes below. Hyperparameters"
        + (" (every seed's)" if not differ else f" (the shipped run's; {differ} differ)")
        + ":",
        "",
        "```yaml",
        yaml.safe_dump(hp, sort_keys=False).rstrip(),
        "```",
        "",
        "## Held-out scores",
        "",
        f"IQM [95 % stratified-bootstrap CI] over held-out episode seeds "
        f"{seeds_text(report.get('seeds', []))} ({report.get('episodes_per_policy', '?')} per "
        "policy; PPO over all seeds: their episodes together), survival by its mean, "
        "`evaluate.py --shipped`; the metrics and the verdict rule: docs/evaluation.md.",
        "",
        "| policy | " + " | ".join(t for _, t in CARD_METRICS) + " |",
        "|---|" + "---|" * len(CARD_METRICS),
    ]
    for label, row in scores["rows"].items():
        metrics = row["metrics"]
        cells = [_cell(metrics.get(k, {}), k) for k, _ in CARD_METRICS]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    target = scores.get("target") or {}
    if target.get("line"):
        lines += ["", target["line"]]
    if robustness_dir is not None:
        text = _robustness_section(robustness_dir, task.env_id)
        lines += ["", "## Held-out physics", "", *text]
    lines += ["", "## Known failure modes", ""]
    rows = _episodes(report_dir, task.env_id)
    lines += _failure_modes(rows, list(scores["rows"])) or ["- (no per-episode file)"]
    if notes.strip():
        lines += ["", notes.strip()]
    run_path = f"agents/trained/{folder.name}/{task.best}"
    lines += [
        "",
        "## Loading the shipped agent without unpickling",
        "",
        "From the root of a clone (agents/model_io.py reads the zip's weights as plain tensors;",
        "the statistics are a plain npz):",
        "",
        "```python",
        "from pathlib import Path",
        "",
        "import gymnasium as gym",
        "import yaml",
        "",
        "from agents.model_io import load_ppo",
        "from agents.stats import NormStats",
        "",
        f'run = Path("{run_path}")',
        'hp = yaml.safe_load((run / "config.yaml").read_text())["hyperparams"]',
        f'env = gym.make("{task.env_id}", **hp["env_kwargs"])',
        'model = load_ppo(run / "best/best_model.zip", hp, env.observation_space, '
        "env.action_space)",
        'stats = NormStats.load(run / "best/vecnormalize.npz")',
        "obs, info = env.reset(seed=1000)",
        "terminated = truncated = False",
        "while not (terminated or truncated):",
        "    action, _ = model.predict(stats.normalize_obs(obs), deterministic=True)",
        "    obs, reward, terminated, truncated, info = env.step(action)",
        "```",
        "",
        f"or evaluate it: `python evaluate.py --shipped --env {task.env_id}`.",
        "",
    ]
    path = folder / CARD
    path.write_text("\n".join(lines))
    return path


def _robustness_section(robustness_dir: Path, env_id: str) -> list[str]:
    from agents.evaluation.robustness import load_robustness, markdown_robustness

    data = dict(load_robustness(robustness_dir / "robustness.json"))
    if env_id not in data.get("tasks", {}):
        raise ConfigError(f"{robustness_dir}/robustness.json does not evaluate {env_id}")
    data["tasks"] = {env_id: data["tasks"][env_id]}
    return [markdown_robustness(data).rstrip()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Write a shipped task folder's model card.")
    ap.add_argument("folder", type=Path, help="the task folder, e.g. agents/trained/PitchHold-v2")
    ap.add_argument("--report", type=Path, required=True, help="an evaluate.py --shipped output")
    ap.add_argument("--robustness", type=Path, default=None, help="an --physics output")
    ap.add_argument("--notes", type=Path, default=None, help="Markdown notes written by hand")
    args = ap.parse_args(argv)
    try:
        notes = args.notes.read_text() if args.notes else ""
        path = write_card(args.folder, args.report, args.robustness, notes)
    except (ConfigError, OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
