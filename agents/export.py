"""A run's normalization statistics as SB3's ``VecNormalize`` pickle, for plain SB3 and the zoo.

    python -m agents.export RUN OUT.pkl [--model best|final]
    python -m agents.export RUN/vecnormalize.npz OUT.pkl

Our run folders keep the statistics in ``vecnormalize.npz`` (numbers only, see
:mod:`agents.stats`), which ``VecNormalize.load`` and ``rl_zoo3.enjoy`` cannot read. This
writes them as the file those read: ``VecNormalize.load(OUT.pkl, venv)``, or
``<Env-Id>/vecnormalize.pkl`` of a zoo run folder for ``rl_zoo3.enjoy``. The pickle holds the
statistics frozen (``training = False``: set it to True to go on updating them) with the run's
clip values, gamma and epsilon, and the spaces of the run's env. A run that stacks frames
(``frame_stack`` N) normalizes each observation before stacking, as the zoo does, so these are
the statistics of one observation: ``VecFrameStack(VecNormalize.load(OUT.pkl, venv), N)``, or a
zoo config.yml holding ``frame_stack: N``.

**Such a file is a pickle, i.e. code**: unpickling runs whatever the file says, so whoever
loads it must trust whoever wrote it. The command prints :data:`WARNING`; our own run folders
never hold one.
"""

from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path
from typing import Any

from agents import files
from agents.errors import ConfigError
from agents.stats import STATS_FILE, NormStats, StatsError

WARNING = (
    "warning: {out} is a pickle, i.e. code: VecNormalize.load and rl_zoo3.enjoy run whatever "
    "a pickle holds when they load it. Share it only with people who trust you, and load only "
    "pickles you trust (this package's run folders keep vecnormalize.npz, numbers only)."
)
#: parents of a statistics file searched for its run folder (run/, run/best/,
#: run/checkpoints/step_N/)
_RUN_DEPTH = 3


def _run_of(stats_file: Path) -> Path:
    """The run folder a ``vecnormalize.npz`` belongs to (the nearest parent with config.yaml)."""
    for folder in [stats_file.parent, *stats_file.parents][:_RUN_DEPTH]:
        if (folder / "config.yaml").is_file():
            return folder
    raise ConfigError(
        f"{stats_file}: no config.yaml in its folder or the {_RUN_DEPTH - 1} above; valid: a "
        f"run folder, or a {STATS_FILE} inside one (top level, best/ or checkpoints/step_N/)"
    )


def source_stats(
    source: str | Path, which: str = "best", allow_foreign_env: bool = False
) -> tuple[NormStats, dict[str, Any], Path]:
    """The statistics to export, the run's config and the file they come from.

    Args:
        source: a run folder (its statistics of the model evaluate.py picks with ``which``)
            or a ``vecnormalize.npz`` inside one.
        which: ``"best"`` or ``"final"``, for a run folder.

    Raises:
        ConfigError, StatsError, LoadError: no such run, a run that does not normalize, or
            unreadable statistics (named).
    """
    from agents.runs import RunFolder, load_stats

    source = Path(source)
    if source.is_file():
        if source.name != STATS_FILE:
            raise ConfigError(f"{source} is invalid; valid: a run folder or a {STATS_FILE}")
        config = RunFolder(_run_of(source)).config(allow_foreign_env)
        return NormStats.load(source), config, source
    if not source.is_dir():
        raise ConfigError(f"{source} is missing; valid: a run folder or a {STATS_FILE}")
    folder = RunFolder(source)
    config = folder.config(allow_foreign_env)
    if not config["hyperparams"].get("normalize"):
        raise ConfigError(f"{source} does not normalize observations: there is nothing to export")
    ck = folder.model_for_evaluation(which)
    if ck.stats is None:
        raise StatsError(f"{ck.path} holds no normalization statistics for {ck.model}")
    return load_stats(ck.stats, ck.num_timesteps), config, ck.stats


def vecnormalize_pickle(stats: NormStats, env_id: str, env_kwargs: dict[str, Any]) -> bytes:
    """``stats`` as the bytes ``VecNormalize.save`` writes (frozen; the spaces of ``env_id``
    made with ``env_kwargs``).

    Raises:
        ConfigError: the task refuses ``env_kwargs``.
        StatsError: the statistics do not fit the task's observations.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.evaluation.policies import make_env

    env = make_env(env_id, env_kwargs, "the run's config.yaml")
    venv = DummyVecEnv([lambda: env])
    try:
        vn = stats.wrap(venv, training=False)
        return pickle.dumps(vn)  # what VecNormalize.save writes (it drops venv on pickling)
    finally:
        venv.close()


def export(source: str | Path, out: str | Path, which: str = "best", **kw: Any) -> Path:
    """Write the statistics of ``source`` (see :func:`source_stats`) to ``out`` as a
    ``VecNormalize`` pickle; returns the statistics file they came from.

    Raises:
        ConfigError: ``out`` exists or its folder does not, or see :func:`source_stats`.
    """
    import aerobat_gym  # noqa: F401  (registers the tasks)

    out = Path(out)
    if out.exists():
        raise ConfigError(f"{out} exists; valid: a new file (remove it first to replace it)")
    if not out.parent.is_dir():
        raise ConfigError(f"{out}: its folder {out.parent} does not exist")
    stats, config, path = source_stats(source, which, **kw)
    hp = config["hyperparams"]
    data = vecnormalize_pickle(stats, config["env_id"], dict(hp.get("env_kwargs") or {}))
    files.write_bytes(out, data)
    return path


def main(argv: list[str] | None = None) -> int:
    from agents import cli
    from agents.model_io import LoadError

    ap = argparse.ArgumentParser(
        prog="python -m agents.export",
        description="Write a run's normalization statistics as SB3's VecNormalize pickle "
        "(for VecNormalize.load and rl_zoo3.enjoy). The file is a pickle, i.e. code.",
    )
    ap.add_argument("source", type=Path, help=f"a run folder, or a {STATS_FILE} inside one")
    ap.add_argument(
        "out", type=Path, help="the pickle to write (a new file, e.g. vecnormalize.pkl)"
    )
    ap.add_argument(
        "--model",
        choices=("best", "final"),
        default="best",
        help="for a run folder: the statistics of its best (default) or final model, as "
        "evaluate.py picks them",
    )
    cli.add_foreign_envs(ap)
    args = ap.parse_args(argv)
    try:
        path = export(args.source, args.out, args.model, allow_foreign_env=args.allow_foreign_env)
    except (ConfigError, StatsError, LoadError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out} from {path}")
    print(WARNING.format(out=args.out), file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
