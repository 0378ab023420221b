"""tools/dev.py's choice of pytest workers: the tests spread over the cores with each file kept
on one worker, and the plugin it needs in the dev extra."""

from __future__ import annotations

import importlib.metadata

import pytest

from tests.scripts import load_script


@pytest.fixture(scope="module")
def dev():
    return load_script("tools/dev.py", "dev_tool")


@pytest.mark.parametrize(
    ("cores", "expected"),
    [
        (2, ["-n", "2", "--dist", "loadfile"]),
        (16, ["-n", "4", "--dist", "loadfile"]),
        (1, []),
    ],
)
def test_workers_follow_the_cores(dev, monkeypatch, cores, expected) -> None:
    monkeypatch.setattr(dev, "usable_cores", lambda: cores)
    assert dev.workers() == expected


def test_the_usable_cores_are_the_affinity_else_the_count(dev, monkeypatch) -> None:
    monkeypatch.setattr(dev.os, "sched_getaffinity", lambda pid: {0, 3, 5}, raising=False)
    assert dev.usable_cores() == 3
    monkeypatch.delattr(dev.os, "sched_getaffinity")
    monkeypatch.setattr(dev.os, "cpu_count", lambda: None)
    assert dev.usable_cores() == 1
    monkeypatch.setattr(dev.os, "cpu_count", lambda: 6)
    assert dev.usable_cores() == 6


def test_the_dev_extra_brings_pytest_xdist() -> None:
    requires = importlib.metadata.requires("aerobat_gym") or []
    dev_extra = [r for r in requires if r.replace(" ", "").endswith('extra=="dev"')]
    assert any(r.startswith("pytest-xdist") for r in dev_extra), requires
