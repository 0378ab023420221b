"""Training runs that never lose work, on real tiny training runs.

A run is stopped with SIGTERM and SIGKILL at several moments, during training and during a
save (the test hook ``agents.files.PAUSE_ENV`` holds the process at the critical moment of a
save, so the kill lands there every time), and resumed each time. Afterwards the step
counter, the normalization statistics, the best model and the evaluation history must be
those of one uninterrupted timeline. Every wait has a generous timeout only so that a broken
run fails instead of hanging; no assert depends on timing.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents import files
from agents.files import PAUSE_ENV
from agents.model_io import model_num_timesteps
from agents.stats import NormStats

ROOT = Path(__file__).resolve().parent.parent
ENV_ID = "Aerobat/PitchHold-v1"
N_ENVS, EVAL_FREQ, BUDGET = 2, 128, 1536
TINY = (
    f"{ENV_ID}:\n  n_envs: {N_ENVS}\n  n_steps: 64\n  batch_size: 64\n  n_epochs: 1\n"
    f"  eval_freq: {EVAL_FREQ}\n  eval_episodes: 1\n  n_timesteps: {BUDGET}\n"
    "  policy_kwargs: {net_arch: [16]}\n"
)
TIMEOUT = 300.0

pytestmark = pytest.mark.slow


def _wait(what: str, predicate, proc=None):
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline:
        got = predicate()
        if got:
            return got
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"train.py exited ({proc.returncode}) while waiting for {what}")
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


class Trainer:
    """train.py in a subprocess, optionally held at every save by the pause hook."""

    def __init__(self, tmp: Path, args: list[str], pause: bool) -> None:
        self.pause_dir = tmp / f"pause-{time.monotonic_ns()}" if pause else None
        env = dict(os.environ)
        env.pop(PAUSE_ENV, None)
        if self.pause_dir is not None:
            self.pause_dir.mkdir()
            env[PAUSE_ENV] = str(self.pause_dir)
        self.log = tmp / f"train-{time.monotonic_ns()}.log"
        self.fh = open(self.log, "w")
        self.proc = subprocess.Popen(
            [sys.executable, "train.py", *args, "--no-progress"],
            cwd=ROOT,
            env=env,
            stdout=self.fh,
            stderr=subprocess.STDOUT,
        )
        self.released = 0

    def next_pause(self) -> dict:
        k = self.released + 1
        marker = self.pause_dir / f"paused-{k}.json"
        _wait(f"save pause {k}", marker.is_file, self.proc)
        return json.loads(marker.read_text())

    def release(self) -> None:
        self.released += 1
        (self.pause_dir / f"release-{self.released}").touch()

    def pause_at(self, phase: str, min_step: int) -> dict:
        """Release every save until one reaches ``phase`` at a step >= ``min_step``."""
        while True:
            p = self.next_pause()
            if p["phase"] == phase and p["step"] >= min_step:
                return p
            self.release()

    def release_all_until_exit(self) -> int:
        while self.proc.poll() is None:
            marker = self.pause_dir / f"paused-{self.released + 1}.json"
            if marker.is_file():
                self.release()
            time.sleep(0.02)
        return self.proc.returncode

    def kill(self, sig: int) -> int:
        self.proc.send_signal(sig)
        return self.wait()

    def wait(self) -> int:
        code = self.proc.wait(timeout=TIMEOUT)
        self.fh.close()
        return code

    def output(self) -> str:
        return self.log.read_text()


def _checkpoint_steps(run: Path) -> list[int]:
    folder = run / "checkpoints"
    if not folder.is_dir():
        return []
    return sorted(int(p.name[5:]) for p in folder.iterdir() if p.name.startswith("step_"))


def _newest(run: Path) -> int:
    return max(_checkpoint_steps(run), default=-1)


def _state(run: Path, step: int) -> dict:
    return json.loads((run / "checkpoints" / f"step_{step:012d}" / "state.json").read_text())


def _resume(tmp: Path, run: Path, pause: bool = False, *extra: str) -> Trainer:
    return Trainer(tmp, ["--resume", str(run), *extra], pause)


def _check_timeline(run: Path, sessions: int, normalized: bool = True) -> dict:
    """Everything a resumed run must agree on; returns the newest checkpoint's state."""
    steps = _newest(run)
    state = _state(run, steps)
    ev = state["eval"]
    # one evaluation at every multiple of EVAL_FREQ, none lost, none repeated
    assert ev["timesteps"] == list(range(EVAL_FREQ, steps + 1, EVAL_FREQ))
    means = [float(np.mean(r)) for r in ev["results"]]
    best = ev["timesteps"][int(np.argmax(means))]
    assert ev["best_step"] == best and ev["best_mean_reward"] == pytest.approx(max(means))
    assert best in _checkpoint_steps(run)  # the best model is a retained checkpoint
    # the copies outside the checkpoints are those of the newest and of the best
    assert model_num_timesteps(run / "model.zip") == steps
    assert model_num_timesteps(run / "best" / "best_model.zip") == best
    assert json.loads((run / "best" / "best.json").read_text())["num_timesteps"] == best
    log = np.load(run / "eval" / "evaluations.npz", allow_pickle=False)
    assert log["timesteps"].tolist() == ev["timesteps"]
    np.testing.assert_array_equal(log["results"], np.array(ev["results"]))
    assert json.loads((run / "meta.json").read_text())["num_timesteps"] == steps
    if normalized:
        ck = run / "checkpoints" / f"step_{steps:012d}"
        stats = NormStats.load(ck / "vecnormalize.npz")
        assert stats.num_timesteps == steps
        assert NormStats.load(run / "vecnormalize.npz").num_timesteps == steps
        # the return statistics saw every step of the surviving timeline exactly once ...
        assert stats.ret_count == pytest.approx(1e-4 + steps, abs=1e-6)
        # ... and the observation statistics also the first observation of each session
        resets = (stats.obs_count - 1e-4 - steps) / N_ENVS
        assert resets == pytest.approx(round(resets), abs=1e-6) and 1 <= round(resets) <= sessions
        best_stats = run / "best" / "vecnormalize.npz"
        assert NormStats.load(best_stats).num_timesteps == best
        assert (
            best_stats.read_bytes()
            == (run / "checkpoints" / f"step_{best:012d}" / "vecnormalize.npz").read_bytes()
        )
    else:
        assert not list(run.rglob("vecnormalize.*"))
    return state


def test_kills_at_every_moment_then_resume(tmp_path) -> None:
    hp = tmp_path / "tiny.yml"
    hp.write_text(TINY)
    runs = tmp_path / "runs"
    run = runs / "Aerobat_PitchHold-v1" / "kills"
    base = ["--env", ENV_ID, "--hyperparams", str(hp), "--runs-dir", str(runs), "--name", "kills"]

    # 1. SIGKILL while a checkpoint is being written (files complete, not yet committed)
    t = Trainer(tmp_path, [*base, "--checkpoint-freq", "0"], pause=True)
    p = t.pause_at("checkpoint", 2 * EVAL_FREQ)
    assert t.kill(signal.SIGKILL) == -signal.SIGKILL
    assert _newest(run) == p["step"] - EVAL_FREQ  # the one being written never appears
    assert any(x.name.startswith(".tmp-") for x in (run / "checkpoints").iterdir())

    # 2. SIGKILL while the copies are refreshed: model.zip is new, vecnormalize.npz old
    t = _resume(tmp_path, run, True)
    start = _newest(run)
    p = t.pause_at("copies", start + EVAL_FREQ)
    assert t.kill(signal.SIGKILL) == -signal.SIGKILL
    assert model_num_timesteps(run / "model.zip") == p["step"]
    assert NormStats.load(run / "vecnormalize.npz").num_timesteps < p["step"]
    # the run can be evaluated as it is (the checkpoints are the record)
    out = tmp_path / "eval-mid"
    evaluate = [sys.executable, "evaluate.py", "--env", ENV_ID, "--seeds", "1"]
    r = subprocess.run(
        [*evaluate, "--runs", str(run), "--model", "final", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert r.returncode == 0, r.stderr[-2000:]

    # 3. SIGTERM during a save: the save completes, training stops at the next step and saves
    t = _resume(tmp_path, run, True)
    start = _newest(run)
    p = t.pause_at("checkpoint", start + EVAL_FREQ)
    t.proc.send_signal(signal.SIGTERM)
    assert t.release_all_until_exit() == 128 + signal.SIGTERM
    assert _newest(run) >= p["step"]
    assert "SIGTERM: stopping after this step and saving" in t.output()

    # 4. SIGTERM during training (whatever the moment, it must end in a clean checkpoint)
    t = _resume(tmp_path, run)
    start = _newest(run)
    _wait("a new checkpoint", lambda: _newest(run) > start, t.proc)
    assert t.kill(signal.SIGTERM) == 128 + signal.SIGTERM
    stopped_at = _newest(run)
    assert stopped_at > start

    # 5. SIGKILL during training
    t = _resume(tmp_path, run)
    _wait("a new checkpoint", lambda: _newest(run) > stopped_at, t.proc)
    assert t.kill(signal.SIGKILL) == -signal.SIGKILL

    # 6. --resume without --timesteps trains the rest of the budget, and no more
    t = _resume(tmp_path, run)
    assert t.wait() == 0, t.output()[-3000:]
    assert "resuming at step" in t.output()
    state = _check_timeline(run, sessions=6)
    assert state["num_timesteps"] == BUDGET
    assert yaml.safe_load((run / "config.yaml").read_text())["timesteps"] == BUDGET
    assert not [p for p in run.rglob(".tmp-*")]
    meta = json.loads((run / "meta.json").read_text())
    assert len(meta["history"]) == 5  # every earlier session is recorded
    # 7. --timesteps on resume adds steps and records the new budget in config.yaml
    t = _resume(tmp_path, run, False, "--timesteps", str(EVAL_FREQ))
    assert t.wait() == 0
    state = _check_timeline(run, sessions=7)
    assert state["num_timesteps"] == BUDGET + EVAL_FREQ
    assert yaml.safe_load((run / "config.yaml").read_text())["timesteps"] == BUDGET + EVAL_FREQ


def test_unnormalized_run_resumes_after_kill(tmp_path) -> None:
    hp = tmp_path / "tiny.yml"
    hp.write_text(
        TINY.replace(f"n_timesteps: {BUDGET}", "n_timesteps: 512") + "  normalize: false\n"
    )
    runs = tmp_path / "runs"
    run = runs / "Aerobat_PitchHold-v1" / "plain"
    t = Trainer(
        tmp_path,
        ["--env", ENV_ID, "--hyperparams", str(hp), "--runs-dir", str(runs), "--name", "plain"],
        pause=False,
    )
    _wait("an evaluation checkpoint", lambda: _newest(run) >= EVAL_FREQ, t.proc)
    t.kill(signal.SIGKILL)
    t = _resume(tmp_path, run)
    assert t.wait() == 0, t.output()[-3000:]
    assert _check_timeline(run, sessions=2, normalized=False)["num_timesteps"] == 512
    out = tmp_path / "eval"
    evaluate = [sys.executable, "evaluate.py", "--env", ENV_ID, "--seeds", "1"]
    r = subprocess.run(
        [*evaluate, "--runs", str(run), "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert r.returncode == 0, r.stderr[-2000:]


def _readme_train_command() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Train your own", 1)[1]
    line = next(ln for ln in section.splitlines() if "train.py --env" in ln)
    return shlex.split(line.split("#", 1)[0])


def test_readme_training_command_as_written(tmp_path) -> None:
    """The README's line, unchanged, run in a copy of the repository's scripts whose
    agents/hyperparams/ppo.yml has a one-rollout budget (16 x 256 steps) instead of 1M: the
    one difference from a fresh clone, and not on the command line. The progress bar is on,
    as by default."""
    argv = _readme_train_command()
    assert argv[:2] == [".venv/bin/python", "train.py"] and "--no-progress" not in argv
    repo = tmp_path / "repo"
    repo.mkdir()
    shutil.copy(ROOT / "train.py", repo / "train.py")
    shutil.copytree(
        ROOT / "agents",
        repo / "agents",
        ignore=shutil.ignore_patterns("__pycache__", "trained"),
    )
    hp = repo / "agents" / "hyperparams" / "ppo.yml"
    text = hp.read_text()
    # the budget PitchHold-v1 takes: the defaults block's (other blocks set their own)
    head, start, rest = text.partition("defaults: &defaults\n")
    block, gap, tail = rest.partition("\n\n")
    assert start and block.count("n_timesteps: 1000000") == 1
    hp.write_text(
        head + start + block.replace("n_timesteps: 1000000", "n_timesteps: 4096") + gap + tail
    )
    venv_python = Path(sys.prefix) / "bin" / "python"
    if venv_python.exists():
        (repo / ".venv").symlink_to(sys.prefix)  # the README's .venv/bin/python
    else:  # not in a venv: the only other change, the interpreter's path
        argv[0] = sys.executable
    r = subprocess.run(argv, cwd=repo, capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    assert "ImportError" not in r.stderr and "no progress bar" not in r.stderr
    (run,) = (repo / "runs" / "Aerobat_PitchHold-v1").iterdir()
    assert run.name.endswith("-seed0")
    assert model_num_timesteps(run / "model.zip") == 4096
    assert NormStats.load(run / "vecnormalize.npz").num_timesteps == 4096


def _n_updates(model: Path) -> int:
    from agents.model_io import read_model_data

    return int(read_model_data(model)["_n_updates"])


def test_interrupted_run_makes_as_many_updates_as_an_uninterrupted_one(tmp_path) -> None:
    """SIGTERM and SIGKILL mid-training, two resumes: the run ends at the same step with the
    same number of PPO updates as one never stopped; the budget (700, not a whole number of
    128-step rollouts) is rounded up to 768 once, and reached exactly by both."""
    hp = tmp_path / "tiny.yml"
    hp.write_text(TINY.replace(f"n_timesteps: {BUDGET}", "n_timesteps: 700"))
    runs = tmp_path / "runs"

    def base(name: str) -> list[str]:
        return ["--env", ENV_ID, "--hyperparams", str(hp), "--runs-dir", str(runs), "--name", name]

    whole = Trainer(tmp_path, base("whole"), pause=False)
    assert whole.wait() == 0, whole.output()[-3000:]
    assert "700 steps is rounded up to 768" in whole.output()
    straight = runs / "Aerobat_PitchHold-v1" / "whole"

    run = runs / "Aerobat_PitchHold-v1" / "cut"
    t = Trainer(tmp_path, base("cut"), pause=False)
    _wait("a checkpoint past step 128", lambda: _newest(run) >= 2 * EVAL_FREQ, t.proc)
    assert t.kill(signal.SIGTERM) == 128 + signal.SIGTERM
    stopped = _newest(run)
    t = _resume(tmp_path, run)
    _wait("a new checkpoint", lambda: _newest(run) > stopped, t.proc)
    assert t.kill(signal.SIGKILL) == -signal.SIGKILL
    t = _resume(tmp_path, run)
    assert t.wait() == 0, t.output()[-3000:]

    for folder in (straight, run):
        assert model_num_timesteps(folder / "model.zip") == 768
        assert yaml.safe_load((folder / "config.yaml").read_text())["timesteps"] == 768
        assert all(s % (N_ENVS * 64) == 0 for s in _checkpoint_steps(folder))  # boundaries
    assert _n_updates(run / "model.zip") == _n_updates(straight / "model.zip") == 768 // 128
    _check_timeline(run, sessions=3)


def _tiny_hp(tmp_path: Path) -> Path:
    hp = tmp_path / "tiny.yml"
    hp.write_text(TINY.replace(f"n_timesteps: {BUDGET}", "n_timesteps: 256"))
    return hp


def test_a_run_with_the_highest_seed_resumes(tmp_path) -> None:
    from conftest import signals_kept

    from train import main as train

    hp = _tiny_hp(tmp_path)
    argv = ["--no-progress", "--checkpoint-freq", "0"]
    new = ["--env", ENV_ID, "--seed", str(2**32 - 1), "--hyperparams", str(hp), "--name", "r"]
    with signals_kept():
        assert train([*new, "--runs-dir", str(tmp_path), "--timesteps", "128", *argv]) == 0
    run = tmp_path / "Aerobat_PitchHold-v1" / "r"
    import gc

    gc.collect()  # the finished session's run lock
    with signals_kept():
        assert train(["--resume", str(run), "--timesteps", "128", *argv]) == 0
    assert model_num_timesteps(run / "model.zip") == 256


@pytest.fixture(scope="module")
def checkpointed_run(tmp_path_factory) -> Path:
    """A tiny run with its checkpoints (steps 128 and 256 kept)."""
    from conftest import signals_kept

    from train import main as train

    tmp = tmp_path_factory.mktemp("checkpointed")
    hp = _tiny_hp(tmp)
    argv = ["--env", ENV_ID, "--hyperparams", str(hp), "--runs-dir", str(tmp), "--name", "r"]
    with signals_kept():
        assert train([*argv, "--no-progress", "--checkpoint-freq", "0"]) == 0
    return tmp / "Aerobat_PitchHold-v1" / "r"


def test_evaluating_while_a_checkpoint_is_pruned_loads_the_newest_whole_one(
    tmp_path, monkeypatch, checkpointed_run
) -> None:
    """The trainer prunes the checkpoint being loaded between its model and its statistics
    (as it does while a run trains): the model and statistics of the newest complete
    checkpoint are loaded instead, together."""
    import agents.model_io as model_io
    from agents.evaluation.policies import RunPolicy

    run = Path(shutil.copytree(checkpointed_run, tmp_path / "r"))
    assert _checkpoint_steps(run)[-2:] == [128, 256]
    real = model_io.load_ppo
    pruned = []

    def load_then_prune(path, *args, **kwargs):
        model = real(path, *args, **kwargs)
        if not pruned:
            pruned.append(Path(path).parent)
            files.remove_dir(Path(path).parent)  # what RunFolder.prune does
        return model

    monkeypatch.setattr(model_io, "load_ppo", load_then_prune)
    pol = RunPolicy(run, "final")
    assert pruned and pruned[0].name == "step_000000000256"
    assert pol.num_timesteps == 128 and pol.stats.num_timesteps == 128
    assert pol.model.num_timesteps == 128


def test_a_deleted_run_folder_is_reported_as_gone(tmp_path, capsys) -> None:
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.ppo import load_hyperparams
    from agents.training import Session

    class DeleteTheRun(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 64 and session.run.path.exists():
                shutil.rmtree(session.run.path)
            return True

    hp = load_hyperparams(ENV_ID, _tiny_hp(tmp_path))
    settings = {"device": "cpu", "checkpoint_freq": 0, "progress": False, "command": "test"}
    session = Session.new(
        ENV_ID, hp, seed=0, timesteps=None, runs_dir=tmp_path, name="r", **settings
    )
    with pytest.raises(OSError):
        session.run_training([DeleteTheRun()])
    err = capsys.readouterr().err
    assert f"the run folder {session.run.path} is gone: nothing is left to resume" in err
    assert "intact" not in err


def test_a_finished_session_lets_go_of_its_run_lock(tmp_path) -> None:
    """Training holds the run folder's lock and releases it when it ends, so the same
    process (a sweep, a notebook) can train in it again and no lock file is left open."""
    from agents import files
    from agents.ppo import load_hyperparams
    from agents.training import Session

    hp = load_hyperparams(ENV_ID, _tiny_hp(tmp_path))
    settings = {"device": "cpu", "checkpoint_freq": 0, "progress": False, "command": "test"}
    session = Session.new(
        ENV_ID, hp, seed=0, timesteps=None, runs_dir=tmp_path, name="r", **settings
    )
    assert session.run_training() == 0
    lock = files.lock_run(session.run.path)  # raises RunLocked while the session holds it
    assert lock is not None
    lock.close()
