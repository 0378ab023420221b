"""The plane of symmetry: ``Simulator.project_longitudinal`` and ``TaskConfig.longitudinal``.

The as-built robot's lateral mode is unstable, so even an exactly symmetric flight grows the
round-off between its left and right wings into a flip within seconds. The v2 pitch tasks fly
the longitudinal dynamics alone (docs/envs.md, "The plane of symmetry"); these tests hold the
projection to being round-off on a symmetric flight, and show what it prevents.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import aerobat_gym  # noqa: F401  (registers the ids)
from aerobat_gym.envs.config import DomainRandomization, TaskConfig
from aerobat_gym.envs.tasks import PRESETS
from aerobat_gym.physics import Simulator
from aerobat_gym.physics import integrate as it
from agents.baseline import BaselinePolicy

SECONDS = 12.0
#: Per-wing fields: the left wing's half first, then the right's.
WING_FIELDS = (
    "wing_angles", "wing_rates", "fdc_lengths", "fdc_rates", "ks_angles", "feather_angles",
    "feather_rates",
)  # fmt: skip


def _random_states(n: int, seed: int) -> np.ndarray:
    """(n, STATE_SIZE) states with no symmetry at all: every entry standard normal, R a random
    rotation (QR of a Gaussian matrix, det +1)."""
    rng = np.random.default_rng(seed)
    states = rng.standard_normal((n, it.STATE_SIZE))
    for st in states:
        q, r = np.linalg.qr(rng.standard_normal((3, 3)))
        q = q * np.sign(np.diag(r))
        q[:, 0] *= np.sign(np.linalg.det(q))
        it.STATE.named(st).R_world_body = q.ravel()
    return states


def _reference(state: np.ndarray) -> np.ndarray:
    """One (STATE_SIZE,) state projected as ``project_longitudinal``'s docstring says, in plain
    numpy: the oracle for the compiled kernel."""
    out = state.copy()
    v = it.STATE.named(out)
    R = state[it.STATE.slice("R_world_body")].reshape(3, 3)
    s = -1.0 if R[2, 2] < 0.0 else 1.0  # the Euler branch with |roll| <= 90 deg
    theta = np.arctan2(R[2, 0], s * np.hypot(R[2, 1], R[2, 2]))  # the unfolded pitch
    c, sn = np.cos(theta), np.sin(theta)
    v.R_world_body = [c, 0.0, -sn, 0.0, 1.0, 0.0, sn, 0.0, c]  # Ry(-theta)
    for name in ("position", "velocity", "inflow_velocity", "inflow_mean_force", "inflow_sum"):
        getattr(v, name)[1] = 0.0
    v.omega_body[[0, 2]] = 0.0
    for name in WING_FIELDS:
        x = getattr(v, name)
        half = x.size // 2
        mean = 0.5 * (x[:half] + x[half:])
        setattr(v, name, np.concatenate([mean, mean]))
    return out


def _mirror(state: np.ndarray) -> np.ndarray:
    """The mirror image of one state about the world x-z plane: world and body polar vectors
    get -y, R becomes M R M (M = diag(1, -1, 1)), the axial omega_body gets -x and -z, and the
    wings swap."""
    out = state.copy()
    v = it.STATE.named(out)
    for name in ("position", "velocity", "inflow_velocity", "inflow_mean_force", "inflow_sum"):
        getattr(v, name)[1] *= -1.0
    v.omega_body[[0, 2]] *= -1.0
    M = np.diag([1.0, -1.0, 1.0])
    v.R_world_body = (M @ v.R_world_body.reshape(3, 3) @ M).ravel()
    for name in WING_FIELDS:
        x = getattr(v, name)
        half = x.size // 2
        setattr(v, name, np.concatenate([x[half:], x[:half]]))
    return out


def _sim_with(states: np.ndarray) -> Simulator:
    """A simulator of len(states) robots holding these states (written through the views of
    ``Simulator.named``: ``set_robot_states`` accepts physical states only)."""
    sim = Simulator(num_robots=states.shape[0])
    named = sim.named.state
    for f in it.STATE.fields:
        setattr(
            named, f.name, states[:, it.STATE.slice(f.name)].reshape(getattr(named, f.name).shape)
        )
    assert np.array_equal(sim.get_state(), states)
    return sim


def _fly(longitudinal: bool, seed: int = 500):
    """The eq. (8) baseline on PitchHold-v2 for 12 s; returns (bank per step in rad, the
    largest projection change, the termination reason)."""
    env = gym.make(
        "Aerobat/PitchHold-v2",
        episode_seconds=SECONDS,
        max_episode_steps=round(SECONDS * 50),
        longitudinal=longitudinal,
        initial_noise={"lateral": False},
    )
    policy = BaselinePolicy.for_env(env)
    sim = env.unwrapped.sim
    obs, _ = env.reset(seed=seed)
    banks, reason, changes = [], "", []
    done = False
    while not done:
        action, _ = policy.predict(obs)
        before = sim.get_state()
        obs, _, terminated, truncated, info = env.step(action)
        banks.append(float(info["roll"]))
        if longitudinal:  # what the step's projection changed: re-project, nothing moves
            changes.append(sim.project_longitudinal())
        done = terminated or truncated
        reason = info["termination_reason"]
        assert np.all(np.isfinite(before))
    env.close()
    return np.array(banks), max(changes, default=0.0), reason


def test_a_symmetric_flight_flips_from_round_off_without_the_projection():
    """Measured: from a mirror-symmetric launch the bank grows from 1e-12 deg at 1 s to a flip
    at 8.7 s (seed 500). The test that the projection matters: without it the episode ends on
    the roll limit before 12 s."""
    banks, _, reason = _fly(longitudinal=False)
    assert reason == "flipped" and len(banks) < SECONDS * 50
    assert abs(banks[49]) < 1e-9  # 1 s: round-off only


def test_the_projection_holds_the_flight_on_the_plane_and_changes_only_round_off():
    banks, change, reason = _fly(longitudinal=True)
    assert reason == "" and len(banks) == SECONDS * 50
    assert np.max(np.abs(banks)) < math.radians(1e-10)
    assert change < 1e-12  # after the step's projection, a second one moves nothing


def test_the_projection_removes_lateral_motion_and_keeps_the_longitudinal():
    env = gym.make("Aerobat/PitchHold-v2")
    env.reset(seed=3)
    sim = env.unwrapped.sim
    s0 = sim.get_state()
    sym_change = sim.project_longitudinal()
    assert sym_change < 1e-12  # a launch row is symmetric
    # perturb laterally: 5 deg of roll, a sideways speed, roll and yaw rates
    c, s = math.cos(math.radians(5.0)), math.sin(math.radians(5.0))
    named = sim.named.state
    sim.set_motion(
        0,
        rotation=named.R_world_body[0].reshape(3, 3) @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        velocity_world=named.velocity[0] + [0.0, 0.3, 0.0],
        omega_body=named.omega_body[0] + [0.2, 0.0, 0.4],
    )
    change = sim.project_longitudinal()
    assert change > 0.05
    v = it.STATE.named(sim.get_state()[0])
    assert abs(v.velocity[1]) == 0.0 and v.omega_body[0] == 0.0 and v.omega_body[2] == 0.0
    R = v.R_world_body.reshape(3, 3)
    assert np.allclose(R[1], [0, 1, 0]) and np.allclose(R @ R.T, np.eye(3), atol=1e-14)
    # the longitudinal part is as it was: pitch within the rotation's change, x-z motion kept
    v0 = it.STATE.named(s0[0])
    assert v.velocity[0] == pytest.approx(v0.velocity[0]) and v.velocity[2] == pytest.approx(
        v0.velocity[2]
    )
    for name, half in (("wing_angles", 2), ("fdc_lengths", 4), ("ks_angles", 6)):
        x = getattr(v, name)
        assert np.array_equal(x[:half], x[half:]), name
    env.close()


def test_the_compiled_projection_matches_the_numpy_reference_on_the_rows_given():
    """Random asymmetric states (R on both Euler branches, R[2, 2] < 0 and > 0): the rows
    given, as indices or as a mask, match the numpy reference of the docstring to round-off,
    with the largest change as returned; the other rows keep every bit."""
    states = _random_states(6, seed=11)
    r22 = states[:, it.S.R_world_body + 8]
    assert (r22 < 0).any() and (r22 > 0).any()
    rows = [4, 1, 2]
    ref = states.copy()
    for r in rows:
        ref[r] = _reference(states[r])
    want_change = np.max(np.abs(ref - states))
    assert want_change > 0.1  # asymmetric: the projection moves a lot
    mask = np.isin(np.arange(6), rows)
    for given in (rows, np.array(rows, dtype=np.int32), mask):
        sim = _sim_with(states)
        change = sim.project_longitudinal(rows=given)
        got = sim.get_state()
        np.testing.assert_allclose(got[rows], ref[rows], rtol=1e-15, atol=1e-15)
        assert np.array_equal(got[~mask], states[~mask])
        assert change == pytest.approx(want_change, rel=1e-15, abs=1e-15)
    sim = _sim_with(states)
    assert sim.project_longitudinal(rows=[]) == 0.0
    assert np.array_equal(sim.get_state(), states)
    change = sim.project_longitudinal()  # every row
    np.testing.assert_allclose(
        sim.get_state(), [_reference(s) for s in states], rtol=1e-15, atol=1e-15
    )
    assert change >= want_change


def test_the_projection_is_idempotent_and_its_result_mirror_symmetric():
    states = _random_states(5, seed=12)
    sim = _sim_with(states)
    assert sim.project_longitudinal() > 0.1
    once = sim.get_state()
    # a second projection: the pitch of a pure pitch rotation comes back to round-off
    assert sim.project_longitudinal() < 1e-15
    np.testing.assert_allclose(sim.get_state(), once, rtol=1e-15, atol=1e-15)
    for s in once:  # the result is its own mirror image (-0.0 == 0.0)
        assert np.array_equal(_mirror(s), s)
    # and the projection sees only the symmetric part: a mirrored start projects bit for bit
    # to the same state
    mirrored = _sim_with(np.array([_mirror(s) for s in states]))
    mirrored.project_longitudinal()
    assert np.array_equal(mirrored.get_state(), once)


@pytest.mark.parametrize(
    "rows", [[3], [-1], [[0, 1]], [0.0, 1.0], np.ones(2, dtype=bool)], ids=repr
)
def test_the_projection_refuses_rows_that_name_no_robot(rows):
    sim = _sim_with(_random_states(3, seed=13))
    before = sim.get_state()
    with pytest.raises(ValueError, match=r"rows|mask"):
        sim.project_longitudinal(rows=rows)
    assert np.array_equal(sim.get_state(), before)


def test_longitudinal_tasks_draw_no_crosswind_and_refuse_per_wing_actions():
    dr = DomainRandomization(wind_speed=(0.5, 1.0))
    env = gym.make("Aerobat/PitchHold-v2", domain_randomization=dr)
    for seed in range(8):
        env.reset(seed=seed)
        wind = env.unwrapped.named.task.task_state.mean_wind[0]
        assert wind[1] == 0.0 and 0.5 <= abs(wind[0]) <= 1.0
    env.close()
    with pytest.raises(ValueError, match=r"longitudinal = True is invalid with per_wing = True"):
        dataclasses.replace(PRESETS["v2"]["AttitudeHold"], longitudinal=True)
    with pytest.raises(ValueError, match=r"longitudinal = True is invalid"):
        TaskConfig(longitudinal=True, hold_roll=True)
    with pytest.raises(ValueError, match=r"TaskConfig.longitudinal = 'yes' is invalid"):
        TaskConfig(longitudinal="yes")  # type: ignore[arg-type]
