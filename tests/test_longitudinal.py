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
from aerobat_gym.physics import integrate as it
from agents.baseline import BaselinePolicy

SECONDS = 12.0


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
