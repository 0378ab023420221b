"""Shared fixtures: tiny trained agents in the shipped layout, made once per test session.

Tests that need a trained run use these instead of the shipped agents (``agents/trained/``),
which are retrained as the tasks change.

Under pytest-xdist the kernels are compiled once, in the controlling process, before the
workers start (``benchmarks/compile_time.py --warm``): each worker would otherwise compile all
of them again from an empty cache, minutes of CPU each."""

from __future__ import annotations

import contextlib
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ENV_ID = "Aerobat/PitchHold-v1"
TASK_FOLDER = "PitchHold-v1"
SEEDS = (0, 1, 2)
#: Two rollouts of two robots, one evaluation per rollout: a model, a best model and
#: normalization statistics in a few seconds (it does not learn to fly).
TINY_HYPERPARAMS = (
    f"{ENV_ID}:\n  n_envs: 2\n  n_steps: 64\n  batch_size: 64\n  n_epochs: 1\n"
    "  eval_freq: 128\n  eval_episodes: 1\n  n_timesteps: 256\n"
    "  policy_kwargs: {net_arch: [16]}\n"
)


ROOT = Path(__file__).resolve().parent.parent


def pytest_configure(config) -> None:
    """Fill the kernel cache once before xdist's workers start (a no-op without ``-n``, and a
    second or so when the cache is already full)."""
    workers = getattr(config.option, "numprocesses", None)
    if not workers or hasattr(config, "workerinput") or config.option.collectonly:
        return
    warm = [sys.executable, str(ROOT / "benchmarks" / "compile_time.py"), "--warm"]
    subprocess.run(warm, cwd=ROOT, check=True)


@contextlib.contextmanager
def signals_kept():
    """train.main installs its own SIGINT/SIGTERM handlers; give pytest its own back."""
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in saved.items():
            signal.signal(s, handler)


@pytest.fixture(scope="session")
def tiny_agents(tmp_path_factory) -> Path:
    """An agents folder in the shipped layout: ``PitchHold-v1/seed{0,1,2}/`` (run folders
    without checkpoints or event files, like shipped ones) and ``PitchHold-v1/shipped.json``
    (best chosen by the training evaluations). Read-only for tests: copy before damaging."""
    from agents.evaluation.shipped import write_shipped
    from train import main as train

    root = tmp_path_factory.mktemp("tiny_agents")
    hp = root / "tiny.yml"
    hp.write_text(TINY_HYPERPARAMS)
    runs = root / "runs"
    for seed in SEEDS:
        argv = [
            "--env", ENV_ID, "--seed", str(seed), "--hyperparams", str(hp), "--runs-dir",
            str(runs), "--name", f"seed{seed}", "--no-progress", "--checkpoint-freq", "0",
        ]  # fmt: skip
        with signals_kept():
            assert train(argv) == 0
    agents = root / "agents"
    agents.mkdir()
    task = Path(shutil.move(runs / ENV_ID.replace("/", "_"), agents / TASK_FOLDER))
    for run in task.iterdir():
        shutil.rmtree(run / "checkpoints")
        shutil.rmtree(run / "tb")
    write_shipped(task)
    return agents


@pytest.fixture(scope="session")
def tiny_run(tiny_agents) -> Path:
    """One tiny trained run folder (seed 0; read-only: copy before damaging)."""
    return tiny_agents / TASK_FOLDER / "seed0"


def run_main(argv, capsys) -> tuple[int, str, str]:
    """``evaluate.main(argv)`` as the command line runs it: (exit code, stdout, stderr)."""
    from evaluate import main

    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    got = capsys.readouterr()
    return code, got.out, got.err
