"""The default rigid coupling against the paper's spring coupling on closed-loop flight.

The rigid coupling is the stiff-spring limit (tests/test_rigid.py shows the limit on a short
open-loop flight). Here the same on what the project is for: the reproduction's 5 s closed-loop
flight and the baseline's PitchHold episodes, judged on the wingbeat-mean pitch and the speeds.
Measured (docs/coupling.md): rigid at a fine step 32.91-33.21 deg, sink 4.885 m/s, forward
-7.552 m/s; springs 16 x stiffer than the defaults 32.98-33.04 deg, 4.834, -7.460. The default
step (2.5 ms) holds 32.02-32.06 deg, sinking at 5.50 m/s (the saturated, sampled controller
amplifies its small state error); the springs at the defaults' stiffness hold 36.9-37.1 deg:
at that stiffness the compliance of the wing joints changes the limit cycle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams
from aerobat_gym.studies.reproduction import flight_metrics, fly

FINE_RIGID = {"sim.dt": 6.25e-4}
SHIPPED = AerobatParams.paper_2021().pitch_control  # the shipped eq. (8) values
STIFF = 16.0  # spring stiffness over the defaults (damping with its square root: same ratio)
STIFF_SPRING = {
    "coupling.model": "spring",
    "sim.dt": 1.0 / 24000.0,
    **AerobatParams.paper_2021().coupling.stiffened(STIFF),
}


def _closed_loop(overrides: dict):
    p = AerobatParams.paper_2021().replace(overrides)
    m = flight_metrics(fly(SHIPPED.l_ref_zp, SHIPPED.K_c, SHIPPED.pitch_ref, 5.0, params=p), p)
    return float(np.mean(m.hold_window_range_deg)), m.sink_rate, m.forward_speed


def test_spring_defaults_are_those_the_stiff_case_scales() -> None:
    c = AerobatParams.paper_2021().coupling
    assert (c.k_joint4, c.k_joint10, c.c_joint4, c.c_joint10) == (2.0e4, 6.0e3, 4.0, 1.2)
    assert STIFF_SPRING["coupling.k_joint4"] == 2.0e4 * STIFF
    assert STIFF_SPRING["coupling.c_joint10"] == 1.2 * math.sqrt(STIFF)


def test_default_step_closed_loop_within_its_stated_error() -> None:
    """Default 2.5 ms against 6.25e-4 s (converged: 2.5e-4 s gives the same to 0.01 deg):
    the wingbeat-mean pitch over the last 2 s within 1.5 deg (measured 1.0) and the sink and
    forward speeds within 0.8 and 2.0 m/s (measured 0.61, 1.75)."""
    pitch, sink, fwd = _closed_loop({})
    pitch_f, sink_f, fwd_f = _closed_loop(FINE_RIGID)
    assert abs(pitch - pitch_f) < 1.5
    assert abs(sink - sink_f) < 0.8 and abs(fwd - fwd_f) < 2.0


@pytest.mark.slow
def test_closed_loop_rigid_is_the_stiff_spring_limit() -> None:
    """The reproduction's flight, both models at converged steps: pitch within 0.2 deg, sink
    within 0.1 m/s, forward speed within 0.2 m/s (measured 0.05, 0.05, 0.09)."""
    pitch_r, sink_r, fwd_r = _closed_loop(FINE_RIGID)
    pitch_s, sink_s, fwd_s = _closed_loop(STIFF_SPRING)
    assert abs(pitch_r - pitch_s) < 0.2
    assert abs(sink_r - sink_s) < 0.1 and abs(fwd_r - fwd_s) < 0.2


def _baseline_episodes(overrides: dict, seeds) -> tuple[np.ndarray, np.ndarray]:
    """Wingbeat-mean pitch (deg) and vertical speed (world z, m/s) over the last 2 s of the
    baseline's PitchHold episodes."""
    import gymnasium as gym

    import aerobat_gym  # noqa: F401  (registers the tasks)
    from agents.baseline import BaselinePolicy

    env = gym.make("Aerobat/PitchHold-v1", params=AerobatParams.paper_2021().replace(overrides))
    pol = BaselinePolicy.for_env(env)
    pitch, vz = [], []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        done, P, Z = False, [], []
        while not done:
            obs, _, term, trunc, info = env.step(pol.predict(obs)[0])
            assert not term, info.get("termination_reason")
            done = trunc
            P.append(info["pitch"])
            Z.append(env.unwrapped.sim.body_velocity()[0][2])
        pitch.append(math.degrees(np.mean(P[-100:])))
        vz.append(np.mean(Z[-100:]))
    env.close()
    return np.array(pitch), np.array(vz)


@pytest.mark.slow
def test_baseline_episodes_rigid_match_the_stiff_spring_limit() -> None:
    """The baseline's episodes on seeds 2000-2003, default rigid step against springs 16 x
    stiffer: each episode's last-2-s pitch within 0.5 deg (measured at most 0.2) and vertical
    speed within 0.3 m/s (measured at most 0.27)."""
    seeds = range(2000, 2004)
    pitch_r, vz_r = _baseline_episodes({}, seeds)
    pitch_s, vz_s = _baseline_episodes(STIFF_SPRING, seeds)
    np.testing.assert_allclose(pitch_r, pitch_s, atol=0.5)
    np.testing.assert_allclose(vz_r, vz_s, atol=0.3)
