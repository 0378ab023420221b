"""The summary tables of docs/agents_v2.md, printed from the stored evaluations.

Usage (from the repo root)::

    python tools/agents_v2_tables.py [--data DIR] [--clean DIR] [--winds DIR ...]

(defaults: docs/data/agents/v2, docs/data/agents/v2-clean, and docs/data/agents/v2-wind05 and
v2-wind08). Reads each task's held-out-physics evaluation (``<data>/eval-<task>/robustness.json``
and its ``nominal/report.json``, written by ``evaluate.py --shipped --env Aerobat/<Task>-v2
--physics all``) and prints, as Markdown: the training table (from the run files of
``agents/trained`` and ``<data>/curves_<Task>.json``), the held-out-seed table (whole-episode
and settled-window RMSE with intervals, survival, verdict), the held-out-physics table
(baseline / PPO settled RMSE IQM and PPO's change per condition), where ``--clean`` holds the
same evaluation of the clean-sensor agents, the two trainings side by side, and, for the tasks
that ``--winds`` holds evaluations of in other trainings (wind range and budget: each such folder
has a ``training.json`` of the steps per seed), each training's held-out physics.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

TASKS = ("PitchHold", "PitchTrack", "GustRejection", "AttitudeHold")
CONDITION_WORDS = {
    "nominal": "nominal",
    "mass": "mass +-10 %",
    "fdc_bandwidth": "FDC bandwidth x0.7",
    "sensor_noise": "sensor noise",
    "wind": "mean wind 1 m/s",
}


def _find(root: Path, task: str) -> Path | None:
    """The evaluation folder of ``task`` under ``root`` (eval-<task> or a combined one)."""
    for folder in sorted(root.glob("eval-*")):
        rob = folder / "robustness.json"
        if rob.is_file() and f"Aerobat/{task}-v2" in json.loads(rob.read_text())["tasks"]:
            return folder
    return None


def _ci(e: dict, fmt: str = "{:.2f}") -> str:
    return f"{fmt.format(e['value'])} [{fmt.format(e['ci'][0])}, {fmt.format(e['ci'][1])}]"


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %"


def held_out_seeds(root: Path) -> list[str]:
    lines = [
        "| task | policy | whole-episode RMSE (deg) | settled RMSE (deg) | survival | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for task in TASKS:
        folder = _find(root, task)
        if folder is None:
            continue
        env_id = f"Aerobat/{task}-v2"
        rob = json.loads((folder / "robustness.json").read_text())["tasks"][env_id]
        rows = json.loads((folder / "nominal" / "report.json").read_text())["tasks"][env_id]
        verdict = rob["conditions"]["nominal"]["verdict"]
        for side in ("baseline_row", "ppo_row"):
            m = rows["rows"][rob[side]]["metrics"]
            cell = ""
            if side == "ppo_row" and verdict is not None:
                change = rob["conditions"]["nominal"]["change"]
                cell = f"**{'PASS' if verdict['met'] else 'FAIL'}, {100 * change:+.0f} %**"
            lines.append(
                f"| {task}-v2 | {rob[side]} | {_ci(m['pitch_rmse_wingbeat_deg']['iqm'])} | "
                f"{_ci(m['pitch_rmse_settled_deg']['iqm'])} | "
                f"{_pct(m['survived']['mean']['value'])} | {cell} |"
            )
    return lines


def _cell(entry: dict) -> str:
    b, p = entry["baseline"], entry["ppo"]
    notes = [f"{100 * entry['change']:+.0f} %"] + [
        f"{who} survives {_pct(s['survival']['value'])}"
        for who, s in (("baseline", b), ("PPO", p))
        if s["survival"]["value"] < 1.0
    ]
    return f"{b['rmse']['value']:.2f} / {p['rmse']['value']:.2f} ({'; '.join(notes)})"


def held_out_physics(root: Path) -> list[str]:
    found = {t: _find(root, t) for t in TASKS}
    tasks = [t for t in TASKS if found[t] is not None]
    reports = {
        t: json.loads((found[t] / "robustness.json").read_text())["tasks"][f"Aerobat/{t}-v2"]
        for t in tasks
    }
    lines = [
        "| condition | " + " | ".join(f"{t}-v2: baseline / PPO" for t in tasks) + " |",
        "|---|" + "---|" * len(tasks),
    ]
    for cond, words in CONDITION_WORDS.items():
        cells = [_cell(reports[t]["conditions"][cond]) for t in tasks]
        lines.append(f"| {words} | " + " | ".join(cells) + " |")
    verdicts = []
    for t in tasks:
        v = reports[t]["verdict"]
        verdicts.append("PASS" if v["met"] else "FAIL (" + ", ".join(v["failing"]) + ")")
    lines.append("| target (>= 15 % below on every condition) | " + " | ".join(verdicts) + " |")
    return lines


def side_by_side(root: Path, clean: Path) -> list[str]:
    lines = [
        "| task | condition | baseline | PPO, clean sensors | PPO, noise + randomization |",
        "|---|---|---|---|---|",
    ]
    for task in TASKS:
        a, b = _find(clean, task), _find(root, task)
        if a is None or b is None:
            continue
        env_id = f"Aerobat/{task}-v2"
        ra = json.loads((a / "robustness.json").read_text())["tasks"][env_id]["conditions"]
        rb = json.loads((b / "robustness.json").read_text())["tasks"][env_id]["conditions"]
        for cond in ("nominal", "sensor_noise", "wind"):
            base = rb[cond]["baseline"]["rmse"]["value"]
            lines.append(
                f"| {task}-v2 | {CONDITION_WORDS[cond]} | {base:.2f} | "
                f"{ra[cond]['ppo']['rmse']['value']:.2f} ({100 * ra[cond]['change']:+.0f} %) | "
                f"{rb[cond]['ppo']['rmse']['value']:.2f} ({100 * rb[cond]['change']:+.0f} %) |"
            )
    return lines


def _training_wind(rob: dict) -> str:
    """The mean-wind range the runs of a robustness.json task entry trained in, "lo-hi m/s"."""
    winds = {
        tuple(kw.get("domain_randomization", {}).get("wind_speed", (0.0, 0.0)))
        for kw in rob["ppo_trained_on"].values()
    }
    if len(winds) != 1:
        raise ValueError(f"the runs trained in different winds: {sorted(winds)}")
    lo, hi = winds.pop()
    return f"U({lo:g}, {hi:g}) m/s"


def _steps_per_seed(root: Path, env_id: str, agents: Path, data: Path) -> int:
    """Training steps per seed of the runs evaluated under ``root``: for the shipped agents'
    data folder, their run files (``agents/<Task>-v2/seed*/meta.json``); for another folder,
    its ``training.json`` (env id -> steps per seed, written when the runs were evaluated)."""
    if root.resolve() == data.resolve():
        task = env_id.removeprefix("Aerobat/")
        steps = {
            json.loads(m.read_text())["num_timesteps"]
            for m in sorted((agents / task).glob("seed*/meta.json"))
        }
    else:
        steps = {json.loads((root / "training.json").read_text())[env_id]}
    if len(steps) != 1:
        raise ValueError(f"{root}: the runs of {env_id} trained for different budgets: {steps}")
    return steps.pop()


def _millions(steps: int) -> str:
    return f"{round(steps / 1e5) / 10:g}M"


def training_winds(roots: list[Path], agents: Path, data: Path) -> list[str]:
    """Per task evaluated in more than one training (the eval folders under ``roots``: wind
    range and budget): PPO's settled RMSE IQM and change per condition for each, the verdict."""
    lines = [
        "| task | training wind | steps per seed | "
        + " | ".join(CONDITION_WORDS.values())
        + " | target |",
        "|---|---|---|" + "---|" * len(CONDITION_WORDS) + "---|",
    ]
    for task in TASKS:
        env_id = f"Aerobat/{task}-v2"
        entries = {}
        for root in roots:
            folder = _find(root, task)
            if folder is None:
                continue
            e = json.loads((folder / "robustness.json").read_text())["tasks"][env_id]
            entries[(_training_wind(e), _steps_per_seed(root, env_id, agents, data))] = e
        if len(entries) < 2:
            continue
        for (wind, steps), e in sorted(entries.items()):
            cells = []
            for cond in CONDITION_WORDS:
                c = e["conditions"][cond]
                cell = f"{c['ppo']['rmse']['value']:.2f} ({100 * c['change']:+.0f} %)"
                survival = c["ppo"]["survival"]["value"]
                if survival < 1.0:
                    cell += f", survives {100 * survival:.0f} %"
                cells.append(cell)
            v = e["verdict"]
            verdict = v["status"] + (f" ({', '.join(v['failing'])})" if v["failing"] else "")
            lines.append(
                f"| {task}-v2 | {wind} | {_millions(steps)} | "
                + " | ".join(cells)
                + f" | {verdict} |"
            )
    return lines


def training(agents: Path, data: Path) -> list[str]:
    """Per task: steps per seed, wall time per seed, steps/s, best training evaluation per
    seed (run files of ``agents/trained/<Task>-v2``) and steps to plateau (``curves_*.json``)."""
    lines = [
        "| task | steps per seed | wall time per seed (s) | steps/s per run | best training "
        "evaluation (seeds 0-4) | steps to plateau (mean of the seeds) |",
        "|---|---|---|---|---|---|",
    ]
    for task in TASKS:
        runs = sorted((agents / f"{task}-v2").glob("seed*/meta.json"))
        curves = data / f"curves_{task}.json"
        if not runs or not curves.is_file():
            continue
        metas = [json.loads(m.read_text()) for m in runs]
        walls = [
            m.get("wall_seconds_this_session", 0.0)
            + sum(h.get("wall_seconds_this_session", 0.0) for h in m.get("history", []))
            for m in metas
        ]
        rates = [m["num_timesteps"] / w for m, w in zip(metas, walls, strict=True)]
        best = [json.loads((m.parent / "best" / "best.json").read_text()) for m in runs]
        plateau = json.loads(curves.read_text())["mean"]["plateau"]
        lines.append(
            f"| {task}-v2 | {metas[0]['num_timesteps']:,} | "
            + ", ".join(f"{w:.0f}" for w in walls)
            + f" | {min(rates):,.0f}-{max(rates):,.0f} | "
            + ", ".join(f"{b['mean_reward']:.1f}" for b in best)
            + f" | {plateau['step'] / 1000:.0f}k"
            + (", still rising" if plateau["still_rising"] else "")
            + " |"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("docs/data/agents/v2"))
    ap.add_argument("--clean", type=Path, default=Path("docs/data/agents/v2-clean"))
    ap.add_argument("--agents", type=Path, default=Path("agents/trained"))
    ap.add_argument(
        "--winds", type=Path, nargs="*",
        default=[Path("docs/data/agents/v2-wind05"), Path("docs/data/agents/v2-wind08")],
        help="folders of evaluations of agents trained otherwise than the shipped ones (wind "
        "range or budget), each with a training.json of steps per seed",
    )  # fmt: skip
    args = ap.parse_args(argv)
    print("Training:\n")
    print("\n".join(training(args.agents, args.data)))
    print("\nHeld-out seeds (settled-window verdict):\n")
    print("\n".join(held_out_seeds(args.data)))
    print("\nHeld-out physics (settled RMSE IQM, deg):\n")
    print("\n".join(held_out_physics(args.data)))
    if args.clean.is_dir():
        print("\nClean-sensor training against noise + randomization (settled RMSE IQM, deg):\n")
        print("\n".join(side_by_side(args.data, args.clean)))
    winds = [args.data, *(w for w in args.winds if w.is_dir())]
    if len(winds) > 1:
        print("\nTraining winds (PPO's settled RMSE IQM, deg, and change against the baseline):\n")
        print("\n".join(training_winds(winds, args.agents, args.data)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
