"""The Gymnasium adapter: every registered id through the API checkers, determinism, pickling,
reward bookkeeping, episode-end semantics, vector envs against single envs, rendering.

Under random actions the default tasks end after about 55 control steps (the body pitches past
the 90 deg error limit in about a second); tests that exercise resets within a few steps tighten
the pitch limit (``SHORT``), tests that need long episodes open the attitude limits and the
position box (``OPEN``).
"""

from __future__ import annotations

import gc
import math
import os
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env, data_equivalence
from gymnasium.vector import AutoresetMode

import aerobat_gym
from aerobat_gym.envs import AerobatEnv, DomainRandomization, GustModel, RewardWeights

ROOT = Path(__file__).resolve().parent.parent
IDS = list(aerobat_gym.ENV_IDS)
OPEN = {
    "pitch_error_limit_deg": 180.0,
    "roll_limit_deg": 180.0,
    "position_box": ((-1e3, -1e3, -1e3), (1e3, 1e3, 1e3)),
}
SHORT = {"pitch_error_limit_deg": 20.0}
NOISY = {"sensor_noise": True, "domain_randomization": True}


def rollout(env, steps: int, seed: int, action_seed: int = 0):
    """(obs, reward, terminated, truncated, info) of ``steps`` random steps with resets."""
    rng = np.random.default_rng(action_seed)
    out = [env.reset(seed=seed)]
    shape = env.action_space.shape
    for _ in range(steps):
        r = env.step(rng.uniform(-1.0, 1.0, shape).astype(np.float32))
        out.append(r)
        if r[2] or r[3]:
            out.append(env.reset())
    return out


# registration
def test_make_in_a_fresh_process() -> None:
    code = (
        "import gymnasium as gym, numpy as np\n"
        "env = gym.make('aerobat_gym:Aerobat/PitchHold-v1')\n"
        "obs, _ = env.reset(seed=0)\n"
        "env.step(np.zeros(4, np.float32))\n"
        "v = gym.make_vec('aerobat_gym:Aerobat/AttitudeHold-v1', num_envs=2,\n"
        "                 vectorization_mode='vector_entry_point')\n"
        "print(obs.shape, v.reset(seed=0)[0].shape)\n"
    )
    res = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["(20,)", "(2,", "26)"]


def test_registration_keeps_version_and_time_limits() -> None:
    assert aerobat_gym.__version__ == "0.1.0"
    for env_id, (_, steps, _) in aerobat_gym.ENV_IDS.items():
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == steps
        env = gym.make(env_id)
        assert env.unwrapped.max_episode_steps == steps  # episode_seconds x control_hz
        env.close()


# the models: v1 on the paper's robot, v2 on the robot as built
@pytest.mark.parametrize("env_id", IDS)
def test_each_id_runs_its_model_single_and_vector(env_id: str) -> None:
    from aerobat_gym.params import model_params

    _, _, model = aerobat_gym.ENV_IDS[env_id]
    assert model == ("paper_2021" if env_id.endswith("-v1") else "as_built")
    version = {"version": "v2"} if env_id.endswith("-v2") else {}  # v2: the v2 presets
    assert gym.spec(env_id).kwargs == {"model": model, **version}
    env = gym.make(env_id)
    task = env.unwrapped.task
    want = model_params(model).replace({"fdc.per_wing": task.per_wing})
    assert env.unwrapped.model == model and env.unwrapped.sim.params == want
    env.close()
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    assert vec.unwrapped.model == model and vec.unwrapped.sim.params == want
    vec.close()


def test_v2_is_the_default_robot_and_v1_the_paper_preset() -> None:
    from aerobat_gym.params import AerobatParams

    v1 = gym.make("Aerobat/PitchHold-v1").unwrapped.sim.params
    v2 = gym.make("Aerobat/PitchHold-v2").unwrapped.sim.params
    assert v1 == AerobatParams.paper_2021() and v2 == AerobatParams() != v1
    # the classes default to the v1 robot
    assert AerobatEnv().model == "paper_2021"
    assert AerobatEnv().sim.params == AerobatParams.paper_2021()


def test_params_override_the_model_and_name_it() -> None:
    from aerobat_gym.params import AerobatParams

    v1_robot = gym.make("Aerobat/PitchHold-v2", params=AerobatParams.paper_2021())
    assert v1_robot.unwrapped.model == "paper_2021"
    assert v1_robot.unwrapped.sim.params == AerobatParams.paper_2021()
    built = gym.make("Aerobat/PitchHold-v1", params=AerobatParams.as_built())
    assert built.unwrapped.model == "as_built"
    odd = AerobatParams().replace({"crank.freq_hz": 9.0})
    custom = gym.make("Aerobat/PitchHold-v2", params=odd)
    assert custom.unwrapped.model == "custom" and custom.unwrapped.sim.params == odd


@pytest.mark.parametrize("bad", ["v2", "as-built", "", 2, None])
def test_an_unknown_model_is_refused_naming_the_valid_ones(bad) -> None:
    if bad is None:  # None is the classes' default model, not an error
        assert AerobatEnv(model=None).model == "paper_2021"
        return
    with pytest.raises(ValueError, match=r"model = .* valid: one of \['as_built', 'paper_2021'\]"):
        gym.make("Aerobat/PitchHold-v2", model=bad)
    with pytest.raises(ValueError, match=r"valid: one of \['as_built', 'paper_2021'\]"):
        gym.make_vec("Aerobat/PitchHold-v2", num_envs=2, vectorization_mode="vector_entry_point",
                     model=bad)  # fmt: skip


@pytest.mark.parametrize("env_id", [i for i in IDS if i.endswith("-v2")])
def test_v2_random_rollout_is_finite_in_its_box_and_ends_with_a_reason(env_id: str) -> None:
    """The FDC box, the action map, the observation bounds and the termination on the robot as
    built: random actions for 150 control steps, resets included."""
    env = gym.make(env_id)
    base = env.unwrapped
    p = base.sim.params
    reps = p.num_fdc_refs // 4
    assert env.action_space.shape == (p.num_fdc_refs,)
    # the box is the verified one, the start at the zero path inside it
    assert np.array_equal(base._batch.fdc_lo, np.tile(p.fdc_min, reps))
    assert np.array_equal(base._batch.fdc_hi, np.tile(p.fdc_max, reps))
    assert np.all(np.abs(base._batch.initial_action) <= 1.0)
    reasons = []
    for obs, *rest in rollout(env, 150, seed=7):
        assert obs.dtype == np.float32 and np.all(np.isfinite(obs))
        assert env.observation_space.contains(obs)
        if len(rest) == 4:
            reward, terminated, truncated, info = rest
            assert math.isfinite(reward) and not truncated
            if terminated:
                reasons.append(info["termination_reason"])
            else:
                assert info["termination_reason"] == ""
    # random actions end episodes within the 150 steps, each with its reason
    known = {"pitch_error", "flipped", "roll_error", "position_box"}
    assert reasons and all(r in known or r.startswith("diverged: ") for r in reasons), reasons
    env.close()


# API checkers: no warnings at all
@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env(env_id: str) -> None:
    import importlib.util

    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    from aerobat_gym.envs.rendering import display_problem

    env = gym.make(env_id)
    # check_env makes and renders every declared mode; "human" is refused on a machine with
    # neither viser (the browser viewer) nor a window (tested apart), so there only the
    # "rgb_array" mode is checked
    headless = importlib.util.find_spec("viser") is None and display_problem() is not None
    # garbage of earlier tests (a file they left open) is collected now, so that its
    # ResourceWarning is not counted as check_env's
    # made before the check: gymnasium's notice that a v1 id has a newer version is make's,
    # not check_env's
    frames = gym.make(env_id, render_mode="rgb_array") if headless else None
    gc.collect()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=headless)
        if frames is not None:
            frames.reset(seed=0)
            env_render_passive_checker(frames.unwrapped)
            frames.close()
    env.close()
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env(env_id: str) -> None:
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_checker.check_env(env, warn=True)
    env.close()
    assert [str(w.message) for w in caught] == []


# determinism and pickling
@pytest.mark.parametrize("env_id", IDS)
def test_seeded_determinism_over_200_steps(env_id: str) -> None:
    kwargs = NOISY if env_id == "Aerobat/GustRejection-v1" else {}
    a = rollout(gym.make(env_id, **kwargs), 200, seed=7)
    b = rollout(gym.make(env_id, **kwargs), 200, seed=7)
    assert data_equivalence(a, b, exact=True)
    c = rollout(gym.make(env_id, **kwargs), 5, seed=8)
    assert not np.array_equal(a[0][0], c[0][0])


def test_determinism_of_long_episodes_with_noise_and_randomization() -> None:
    kw = {**OPEN, **NOISY}
    a = rollout(gym.make("Aerobat/PitchTrack-v1", **kw), 200, seed=3)
    b = rollout(gym.make("Aerobat/PitchTrack-v1", **kw), 200, seed=3)
    assert data_equivalence(a, b, exact=True)


@pytest.mark.parametrize("env_id", ["Aerobat/PitchHold-v1", "Aerobat/GustRejection-v1"])
def test_pickle_round_trip(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array", **OPEN, **NOISY)
    env.reset(seed=11)
    env.render()  # a live figure must not break pickling
    rng = np.random.default_rng(0)
    for _ in range(5):
        env.step(rng.uniform(-1, 1, 4).astype(np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(10):
        a = rng.uniform(-1, 1, 4).astype(np.float32)
        assert data_equivalence(env.step(a), clone.step(a), exact=True)
    assert clone.render().shape == (480, 480, 3)


# reward bookkeeping
@pytest.mark.parametrize("env_id", IDS)
def test_reward_is_the_sum_of_the_info_terms(env_id: str) -> None:
    # a tight pitch limit so that the rollout also exercises the termination charge
    env = gym.make(env_id, pitch_error_limit_deg=30.0)
    terms = env.unwrapped._batch.reward_terms
    n_terminated = 0
    for entry in rollout(env, 40, seed=1):
        if len(entry) == 2:
            continue  # a reset
        _, reward, terminated, _, info = entry
        parts = [info[f"reward_{t}"] for t in terms]
        assert reward == sum(parts)  # exactly, same order
        assert all(p <= 0.0 for p in parts)
        assert (info["reward_termination"] < 0.0) == terminated
        n_terminated += terminated
    assert n_terminated > 0


def test_reward_terms_follow_eq9_and_the_termination_charge() -> None:
    weights = RewardWeights(angular_momentum=1e5, velocity=0.5, attitude=10.0, action_rate=2.0)
    env = gym.make("Aerobat/PitchHold-v1", reward_weights=weights, pitch_error_limit_deg=20.0)
    u = env.unwrapped
    env.reset(seed=4)
    a_prev = u._batch.initial_action.copy()
    a = np.array([0.5, -0.5, 0.2, 0.1], np.float32)
    dt = u.control_dt
    while True:
        _, _, terminated, truncated, info = env.step(a)
        sim = u.sim
        pi = sim.angular_momentum()[0]
        v = sim.body_velocity()[0]
        err = info["pitch_ref"] - sim.pitch()[0]
        assert info["pitch_error"] == pytest.approx(err, abs=1e-15)
        assert info["reward_angular_momentum"] == pytest.approx(-1e5 * (pi @ pi) * dt)
        assert info["reward_velocity"] == pytest.approx(-0.5 * (v @ v) * dt)
        assert info["reward_pitch"] == pytest.approx(-10.0 * err**2 * dt)
        assert info["reward_action_rate"] == pytest.approx(
            -2.0 * np.mean((a.astype(float) - a_prev) ** 2) * dt
        )
        a_prev = a.astype(float)
        if terminated or truncated:
            break
    assert terminated and info["termination_reason"] == "pitch_error"
    lim = math.radians(20.0)
    expected = -10.0 * lim**2 * (u.task.episode_seconds - info["time"])
    assert info["reward_termination"] == pytest.approx(expected)


# episode end
def test_truncation_only_by_the_registered_time_limit() -> None:
    env = gym.make("Aerobat/PitchHold-v1", max_episode_steps=6, **OPEN)
    env.reset(seed=0)
    ends = [env.step(np.zeros(4, np.float32))[2:4] for _ in range(6)]
    assert ends == [(False, False)] * 5 + [(False, True)]
    raw = AerobatEnv(**OPEN)  # the env itself never truncates
    raw.reset(seed=0)
    assert not any(raw.step(np.zeros(4, np.float32))[3] for _ in range(8))


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [
        ({"pitch_error_limit_deg": 1.0}, "pitch_error"),
        (
            {
                "position_box": ((-1e-3, -1e-3, -1e-3), (1e-3, 1e-3, 1e-3)),
                "pitch_error_limit_deg": 180.0,
                "roll_limit_deg": 180.0,
            },
            "position_box",
        ),
        (
            {"params": aerobat_gym.params.AerobatParams().replace({"sim.max_rate": 0.05})},
            "diverged: body angular rate above SimParams.max_rate",
        ),
    ],
)
def test_termination_reasons(kwargs: dict, reason: str) -> None:
    env = gym.make("Aerobat/PitchHold-v1", **kwargs)
    env.reset(seed=2)
    for _ in range(50):
        obs, _, terminated, truncated, info = env.step(np.zeros(4, np.float32))
        if terminated:
            break
    assert terminated and not truncated
    assert info["termination_reason"] == reason
    assert env.observation_space.contains(obs)
    with pytest.raises(ResetNeeded):
        env.unwrapped.step(np.zeros(4, np.float32))


def test_roll_limits_flip_and_roll_error() -> None:
    env = gym.make("Aerobat/AttitudeHold-v1", pitch_error_limit_deg=180.0, roll_limit_deg=1.0)
    env.reset(seed=0, options={"pitch_ref": 0.3})
    info = {}
    for _ in range(50):
        *_, terminated, _, info = env.step(np.zeros(8, np.float32))
        if terminated:
            break
    assert info["termination_reason"] == "roll_error"
    assert info["pitch_ref"] == 0.3


def test_starting_state_spread() -> None:
    still = {"pitch": 0.0, "roll": 0.0, "yaw": 0.0, "omega": 0.0, "velocity": 0.0}
    env = gym.make("Aerobat/PitchHold-v1", initial_noise={**still, "crank_phase": False})
    _, info = env.reset(seed=0)
    sim = env.unwrapped.sim
    assert info["pitch"] == pytest.approx(info["pitch_ref"], abs=1e-12)
    assert sim.crank_angle()[0] == pytest.approx(-0.5 * math.pi)
    np.testing.assert_allclose(sim.fdc_lengths()[0, :4], env.unwrapped._batch.initial_fdc)
    env = gym.make("Aerobat/PitchHold-v1", initial_noise={"pitch": 0.0})  # others: the task's
    yaws, pitch_errors = [], []
    for seed in range(6):
        _, info = env.reset(seed=seed)
        yaws.append(env.unwrapped.sim.yaw()[0])
        pitch_errors.append(info["pitch_error"])
    assert np.ptp(yaws) > 1.0 and np.allclose(pitch_errors, 0.0, atol=1e-12)
    env = gym.make("Aerobat/AttitudeHold-v1")
    rolls = [env.reset(seed=s)[1]["roll"] for s in range(8)]
    assert max(map(abs, rolls)) <= math.radians(20.0) + 1e-12
    assert max(map(abs, rolls)) > math.radians(5.0)


# spaces, observations, actions
@pytest.mark.parametrize("env_id", IDS)
def test_observations_in_space_float32_and_fresh(env_id: str) -> None:
    env = gym.make(env_id, **NOISY)
    space = env.observation_space
    assert space.dtype == np.float32 and np.all(np.isfinite(space.low))
    assert len(env.unwrapped.obs_names) == space.shape[0]
    previous = []
    for r in rollout(env, 30, seed=5):
        obs = r[0]
        assert obs.dtype == np.float32 and space.contains(obs)
        assert all(not np.shares_memory(obs, p) for p in previous)
        previous.append(obs)
    before = previous[-1].copy()
    env.step(np.zeros(env.action_space.shape, np.float32))
    assert np.array_equal(previous[-1], before)  # a step does not write into old arrays


def test_action_maps_affinely_onto_the_box_and_clipping_is_counted() -> None:
    env = gym.make("Aerobat/PitchHold-v1", **OPEN)
    env.reset(seed=0)
    sim = env.unwrapped.sim
    _, _, _, _, info = env.step(np.array([-1.0, 1.0, 0.0, 0.5], np.float32))
    lo, hi = sim.fdc_min, sim.fdc_max
    ref = sim.fdc_references()[0, :4]
    expected = [lo[0], hi[1], 0.5 * (lo[2] + hi[2]), lo[3] + 0.75 * (hi[3] - lo[3])]
    np.testing.assert_allclose(ref, expected)
    assert info["action_clipped"] == 0
    _, _, _, _, info = env.step(np.array([-3.0, 1.5, 0.0, 0.0], np.float32))
    np.testing.assert_allclose(sim.fdc_references()[0, :2], [lo[0], hi[1]])
    assert info["action_clipped"] == 2 and info["action_clipped_total"] == 2
    _, _, _, _, info = env.step(np.array([2.0, 0.0, 0.0, 0.0], np.float32))
    assert info["action_clipped"] == 1 and info["action_clipped_total"] == 3


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_raise(bad: float) -> None:
    env = gym.make("Aerobat/PitchHold-v1")
    env.reset(seed=0)
    action = np.zeros(4, np.float32)
    action[2] = bad
    with pytest.raises(ValueError, match=rf"action\[2\] = {bad}"):
        env.step(action)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, np.float32))
    venv = gym.make_vec("Aerobat/PitchHold-v1", num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    actions = np.zeros((2, 4), np.float32)
    actions[1, 0] = bad
    with pytest.raises(ValueError, match=rf"actions\[1, 0\] = {bad}"):
        venv.step(actions)


# task features
def test_pitch_track_reference_steps_inside_the_range() -> None:
    env = gym.make("Aerobat/PitchTrack-v1", **OPEN)
    _, info = env.reset(seed=0)
    lo, hi = env.unwrapped._batch.pitch_ref_range
    refs = [info["pitch_ref"]]
    for _ in range(250):  # 5 s: holds are 1-3 s
        obs, *_, info = env.step(np.zeros(4, np.float32))
        refs.append(info["pitch_ref"])
        assert obs[18] == np.float32(info["pitch_ref"])
    changes = np.count_nonzero(np.diff(refs))
    assert 1 <= changes <= 5
    assert all(lo <= r <= hi for r in refs)


def test_gusts_are_one_minus_cosine_pulses() -> None:
    model = GustModel(speed=(1.0, 1.5), duration=(0.3, 0.5), gap=(0.1, 0.3))
    env = gym.make("Aerobat/GustRejection-v1", gusts=model, **OPEN)
    env.reset(seed=0)
    ts = env.unwrapped._batch.named.task_state
    dt = env.unwrapped.control_dt
    winds, expected = [], []
    for k in range(100):
        winds.append(env.step(np.zeros(4, np.float32))[4]["wind"])
        # the step took the gust in the task state (events are drawn at the next step's start)
        s = ((k + 0.5) * dt - ts.gust_start[0]) / ts.gust_duration[0]
        shape = 0.5 * (1.0 - math.cos(2.0 * math.pi * s)) if 0.0 <= s <= 1.0 else 0.0
        expected.append(ts.mean_wind[0] + shape * ts.gust_peak[0])
    winds = np.array(winds)
    np.testing.assert_allclose(winds, np.array(expected), rtol=0, atol=1e-12)
    speed = np.linalg.norm(winds, axis=1)
    assert speed.max() <= 1.5 + 1e-12 and speed.max() > 0.9
    assert np.sum(speed == 0.0) > 0  # quiet gaps
    assert np.all(np.abs(winds[:, 2]) <= speed * math.sin(model.max_elevation) + 1e-12)


def test_domain_randomization_draws_in_range_and_applies() -> None:
    dr = DomainRandomization(aero_scale=(0.5, 0.6))
    env = gym.make("Aerobat/PitchHold-v1", domain_randomization=dr)
    draws = [env.reset(seed=s)[1] for s in range(4)]
    for info in draws:
        assert 0.5 <= info["dr_aero_scale"] <= 0.6
        assert 0.9 <= info["dr_mass_scale_body"] <= 1.1
        assert 0.7 <= info["dr_fdc_bandwidth_scale"] <= 1.0
        assert 0.0 <= np.linalg.norm(info["wind"]) <= 0.5
    assert len({d["dr_spring_scale"] for d in draws}) == 4
    plain = gym.make("Aerobat/PitchHold-v1")
    a, b = (rollout(e, 3, seed=0) for e in (env, plain))
    assert not np.array_equal(a[-1][0], b[-1][0])


# vector envs
def sync_and_vector(env_id: str, n: int, mode: AutoresetMode, **kwargs):
    common = {"num_envs": n, **kwargs}
    vec = gym.make_vec(
        env_id, vectorization_mode="vector_entry_point", autoreset_mode=mode, **common
    )
    sync = gym.make_vec(
        env_id, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **common
    )
    return vec, sync


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_env_equals_single_envs(env_id: str, mode: AutoresetMode) -> None:
    """One batched Simulator reproduces N single envs (with their TimeLimit) bit for bit:
    observations, rewards, terminations, truncations and infos, through autoresets."""
    kwargs = {**SHORT, **(NOISY if env_id != "Aerobat/PitchHold-v1" else {})}
    vec, sync = sync_and_vector(env_id, 3, mode, **kwargs)
    long_vec, long_sync = sync_and_vector(env_id, 3, mode, max_episode_steps=7, **OPEN)
    for v, s in ((vec, sync), (long_vec, long_sync)):
        assert v.metadata["autoreset_mode"] == mode
        assert data_equivalence(v.reset(seed=9), s.reset(seed=9), exact=True)
        rng = np.random.default_rng(1)
        ends = 0
        for _ in range(25):
            a = rng.uniform(-1.1, 1.1, v.action_space.shape).astype(np.float32)
            rv, rs = v.step(a), s.step(a)
            assert data_equivalence(rv, rs, exact=True)
            ends += int(np.sum(rv[2] | rv[3]))
        assert ends > 0
    # partial reset with a mask, then a list of seeds
    mask = np.array([True, False, True])
    assert data_equivalence(
        vec.reset(options={"reset_mask": mask}),
        sync.reset(options={"reset_mask": mask}),
        exact=True,
    )
    assert data_equivalence(vec.reset(seed=[1, None, 3]), sync.reset(seed=[1, None, 3]), exact=True)


def test_threaded_batch_equals_single_envs() -> None:
    vec, sync = sync_and_vector(
        "Aerobat/PitchHold-v1", 8, AutoresetMode.NEXT_STEP, max_episode_steps=5, **OPEN
    )
    assert vec.unwrapped.sim.parallel
    assert data_equivalence(vec.reset(seed=0), sync.reset(seed=0), exact=True)
    rng = np.random.default_rng(2)
    for _ in range(8):
        a = rng.uniform(-1, 1, (8, 4)).astype(np.float32)
        assert data_equivalence(vec.step(a), sync.step(a), exact=True)


def test_next_step_autoreset_semantics() -> None:
    vec = gym.make_vec(
        "Aerobat/PitchHold-v1",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        max_episode_steps=3,
        **OPEN,
    )
    vec.reset(seed=0)
    zeros = np.zeros((2, 4), np.float32)
    for _ in range(2):
        vec.step(zeros)
    obs, reward, term, trunc, info = vec.step(zeros)
    assert trunc.all() and not term.any()
    obs, reward, term, trunc, info = vec.step(zeros)  # the reset step
    np.testing.assert_array_equal(reward, 0.0)
    assert not (term | trunc).any() and "reward_pitch" not in info
    np.testing.assert_array_equal(info["time"], 0.0)
    assert vec.observation_space.contains(obs)


def test_sb3_vec_env_equals_dummy_vec_env() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents import AerobatSB3VecEnv

    kwargs = {"max_episode_steps": 6, **OPEN}
    for env_id, kw in (("Aerobat/GustRejection-v1", kwargs), ("Aerobat/AttitudeHold-v1", SHORT)):
        ours = AerobatSB3VecEnv(env_id, 3, **kw)
        ref = DummyVecEnv([lambda env_id=env_id, kw=kw: gym.make(env_id, **kw)] * 3)
        ours.seed(4)
        ref.seed(4)
        assert np.array_equal(ours.reset(), ref.reset())
        assert data_equivalence(ours.reset_infos, ref.reset_infos, exact=True)
        rng = np.random.default_rng(0)
        dones = 0
        for _ in range(14):
            a = rng.uniform(-1, 1, (3, ours.action_space.shape[0])).astype(np.float32)
            got, want = ours.step(a), ref.step(a)
            assert data_equivalence(got, want, exact=True)
            assert data_equivalence(ours.reset_infos, ref.reset_infos, exact=True)
            dones += int(got[2].sum())
        assert dones > 0
        ours.close()


# rendering
def test_rgb_array_frames_have_the_declared_shape() -> None:
    env = gym.make("Aerobat/AttitudeHold-v1", render_mode="rgb_array", render_size=(320, 240))
    env.reset(seed=0)
    first = env.render()
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert frame.std() > 10 and not np.array_equal(frame, first)  # something is drawn, it moves
    env.close()
    vec = gym.make_vec(
        "Aerobat/PitchHold-v1",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        render_mode="rgb_array",
        render_size=(160, 120),
    )
    vec.reset(seed=0)
    frames = vec.render()
    assert len(frames) == 2 and all(f.shape == (120, 160, 3) for f in frames)


@pytest.mark.skipif(sys.platform in ("darwin", "win32"), reason="X11/Wayland display variables")
def test_human_mode_without_viser_or_a_display_is_refused_at_make(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "viser", None)  # `import viser` fails: not installed
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(
        RuntimeError,
        match=r"viser is not installed \(pip install aerobat_gym\[viewer\].*"
        r"neither DISPLAY nor WAYLAND_DISPLAY.*rgb_array.*--video",
    ):
        gym.make("Aerobat/PitchHold-v1", render_mode="human")
    env = gym.make("Aerobat/PitchHold-v1", render_mode="rgb_array")  # the way out works
    env.reset(seed=0)
    assert env.render().shape == (480, 480, 3)
    env.close()


def test_human_mode_with_a_non_interactive_backend_is_refused() -> None:
    """A display variable is not enough: matplotlib's Agg backend opens no window (and
    without viser there is no browser viewer either)."""
    code = (
        "import sys; sys.modules['viser'] = None\n"
        "import gymnasium as gym, aerobat_gym\n"
        "try:\n"
        "    gym.make('Aerobat/PitchHold-v1', render_mode='human')\n"
        "except RuntimeError as e:\n"
        "    print(e)\n"
    )
    env = {**os.environ, "DISPLAY": ":0", "MPLBACKEND": "agg"}
    res = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "backend 'agg' is non-interactive" in res.stdout
    assert 'render_mode="rgb_array"' in res.stdout


def _pose_and_renderer(**kwargs):
    from aerobat_gym.envs.rendering import AerobatRenderer

    env = AerobatEnv()
    env.reset(seed=0)
    pose = env._batch.pose(0)
    return pose, lambda: AerobatRenderer(env._batch.params, **kwargs)


def _count(frame: np.ndarray, rgb) -> int:
    return int(np.all(frame == np.array(rgb, np.uint8), axis=-1).sum())


def test_frame_draws_the_wind_arrow_only_with_wind() -> None:
    from aerobat_gym.envs import rendering

    pose, renderer = _pose_and_renderer()
    calm = renderer().draw({**pose, "wind": np.zeros(3)})
    windy = renderer().draw({**pose, "wind": np.array([0.0, 2.0, 0.0])})
    assert _count(calm, rendering._WIND) == 0
    assert _count(windy, rendering._WIND) > 100  # the arrow and its label


def test_floor_is_world_fixed_it_scrolls_and_repeats_with_its_period() -> None:
    from aerobat_gym.envs.rendering import FLOOR_TILE

    pose, renderer = _pose_and_renderer()

    def at(dx: float) -> np.ndarray:
        return renderer().draw({**pose, "position": pose["position"] + [dx, 0.0, 0.0]})

    here, half, period = at(0.0), at(0.5 * FLOOR_TILE), at(2.0 * FLOOR_TILE)
    differ = lambda a, b: float(np.any(a != b, axis=-1).mean())  # noqa: E731
    assert differ(here, half) > 0.05  # tiles moved past the robot
    assert differ(here, period) < 0.002  # the checker's period: the same floor (edge pixels)


def test_trail_follows_the_com_and_restarts_at_reset() -> None:
    from aerobat_gym.envs import rendering

    pose, renderer = _pose_and_renderer()
    r = renderer()
    alone = _count(r.draw(pose), rendering._TRAIL)
    for k in range(1, 20):  # 0.4 s of flight at 0.5 m/s sideways and down
        p = pose["position"] + 0.01 * k * np.array([0.0, 1.0, -1.0])
        moved = r.draw({**pose, "time": pose["time"] + 0.02 * k, "position": p})
    assert _count(moved, rendering._TRAIL) > alone + 50
    again = r.draw(pose)  # an earlier time: a reset, a new trail
    assert _count(again, rendering._TRAIL) == alone
    assert len(r._trails[0]) == 1


def test_a_diverged_pose_draws_a_notice_instead_of_failing() -> None:
    pose, renderer = _pose_and_renderer()
    r = renderer()
    good = r.draw(pose)
    bad = r.draw({**pose, "position": np.full(3, np.nan)})
    assert bad.shape == good.shape and bad.std() > 1  # the notice is drawn
    assert not np.array_equal(bad, good)


def test_human_window_shows_the_rgb_array_frame() -> None:
    pose, renderer = _pose_and_renderer(size=(200, 160))
    frame = renderer().draw(pose)
    from aerobat_gym.envs.rendering import AerobatRenderer

    window = AerobatRenderer(AerobatEnv()._batch.params, "human", (200, 160), 50.0)
    assert window.draw(pose) is None
    np.testing.assert_array_equal(np.asarray(window._im.get_array()), frame)
    window.close()


def test_wing_geometry_matches_the_planform() -> None:
    from aerobat_gym.envs.rendering import AerobatRenderer
    from aerobat_gym.physics.aero import planform_segments

    env = AerobatEnv()
    env.reset(seed=0)
    pose = env._batch.pose(0)
    r = AerobatRenderer(env._batch.params)
    links, membranes = r.wing_geometry(pose["crank"], pose["fdc"], pose["wing_angles"])
    left, right = links
    np.testing.assert_allclose(left[:, [0, 2]], right[:, [0, 2]], equal_nan=True)  # mirror
    np.testing.assert_allclose(left[:, 1], -right[:, 1], equal_nan=True)
    (_, _, _), (_, x_front, x_rear) = planform_segments(env._batch.params.aero)
    chord_root = membranes[1][0, 0] - membranes[1][-1, 0]
    assert chord_root == pytest.approx(x_front[0] - x_rear[0])
    r.close()


def _feathered_pose():
    """A pose of the as-built robot (feathering on) a few steps into a flight, its plates
    turned by their own feathering angles."""
    from aerobat_gym.params import AerobatParams

    env = AerobatEnv(params=AerobatParams.as_built())
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(env.action_space.shape, np.float32))
    pose = env._batch.pose(0)
    assert np.all(np.abs(pose["feather_angles"]) > 0.02)  # every plate is turned
    return pose, env._batch.params


def test_feathered_plates_lie_where_the_aerodynamics_puts_their_elements() -> None:
    """Each drawn plate is the plane of its aerodynamic elements (no flow: the points of action
    are the element centres), turned about the bone by its own angle; the rigid plates are
    not that plane."""
    from aerobat_gym.envs.rendering import wing_geometry
    from aerobat_gym.physics.aero import ELEMENT_TABLE, element_table, evaluate_aero

    pose, params = _feathered_pose()
    fa = pose["feather_angles"]
    fdc = pose["fdc"]
    aero = evaluate_aero(pose["wing_angles"], fdc_l3c=fdc[[1, 5]], params=params, feather_angles=fa)
    segment = element_table(params.aero)[:, ELEMENT_TABLE.at.segment]
    _, feathered = wing_geometry(params, pose["crank"], fdc, pose["wing_angles"], fa)
    _, rigid = wing_geometry(params, pose["crank"], fdc, pose["wing_angles"])
    for k in range(4):
        points = aero.element_points_body[k // 2][segment == k % 2]

        def off_plane(poly: np.ndarray, points: np.ndarray = points) -> float:
            normal = np.cross(poly[1] - poly[0], poly[-1] - poly[0])
            normal /= np.linalg.norm(normal)
            return float(np.max(np.abs((points - poly[0]) @ normal)))

        assert off_plane(feathered[k]) < 1e-9, k
        assert off_plane(rigid[k]) > 1e-3, k  # millimetres off: the turn is visible


def test_frame_of_feathered_plates_differs_exactly_where_the_plates_are() -> None:
    from PIL import Image, ImageDraw, ImageFilter

    from aerobat_gym.envs.rendering import AerobatRenderer

    pose, params = _feathered_pose()
    rigid_pose = {**pose, "feather_angles": np.zeros(4)}
    bare_pose = {k: v for k, v in pose.items() if k != "feather_angles"}
    r = AerobatRenderer(params)
    feathered, rigid, bare = r.draw(pose), r.draw(rigid_pose), r.draw(bare_pose)
    np.testing.assert_array_equal(rigid, bare)  # zero angles: the rigid plates' frame
    changed = np.any(feathered != rigid, axis=-1)
    # where the plates are: both poses' membrane polygons, drawn as the renderer draws them
    plates = Image.new("L", (r.width, r.height), 0)
    draw = ImageDraw.Draw(plates)
    R = np.asarray(pose["R"])
    for fa in (pose["feather_angles"], None):
        _, membranes = r.wing_geometry(pose["crank"], pose["fdc"], pose["wing_angles"], fa)
        for poly in membranes:
            px, _ = r._project(poly @ R.T)
            draw.polygon([tuple(p) for p in px.tolist()], fill=255, outline=255, width=1)
    # a turned plate's depth can move a link or body line (line width r._lw) over or under
    # it: those pixels lie within a line width of the plate's edge
    where = np.asarray(plates.filter(ImageFilter.MaxFilter(2 * r._lw + 1))) > 0
    assert changed.sum() > 200  # the turned plates show
    assert not np.any(changed & ~where), "pixels changed off the plates"
    r.close()


def test_record_video() -> None:
    pytest.importorskip("moviepy")
    import tempfile

    from gymnasium.wrappers import RecordVideo

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "videos"  # a new folder: RecordVideo warns about existing ones
        env = RecordVideo(gym.make("Aerobat/PitchHold-v1", render_mode="rgb_array"), str(folder))
        env.reset(seed=0)
        for _ in range(5):
            if env.step(env.action_space.sample())[2]:
                break
        env.close()
        assert list(folder.glob("*.mp4"))


def test_docstring_action_table_matches_the_box():
    """The action table in AerobatEnv's docstring states the verified box in mm."""
    import re

    from aerobat_gym.envs.base import AerobatEnv
    from aerobat_gym.params import AerobatParams

    p = AerobatParams()
    rows = re.findall(
        r"\| (\d) \| \w+ \((?:humerus|rocker)\) \| ([\d.]+) mm \| ([\d.]+) mm \|",
        AerobatEnv.__doc__,
    )
    assert len(rows) == 4
    for i, lo, hi in rows:
        assert abs(float(lo) - 1e3 * p.fdc_min[int(i)]) < 0.006
        assert abs(float(hi) - 1e3 * p.fdc_max[int(i)]) < 0.006


def test_a_pickled_vector_env_keeps_its_clock_and_event_schedules() -> None:
    """The task state lives in arrays the compiled step updates in place; a pickled copy must
    go on exactly as the original (its step counts, so its time limit, and its gust and
    reference schedules), through truncations and events."""
    kw = {**OPEN, "gusts": {"gap": (0.05, 0.1), "duration": (0.05, 0.1)}}
    vec = gym.make_vec(
        "Aerobat/GustRejection-v1", num_envs=2, vectorization_mode="vector_entry_point",
        max_episode_steps=12, **kw,
    )  # fmt: skip
    vec.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(5):
        vec.step(rng.uniform(-1, 1, (2, 4)).astype(np.float32))
    clone = pickle.loads(pickle.dumps(vec))
    ends = 0
    for _ in range(30):
        a = rng.uniform(-1, 1, (2, 4)).astype(np.float32)
        got, want = clone.step(a), vec.step(a)
        assert data_equivalence(got, want, exact=True)
        ends += int(np.sum(want[3]))
    assert ends >= 4  # truncated by the time limit, in the copy too
