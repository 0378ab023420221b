"""Which shipped tasks the main job evaluates: each task's newest version by default."""

from __future__ import annotations

from pathlib import Path

import pytest

from agents.errors import ConfigError
from agents.evaluation.shipped import ShippedTask, select_versions, version_of


def _task(env_id: str) -> ShippedTask:
    return ShippedTask(Path(env_id.split("/")[-1]), env_id, (Path("seed0"),), "seed0")


TASKS = [
    _task("Aerobat/AttitudeHold-v1"),
    _task("Aerobat/PitchHold-v1"),
    _task("Aerobat/PitchHold-v2"),
    _task("Aerobat/PitchTrack-v1"),
]


def test_newest_takes_each_tasks_highest_shipped_version_in_order() -> None:
    ids = [t.env_id for t in select_versions(TASKS)]
    assert ids == ["Aerobat/AttitudeHold-v1", "Aerobat/PitchHold-v2", "Aerobat/PitchTrack-v1"]
    assert select_versions(TASKS, "all") == TASKS
    assert [t.env_id for t in select_versions(TASKS, "v2")] == ["Aerobat/PitchHold-v2"]
    assert len(select_versions(TASKS, "v1")) == 3


def test_bad_versions_are_refused_naming_the_shipped_ones() -> None:
    with pytest.raises(
        ConfigError, match=r"--version v3: no task is shipped in it; shipped: \['v1', 'v2'\]"
    ):
        select_versions(TASKS, "v3")
    with pytest.raises(ConfigError, match=r"--version 'latest' is invalid; valid: newest, all"):
        select_versions(TASKS, "latest")
    with pytest.raises(ConfigError, match=r"env id 'Aerobat/PitchHold' has no version suffix"):
        version_of("Aerobat/PitchHold")
    assert version_of("Aerobat/GustRejection-v12") == ("Aerobat/GustRejection", 12)


def test_version_goes_with_all_shipped_only(capsys) -> None:
    from agents.commands.evaluate import parse_args

    assert parse_args(["--all-shipped", "--version", "v1"]).version == "v1"
    assert parse_args(["--all-shipped"]).version == "newest"
    with pytest.raises(SystemExit) as e:
        parse_args(["--env", "Aerobat/PitchHold-v1", "--baseline", "--version", "v1"])
    assert e.value.code == 2
    assert "--version chooses among the shipped tasks" in capsys.readouterr().err
