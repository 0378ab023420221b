"""Frame stacking (``frame_stack`` in a hyperparameter block, agents/frame_stack.py): the value
is checked, a stacked run trains and resumes with VecFrameStack outside VecNormalize (rl-zoo3's
order), every loop that flies a saved run (evaluate.py --runs and --shipped, the video, the
viewer) feeds its policy what that wrapper chain feeds it, and frame_stack 1 changes nothing."""

from __future__ import annotations

import gc
import io
import json
import re
import shutil
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import aerobat_gym  # noqa: F401  (registers the tasks)
from agents.errors import ConfigError
from agents.frame_stack import MAX_FRAME_STACK, push_frame, stacked_space

ENV_ID = "Aerobat/PitchHold-v1"
#: conftest's tiny run (two rollouts of two robots, an evaluation after each), with ``extra``
TINY = (
    f"{ENV_ID}:\n  n_envs: 2\n  n_steps: 64\n  batch_size: 64\n  n_epochs: 1\n"
    "  eval_freq: 128\n  eval_episodes: 1\n  n_timesteps: 256\n"
    "  policy_kwargs: {{net_arch: [16]}}\n{extra}"
)
SEED = 5  # the held-out episode flown every way below
TRAIN_FLAGS = ["--no-progress", "--checkpoint-freq", "0"]


def _train(tmp_path: Path, name: str, extra: str, seed: int = 3) -> Path:
    from conftest import signals_kept

    from train import main as train

    hp = tmp_path / f"{name}.yml"
    hp.write_text(TINY.format(extra=extra))
    argv = ["--env", ENV_ID, "--seed", str(seed), "--hyperparams", str(hp), "--name", name]
    with signals_kept():
        assert train([*argv, "--runs-dir", str(tmp_path / "runs"), *TRAIN_FLAGS]) == 0
    gc.collect()  # the finished session and its run lock
    return tmp_path / "runs" / ENV_ID.replace("/", "_") / name


@pytest.mark.parametrize("bad", [0, -1, 2.5, "3", True, MAX_FRAME_STACK + 1])
def test_a_bad_frame_stack_is_refused_naming_the_value_and_the_range(bad, tmp_path, capsys):
    from agents.ppo import load_hyperparams, validate_hyperparams
    from train import main as train

    for good in (1, 3, MAX_FRAME_STACK):
        validate_hyperparams({"frame_stack": good}, "here")
    with pytest.raises(ConfigError) as exc:
        validate_hyperparams({"frame_stack": bad}, "here")
    assert f"frame_stack = {bad!r} is invalid" in str(exc.value)
    assert f"an integer in [1, {MAX_FRAME_STACK}]" in str(exc.value)
    # the same from a zoo-style file, through load_hyperparams and train.py
    path = tmp_path / "bad.yml"
    path.write_text(TINY.format(extra=f"  frame_stack: {json.dumps(bad)}\n"))
    with pytest.raises(ConfigError, match=re.escape(f"{path} [{ENV_ID}]: frame_stack = {bad!r}")):
        load_hyperparams(ENV_ID, path)
    runs = tmp_path / "runs"
    assert train(["--env", ENV_ID, "--hyperparams", str(path), "--runs-dir", str(runs)]) == 2
    assert f"frame_stack = {bad!r} is invalid" in capsys.readouterr().err
    assert not runs.exists()  # refused before anything was written


def test_push_frame_updates_a_stack_as_vec_frame_stack_does():
    """Two rows, four frames a stack, episodes ending at random steps: :func:`push_frame`,
    with the step that starts an episode as ``episode_start``, gives SB3's stack step by
    step, and :func:`stacked_space` its space."""
    from gymnasium.spaces import Box
    from stable_baselines3.common.vec_env.stacked_observations import StackedObservations

    n, dim = 4, 5
    space = Box(-np.inf, np.inf, (dim,), np.float32)
    rng = np.random.default_rng(0)
    frames = rng.normal(size=(40, 2, dim)).astype(np.float32)
    dones = rng.random((40, 2)) < 0.15
    sb3 = StackedObservations(2, n, space)
    theirs = sb3.reset(frames[0])
    ours = push_frame(None, frames[0], n)
    np.testing.assert_array_equal(ours, theirs)
    for t in range(1, len(frames)):
        infos = [{"terminal_observation": frames[t - 1, i]} for i in range(2)]
        theirs, _ = sb3.update(frames[t], dones[t], infos)
        ours = push_frame(ours, frames[t], n, episode_start=dones[t])
        np.testing.assert_array_equal(ours, theirs, err_msg=f"step {t}")
    assert dones[1:].any(axis=0).all()  # both rows restarted at least once
    np.testing.assert_array_equal(ours[0, -dim:], frames[-1, 0])  # the newest frame last
    assert stacked_space(space, n) == sb3.stacked_observation_space
    assert stacked_space(space, 1) is space
    with pytest.raises(ValueError, match=r"a stack of shape \(2, 15\).*valid: \(2, 20\)"):
        push_frame(np.zeros((2, 15)), frames[0], n)


class _Recorder:
    """A policy that records the actions of the policy it wraps."""

    def __init__(self, policy) -> None:
        self.policy, self.actions = policy, []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        action, state = self.policy.predict(obs, state, episode_start, deterministic)
        self.actions.append(np.array(action))
        return action, state


def _by_hand(run: Path) -> tuple[np.ndarray, float]:
    """The actions and return of episode SEED as SB3's own wrappers fly the run's evaluated
    model: DummyVecEnv, its statistics in a frozen VecNormalize, VecFrameStack(3) outside."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack

    from agents.runs import RunFolder
    from agents.stats import NormStats

    ck = RunFolder(run).model_for_evaluation("best")
    model = PPO.load(ck.model, device="cpu")  # our own test's file: SB3's loader is the reference
    assert ck.stats is not None
    vn = NormStats.load(ck.stats).wrap(DummyVecEnv([lambda: gym.make(ENV_ID)]), training=False)
    vn.norm_reward = False
    venv = VecFrameStack(vn, 3)
    venv.seed(SEED)
    obs = venv.reset()
    actions, total, done = [], 0.0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, dones, _ = venv.step(action)
        actions.append(action[0])
        total += float(reward[0])
        done = bool(dones[0])
    venv.close()
    return np.array(actions), total


def _ppo_row(out: Path) -> dict:
    rows = [r for r in json.loads((out / "episodes.json").read_text()) if r["group"] == "PPO"]
    assert len(rows) == 1 and rows[0]["seed"] == SEED
    return rows[0]


@pytest.mark.slow
def test_a_frame_stack_run_trains_resumes_and_evaluates_as_stacked_by_hand(tmp_path):
    from conftest import signals_kept

    from aerobat_gym.viewer.flight import record_flight
    from agents.evaluation.episodes import run_episode
    from agents.evaluation.policies import RunPolicy
    from agents.evaluation.shipped import write_shipped
    from agents.evaluation.video import record_episode
    from agents.model_io import LoadError, load_ppo
    from agents.stats import NormStats
    from evaluate import main as evaluate
    from train import main as train

    run = _train(tmp_path, "stacked", "  frame_stack: 3\n")
    config = yaml.safe_load((run / "config.yaml").read_text())
    assert config["hyperparams"]["frame_stack"] == 3
    env = gym.make(ENV_ID)
    dim = env.observation_space.shape[0]
    # the statistics are of one observation (normalized before stacking); the policy's input
    # is three of them
    assert NormStats.load(run / "vecnormalize.npz").obs_mean.shape == (dim,)
    hp = config["hyperparams"]
    model = load_ppo(
        run / "model.zip", hp, stacked_space(env.observation_space, 3), env.action_space
    )
    assert model.observation_space.shape == (3 * dim,)
    with pytest.raises(LoadError, match=rf"trained on observations of shape \({3 * dim},\)"):
        load_ppo(run / "model.zip", hp, env.observation_space, env.action_space)

    steps = json.loads((run / "meta.json").read_text())["num_timesteps"]
    with signals_kept():
        assert train(["--resume", str(run), "--timesteps", "128", *TRAIN_FLAGS]) == 0
    gc.collect()
    meta = json.loads((run / "meta.json").read_text())
    assert meta["num_timesteps"] >= steps + 128 and len(meta["history"]) == 1
    assert yaml.safe_load((run / "config.yaml").read_text())["hyperparams"]["frame_stack"] == 3

    hand, hand_return = _by_hand(run)
    assert len(hand) > 10
    # the evaluation's episode loop, the video's and the viewer's, each with the run's policy
    policy = RunPolicy(run)
    assert policy.frame_stack == 3 and policy.observation_space == env.observation_space
    loops = {
        "run_episode": lambda rec: run_episode(env, rec, SEED),
        "record_episode": lambda rec: record_episode(
            gym.make(ENV_ID, render_mode="rgb_array", render_size=(32, 32)), rec, SEED
        ),
        "record_flight": lambda rec: record_flight(env, rec, SEED, "PPO", env.unwrapped.model),
    }
    for name, fly in loops.items():
        rec = _Recorder(policy)
        fly(rec)
        np.testing.assert_array_equal(np.array(rec.actions), hand, err_msg=name)
    env.close()

    # evaluate.py --runs and --shipped report that episode
    common = ["--env", ENV_ID, "--seeds", str(SEED), "--bootstrap-reps", "100", "--no-progress"]
    assert evaluate([*common, "--runs", str(run), "--out", str(tmp_path / "eval")]) == 0
    row = _ppo_row(tmp_path / "eval")
    assert row["return"] == pytest.approx(hand_return, rel=1e-5)
    assert row["fdc_effort"] == pytest.approx(float(np.mean(np.abs(hand))), rel=1e-6)
    agents = tmp_path / "agents" / ENV_ID.split("/")[-1]
    shutil.copytree(run, agents / "seed0")
    write_shipped(agents)
    shipped = ["--shipped", "--agents-dir", str(agents.parent), "--out", str(tmp_path / "ship")]
    assert evaluate([*common, *shipped]) == 0
    assert _ppo_row(tmp_path / "ship")["return"] == row["return"]


def _weights(model_zip: Path) -> dict:
    import torch

    with zipfile.ZipFile(model_zip) as zf:
        return torch.load(io.BytesIO(zf.read("policy.pth")), weights_only=True)


@pytest.mark.slow
def test_frame_stack_1_trains_and_evaluates_as_a_run_without_it(tmp_path):
    """A run with ``frame_stack: 1`` and one without the key, same seed: the same weights and
    statistics, the env's own observation space, the same evaluation episode; and the run
    without it records no frame_stack, as before the key existed."""
    from agents.evaluation.episodes import run_episode
    from agents.evaluation.policies import RunPolicy
    from agents.stats import NormStats

    plain = _train(tmp_path, "plain", "")
    one = _train(tmp_path, "one", "  frame_stack: 1\n")
    assert "frame_stack" not in yaml.safe_load((plain / "config.yaml").read_text())["hyperparams"]
    assert yaml.safe_load((one / "config.yaml").read_text())["hyperparams"]["frame_stack"] == 1
    a, b = _weights(plain / "model.zip"), _weights(one / "model.zip")
    assert a.keys() == b.keys()
    for key in a:
        assert bool((a[key] == b[key]).all()), key
    sa, sb = NormStats.load(plain / "vecnormalize.npz"), NormStats.load(one / "vecnormalize.npz")
    np.testing.assert_array_equal(sa.obs_mean, sb.obs_mean)
    np.testing.assert_array_equal(sa.obs_var, sb.obs_var)
    env = gym.make(ENV_ID)
    rows = []
    for run in (plain, one):
        policy = RunPolicy(run)
        assert policy.model.observation_space == env.observation_space
        obs, _ = env.reset(seed=SEED)
        assert policy.predict(obs)[1] is None  # no memory: SB3's own state for an MLP
        rows.append(run_episode(env, policy, SEED).row)
    env.close()
    assert rows[0] == rows[1]


@pytest.mark.slow
def test_training_evaluations_normalize_with_the_training_statistics_under_the_stack(tmp_path):
    """The evaluation env's VecNormalize sits under VecFrameStack: each evaluation still gets
    the training statistics of that moment (those the checkpoint after it saves)."""
    from conftest import signals_kept
    from stable_baselines3.common.vec_env import VecFrameStack, unwrap_vec_normalize

    from agents.ppo import load_hyperparams
    from agents.stats import NormStats
    from agents.training import Session

    path = tmp_path / "hp.yml"
    path.write_text(TINY.format(extra="  frame_stack: 2\n"))
    session = Session.new(
        ENV_ID,
        load_hyperparams(ENV_ID, path),
        seed=3,
        timesteps=None,
        runs_dir=tmp_path / "runs",
        name="s",
        device="cpu",
        checkpoint_freq=0,
        progress=False,
        command="test",
        quiet=True,
    )
    assert isinstance(session.eval_env, VecFrameStack)
    assert session.eval_env.observation_space.shape == session.venv.observation_space.shape
    with signals_kept():
        assert session.run_training() == 0
    assert session.run is not None
    saved = NormStats.load(session.run.path / "vecnormalize.npz")  # the last evaluation's step
    evaluated = unwrap_vec_normalize(session.eval_env)
    assert evaluated is not None and saved.obs_count > 1
    np.testing.assert_array_equal(evaluated.obs_rms.mean, saved.obs_mean)
    np.testing.assert_array_equal(evaluated.obs_rms.var, saved.obs_var)


def test_frame_stack_is_searchable_but_not_in_the_shipped_space(tmp_path):
    from optuna.trial import FixedTrial

    from agents.ppo import load_hyperparams
    from agents.sweep.space import DEFAULT_SPACE, load_space

    base = load_hyperparams(ENV_ID)
    path = tmp_path / "space.yml"
    path.write_text("params:\n  frame_stack: {type: categorical, choices: [1, 3, 5]}\n")
    space = load_space(path)
    space.check_against(base, str(path))
    assert space.suggest(FixedTrial({"frame_stack": 3}), base)["frame_stack"] == 3
    path.write_text("params:\n  frame_stack: {type: categorical, choices: [1, 0]}\n")
    with pytest.raises(
        ConfigError,
        match=re.escape(f"frame_stack = 0 is invalid; valid: an integer in [1, {MAX_FRAME_STACK}]"),
    ):
        load_space(path).check_against(base, str(path))
    assert "frame_stack" not in yaml.safe_load(DEFAULT_SPACE.read_text())["params"]


@pytest.mark.slow
def test_a_study_over_frame_stack_trains_each_trial_with_its_stack(tmp_path):
    """Two trials on a grid over frame_stack 1 and 3: each trial's run folder records its
    value, its model takes that many observations, RunPolicy flies it, and the best
    trial's hyperparameters file carries the key."""
    from agents.evaluation.policies import RunPolicy
    from agents.model_io import read_model_data
    from agents.ppo import load_hyperparams
    from agents.runs import RunFolder
    from sweep import main as sweep

    hp, space = tmp_path / "tiny.yml", tmp_path / "space.yml"
    hp.write_text(TINY.format(extra=""))
    space.write_text(
        "sampler: {name: GridSampler, search_space: {frame_stack: [1, 3]}}\n"
        "params:\n  frame_stack: {type: categorical, choices: [1, 3]}\n"
    )
    runs = tmp_path / "runs"
    argv = ["--env", ENV_ID, "--hyperparams", hp, "--space", space, "--runs-dir", runs]
    assert sweep([str(a) for a in [*argv, "--study", "s", "--trials", "2", "--no-prune"]]) == 0
    folder = runs / ENV_ID.replace("/", "_") / "s"
    env = gym.make(ENV_ID)
    dim = env.observation_space.shape[0]
    seen = set()
    for run in sorted(folder.glob("trial-*")):
        n = RunFolder(run).config()["hyperparams"]["frame_stack"]
        seen.add(n)
        assert read_model_data(run / "model.zip")["observation_space"]["_shape"] == [n * dim]
        policy = RunPolicy(run)
        obs, _ = env.reset(seed=SEED)
        action, state = policy.predict(obs)
        assert env.action_space.contains(action.astype(env.action_space.dtype))
        assert (state is None) == (n == 1)
    env.close()
    assert seen == {1, 3}
    assert load_hyperparams(ENV_ID, folder / "best_hyperparams.yml")["frame_stack"] in seen


def test_the_memory_comparison_file_differs_from_its_counterpart_only_in_the_stack() -> None:
    """agents/hyperparams/ppo_memory.yml is ppo.yml's PitchHold-v2 block with frame_stack 5,
    trained on the robots its unstacked counterpart trained on (the 0.5 m/s-wind agents, whose
    evaluation records their train_env_kwargs): the stack is the only difference the
    comparison measures. The shipped block has since moved to stronger winds, and only there."""
    from agents.ppo import load_hyperparams

    root = Path(__file__).resolve().parent.parent
    env_id = "Aerobat/PitchHold-v2"
    shipped = load_hyperparams(env_id, root / "agents" / "hyperparams" / "ppo.yml")
    memory = load_hyperparams(env_id, root / "agents" / "hyperparams" / "ppo_memory.yml")
    assert memory.pop("frame_stack") == 5 and "frame_stack" not in shipped
    rob = json.loads(
        (root / "docs/data/agents/v2-wind05/eval-pitchhold/robustness.json").read_text()
    )
    counterpart = rob["tasks"][env_id]["ppo_trained_on"]["seed0"]
    assert memory.pop("train_env_kwargs") == counterpart
    shipped_robots = shipped.pop("train_env_kwargs")
    assert memory == shipped
    # the shipped block differs from the counterpart's robots in the wind alone
    shipped_robots["domain_randomization"]["wind_speed"] = [0.0, 0.5]
    assert shipped_robots == counterpart
