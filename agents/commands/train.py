"""Train PPO (Stable-Baselines3) on a registered Aerobat task.

:func:`main` is ``python train.py`` in a checkout and the ``aerobat-train`` console script of an
installed package; both take the same flags.

Every run goes to a new folder (see :mod:`agents.runs` for its contents). Checkpoints are
committed at the start, after every evaluation, every ``--checkpoint-freq`` steps and at the
end; Ctrl-C or SIGTERM stops at the next step and saves (a second one stops at once). ``--resume
RUN`` continues a run from its newest complete checkpoint, whatever stopped it, up to its budget
(or ``--timesteps`` more steps).

Examples::

    python train.py --env Aerobat/PitchHold-v1
    python train.py --env Aerobat/GustRejection-v1 --timesteps 300000 --seed 2
    python train.py --resume runs/Aerobat_PitchHold-v1/20261213-170000-seed0
    python train.py --resume runs/Aerobat_PitchHold-v1/20261213-170000-seed0 --timesteps 200000
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from agents import cli
from agents.errors import ConfigError

#: settings a resumed run takes from its config.yaml (changing them would mix two runs)
_FIXED_ON_RESUME = ("seed", "n_envs", "hyperparams", "eval_freq", "name")


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description="Train PPO on an Aerobat task.")
    cli.add_env(ap)
    ap.add_argument(
        "--timesteps",
        type=cli.int_in(1, 10**12),
        default=None,
        help="environment steps to train (default: n_timesteps of the YAML; with --resume: "
        "steps beyond the checkpoint, default the rest of the run's budget); rounded up to "
        "whole rollouts (n_envs * n_steps)",
    )
    cli.add_seed(ap)
    ap.add_argument(
        "--n-envs", type=cli.int_in(1), default=None, help="robots per batch (default: YAML)"
    )
    ap.add_argument(
        "--hyperparams",
        type=Path,
        default=None,
        help="zoo-style YAML keyed by env id (default agents/hyperparams/ppo.yml)",
    )
    cli.add_runs_dir(ap)
    ap.add_argument(
        "--name", default=None, help="run folder name (default: time and seed; no paths)"
    )
    ap.add_argument("--resume", type=Path, default=None, help="continue this run folder")
    ap.add_argument(
        "--eval-freq", type=cli.int_in(1), default=None, help="env steps between evaluations"
    )
    ap.add_argument(
        "--checkpoint-freq",
        type=cli.int_in(0),
        default=100_000,
        help="env steps between checkpoints besides those after evaluations (0 = none); "
        "checkpoints are taken at the first rollout boundary past each multiple",
    )
    cli.add_progress(ap)
    ap.add_argument(
        "--quiet",
        action="store_true",
        help="no progress bar and no evaluation lines (they are still kept in the run "
        "folder's train.log)",
    )
    cli.add_device(ap)
    cli.add_trust_pickle(
        ap,
        "with --resume: allow a run whose files need pickle (vecnormalize.pkl of old "
        "runs); a pickle can run code, so only for runs you trust",
    )
    cli.add_foreign_envs(ap)
    args = ap.parse_args(argv)
    if args.resume is None and args.env is None:
        ap.error("give --env ENV_ID (or --resume RUN)")
    if args.resume is not None:
        given = [n for n in _FIXED_ON_RESUME if getattr(args, n) is not None]
        if given:
            flags = ", ".join("--" + n.replace("_", "-") for n in given)
            ap.error(f"{flags} cannot change with --resume: the run's config.yaml fixes them")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    import aerobat_gym  # noqa: F401  (registers the tasks)
    from agents.cli import check_device_available, check_env_id
    from agents.files import RunLocked
    from agents.model_io import LoadError
    from agents.ppo import load_hyperparams, validate_hyperparams
    from agents.stats import StatsError
    from agents.training import Session, stop_on_signals

    command = " ".join(shlex.quote(a) for a in [*cli.launcher(sys.argv[0]), *sys.argv[1:]])
    common = {
        "device": args.device,
        "checkpoint_freq": args.checkpoint_freq,
        "progress": not args.no_progress,
        "command": command,
        "quiet": args.quiet,
    }
    try:
        check_device_available(args.device)
        if args.resume is not None:
            session = Session.resume(
                args.resume,
                timesteps=args.timesteps,
                trust_pickle=args.trust_pickle,
                allow_foreign_env=args.allow_foreign_env,
                **common,
            )
            if args.env is not None and args.env != session.env_id:
                raise ConfigError(f"--env {args.env} differs from the run's {session.env_id}")
        else:
            check_env_id(args.env, "--env", args.allow_foreign_env)
            hp = load_hyperparams(args.env, args.hyperparams)
            if args.n_envs is not None:
                hp["n_envs"] = args.n_envs
            if args.eval_freq is not None:
                hp["eval_freq"] = args.eval_freq
            validate_hyperparams(hp, "--n-envs / --eval-freq with the hyperparameters")
            session = Session.new(
                args.env,
                hp,
                seed=0 if args.seed is None else args.seed,
                timesteps=args.timesteps,
                runs_dir=args.runs_dir,
                name=args.name,
                **common,
            )
    except (ConfigError, LoadError, StatsError, RunLocked) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    with stop_on_signals(session):
        return session.run_training()


if __name__ == "__main__":
    raise SystemExit(main())
