"""Evaluate the paper's controller and trained PPO runs on the same held-out episodes.

:func:`main` is ``python evaluate.py`` in a checkout and the ``aerobat-evaluate`` console script
of an installed package; both take the same flags.

Deterministic actions, normalization statistics frozen, 50 held-out episode seeds by default
(1000-1049, never used by train.py's runs; checked per run). Reports per task and policy the
mean and the interquartile mean of every metric with 95 % stratified-bootstrap intervals
(rliable), over the episodes of each run and, for several runs (training seeds), over all of
them, and the issue's target as PASS / FAIL against the paper's controller. Writes a new
folder: per-episode CSV and JSON, report.json, report.md (the tables and verdicts), rliable's
interval plot and pitch traces per task, and with ``--video`` one real-time video per policy
(MP4 with imageio-ffmpeg installed, else GIF). Protocol, metric definitions, statistics and the
verdict rule: docs/evaluation.md. ``--physics`` evaluates everything again on held-out physics
(mass, FDC bandwidth, sensor noise, mean wind; :mod:`agents.evaluation.robustness`), one
subfolder per condition, with ``robustness.md`` comparing PPO with the baseline on each.

Examples::

    python evaluate.py --all-shipped --out results/main    # the main job: agents/trained/
    python evaluate.py --shipped --env Aerobat/PitchHold-v1
    python evaluate.py --env Aerobat/PitchHold-v1 --baseline \\
        --runs runs/Aerobat_PitchHold-v1/seed0 runs/Aerobat_PitchHold-v1/seed1 \\
        runs/Aerobat_PitchHold-v1/seed2 --out results/my-eval
    python evaluate.py --env Aerobat/GustRejection-v1 --episodes 5 --baseline
    python evaluate.py --all-shipped --physics all --out results/robustness
"""

from __future__ import annotations

import argparse
import re
import shlex
import sys
from pathlib import Path

from agents import cli
from agents.errors import ConfigError

MAX_SEED = 2**32 - 1  # numpy's legacy seeding range; Gymnasium takes any int >= 0
MAX_EPISODES = 10_000  # per policy: over a day of episodes at 10 s each
#: bootstrap replications: 10x the default; memory grows with reps x episodes x metrics
MAX_BOOTSTRAP_REPS = 100_000
#: the shipped agents of a checkout; an installed package leaves them out (README, "Installing")
SHIPPED = Path(__file__).resolve().parent.parent / "trained"
#: where the shipped agents are for an installed package
SHIPPED_SOURCE = "https://github.com/aerobat-gym/aerobat_gym/tree/main/agents/trained"


def parse_seeds(text: str) -> list[int]:
    """'A-B' (inclusive), 'A,B,C', 'A' or a mix ('1-3,7') -> list of ints."""
    ranges, count = [], 0
    for part in text.split(","):
        m = re.fullmatch(r"(-?\d+)(?:-(-?\d+))?", part.strip())
        if not m:
            raise argparse.ArgumentTypeError(f"{text!r}: use A-B, A,B,C or A (integers)")
        lo = int(m.group(1))
        hi = lo if m.group(2) is None else int(m.group(2))
        if hi < lo:
            raise argparse.ArgumentTypeError(f"{text!r}: {lo}-{hi} is empty; valid: A-B, A <= B")
        count += hi - lo + 1
        if count > MAX_EPISODES:  # checked before building the list
            raise argparse.ArgumentTypeError(
                f"{text!r} is {count} or more episodes per policy; valid: at most {MAX_EPISODES}"
            )
        for v in (lo, hi):
            if not 0 <= v <= MAX_SEED:
                raise argparse.ArgumentTypeError(
                    f"{text!r}: seed {v} is invalid; valid: integers in [0, {MAX_SEED}]"
                )
        ranges.append((lo, hi))
    seeds = [seed for lo, hi in ranges for seed in range(lo, hi + 1)]
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"{text!r} repeats a seed; valid: each seed once")
    return seeds


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        description="Evaluate the baseline and PPO runs on Aerobat tasks (held-out seeds)."
    )
    cli.add_env(ap)
    ap.add_argument(
        "--shipped",
        action="store_true",
        help="the shipped agents: every seed of <agents-dir>/<Task>/shipped.json against the "
        "baseline (implies --baseline); --env picks one task, else all of them",
    )
    ap.add_argument(
        "--all-shipped",
        action="store_true",
        help="the main job: --shipped on every task that has shipped agents",
    )
    ap.add_argument(
        "--version",
        default="newest",
        help="with --shipped and no --env: which versions' tasks: newest (default: each task's "
        "newest version with shipped agents), all, or vN (e.g. v1)",
    )
    ap.add_argument(
        "--agents-dir",
        type=Path,
        default=SHIPPED,
        help="with --shipped: the folder of task folders (default agents/trained)",
    )
    ap.add_argument(
        "--seeds",
        type=parse_seeds,
        default=None,
        help="held-out episode seeds: A-B inclusive, or A,B,C (default 1000-1049, 50 episodes)",
    )
    ap.add_argument(
        "--episodes",
        type=cli.int_in(1, MAX_EPISODES),
        default=None,
        help="N episodes: seeds 1000 to 1000 + N - 1 (instead of --seeds; the protocol: >= 50)",
    )
    ap.add_argument(
        "--runs",
        "--run",
        dest="runs",
        type=Path,
        nargs="+",
        action="extend",
        default=[],
        help="run folders to evaluate (several: training seeds, also aggregated together; "
        "--run A --run B and --runs A B alike): train.py's, or rl_zoo3.train's "
        "(<log>/ppo/<Env-Id>_<n>/; its final model, and its statistics only with "
        "--trust-pickle: they are a pickle)",
    )
    ap.add_argument("--baseline", action="store_true", help="evaluate the paper's controller")
    ap.add_argument(
        "--model",
        choices=("best", "final"),
        default="best",
        help="which model of a run folder (default best, falls back to final)",
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder, new or empty (default: a new results/eval-<time> or "
        "results/shipped-<time>)",
    )
    ap.add_argument(
        "--bootstrap-reps",
        type=cli.int_in(100, MAX_BOOTSTRAP_REPS),
        default=None,
        help=f"bootstrap replications of the intervals, 100 to {MAX_BOOTSTRAP_REPS} "
        "(default 10000)",
    )
    cli.add_progress(ap)
    cli.add_trust_pickle(
        ap,
        "allow runs whose files need pickle (vecnormalize.pkl of old runs and of rl-zoo3 "
        "runs, model files with unknown pickled entries); a pickle can run code, so only for "
        "files you trust",
    )
    cli.add_foreign_envs(ap)
    ap.add_argument(
        "--video",
        action="store_true",
        help="record one episode per policy (first seed) as a video in real time: MP4 "
        "(needs imageio-ffmpeg: pip install aerobat_gym[video]), else an animated GIF",
    )
    ap.add_argument(
        "--physics",
        nargs="+",
        metavar="NAME",
        default=None,
        help="held-out physics: evaluate every job under each condition (nominal, mass, "
        "fdc_bandwidth, sensor_noise, wind, or all), each into a subfolder of --out named "
        "after it, plus robustness.md and robustness.json comparing PPO with the baseline "
        "(docs/evaluation.md); default: the nominal task alone, no subfolders",
    )
    args = ap.parse_args(argv)
    if args.physics is not None:
        from agents.evaluation.robustness import parse_conditions

        try:
            args.physics = parse_conditions(args.physics)
        except ValueError as exc:
            ap.error(f"--physics: {exc}")
    if args.seeds is not None and args.episodes is not None:
        ap.error("--seeds and --episodes exclude each other (--episodes N: seeds 1000-...)")
    if args.seeds is None:  # the held-out seeds 1000-1049, or the first N from 1000
        from agents.evaluation.run import DEFAULT_SEEDS

        n = args.episodes or len(DEFAULT_SEEDS)
        args.seeds = list(range(DEFAULT_SEEDS.start, DEFAULT_SEEDS.start + n))
    if args.all_shipped:
        if args.env is not None:
            ap.error("--all-shipped evaluates every task; for one: --shipped --env ENV_ID")
        args.shipped = True
    if args.version != "newest" and (not args.shipped or args.env is not None):
        ap.error("--version chooses among the shipped tasks: give it with --all-shipped")
    if args.shipped:
        if args.runs:
            ap.error("--runs and --shipped exclude each other (--shipped evaluates --agents-dir)")
        return args
    if args.env is None:
        ap.error("give --env ENV_ID (or --shipped)")
    if not args.baseline and not args.runs:
        ap.error("nothing to evaluate: give --baseline and/or --runs RUN [RUN ...]")
    return args


def _shipped_jobs(args, known: list[str]):
    """The shipped tasks' jobs (each: the baseline and every seed) and notes to print: the
    one of ``--env`` (``<agents-dir>/<Task>/shipped.json`` alone), else every task folder's."""
    from agents.cli import check_env_id
    from agents.evaluation.policies import load_runs
    from agents.evaluation.shipped import (
        FILE,
        find_shipped,
        read_shipped,
        select_versions,
        task_folder,
    )

    notes = []
    if not args.agents_dir.is_dir():
        raise ConfigError(
            f"--agents-dir {args.agents_dir} is not a folder; an installed package leaves the "
            f"shipped agents out: get agents/trained of the repository ({SHIPPED_SOURCE}) and "
            "give its path with --agents-dir"
        )
    if args.env is not None:
        folder = task_folder(args.agents_dir, args.env)
        if not (folder / FILE).is_file():
            valid = sorted(f"Aerobat/{p.parent.name}" for p in args.agents_dir.glob(f"*/{FILE}"))
            raise ConfigError(
                f"--env {args.env} has no shipped agent; valid with --shipped: {valid} "
                f"(no {folder / FILE})"
            )
        tasks = [read_shipped(folder)]
    else:
        tasks, skipped = find_shipped(args.agents_dir)
        notes += [f"note: {p} has no {FILE}; skipped" for p in skipped]
        if not tasks:
            raise ConfigError(
                f"no shipped agents in {args.agents_dir} (task folders with a {FILE}; "
                "see docs/evaluation.md)"
            )
        chosen = select_versions(tasks, args.version)
        left = [t.env_id for t in tasks if t not in chosen]
        if left:
            notes.append(
                f"note: --version {args.version}: not evaluated {left} (--version all for every "
                "shipped task)"
            )
        tasks = chosen
    for t in tasks:
        check_env_id(t.env_id, f"{t.folder}/{FILE}", args.allow_foreign_env)
        if t.env_id not in known:
            raise ConfigError(
                f"{t.folder}/{FILE}: unknown env id {t.env_id!r}; registered: {known}"
            )
    jobs = []
    for t in tasks:
        job, more = load_runs(
            t.env_id,
            list(t.runs),
            args.model,
            args.trust_pickle,
            baseline=True,
            shipped=t.best,
            allow_foreign_env=args.allow_foreign_env,
        )
        jobs.append(job)
        notes += more
    return jobs, notes


def _evaluate_conditions(by_condition, seeds, out: Path, common: dict, settings: dict) -> None:
    """``--physics``: each condition's evaluation into ``out/<condition>/``, then
    ``robustness.json`` and ``robustness.md`` in ``out``."""
    from agents.evaluation import robustness as rb
    from agents.evaluation import run as ev

    reports = {}
    for c, prepared in by_condition.items():
        print(f"\nphysics {c}: {rb.DESCRIPTIONS[c]}")
        (out / c).mkdir()
        physics = {"physics": {"name": c, "env_kwargs": rb.condition_json(c)}}
        reports[c] = ev.evaluate(
            prepared, seeds, out / c, **common, settings={**settings, **physics},
            desc=f"physics {c}",
        )  # fmt: skip
    jobs = [p.job for p in next(iter(by_condition.values()))]
    report = rb.robustness_report(reports, settings, rb.training_settings(jobs))
    written = rb.write_robustness(out, report)
    print("\n" + rb.markdown_robustness(report), end="")
    print(f"\nwrote {out}/: " + ", ".join([*by_condition, *(p.name for p in written)]))


def main(argv=None) -> int:
    args = parse_args(argv)
    import gymnasium as gym

    import aerobat_gym  # noqa: F401  (registers the tasks)
    from agents.cli import check_env_id
    from agents.evaluation import run as ev
    from agents.evaluation.policies import load_runs
    from agents.model_io import LoadError
    from agents.ppo import environment_info
    from agents.stats import StatsError

    known = sorted(k for k in gym.registry if k.startswith("Aerobat/"))
    prepared: list = []
    try:
        if args.out is not None and (problem := ev.output_problem(args.out)):
            raise ConfigError(problem)
        if args.shipped:
            jobs, notes = _shipped_jobs(args, known)
        else:
            check_env_id(args.env, "--env", args.allow_foreign_env)
            if args.env not in gym.registry:
                raise ConfigError(f"unknown env id {args.env!r}; registered: {known}")
            resolved = [Path(r).resolve() for r in args.runs]
            twice = sorted({str(r) for r in resolved if resolved.count(r) > 1})
            if twice:
                raise ConfigError(f"--runs lists {twice[0]} more than once")
            job, notes = load_runs(
                args.env,
                args.runs,
                args.model,
                args.trust_pickle,
                baseline=args.baseline,
                allow_foreign_env=args.allow_foreign_env,
            )
            jobs = [job]
        by_condition: dict[str, list] = {}
        if args.physics is None:
            for job in jobs:
                prepared.append(ev.Prepared(job))
        else:
            from agents.evaluation import robustness as rb

            conditioned = {c: [rb.apply_condition(job, c) for job in jobs] for c in args.physics}
            for c, cjobs in conditioned.items():  # every env made before anything is written
                for job in cjobs:
                    prepared.append(ev.Prepared(job))
                    by_condition.setdefault(c, []).append(prepared[-1])
        for run, used in ev.held_out_notes(jobs, args.seeds).items():
            notes.append(
                f"note: seeds {ev.seeds_text(used)} reset {run}'s training or its evaluations; "
                "those episodes are not held out"
            )
        out = ev.claim_output(args.out, "shipped" if args.shipped else "eval")
    except (ConfigError, LoadError, StatsError, OSError) as exc:
        for p in prepared:
            p.close()
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for note in notes:
        print(note)
    settings = {
        "command": " ".join(
            shlex.quote(a)
            for a in [*cli.launcher("evaluate.py"), *(sys.argv[1:] if argv is None else argv)]
        ),
        "environment": environment_info(),
        "model": args.model,
    }
    common = {
        "reps": args.bootstrap_reps or ev.DEFAULT_REPS,
        "progress": not args.no_progress,
        "video": args.video,
    }
    try:
        if args.physics is None:
            ev.evaluate(prepared, args.seeds, out, **common, settings=settings)
        else:
            _evaluate_conditions(by_condition, args.seeds, out, common, settings)
    except BaseException:
        for p in prepared:  # the conditions not reached yet
            p.close()
        ev.release_output(out)
        if out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # nothing half-written: no empty folder either
        raise
    ev.release_output(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
