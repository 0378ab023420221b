"""Shared plumbing of the study commands: result folders that never overwrite, provenance."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Iterable
from pathlib import Path

from aerobat_gym._files import git_commit
from aerobat_gym.params import AerobatParams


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


def model_summary(params: AerobatParams) -> str:
    """``balance +0 mm, feathering on, inflow on``: what of a model the held-body loads use,
    for a study's first output line."""
    on = {True: "on", False: "off"}
    return (
        f"balance {params.balance * 1e3:+.0f} mm, feathering {on[params.feathering.enabled]}, "
        f"inflow {on[params.inflow.enabled]}"
    )
