"""Shared plumbing of the study commands: result folders that never overwrite, provenance."""

from __future__ import annotations

import datetime as _dt
import subprocess
from collections.abc import Iterable
from pathlib import Path


def git_commit(dirty_mark: bool = False) -> str | None:
    """HEAD commit of the checkout holding this package (None outside a git checkout).

    With ``dirty_mark``, '-dirty' is appended when tracked files have local changes."""
    root = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10
        )
        if out.returncode != 0:
            return None
        commit = out.stdout.strip()
        if dirty_mark:
            status = subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no"],
                cwd=root,
                capture_output=True,
                text=True,
                timeout=10,
            )
            if status.stdout.strip():
                commit += "-dirty"
        return commit
    except (OSError, subprocess.SubprocessError):
        return None


def existing_outputs(out_dir: str | Path, names: Iterable[str]) -> list[str]:
    """Which of ``names`` already exist in ``out_dir`` (the caller refuses to overwrite them)."""
    d = Path(out_dir)
    return [name for name in names if (d / name).exists()]


def default_out_dir(prefix: str) -> Path:
    """``results/<prefix>-YYYYmmdd-HHMMSS`` (relative to the working directory)."""
    return Path("results") / f"{prefix}-{_dt.datetime.now():%Y%m%d-%H%M%S}"


def provenance(command: str, wall_time_s: float) -> dict[str, object]:
    """The ``meta`` block a study writes next to its results."""
    from aerobat_gym import __version__

    return {
        "command": command,
        "aerobat_gym_version": __version__,
        "git_commit": git_commit(),
        "created": _dt.datetime.now().isoformat(timespec="seconds"),
        "wall_time_s": wall_time_s,
    }
