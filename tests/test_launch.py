"""The v2 tasks' start in flight: the shipped launch table, its checks, and the envs' use of it.

The table is made by ``python -m aerobat_gym.studies.launch`` from the default robot's eq. (8)
closed loop; these tests fail when it no longer matches that robot (a new calibration: rerun
the command), when a reset in flight is not the recorded flight, perturbed, and when the start
at rest is not today's.
"""

from __future__ import annotations

import math
import zipfile

import gymnasium as gym
import numpy as np
import pytest

import aerobat_gym  # noqa: F401  (registers the ids)
from aerobat_gym.envs.launch import (
    FLIGHT_NOISE_SCALE,
    LAUNCH_FILE,
    LaunchTable,
    LaunchTableError,
    params_fingerprint,
    shipped_table,
    state_fields,
)
from aerobat_gym.metrics import settled_rmse, wingbeat_mean
from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator
from aerobat_gym.physics import integrate as it
from aerobat_gym.physics.so3 import pitch_of

#: Only the pitch spread: with no lateral perturbation a symmetric flight stays symmetric (the
#: as-built lateral mode is unstable: any roll grows, from rest as from flight).
PITCH_ONLY = {"roll": 0.0, "omega": 0.0, "velocity": 0.0}


def test_the_shipped_table_matches_the_default_robot_and_its_controller() -> None:
    """A new calibration (params.py's AS_BUILT_* values) fails here: rerun the command."""
    t = shipped_table()
    p = AerobatParams()
    c = p.pitch_control
    assert t.fingerprint == params_fingerprint(p), (
        "regenerate: python -m aerobat_gym.studies.launch"
    )
    np.testing.assert_array_equal(t.l_ref_zp, c.l_ref_zp)
    np.testing.assert_array_equal(t.K_c, c.K_c)
    assert t.control_dt == c.control_dt and t.fields == state_fields()
    assert t.states.shape == (t.pitch_ref.size, it.STATE_SIZE) and np.isfinite(t.states).all()
    # the trims cover PitchHold's reference, 33 deg, within a degree
    assert np.min(np.abs(t.trims - math.radians(33.0))) < math.radians(1.0)


def test_regenerating_two_flights_reproduces_their_rows() -> None:
    """The tool flown again at two of the table's references gives the same rows to
    round-off (robots of a batch are independent, so a smaller batch flies the same)."""
    from aerobat_gym.studies.launch import make_table

    t = shipped_table()
    refs = np.unique(t.pitch_ref)[[0, -1]]
    table, reports = make_table(references_deg=tuple(float(np.degrees(r)) for r in refs))
    assert table is not None and all(r["trimmed"] for r in reports)
    for ref in refs:
        want = t.pitch_ref == ref
        got = np.isclose(table.pitch_ref, ref, rtol=0.0, atol=1e-12)
        assert got.sum() == want.sum() == 20
        # a parameter change moves them by far more than the round-off of another batch size
        np.testing.assert_allclose(table.states[got], t.states[want], rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(table.fdc_references[got], t.fdc_references[want], atol=1e-12)
        np.testing.assert_allclose(table.pitch_trim[got], t.pitch_trim[want], atol=1e-12)
    assert table.fingerprint == t.fingerprint


def test_every_row_is_a_state_the_simulator_accepts_and_symmetric() -> None:
    t = shipped_table()
    sim = Simulator(AerobatParams(), num_robots=t.states.shape[0])
    sim.set_robot_states(
        np.arange(t.states.shape[0]), t.states, fdc_references=t.fdc_references[:, :4]
    )
    np.testing.assert_array_equal(sim.get_state(), t.states)
    assert np.abs(sim.roll()).max() < 1e-12 and np.abs(sim.yaw()).max() < 1e-12
    assert np.abs(sim.position()).max() == 0.0
    # phases spread over the wingbeat: P x B distinct crank phases per flight
    for ref in np.unique(t.pitch_ref):
        phases = t.crank_phase[t.pitch_ref == ref]
        assert np.unique(np.round(phases, 6)).size == phases.size == 20


@pytest.mark.parametrize(
    ("change", "pattern"),
    [
        ("garbage", "truncated or not a launch table"),
        ("drop", r"lacks \['states'\]"),
        ("nan", "member 'states' is not finite"),
        ("shape", "member 'fdc_references' has shape"),
        ("layout", "another state layout"),
        ("pickle", "needs pickle; refused"),
    ],
)
def test_a_corrupt_table_is_refused_with_a_clear_error(tmp_path, change, pattern) -> None:
    path = tmp_path / "launch.npz"
    data = dict(np.load(LAUNCH_FILE, allow_pickle=False))
    if change == "garbage":
        path.write_bytes(b"not a zip file at all")
    else:
        if change == "drop":
            del data["states"]
        elif change == "nan":
            data["states"] = data["states"].copy()
            data["states"][3, 5] = np.nan
        elif change == "shape":
            data["fdc_references"] = data["fdc_references"][:, :4]
        elif change == "layout":
            data["fields"] = data["fields"][:-1]
        elif change == "pickle":
            data["beat"] = np.array([{"a": 1}] * data["beat"].size, dtype=object)
        np.savez(path, **data)
    with pytest.raises(LaunchTableError, match=pattern) as err:
        LaunchTable.load(path)
    assert str(path) in str(err.value)
    if change != "garbage" and change != "pickle":
        assert "python -m aerobat_gym.studies.launch" in str(err.value)


def test_a_truncated_table_is_refused(tmp_path) -> None:
    path = tmp_path / "cut.npz"
    path.write_bytes(LAUNCH_FILE.read_bytes()[:5000])
    with pytest.raises(LaunchTableError, match="truncated or not a launch table"):
        LaunchTable.load(path)
    assert zipfile.is_zipfile(LAUNCH_FILE)


def test_set_robot_states_refuses_states_the_step_cannot_continue() -> None:
    t = shipped_table()
    sim = Simulator(AerobatParams(), num_robots=2)
    good = t.states[:2].copy()
    v = it.STATE.named
    bad = good.copy()
    v(bad).crank_angle = v(bad).crank_angle + 0.3  # the stored linkage pose no longer closes
    with pytest.raises(ValueError, match=r"states\[0\].*KS angles do not close"):
        sim.set_robot_states([0, 1], bad)
    bad = good.copy()
    v(bad).fdc_lengths = v(bad).fdc_lengths * 3.0
    with pytest.raises(ValueError, match="outside the verified FDC box"):
        sim.set_robot_states([0, 1], bad)
    bad = good.copy()
    v(bad).R_world_body = v(bad).R_world_body * 1.01
    with pytest.raises(ValueError, match="not a rotation"):
        sim.set_robot_states([0, 1], bad)
    with pytest.raises(ValueError, match="distinct"):
        sim.set_robot_states([1, 1], good)
    rigid = Simulator(AerobatParams().replace({"feathering.enabled": False}), num_robots=1)
    with pytest.raises(ValueError, match=r"feather_angles is nonzero.*feathering is off"):
        rigid.set_robot_states([0], good[:1])
    before = sim.get_state()
    sim.set_robot_states([1], good[:1])  # one row written, the other untouched
    np.testing.assert_array_equal(sim.get_state()[0], before[0])
    np.testing.assert_array_equal(sim.get_state()[1], good[0])


def test_start_option_is_checked_and_v2_defaults_to_flight() -> None:
    with pytest.raises(
        ValueError, match=r"start = 'air' is invalid; valid: one of \['flight', 'rest'\]"
    ):
        gym.make("Aerobat/PitchHold-v2", start="air")
    assert gym.make("Aerobat/PitchHold-v2").unwrapped.task.start == "flight"
    assert gym.make("Aerobat/PitchHold-v1").unwrapped.task.start == "rest"
    assert gym.make("Aerobat/PitchHold-v2", start="rest").unwrapped.task.start == "rest"


def _flight_reset(env_id: str, seed: int, **kwargs):
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed)
    return env, obs, info


def test_a_flight_start_is_the_nearest_trim_perturbed_and_seeded() -> None:
    t = shipped_table()
    env, obs, info = _flight_reset("Aerobat/PitchHold-v2", 7)
    row = info["launch_row"]
    assert info["launch_pitch_trim"] == t.pitch_trim[row]
    want = t.trims[np.argmin(np.abs(t.trims - info["pitch_ref"]))]
    assert t.pitch_trim[row] == want
    sim = env.unwrapped.sim
    rec = it.STATE.named(t.states[row])
    # everything the body frame carries is the recorded flight's, the attitude within the spread
    np.testing.assert_array_equal(sim.named.state.wing_angles[0], rec.wing_angles)
    np.testing.assert_array_equal(sim.named.state.feather_angles[0], rec.feather_angles)
    np.testing.assert_array_equal(sim.named.state.inflow_velocity[0], rec.inflow_velocity)
    np.testing.assert_array_equal(sim.crank_angle()[0], rec.crank_angle)
    spread = FLIGHT_NOISE_SCALE * env.unwrapped.task.initial.pitch
    rec_pitch = float(pitch_of(rec.R_world_body.reshape(3, 3)))
    assert abs(sim.pitch()[0] - rec_pitch) <= spread + 1e-12
    assert abs(sim.yaw()[0]) < 1e-12
    # a forward speed: the recorded flight's, within the velocity spread
    v = sim.body_velocity()[0]
    assert np.linalg.norm(v) > 0.5 and np.linalg.norm(v - rec.velocity) <= math.sqrt(3) * 0.1 + 1e-9
    # seeded: the same seed, the same start; another seed, another
    _, obs2, info2 = _flight_reset("Aerobat/PitchHold-v2", 7)
    np.testing.assert_array_equal(obs, obs2)
    assert info2["launch_row"] == info["launch_row"]
    _, obs3, _ = _flight_reset("Aerobat/PitchHold-v2", 8)
    assert not np.array_equal(obs, obs3)


def test_the_start_at_rest_is_unchanged() -> None:
    """start="rest" on v2 is the start the v1 code path makes on the same robot with the same
    (mirror-symmetric) spread and the plane of symmetry (the v1 ids, whose recorded trajectories
    tests/test_env_reference.py checks bit for bit, never touch the launch table)."""
    rest = gym.make("Aerobat/PitchHold-v2", start="rest")
    v1_path = gym.make("Aerobat/PitchHold-v1", params=AerobatParams(), longitudinal=True)
    assert v1_path.unwrapped._batch.launch_table is None
    for seed in (3, 4):
        obs_a, info_a = rest.reset(seed=seed)
        obs_b, info_b = v1_path.reset(seed=seed)
        np.testing.assert_array_equal(obs_a, obs_b)
        assert info_a.keys() == info_b.keys() and "launch_row" not in info_a
        for key, value in info_a.items():
            np.testing.assert_array_equal(value, info_b[key], err_msg=key)
        np.testing.assert_array_equal(
            rest.unwrapped.sim.get_state(), v1_path.unwrapped.sim.get_state()
        )
        for _ in range(3):
            a = rest.action_space.sample()
            np.testing.assert_array_equal(rest.step(a)[0], v1_path.step(a)[0])


def test_vector_rows_start_as_single_envs_seeded_alike() -> None:
    for env_id in ("Aerobat/PitchTrack-v2", "Aerobat/AttitudeHold-v2"):
        vec = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
        obs_v, info_v = vec.reset(seed=40)
        for i in range(3):
            env, obs, info = _flight_reset(env_id, 40 + i)
            np.testing.assert_array_equal(obs_v[i], obs)
            assert info_v["launch_row"][i] == info["launch_row"]
            np.testing.assert_array_equal(
                vec.unwrapped._batch.sim.get_state()[i], env.unwrapped.sim.get_state()[0]
            )
        vec.close()


def test_attitude_hold_starts_in_flight_with_its_roll_spread() -> None:
    rolls = []
    for seed in range(12):
        env, _, _ = _flight_reset("Aerobat/AttitudeHold-v2", seed)
        assert env.action_space.shape == (8,)
        rolls.append(env.unwrapped.sim.roll()[0])
        env.step(env.action_space.sample())
    spread = FLIGHT_NOISE_SCALE * math.radians(20.0)
    assert max(np.abs(rolls)) <= spread + 1e-9 and max(np.abs(rolls)) > 0.5 * spread


def _baseline_episode(env_id: str, seed: int, **kwargs) -> tuple[np.ndarray, bool]:
    from agents.baseline import BaselinePolicy

    env = gym.make(env_id, **kwargs)
    policy = BaselinePolicy.for_env(env)
    obs, info = env.reset(seed=seed)
    err, done, terminated = [info["pitch_error"]], False, False
    while not done:
        action, _ = policy.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        err.append(info["pitch_error"])
        done = terminated or truncated
    return np.asarray(err), terminated


def test_the_baseline_holds_a_flight_start_and_settles_better_than_from_rest() -> None:
    """With the pitch spread only (a symmetric flight), eq. (8) from a launch row starts with
    the wingbeat-mean pitch near the reference, keeps flying, and its settled-window RMSE is
    within 3 deg, what its own offset leaves (a proportional law: the calibrated hold sits
    2.6 deg under 33 deg), which a learned controller can remove. From rest, pitched up with
    the same spread, the same controller does worse on every seed: it ends the episode (it
    falls over before the wings carry it) or settles further off."""
    for seed in range(3):
        e, term = _baseline_episode("Aerobat/PitchHold-v2", seed, initial_noise=PITCH_ONLY)
        assert not term
        first = wingbeat_mean(e, 5)[5]  # the first wingbeat's mean error
        assert abs(first) < FLIGHT_NOISE_SCALE * math.radians(10.0) + math.radians(1.0)
        flight = settled_rmse(e, 5, 0.02, 1.0)
        assert flight < math.radians(3.0)
        e, term = _baseline_episode(
            "Aerobat/PitchHold-v2", seed, initial_noise=PITCH_ONLY, start="rest"
        )
        assert term or flight < settled_rmse(e, 5, 0.02, 1.0)


def test_flight_starts_take_domain_randomization_and_sensor_noise() -> None:
    env = gym.make("Aerobat/GustRejection-v2", domain_randomization=True, sensor_noise=True)
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        assert env.observation_space.contains(obs) and "dr_mass_scale_body" in info
        for _ in range(5):
            obs, *_ = env.step(env.action_space.sample())
        assert np.isfinite(obs).all()


def test_v2_pitch_tasks_start_mirror_symmetric_and_stay_so() -> None:
    """The v2 pitch tasks move both wings alike, so they fly in the plane of symmetry
    (``longitudinal``): they start mirror symmetric (no roll, yaw, roll or yaw rate, or sideways
    speed) and their gusts blow in the plane; the eq. (8) baseline then keeps PitchHold-v2
    flying to the end. AttitudeHold-v2 keeps its roll spread, and a lateral spread applies
    again with ``longitudinal=False``."""
    for env_id in ("Aerobat/PitchHold-v2", "Aerobat/PitchTrack-v2", "Aerobat/GustRejection-v2"):
        env = gym.make(env_id)
        assert env.unwrapped.task.longitudinal
        for seed in range(3):
            env.reset(seed=seed)
            sim = env.unwrapped.sim
            assert abs(sim.roll()[0]) < 1e-12
            assert np.allclose(sim.omega_body()[0][[0, 2]], 0.0, atol=1e-12)
            assert abs(sim.body_velocity()[0][1]) < 1e-12
            if env.unwrapped.task.gusts is not None:
                assert env.unwrapped.named.task.task_state.gust_peak[0][1] == 0.0
    rolls = []
    for seed in range(3):
        env = gym.make("Aerobat/AttitudeHold-v2")
        env.reset(seed=seed)
        rolls.append(env.unwrapped.sim.roll()[0])
    assert np.ptp(rolls) > math.radians(1.0)
    env = gym.make("Aerobat/PitchHold-v2", initial_noise={"lateral": True})
    env.reset(seed=0)
    assert abs(env.unwrapped.sim.roll()[0]) < 1e-12  # longitudinal: no lateral draws
    env = gym.make("Aerobat/PitchHold-v2", longitudinal=False)
    env.reset(seed=0)
    assert abs(env.unwrapped.sim.roll()[0]) > 1e-6
    # symmetric flight stays symmetric: the baseline holds PitchHold-v2 to the end
    e, term = _baseline_episode("Aerobat/PitchHold-v2", 0)
    assert not term and e.size == 251
