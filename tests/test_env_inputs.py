"""Typed inputs at the env boundary: action dtypes, constructor arguments, reset seeds and
options, the settings dataclasses' types and bounds, and the task presets they build."""

from __future__ import annotations

import dataclasses
import math
import re

import gymnasium as gym
import numpy as np
import pytest

import aerobat_gym
from aerobat_gym.envs import base
from aerobat_gym.envs.config import (
    GustModel,
    ReferenceSteps,
    RewardWeights,
    SensorNoise,
    TaskConfig,
)
from aerobat_gym.envs.tasks import PITCH_HOLD, PRESETS, TASKS, configure, preset_of
from aerobat_gym.physics.simulator import InitialStateNoise


@pytest.mark.parametrize(
    "action",
    [
        np.array([0.1 + 0.5j, 0.0, 0.0, 0.0]),  # numpy would drop the imaginary part
        [0.1 + 0.5j, 0.0, 0.0, 0.0],
        np.array([True, False, True, False]),  # would read as 1, 0, 1, 0
        [True, False, True, False],
        np.array(["0.1", "0", "0", "0"]),
        np.array([0.1, None, 0.0, 0.0], dtype=object),
    ],
)
def test_non_real_actions_are_refused(action) -> None:
    env = gym.make("Aerobat/PitchHold-v1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"dtype .* is invalid; valid: real numbers"):
        env.step(action)
    env.close()


def test_vector_env_refuses_bool_actions_and_takes_ints() -> None:
    venv = gym.make_vec("Aerobat/PitchHold-v1", num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="dtype bool"):
        venv.step(np.zeros((2, 4), dtype=bool))
    venv.step(np.zeros((2, 4), dtype=np.int64))  # integers are real numbers
    venv.close()


@pytest.mark.parametrize(
    ("field", "value"),
    [("termination", "no"), ("termination", 0), ("attitude", True), ("velocity", "0.04")],
)
def test_reward_weights_are_typed(field: str, value) -> None:
    with pytest.raises(ValueError, match=rf"RewardWeights\.{field} = "):
        RewardWeights(**{field: value})
    with pytest.raises(ValueError, match=rf"RewardWeights\.{field}"):
        gym.make("Aerobat/PitchHold-v1", reward_weights={field: value})
    assert RewardWeights(termination=False).termination is False


@pytest.mark.parametrize(
    ("field", "value", "valid"),
    [
        ("pitch", -0.1, r"\[0, 1.571\] rad"),
        ("pitch", 2.0, r"\[0, 1.571\] rad"),
        ("roll", math.nan, r"\[0, 3.142\] rad"),
        ("yaw", math.inf, r"\[0, 3.142\] rad"),
        ("omega", 150.0, r"\[0, 100\] rad/s"),
        ("velocity", 30.0, r"\[0, 25\] m/s"),
        ("velocity", True, r"\[0, 25\] m/s"),
        ("omega", "0.5", r"\[0, 100\] rad/s"),
    ],
)
def test_initial_state_noise_has_bounds(field: str, value, valid: str) -> None:
    with pytest.raises(ValueError, match=rf"InitialStateNoise\.{field} = .*valid: .*{valid}"):
        InitialStateNoise(**{field: value})
    with pytest.raises(ValueError, match=rf"InitialStateNoise\.{field}"):
        gym.make("Aerobat/PitchHold-v1", initial_noise={field: value})


def test_initial_state_noise_bounds_keep_every_start_below_divergence() -> None:
    """The largest spread on all three axes stays below the simulator's divergence limits."""
    from aerobat_gym.params import SimParams

    widest = InitialStateNoise(pitch=math.pi / 2, roll=math.pi, yaw=math.pi, omega=100, velocity=25)
    assert math.sqrt(3) * widest.omega < SimParams().max_rate
    assert math.sqrt(3) * widest.velocity < SimParams().max_speed
    with pytest.raises(ValueError, match="crank_phase"):
        InitialStateNoise(crank_phase="yes")


# constructor arguments: each bad value is an error naming the argument, value and range
@pytest.mark.parametrize(
    ("kwargs", "error", "pattern"),
    [
        (
            {"control_hz": True},
            ValueError,
            r"control_hz = True is invalid; valid: .*\(0, 10000\] Hz",
        ),
        (
            {"control_hz": "50"},
            ValueError,
            r"control_hz = '50' is invalid; valid: .*\(0, 10000\] Hz",
        ),
        ({"control_hz": 0}, ValueError, r"control_hz = 0 is invalid"),
        (
            {"episode_seconds": "5"},
            ValueError,
            r"episode_seconds = '5' is invalid; .*\(0, 86400\] s",
        ),
        ({"episode_seconds": 1e307}, ValueError, r"episode_seconds = 1e\+307 .*\(0, 86400\] s"),
        (
            {"pitch_error_limit_deg": True},
            ValueError,
            r"pitch_error_limit_deg = True is invalid; valid: .*\(0, 180\] deg",
        ),
        ({"roll_limit_deg": math.nan}, ValueError, r"roll_limit_deg = nan .*\(0, 180\] deg"),
        ({"pitch_ref_deg": "33"}, ValueError, r"pitch_ref_deg = '33' .*\[-180, 180\] deg"),
        ({"pitch_ref_deg": 200.0}, ValueError, r"pitch_ref_deg = 200.0 .*\[-180, 180\] deg"),
        ({"roll_ref_deg": 95.0}, ValueError, r"roll_ref_deg = 95.0 .*\[-90, 90\] deg"),
        (
            {"pitch_ref_range_deg": (30,)},
            ValueError,
            r"pitch_ref_range_deg = \(30,\) is invalid; valid: a pair .*\[-180, 180\] deg",
        ),
        ({"pitch_ref_range_deg": (60, 30)}, ValueError, r"pitch_ref_range_deg = .*low <= high"),
        ({"pitch_ref_range_deg": (30, True)}, ValueError, r"pitch_ref_range_deg\[1\] = True"),
        (
            {"sensor_noise": {"attitude": True}},
            ValueError,
            r"SensorNoise\.attitude = True is invalid; valid: .*\[0, inf\) rad",
        ),
        ({"sensor_noise": {"omega": "0.1"}}, ValueError, r"SensorNoise\.omega = '0.1'"),
        (
            {"sensor_noise": {"rate": 0.1}},
            ValueError,
            r"sensor_noise: unknown field\(s\) \['rate'\]",
        ),
        ({"sensor_noise": 1}, TypeError, r"sensor_noise = 1 is invalid; valid: a SensorNoise"),
        ({"gusts": "yes"}, TypeError, r"gusts = 'yes' is invalid; valid: a GustModel"),
        ({"reward_weights": True}, TypeError, r"reward_weights = True is invalid"),
        ({"domain_randomization": {"wind_speed": (1.0,)}}, ValueError, r"wind_speed = \(1.0,\)"),
        ({"position_box": ((0, 0), (1, 1))}, ValueError, r"position_box = .*\(x, y, z\) low"),
        ({"position_box": ((0, 0, "0"), (1, 1, 1))}, ValueError, r"position_box\[0\]\[2\] = '0'"),
        ({"control_rate": 50}, TypeError, r"unknown argument\(s\) \['control_rate'\]; valid: "),
        ({"params": {"aero.rho": 1.0}}, TypeError, r"params must be an AerobatParams"),
    ],
)
def test_bad_constructor_arguments_name_themselves(kwargs: dict, error: type, pattern: str) -> None:
    with pytest.raises(error, match=pattern):
        gym.make("Aerobat/PitchHold-v1", **kwargs)


@pytest.mark.parametrize(
    "render_size", [(-5, -5), (0, 480), (480.0, 480), (True, 480), (480,), 480]
)
def test_bad_render_size_is_refused(render_size) -> None:
    with pytest.raises(
        ValueError, match=r"render_size = .* is invalid; valid: .*\[1, 8192\] pixels"
    ):
        gym.make("Aerobat/PitchHold-v1", render_mode="rgb_array", render_size=render_size)


def test_numbers_of_the_right_kind_pass() -> None:
    """ints and numpy scalars are numbers; they arrive as floats."""
    env = gym.make(
        "Aerobat/PitchHold-v1",
        control_hz=np.int64(50),
        episode_seconds=np.float32(2.0),
        pitch_error_limit_deg=45,
        pitch_ref_range_deg=np.array([35, 50]),
        render_size=(np.int32(64), 48),
        position_box=np.array([[-5, -5, -5], [5, 5, 5]]),
    )
    task = env.unwrapped.task
    assert task.control_hz == 50.0 and type(task.control_hz) is float
    assert task.episode_seconds == 2.0 and task.max_episode_steps == 100
    assert task.pitch_error_limit == pytest.approx(math.radians(45.0))
    assert task.pitch_ref_range == pytest.approx((math.radians(35.0), math.radians(50.0)))
    assert env.unwrapped.render_size == (64, 48)
    assert task.position_box == ((-5.0, -5.0, -5.0), (5.0, 5.0, 5.0))


# reset seeds and options
@pytest.mark.parametrize("bad", ["0.5", True, 4.0, math.nan, None])
def test_bad_pitch_ref_reset_option_is_refused(bad) -> None:
    env = gym.make("Aerobat/PitchHold-v1")
    with pytest.raises(ValueError, match=r"options\['pitch_ref'\] = .* is invalid; valid: .*rad"):
        env.reset(seed=0, options={"pitch_ref": bad})
    _, info = env.reset(seed=0, options={"pitch_ref": np.float32(0.5)})
    assert info["pitch_ref"] == pytest.approx(0.5)


def test_numpy_integer_seeds_equal_python_ones() -> None:
    env = gym.make("Aerobat/PitchHold-v1")
    obs, _ = env.reset(seed=7)
    for seed in (np.int64(7), np.uint32(7), np.int8(7)):
        again, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(again, obs)
    for seed, error in ((True, TypeError), (7.0, TypeError), ("7", TypeError), (-1, ValueError)):
        with pytest.raises(error, match=rf"seed = {re.escape(repr(seed))} is invalid"):
            env.reset(seed=seed)


# gusts at least one control period long
def test_gusts_shorter_than_the_control_period_are_refused() -> None:
    with pytest.raises(
        ValueError, match=r"GustModel\.duration = \(0\.01, 0\.5\) s .* control_hz = 50.*>= 0\.02 s"
    ):
        gym.make("Aerobat/GustRejection-v1", gusts={"duration": (0.01, 0.5)})
    # the default gusts (0.2 s and up) are too short for a 4 Hz controller (0.25 s)
    with pytest.raises(ValueError, match=r"control_hz = 4: .*>= 0\.25 s"):
        gym.make("Aerobat/GustRejection-v1", control_hz=4)
    assert configure(TASKS["GustRejection"], gusts={"duration": (0.02, 0.5)}).gusts is not None


def test_gusts_of_one_control_period_blow() -> None:
    """The shortest gust allowed is sampled at least once: every one of them shows in the wind."""
    model = GustModel(speed=(2.0, 2.0), duration=(0.02, 0.02), gap=(0.05, 0.15))
    env = gym.make(
        "Aerobat/GustRejection-v1", gusts=model, pitch_error_limit_deg=180.0, roll_limit_deg=180.0
    )
    env.reset(seed=0)
    speeds, starts = [], set()
    for _ in range(50):
        info = env.step(np.zeros(4, np.float32))[4]
        speeds.append(float(np.linalg.norm(info["wind"])))
        starts.add(float(env.unwrapped.named.task.task_state.gust_start[0]))
    speeds = np.array(speeds)
    # gusts come every 0.07-0.17 s: 1 s holds at least 5, each sampled by one step or two
    assert np.count_nonzero(speeds > 0.0) >= 5 and len(starts) >= 5
    assert speeds.max() <= 2.0 + 1e-12


# the task presets
def test_each_registered_id_has_its_preset() -> None:
    import gymnasium.envs.registration as reg

    for env_id, (stem, steps, _) in aerobat_gym.ENV_IDS.items():
        version = env_id.rsplit("-", 1)[1]
        preset = PRESETS[version][stem]
        cls = getattr(base, f"{stem}Env")
        assert cls.preset is TASKS[stem] and preset.name == stem
        assert preset.max_episode_steps == steps == reg.registry[env_id].max_episode_steps
        # no arguments: the version's preset itself
        assert gym.make(env_id).unwrapped.task == preset
    assert PRESETS["v1"] is TASKS
    for version in PRESETS:
        assert set(PRESETS[version]) == {stem for stem, _, _ in aerobat_gym.ENV_IDS.values()}
    with pytest.raises(TypeError):
        TASKS["PitchHold"] = PITCH_HOLD  # type: ignore[index]


def test_v2_presets_differ_from_v1_where_docs_envs_says() -> None:
    """Each v2 preset is its v1 task started in flight; the pitch tasks fly in the plane of
    symmetry; PitchTrack's references and GustRejection's gust speeds are the as-built robot's
    (docs/envs.md, "Version 2"). Nothing else differs."""
    deg = math.pi / 180.0
    for stem, v1 in TASKS.items():
        v2 = PRESETS["v2"][stem]
        changed = {
            f.name
            for f in dataclasses.fields(TaskConfig)
            if getattr(v1, f.name) != getattr(v2, f.name)
        }
        want = {"start"} | ({"longitudinal"} if stem != "AttitudeHold" else set())
        want |= {"PitchTrack": {"pitch_ref_range"}, "GustRejection": {"gusts"}}.get(stem, set())
        assert changed == want, stem
        assert v2.start == "flight" and v2.longitudinal == (stem != "AttitudeHold")
    assert PRESETS["v2"]["PitchTrack"].pitch_ref_range == pytest.approx((24 * deg, 36 * deg))
    g1, g2 = TASKS["GustRejection"].gusts, PRESETS["v2"]["GustRejection"].gusts
    assert g2 == dataclasses.replace(g1, speed=(0.5, 1.5))
    with pytest.raises(
        ValueError, match=r"version = 'v9' is invalid; valid: one of \['v1', 'v2'\]"
    ):
        preset_of("PitchHold", "v9")
    with pytest.raises(ValueError, match="version = 'v9'"):
        gym.make("Aerobat/PitchHold-v1", version="v9")


def test_presets_differ_from_pitch_hold_only_where_their_task_does() -> None:
    def changed(task: TaskConfig) -> set[str]:
        return {
            f.name
            for f in dataclasses.fields(TaskConfig)
            if getattr(task, f.name) != getattr(PITCH_HOLD, f.name)
        }

    assert changed(TASKS["PitchTrack"]) == {"name", "episode_seconds", "reference_steps"}
    assert changed(TASKS["GustRejection"]) == {"name", "episode_seconds", "gusts"}
    assert changed(TASKS["AttitudeHold"]) == {
        "name", "per_wing", "hold_roll", "roll_limit", "initial",
    }  # fmt: skip
    assert TASKS["AttitudeHold"].initial.roll == pytest.approx(math.radians(20.0))
    assert PITCH_HOLD.pitch_ref == pytest.approx(math.radians(33.0))  # the paper's
    assert isinstance(PITCH_HOLD.pitch_ref_range, tuple)
    with pytest.raises(ValueError, match=r"pitch_ref = None is invalid"):
        TaskConfig(pitch_ref=None)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"pitch_ref_range = None is invalid"):
        TaskConfig(pitch_ref_range=None)  # type: ignore[arg-type]


def test_configure_applies_arguments_to_the_preset() -> None:
    track = TASKS["PitchTrack"]
    assert configure(track) == track
    # None keeps the preset's value, but switches an optional feature off, as False does
    assert configure(track, episode_seconds=None, pitch_ref_deg=None) == track
    assert configure(track, reference_steps=None).reference_steps is None
    assert configure(track, reference_steps=False).reference_steps is None
    assert configure(PITCH_HOLD, reference_steps=True).reference_steps == ReferenceSteps()
    # a mapping changes those fields of the preset's value (or of the defaults)
    gusts = configure(TASKS["GustRejection"], gusts={"speed": (1, 2)}).gusts
    assert gusts == GustModel(speed=(1.0, 2.0))
    noise = configure(PITCH_HOLD, sensor_noise={"omega": 0.1}).sensor_noise
    assert noise == SensorNoise(omega=0.1)
    initial = configure(TASKS["AttitudeHold"], initial_noise={"pitch": 0.0}).initial
    assert initial.pitch == 0.0 and initial.roll == pytest.approx(math.radians(20.0))
    weights = RewardWeights(velocity=0.5)
    assert configure(PITCH_HOLD, reward_weights=weights).reward is weights
    # degrees in, radians kept
    task = configure(PITCH_HOLD, pitch_ref_deg=40, roll_ref_deg=-5, roll_limit_deg=30)
    assert task.pitch_ref == pytest.approx(math.radians(40.0))
    assert task.roll_ref == pytest.approx(math.radians(-5.0))
    assert task.roll_limit == pytest.approx(math.radians(30.0))
    assert PITCH_HOLD.pitch_ref == pytest.approx(math.radians(33.0))  # presets are untouched


def test_vector_env_checks_seeds_options_and_render_size_as_the_single_env() -> None:
    vec = gym.make_vec("Aerobat/PitchHold-v1", num_envs=2, vectorization_mode="vector_entry_point")
    a, _ = vec.reset(seed=[np.int64(3), np.uint32(4)])
    b, _ = vec.reset(seed=[3, 4])
    np.testing.assert_array_equal(a, b)
    c, _ = vec.reset(seed=np.int64(3))
    np.testing.assert_array_equal(c, b)
    with pytest.raises(ValueError, match="seed = -1"):
        vec.reset(seed=[-1, 2])
    with pytest.raises(TypeError, match="seed = True"):
        vec.reset(seed=True)
    with pytest.raises(ValueError, match=r"options\['pitch_ref'\]"):
        vec.reset(options={"pitch_ref": "0.5"})
    with pytest.raises(ValueError, match="render_size"):
        gym.make_vec(
            "Aerobat/PitchHold-v1", num_envs=2, vectorization_mode="vector_entry_point",
            render_size=(-5, -5),
        )  # fmt: skip


def test_env_named_reads_like_dm_control_named_data() -> None:
    env = gym.make("Aerobat/PitchHold-v1")
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(env.action_space.sample())
    named = env.unwrapped.named
    np.testing.assert_array_equal(named.physics.state.omega_body, env.unwrapped.sim.omega_body())
    assert (
        named.task.observation.pitch_error[0] == obs[env.unwrapped.obs_names.index("pitch_error")]
    )
    assert named.task.counters.steps[0] == 1
