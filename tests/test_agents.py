"""Agents: the baseline policy, train.py and evaluate.py end to end, shipped models, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import aerobat_gym
from agents.baseline import BaselinePolicy
from agents.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent
TRAINED = ROOT / "agents" / "trained"


def _run(*args, cwd=ROOT, timeout=600):
    return subprocess.run(
        [sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout
    )


@pytest.mark.parametrize("env_id", ["Aerobat/PitchHold-v1", "Aerobat/AttitudeHold-v1"])
def test_baseline_acts_inside_the_action_space(env_id):
    env = gym.make(env_id)
    pol = BaselinePolicy.for_env(env)
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        act, state = pol.predict(obs)
        assert state is None
        assert env.action_space.contains(act)
        obs, _, terminated, truncated, _ = env.step(act)
        if terminated or truncated:
            obs, _ = env.reset()
    batch, _ = pol.predict(np.stack([obs, obs]))
    assert batch.shape == (2, *env.action_space.shape)
    env.close()


def test_baseline_reads_only_the_pitch_error():
    env = gym.make("Aerobat/PitchHold-v1")
    pol = BaselinePolicy.for_env(env)
    obs, _ = env.reset(seed=0)
    other = np.zeros_like(obs)
    i = pol.i_pitch_error
    other[i] = obs[i]
    np.testing.assert_array_equal(pol.predict(obs)[0], pol.predict(other)[0])
    with pytest.raises(ValueError, match="entries"):
        pol.predict(obs[:-1])


def test_baseline_roll_term_has_the_documented_sign():
    env = gym.make("Aerobat/AttitudeHold-v1")
    pol = BaselinePolicy.for_env(env)
    obs, _ = env.reset(seed=0)
    names = list(env.unwrapped.obs_names)
    obs[names.index("roll_error")] = 0.1
    obs[names.index("pitch_error")] = 0.0
    act, _ = pol.predict(obs)
    # L5a_left - L5a_right = 2 K_roll (phi_ref - phi): the sign of the shipped gain
    assert np.sign(act[2] - act[6]) == np.sign(pol.k_roll) != 0


def test_bad_arguments_give_clear_errors(tmp_path):
    r = _run("train.py", "--env", "Aerobat/NoSuchTask-v1", "--runs-dir", str(tmp_path))
    assert r.returncode == 2
    assert "env_id = 'Aerobat/NoSuchTask-v1' is not a task of this package; valid: [" in r.stderr
    bad = tmp_path / "bad.yml"
    bad.write_text("Aerobat/PitchHold-v1: [unclosed\n")
    r = _run(
        "train.py",
        "--env",
        "Aerobat/PitchHold-v1",
        "--hyperparams",
        str(bad),
        "--runs-dir",
        str(tmp_path),
    )
    assert r.returncode == 2 and "not valid YAML" in r.stderr
    unknown = tmp_path / "unknown.yml"
    unknown.write_text("Aerobat/PitchHold-v1: {n_envs: 2, learning_rat: 0.1}\n")
    r = _run(
        "train.py",
        "--env",
        "Aerobat/PitchHold-v1",
        "--hyperparams",
        str(unknown),
        "--runs-dir",
        str(tmp_path),
    )
    assert r.returncode == 2 and "learning_rat" in r.stderr
    r = _run("train.py", "--resume", str(tmp_path / "missing"))
    assert r.returncode == 2 and "not a run folder" in r.stderr
    r = _run(
        "evaluate.py",
        "--env",
        "Aerobat/PitchHold-v1",
        "--runs",
        str(tmp_path / "missing"),
        "--out",
        str(tmp_path / "ev"),
    )
    assert r.returncode == 2 and "not a run folder" in r.stderr
    r = _run("evaluate.py", "--env", "Aerobat/PitchHold-v1", "--seeds", "9-3", "--baseline")
    assert r.returncode == 2 and "--seeds" in r.stderr


@pytest.mark.slow
def test_train_resume_then_evaluate(tmp_path):
    hp = tmp_path / "tiny.yml"
    hp.write_text(
        "Aerobat/PitchHold-v1:\n  n_envs: 2\n  n_steps: 64\n  batch_size: 64\n  n_epochs: 1\n"
        "  eval_freq: 128\n  eval_episodes: 1\n  policy_kwargs: {net_arch: [16]}\n"
    )
    r = _run(
        "train.py",
        "--env",
        "Aerobat/PitchHold-v1",
        "--timesteps",
        "256",
        "--hyperparams",
        str(hp),
        "--runs-dir",
        str(tmp_path / "runs"),
        "--name",
        "tiny",
        "--no-progress",
        "--checkpoint-freq",
        "0",
    )
    assert r.returncode == 0, r.stderr[-2000:]
    run = tmp_path / "runs" / "Aerobat_PitchHold-v1" / "tiny"
    for f in (
        "model.zip",
        "vecnormalize.npz",
        "config.yaml",
        "command.txt",
        "meta.json",
        "eval/evaluations.npz",
        "best/best_model.zip",
        "best/vecnormalize.npz",
    ):
        assert (run / f).is_file(), f
    assert any((run / "tb").rglob("events.out.tfevents.*"))
    meta = json.loads((run / "meta.json").read_text())
    assert meta["num_timesteps"] >= 256 and meta["git"]
    r = _run(
        "train.py",
        "--resume",
        str(run),
        "--timesteps",
        "128",
        "--no-progress",
        "--checkpoint-freq",
        "0",
    )
    assert r.returncode == 0, r.stderr[-2000:]
    meta2 = json.loads((run / "meta.json").read_text())
    assert meta2["num_timesteps"] >= meta["num_timesteps"] + 128
    assert len(meta2["history"]) == 1  # the first session is kept
    assert yaml.safe_load((run / "config.yaml").read_text())["timesteps"] == meta2["num_timesteps"]
    out = tmp_path / "eval"
    r = _run(
        "evaluate.py",
        "--env",
        "Aerobat/PitchHold-v1",
        "--seeds",
        "5-6",
        "--baseline",
        "--runs",
        str(run),
        "--out",
        str(out),
        "--bootstrap-reps",
        "200",
    )
    assert r.returncode == 0, r.stderr[-2000:]
    for f in (
        "episodes.csv",
        "episodes.json",
        "report.md",
        "report.json",
        "intervals_PitchHold-v1.png",
        "pitch_PitchHold-v1.png",
    ):
        assert (out / f).is_file(), f
    assert "baseline" in r.stdout and "PPO tiny" in r.stdout and "target" in r.stdout
    r = _run(
        "evaluate.py",
        "--env",
        "Aerobat/PitchHold-v1",
        "--seeds",
        "5",
        "--baseline",
        "--out",
        str(out),
    )
    assert r.returncode == 2  # never writes over an earlier result


def test_baseline_meets_its_return_threshold_on_fixed_seeds():
    """Stated threshold: over seeds 0-9 of PitchHold the paper's controller survives at least
    9 of 10 episodes (measured 10) with a mean return above -1500 (measured -1124), while
    holding the FDCs at the centre of the box (no feedback) returns below -5000 (measured
    -10333: it survives, but at the wrong pitch)."""
    from agents.evaluation.episodes import run_episode

    env = gym.make("Aerobat/PitchHold-v1")
    pol = BaselinePolicy.for_env(env)

    class Still:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros(4, dtype=np.float32), None

    base = [run_episode(env, pol, seed).row for seed in range(10)]
    still = [run_episode(env, Still(), seed).row for seed in range(10)]
    assert sum(ep["survived"] for ep in base) >= 9
    assert np.mean([ep["return"] for ep in base]) > -1500.0
    assert np.mean([ep["return"] for ep in still]) < -5000.0
    env.close()


@pytest.mark.parametrize("env_id", sorted(aerobat_gym.ENV_IDS))
def test_shipped_agents_load_and_act(env_id):
    """Every seed of a shipped task (agents/trained/<task>/shipped.json, docs/evaluation.md)
    loads without pickle and acts inside the action space."""
    from agents.evaluation.policies import RunPolicy
    from agents.evaluation.shipped import FILE, read_shipped

    folder = TRAINED / env_id.split("/")[-1]
    if not (folder / FILE).is_file():
        pytest.skip(f"{env_id} has no shipped agents yet ({folder / FILE})")
    shipped = read_shipped(folder)
    assert shipped.env_id == env_id and len(shipped.runs) >= 3
    for run in shipped.runs:
        for f in ("model.zip", "vecnormalize.npz", "best/best_model.zip", "best/vecnormalize.npz"):
            assert (run / f).is_file(), f"shipped agent file missing: {run / f}"
        assert not list(run.rglob("*.pkl"))  # shipped files load without pickle
        pol = RunPolicy(run)
        env = gym.make(pol.config["env_id"], **pol.env_kwargs)
        obs, _ = env.reset(seed=123)
        for _ in range(10):
            act, _ = pol.predict(obs)
            assert env.action_space.contains(act)
            obs, _, terminated, truncated, _ = env.step(act)
            if terminated or truncated:
                obs, _ = env.reset()
        env.close()


def test_torch_threads_is_a_checked_hyperparameter():
    import torch

    from agents.ppo import set_torch_threads, validate_hyperparams

    validate_hyperparams({"torch_threads": 1}, "here")
    for bad in (0, "one", True, 1.5):
        with pytest.raises(ConfigError, match="torch_threads"):
            validate_hyperparams({"torch_threads": bad}, "here")
    before = torch.get_num_threads()
    try:
        set_torch_threads({"torch_threads": 1})
        assert torch.get_num_threads() == 1
        set_torch_threads({})  # absent: unchanged
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_attitudehold_baseline_roll_term_has_the_sign_that_flies():
    """Stated threshold: on AttitudeHold seeds 500-505 the shipped roll gain (+3 mm/rad) keeps
    at least 5 of 6 episodes (measured 6 of 6 on seeds 500-523), the opposite sign at most 1
    (measured 0; a gain of -5 mm/rad fails every held-out episode)."""
    from agents.baseline import K_ROLL_L5A
    from agents.evaluation.episodes import run_episode

    env = gym.make("Aerobat/AttitudeHold-v1")
    seeds = range(500, 506)
    kept = sum(run_episode(env, BaselinePolicy.for_env(env), s).row["survived"] for s in seeds)
    flipped = BaselinePolicy.for_env(env, k_roll=-K_ROLL_L5A)
    kept_flipped = sum(run_episode(env, flipped, s).row["survived"] for s in seeds)
    env.close()
    assert K_ROLL_L5A > 0 and kept >= 5 and kept_flipped <= 1


def test_attitudehold_v2_baseline_roll_term_on_l3b_holds_and_its_opposite_does_not():
    """Stated threshold: on AttitudeHold-v2 seeds 500-505 the as-built roll term (L3b, -20
    mm/rad; agents/baseline.py) keeps at least 5 of 6 episodes (measured 24 of 24 on seeds
    500-523), the opposite sign and the v1 term (L5a, +3 mm/rad) at most 1 each (measured 0 of
    8 and 0 of 8 on seeds 500-507)."""
    from agents.baseline import ROLL_TERMS
    from agents.evaluation.episodes import run_episode

    env = gym.make("Aerobat/AttitudeHold-v2")
    seeds = range(500, 506)
    pol = BaselinePolicy.for_env(env)
    assert (pol.roll_fdc, pol.k_roll) == ROLL_TERMS["as_built"] == (0, -2e-2)
    kept = sum(run_episode(env, pol, s).row["survived"] for s in seeds)
    opposite = BaselinePolicy.for_env(env, k_roll=-pol.k_roll)
    kept_opposite = sum(run_episode(env, opposite, s).row["survived"] for s in seeds)
    v1_term = BaselinePolicy.for_env(env, k_roll=3e-3, roll_fdc=2)
    kept_v1 = sum(run_episode(env, v1_term, s).row["survived"] for s in seeds)
    env.close()
    assert kept >= 5 and kept_opposite <= 1 and kept_v1 <= 1
    with pytest.raises(ValueError, match=r"roll_fdc = 4 is invalid; valid: an FDC index 0-3"):
        BaselinePolicy.for_env(env, roll_fdc=4)


def test_train_env_kwargs_reach_the_training_robots_only(tmp_path):
    """``train_env_kwargs`` (the ``train.py`` block) give the training robots sensor noise and
    domain randomization; the evaluation robot flies ``env_kwargs`` alone, the task as judged.
    A bad value is refused with its name."""
    from agents.ppo import load_hyperparams
    from agents.training import make_envs

    path = tmp_path / "hp.yml"
    path.write_text(
        "train.py:\n  Aerobat/PitchHold-v1:\n    train_env_kwargs:\n"
        "      sensor_noise: {attitude: 0.03}\n"
        "      domain_randomization: {wind_speed: [0.0, 0.5]}\n"
        "Aerobat/PitchHold-v1: {n_envs: 2, env_kwargs: {episode_seconds: 1.0}}\n"
    )
    hp = load_hyperparams("Aerobat/PitchHold-v1", path)
    venv, eval_env = make_envs("Aerobat/PitchHold-v1", hp, seed=0)
    try:
        train_task, eval_task = venv.venv.venv.task, eval_env.venv.venv.task
        assert train_task.episode_seconds == eval_task.episode_seconds == 1.0
        assert train_task.sensor_noise.attitude == 0.03
        assert train_task.domain_randomization.wind_speed == (0.0, 0.5)
        assert eval_task.sensor_noise is None and eval_task.domain_randomization is None
    finally:
        venv.close()
        eval_env.close()
    for bad, match in (
        ("[1, 2]", "train_env_kwargs = .* must be a mapping"),
        ("{sensor_noise: {attitude: -1.0}}", r"with train_env_kwargs .* are not accepted"),
    ):
        path.write_text(
            f"train.py:\n  Aerobat/PitchHold-v1:\n    train_env_kwargs: {bad}\n"
            "Aerobat/PitchHold-v1: {n_envs: 2}\n"
        )
        with pytest.raises(ConfigError, match=match):
            make_envs("Aerobat/PitchHold-v1", load_hyperparams("Aerobat/PitchHold-v1", path), 0)
