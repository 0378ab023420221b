"""The shipped agents' layout, read by ``evaluate.py --shipped`` (the main job)::

    agents/trained/<Task>-v1/
        shipped.json            which run folders are the task's seeds, and the one shipped
        seed0/ seed1/ seed2/    run folders (agents.runs), one per training seed

``shipped.json``::

    {
        "format": "aerobat_gym.shipped.v1",
        "env_id": "Aerobat/PitchHold-v1",
        "runs": ["seed0", "seed1", "seed2"],
        "best": "seed1",
        "chosen_by": "highest best-model evaluation return during training",
    }

``runs`` are folder names inside the task folder (no paths), each a run trained on ``env_id``;
``best`` is one of them; ``chosen_by`` (optional) says how. The task folder is named after
the id without its namespace (:func:`task_folder`). Folders of ``agents/trained/`` without a
``shipped.json`` are not evaluated. Every run is evaluated and reported; ``best`` is
the one marked "(shipped)".

``python -m agents.evaluation.shipped agents/trained/PitchHold-v1`` writes the file for the
run folders it finds there, choosing ``best`` by the training's own evaluations (the return of
each run's best model on its evaluation episodes, seeds 10000 + seed), so the choice never sees
the held-out episodes it is then judged on; ``--best NAME`` chooses by hand.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from aerobat_gym._files import load_json
from agents.errors import ConfigError

FILE = "shipped.json"
FORMAT = "aerobat_gym.shipped.v1"
CHOSEN_BY = (
    "highest best-model evaluation return during training (its evaluation episodes, seeds "
    "10000 + seed; never the held-out seeds)"
)


@dataclass(frozen=True)
class ShippedTask:
    """A task's shipped runs.

    Attributes:
        folder: the task folder.
        env_id: the task.
        runs: the run folders, in the file's order.
        best: the name of the shipped run.
    """

    folder: Path
    env_id: str
    runs: tuple[Path, ...]
    best: str


def task_folder(root: Path, env_id: str) -> Path:
    """A task's folder in ``root``: its id without the namespace (``Aerobat/PitchHold-v1``:
    ``root/PitchHold-v1``)."""
    return Path(root) / env_id.split("/")[-1]


def _is_name(name: object) -> bool:
    return (
        isinstance(name, str)
        and name not in ("", ".", "..")
        and "/" not in name
        and "\\" not in name
        and not name.startswith(".")
    )


def read_shipped(folder: Path) -> ShippedTask:
    """The task folder's ``shipped.json``, checked against the run folders beside it.

    Raises:
        ConfigError: the file is unreadable or malformed, or names a run folder that is
            missing or trained on another task (the message names it).
    """
    from agents.runs import read_run_config

    path = folder / FILE
    data = load_json(path, what="shipped agents file", error=ConfigError)
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ConfigError(f"{path}: format is not {FORMAT!r}")
    env_id, runs, best = data.get("env_id"), data.get("runs"), data.get("best")
    if not isinstance(env_id, str):
        raise ConfigError(f"{path}: env_id = {env_id!r}; valid: a registered env id")
    if (
        not isinstance(runs, list)
        or not runs
        or not all(_is_name(r) for r in runs)
        or len(set(runs)) != len(runs)
    ):
        raise ConfigError(
            f"{path}: runs = {runs!r}; valid: a non-empty list of distinct folder names "
            "inside the task folder"
        )
    if best not in runs:
        raise ConfigError(f"{path}: best = {best!r}; valid: one of {runs}")
    for name in runs:
        cfg = read_run_config(folder / name)
        if cfg["env_id"] != env_id:
            raise ConfigError(
                f"{folder / name} was trained on {cfg['env_id']}; {path} ships it for {env_id}"
            )
    if Path(folder).resolve().name != task_folder(Path(), env_id).name:
        raise ConfigError(
            f"{path} ships {env_id}; its folder must be named {task_folder(Path(), env_id).name}"
        )
    return ShippedTask(folder, env_id, tuple(folder / r for r in runs), str(best))


def find_shipped(root: Path) -> tuple[list[ShippedTask], list[Path]]:
    """Every task folder of ``root`` with a ``shipped.json`` (sorted), and the folders
    without one (skipped).

    Raises:
        ConfigError: a ``shipped.json`` is bad (see :func:`read_shipped`).
    """
    if not root.is_dir():
        return [], []
    folders = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    tasks = [read_shipped(p) for p in folders if (p / FILE).is_file()]
    return tasks, [p for p in folders if not (p / FILE).is_file()]


def version_of(env_id: str) -> tuple[str, int]:
    """(task, version number) of an id ``Namespace/Task-vN``: ``("Aerobat/PitchHold", 2)``.

    Raises:
        ConfigError: an id without a ``-vN`` suffix.
    """
    stem, sep, version = env_id.rpartition("-v")
    if not (sep and stem and version.isdigit()):
        raise ConfigError(f"env id {env_id!r} has no version suffix -vN")
    return stem, int(version)


def select_versions(tasks: list[ShippedTask], version: str = "newest") -> list[ShippedTask]:
    """The shipped tasks of one version: ``"newest"`` (each task's highest version that has
    shipped agents), ``"all"``, or ``"vN"`` (the tasks shipped in version N); order kept.

    Raises:
        ConfigError: a bad ``version``, or ``"vN"`` that no task is shipped in (the message
            lists the versions that are).
    """
    keyed = [(version_of(t.env_id), t) for t in tasks]
    if version == "all":
        return list(tasks)
    if version == "newest":
        newest: dict[str, int] = {}
        for (stem, n), _ in keyed:
            newest[stem] = max(n, newest.get(stem, n))
        return [t for (stem, n), t in keyed if newest[stem] == n]
    shipped = sorted({f"v{n}" for (_, n), _ in keyed})
    if not (version.startswith("v") and version[1:].isdigit()):
        raise ConfigError(
            f"--version {version!r} is invalid; valid: newest, all, or one of {shipped}"
        )
    chosen = [t for (_, n), t in keyed if n == int(version[1:])]
    if not chosen:
        raise ConfigError(f"--version {version}: no task is shipped in it; shipped: {shipped}")
    return chosen


def training_score(run: Path) -> float | None:
    """The best mean evaluation return a run reached during training (None if it never
    evaluated): ``best/best.json``, else its evaluation log."""
    from agents.runs import EvalState

    try:
        return float(load_json(run / "best" / "best.json", what="best model record")["mean_reward"])
    except (ValueError, KeyError, TypeError):
        pass
    log = run / "eval" / "evaluations.npz"
    if log.is_file():
        state = EvalState.from_npz(log)
        if state.timesteps:
            return state.best_mean_reward
    return None


def write_shipped(folder: Path, best: str | None = None) -> Path:
    """Write ``folder/shipped.json`` for the run folders in ``folder``.

    Args:
        folder: the task folder.
        best: the shipped run's name (default: the highest :func:`training_score`).

    Raises:
        ConfigError: no run folders, runs of different tasks, an unknown ``best``, or no
            evaluation history to choose from.
    """
    from agents import files
    from agents.runs import read_run_config

    runs = sorted(p for p in folder.iterdir() if (p / "config.yaml").is_file())
    if not runs:
        raise ConfigError(f"{folder} holds no run folders (subfolders with config.yaml)")
    ids = {read_run_config(r)["env_id"] for r in runs}
    if len(ids) != 1:
        raise ConfigError(f"{folder} holds runs of several tasks: {sorted(ids)}")
    names = [r.name for r in runs]
    chosen_by = "by hand"
    if best is None:
        scores = {r.name: training_score(r) for r in runs}
        missing = [n for n, s in scores.items() if s is None]
        if missing:
            raise ConfigError(f"{missing} never evaluated during training; pass --best NAME")
        best = max(names, key=lambda n: float(scores[n] or 0.0))  # none is None here
        chosen_by = CHOSEN_BY
    elif best not in names:
        raise ConfigError(f"--best {best!r}; valid: one of {names}")
    data = {"format": FORMAT, "env_id": ids.pop(), "runs": names, "best": best}
    data["chosen_by"] = chosen_by
    files.write_text(folder / FILE, json.dumps(data, indent=2) + "\n")
    read_shipped(folder)
    return folder / FILE


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m agents.evaluation.shipped",
        description="Write a task folder's shipped.json (see the module docstring).",
    )
    ap.add_argument("folders", type=Path, nargs="+", help="task folders, e.g. agents/trained/X")
    ap.add_argument("--best", default=None, help="the shipped run (default: best in training)")
    args = ap.parse_args(argv)
    for folder in args.folders:
        try:
            path = write_shipped(folder, args.best)
        except (ConfigError, OSError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(f"{path}: best {load_json(path, what='shipped agents file')['best']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
