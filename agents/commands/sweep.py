"""Hyperparameter searches and seed repeats of PPO on Optuna; every trial is a run folder.

:func:`main` is ``python sweep.py`` in a checkout and the ``aerobat-sweep`` console script of an
installed package; both take the same flags.

A study lives in Optuna's RDB storage: by default a SQLite file in the study's folder
(``runs/<env>/<study>/study.db``), so one command works on one machine; with ``--storage
postgresql://...`` any number of workers on any machines share it, each running the same
command. Rerunning a command continues its study; a larger ``--trials`` adds trials.

Examples::

    # 12 trials of 200k steps on PitchHold, bad ones pruned at their evaluations
    python sweep.py --env Aerobat/PitchHold-v1 --study pitchhold-200k --trials 12 \\
        --timesteps 200000
    # the same study from several machines: this command on each one
    python sweep.py --env Aerobat/PitchHold-v1 --study pitchhold-200k --trials 12 \\
        --timesteps 200000 --storage postgresql://aerobat@db-host/optuna
    # the best trial's configuration over three training seeds, 1M steps each
    python sweep.py --repeat-seeds 0 1 2 --study pitchhold-best-seeds \\
        --config runs/Aerobat_PitchHold-v1/pitchhold-200k/trial-0007 --timesteps 1000000
    # summary, best hyperparameters and plots of a study, without training
    python sweep.py --report --env Aerobat/PitchHold-v1 --study pitchhold-200k
"""

from __future__ import annotations

import argparse
import shlex
import signal
import sys
from pathlib import Path

from agents import cli
from agents.errors import ConfigError

#: the longest --heartbeat, in seconds (a dead worker's trial is rerun 5 times as late)
MAX_HEARTBEAT = 3600


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        description="Hyperparameter searches and seed repeats of PPO on Optuna."
    )
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument(
        "--trials",
        type=cli.int_in(1),
        help="search: run trials until the study holds this many (complete, pruned or "
        "running, counting every worker's)",
    )
    mode.add_argument(
        "--repeat-seeds",
        type=cli.seed,
        nargs="+",
        metavar="SEED",
        help="seed repeat: train the configuration of --config once per seed",
    )
    mode.add_argument(
        "--report", action="store_true", help="write and print a study's summary; no training"
    )
    ap.add_argument("--study", required=True, help="study name (also its folder's name)")
    cli.add_env(ap)
    ap.add_argument(
        "--storage",
        default=None,
        help="Optuna RDB storage URL: sqlite:///PATH or postgresql://USER@HOST/DB (default: "
        "sqlite file study.db in the study's folder)",
    )
    ap.add_argument("--timesteps", type=cli.int_in(1), default=None, help="steps per trial")
    ap.add_argument(
        "--space",
        type=Path,
        default=None,
        help="search space YAML (default agents/hyperparams/ppo_search.yml)",
    )
    ap.add_argument(
        "--hyperparams",
        type=Path,
        default=None,
        help="base hyperparameters, zoo-style YAML keyed by env id (default "
        "agents/hyperparams/ppo.yml)",
    )
    ap.add_argument(
        "--config",
        type=Path,
        default=None,
        help="seed repeat: a run folder (a trial's), its config.yaml, or a hyperparameter YAML "
        "(default: the base hyperparameters of --env)",
    )
    cli.add_seed(ap, "(search: the training seed of every trial; default 0)")
    ap.add_argument(
        "--sampler-seed",
        type=cli.seed,
        default=None,
        help="search: seed of the sampler (give each worker its own, or none)",
    )
    ap.add_argument("--no-prune", action="store_true", help="search: never prune a trial")
    ap.add_argument(
        "--n-envs", type=cli.int_in(1), default=None, help="robots per batch (default: YAML)"
    )
    ap.add_argument(
        "--eval-freq", type=cli.int_in(1), default=None, help="env steps between evaluations"
    )
    cli.add_runs_dir(ap)
    ap.add_argument(
        "--checkpoint-freq",
        type=cli.int_in(0),
        default=100_000,
        help="env steps between checkpoints besides those after evaluations (0 = none)",
    )
    cli.add_device(ap)
    ap.add_argument(
        "--heartbeat",
        type=cli.int_in(1, MAX_HEARTBEAT),
        default=None,
        metavar="SECONDS",
        help="seconds between a running trial's heartbeats (default 60); a trial without one "
        "for 5 times as long is dead (its worker was killed): it is failed and run again. Give "
        "every worker of a study the same",
    )
    args = ap.parse_args(argv)
    search_only = ("space", "seed", "sampler_seed")
    if args.repeat_seeds is not None:
        if len(set(args.repeat_seeds)) != len(args.repeat_seeds):
            ap.error(f"--repeat-seeds {args.repeat_seeds} repeats a seed")
        given = [n for n in search_only if getattr(args, n) is not None] + (
            ["no_prune"] if args.no_prune else []
        )
        if given:
            flags = ", ".join("--" + n.replace("_", "-") for n in given)
            ap.error(f"{flags} only apply to a search (--trials), not to --repeat-seeds")
    elif args.config is not None:
        ap.error("--config only applies to --repeat-seeds")
    if args.repeat_seeds is None and args.env is None:
        ap.error("give --env ENV_ID")
    return args


def _command(argv: list[str]) -> str:
    """The command line as run, for command.txt and the log, with every URL's password hidden
    (whatever the flag: argparse also takes ``--stor`` for ``--storage``)."""
    from agents.sweep.storage import mask

    shown = []
    for a in argv:
        if "://" in a:
            flag, sep, value = a.partition("=") if a.startswith("--") else ("", "", a)
            a = flag + sep + mask(value)
        shown.append(a)
    return " ".join(shlex.quote(a) for a in [*cli.launcher("sweep.py"), *shown])


def main(argv=None) -> int:
    args = parse_args(argv)
    import logging

    import optuna

    import aerobat_gym  # noqa: F401  (registers the tasks)
    from agents.sweep import report, specs
    from agents.sweep.space import load_space
    from agents.sweep.storage import HEARTBEAT_INTERVAL, StorageUnavailable
    from agents.sweep.study import load_study, open_study
    from agents.sweep.worker import Interrupted, Worker
    from agents.training import stop_on_signals

    optuna.logging.set_verbosity(logging.ERROR)  # the worker prints its own progress lines

    def log(line: str) -> None:
        print(f"[sweep {args.study}] {line}", flush=True)

    overrides = {"n_envs": args.n_envs, "eval_freq": args.eval_freq}
    heartbeat = HEARTBEAT_INTERVAL if args.heartbeat is None else args.heartbeat
    command = _command(sys.argv[1:] if argv is None else list(argv))
    try:
        if args.env is not None:
            cli.check_env_id(args.env, "--env", foreign_flag=False)
        if args.report:
            study, folder, shown, spec = load_study(
                args.runs_dir, args.env, args.study, args.storage
            )
            print(report.write_report(study, folder, spec, shown, plots=True), end="")
            return 0
        cli.check_device_available(args.device)
        space = None
        if args.trials is not None:
            space = load_space(args.space, prune=not args.no_prune)
            spec = specs.search_spec(
                args.env,
                space,
                hyperparams=args.hyperparams,
                timesteps=args.timesteps,
                seed=0 if args.seed is None else args.seed,
                overrides=overrides,
            )
            sampler, pruner, seeds = (
                space.make_sampler(args.sampler_seed),
                space.make_pruner(),
                None,
            )
        else:
            env_id, hp, budget = specs.repeat_config(args.config, args.env, args.hyperparams)
            cli.check_env_id(env_id, f"--config {args.config}", foreign_flag=False)
            spec = specs.repeat_spec(
                env_id,
                hp,
                seeds=list(args.repeat_seeds),
                timesteps=args.timesteps if args.timesteps is not None else budget,
                overrides=overrides,
            )
            sampler, pruner, seeds = None, optuna.pruners.NopPruner(), spec["seeds"]
        study, folder, shown = open_study(
            args.runs_dir,
            args.study,
            spec,
            args.storage,
            sampler=sampler,
            pruner=pruner,
            seeds=seeds,
            heartbeat=heartbeat,
        )
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except StorageUnavailable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1

    with open(folder / "command.txt", "a") as fh:
        fh.write(command + "\n")
    worker = Worker(
        study,
        folder,
        spec,
        args.runs_dir,
        space,
        settings={
            "device": args.device,
            "checkpoint_freq": args.checkpoint_freq,
            "command": command,
        },
        log=log,
        on_trial_end=lambda: report.write_report(study, folder, spec, shown),
        heartbeat=heartbeat,
    )
    what = f"{args.trials} trials" if space is not None else f"seeds {spec['seeds']}"
    log(f"study {args.study} in {shown}: {what} of {spec['timesteps']} steps on {spec['env_id']}")

    try:
        with stop_on_signals(worker, "the running trial"):
            ran = worker.run(args.trials)
    except (Interrupted, KeyboardInterrupt):
        signum = worker.stop_signal or signal.SIGINT
        report.write_report(study, folder, spec, shown)
        print(
            f"stopped: trial(s) {worker.ran} of this worker; an interrupted trial is marked "
            "failed (its run folder resumes with train.py --resume, but the study does not "
            "count it); rerun the same command to continue the study",
            file=sys.stderr,
        )
        return 128 + signum
    except StorageUnavailable as exc:
        print(
            f"error: {exc}; a trial left running is failed by the next worker after "
            f"{worker.grace_period} s without a heartbeat, and run again",
            file=sys.stderr,
        )
        return 1
    if ran == 0:
        log(
            f"nothing to do: the study holds {worker.counted()} trials of {args.trials}"
            if space is not None
            else "nothing to do: every seed of the study is taken"
        )
    print(report.write_report(study, folder, spec, shown, plots=True), end="")
    log(f"summary: {folder / 'summary.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
