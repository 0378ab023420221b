"""The batched evaluation (``evaluate``'s default: each policy's episodes on a task flown as the
rows of one vector env, agents/evaluation/episodes.py::run_episodes) writes the very files the
sequential one (one ``gym.make`` env, one episode at a time, ``run_episode``) writes: the same
episodes, bit for bit, on every kind of task and policy."""

from __future__ import annotations

import gc
import json
from pathlib import Path

import numpy as np
import pytest

import aerobat_gym  # noqa: F401  (registers the tasks)

SEEDS = [1000, 1001, 1002]
FILES = ("episodes.csv", "episodes.json", "report.json")
#: conftest's tiny run, on the per-wing task, stacking its last 3 observations
TINY_STACKED = (
    "Aerobat/AttitudeHold-v2:\n  n_envs: 2\n  n_steps: 64\n  batch_size: 64\n  n_epochs: 1\n"
    "  eval_freq: 128\n  eval_episodes: 1\n  n_timesteps: 256\n"
    "  policy_kwargs: {net_arch: [16]}\n  frame_stack: 3\n"
)


@pytest.fixture(scope="module")
def stacked_run(tmp_path_factory) -> Path:
    """A tiny AttitudeHold-v2 run (per-wing actions) with ``frame_stack: 3``."""
    from conftest import signals_kept

    from train import main as train

    root = tmp_path_factory.mktemp("stacked")
    hp = root / "tiny.yml"
    hp.write_text(TINY_STACKED)
    argv = [
        "--env", "Aerobat/AttitudeHold-v2", "--seed", "4", "--hyperparams", str(hp),
        "--runs-dir", str(root / "runs"), "--name", "stacked", "--no-progress",
        "--checkpoint-freq", "0",
    ]  # fmt: skip
    with signals_kept():
        assert train(argv) == 0
    gc.collect()  # the finished session and its run lock
    return root / "runs" / "Aerobat_AttitudeHold-v2" / "stacked"


def _evaluate(env_id: str, run: Path, out: Path, batched: bool, physics: str | None) -> None:
    from agents.evaluation import robustness as rb
    from agents.evaluation import run as ev
    from agents.evaluation.policies import load_runs

    job, _ = load_runs(env_id, [run], "best", False, baseline=True)
    if physics is not None:
        job = rb.apply_condition(job, physics)
    out.mkdir()
    ev.evaluate([ev.Prepared(job)], SEEDS, out, reps=200, progress=False, batched=batched)


@pytest.mark.parametrize(
    ("env_id", "stacked", "physics"),
    [
        ("Aerobat/PitchHold-v1", False, None),
        ("Aerobat/GustRejection-v2", False, None),  # gusts and reference events per row
        ("Aerobat/AttitudeHold-v2", True, None),  # per-wing, a frame-stacked run
        ("Aerobat/PitchHold-v1", False, "sensor_noise"),  # noise drawn per row
        ("Aerobat/PitchHold-v1", False, "mass"),  # domain randomization drawn per row
    ],
)
def test_the_batched_evaluation_writes_the_sequential_files_bit_for_bit(
    env_id, stacked, physics, tmp_path, tiny_run, request
):
    """The baseline and a tiny run (trained on PitchHold-v1; GustRejection-v2 has its spaces),
    on three held-out seeds, nominal or under a held-out physics condition (sensor noise, mass
    randomization): episodes.csv, episodes.json and report.json are byte for byte
    those of the sequential evaluation. Each case has episodes that fly to the time limit and
    episodes that terminate early (on PitchHold-v1 within the baseline's batch; on the v2
    tasks the tiny runs'), so rows of a batch end at different steps."""
    run = request.getfixturevalue("stacked_run") if stacked else tiny_run
    _evaluate(env_id, run, tmp_path / "batched", True, physics)
    _evaluate(env_id, run, tmp_path / "sequential", False, physics)
    for name in FILES:
        batched = (tmp_path / "batched" / name).read_bytes()
        assert batched == (tmp_path / "sequential" / name).read_bytes(), name
    episodes = json.loads((tmp_path / "batched" / "episodes.json").read_text())
    assert len(episodes) == 2 * len(SEEDS)
    ended: dict[str, list[str]] = {}
    for ep in episodes:
        ended.setdefault(ep["policy"], []).append(ep["termination_reason"])
    reasons = [ep["termination_reason"] for ep in episodes]
    assert "" in reasons and any(reasons), ended  # full-length and early-terminated episodes


def test_run_episodes_flies_the_episodes_of_run_episode_in_any_batch_size(monkeypatch):
    """Seeds split over several batches (at most MAX_BATCH rows each) give the episodes of
    run_episode, seed by seed, traces included; an episode that terminates early among them
    (PitchHold-v1's seed 1001 under the baseline)."""
    from agents.baseline import BaselinePolicy
    from agents.evaluation import episodes as E
    from agents.evaluation.policies import make_env, make_vector_env

    env_id = "Aerobat/PitchHold-v1"
    env = make_env(env_id, {}, "here")
    policy = BaselinePolicy.for_env(env)
    seeds = [1000, 1001, 1002]
    one_by_one = [E.run_episode(env, policy, s) for s in seeds]
    env.close()
    monkeypatch.setattr(E, "MAX_BATCH", 2)
    sizes: list[int] = []

    def make(n: int):
        sizes.append(n)
        return make_vector_env(env_id, {}, "here", n)

    ended: list[int] = []
    batched = E.run_episodes(make, policy, seeds, on_end=ended.append)
    assert sizes == [2, 1] and sum(ended) == len(seeds)
    assert [ep.row["termination_reason"] for ep in batched] == ["", "pitch_error", ""]
    for a, b in zip(one_by_one, batched, strict=True):
        assert json.dumps(a.row) == json.dumps(b.row)
        for key in a.trace:
            np.testing.assert_array_equal(a.trace[key], b.trace[key])


@pytest.mark.parametrize("stacked", [False, True])
def test_run_policy_acts_on_each_row_of_a_batch_as_on_that_row_alone(stacked, tiny_run, request):
    """RunPolicy.predict on (n, obs_dim): row i's action is, bit for bit, the one row i gets
    alone, its frame stack kept per row and reset per row by ``episode_start``."""
    from agents.evaluation.policies import RunPolicy

    run = request.getfixturevalue("stacked_run") if stacked else tiny_run
    policy = RunPolicy(run)
    rng = np.random.default_rng(0)
    n, dim = 5, policy.observation_space.shape[0]
    batch_state = None
    row_states: list = [None] * n
    for step in range(4):
        obs = rng.normal(0.0, 1.0, (n, dim)).astype(np.float32)
        start = np.zeros(n, dtype=bool)
        if step == 2:
            start[1] = True  # row 1 begins a new episode
            row_states[1] = None
        actions, batch_state = policy.predict(obs, batch_state, start if step == 2 else None)
        assert actions.shape == (n, *policy.action_space.shape)
        for i in range(n):
            alone, row_states[i] = policy.predict(obs[i], row_states[i])
            np.testing.assert_array_equal(actions[i], alone)
            if stacked:
                np.testing.assert_array_equal(batch_state[i], row_states[i])


def test_a_single_rows_actions_do_not_depend_on_torchs_thread_count():
    """evaluate runs torch on one thread (agents/evaluation/run.py::_one_torch_thread): a
    production-size policy (two 128-wide layers) acts the same on one observation with one or
    two intra-op threads."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    env = gym.make("Aerobat/PitchHold-v1")
    model = PPO("MlpPolicy", env, policy_kwargs={"net_arch": [128, 128]}, seed=0, device="cpu")
    obs = np.random.default_rng(1).normal(0.0, 1.5, (300, 20)).astype(np.float32)
    before = torch.get_num_threads()
    acted = {}
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            acted[threads] = np.stack([model.predict(o, deterministic=True)[0] for o in obs])
    finally:
        torch.set_num_threads(before)
        env.close()
    np.testing.assert_array_equal(acted[1], acted[2])
