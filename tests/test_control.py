"""The eq. (7) loops: the simulator's closed-form crank and FDC integration obeys the law

    u_g = Kd1 (omega_ref - theta1')                 crank acceleration, rad/s^2
    u_p = Kp2 (l_ref - l) - Kd2 l'                  FDC accelerations, m/s^2

and the shipped eq. (8) controller is built from its parameters.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from aerobat_gym.control import shipped_pitch_controller
from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator


def test_fdc_and_crank_follow_eq7():
    # eq. (7)'s linear loop without a rate limit: the v1 robot's (the micro servo of the robot
    # as built saturates its speed, tests/test_fdc_actuator.py)
    p = AerobatParams.paper_2021().replace({"aero.enabled": False, "world.gravity": 0.0})
    sim = Simulator(p)
    l0 = sim.fdc_nominal
    sim.reset(fdc_lengths=l0)
    target = sim.fdc_min + 0.8 * (sim.fdc_max - sim.fdc_min)
    t_end = 0.05
    sim.step(target, t_end)

    def rhs(_t, y):
        length, rate = y[:4], y[4:]
        u_p = p.fdc.kp * (target - length) - p.fdc.kd * rate
        return np.concatenate([rate, u_p])

    sol = solve_ivp(rhs, (0, t_end), np.concatenate([l0, np.zeros(4)]), rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(sim.fdc_lengths()[0, :4], sol.y[:4, -1], rtol=0, atol=1e-10)
    np.testing.assert_allclose(sim.fdc_lengths()[0, 4:], sol.y[:4, -1], rtol=0, atol=1e-10)
    # the crank starts at speed and stays there: u_g = Kd1 (omega_ref - theta1') = 0
    assert abs(sim.crank_rate()[0] - p.crank.omega_ref) < 1e-9


def test_fdc_step_settles_within_50_ms():
    """docs/model.md §3: gains chosen for a well-damped response settling in roughly 20-50 ms."""
    # the FDC loops are integrated exactly whatever the step; 1 ms samples the response finely.
    # The v1 robot's 200 rad/s loop: the micro servo of the robot as built is a 5 Hz loop
    # (docs/fdc_actuator.md), far slower than docs/model.md §3's estimate
    p = AerobatParams.paper_2021().replace(
        {"aero.enabled": False, "world.gravity": 0.0, "sim.dt": 1e-3}
    )
    sim = Simulator(p)
    target = sim.fdc_max.copy()
    lengths = []
    for _ in range(60):
        sim.step(target, 0.001)
        lengths.append(sim.fdc_lengths()[0, :4])
    err = np.abs(np.array(lengths) - target) / np.abs(target - sim.fdc_nominal)
    t = 0.001 * np.arange(1, 61)
    settled = t[np.argmax(np.all(err < 0.02, axis=1))]
    assert 0.02 <= settled <= 0.05, settled
    assert np.all(np.array(lengths) <= target + 1e-12)  # no overshoot (critically damped)


@pytest.mark.parametrize("kp, kd", [(4e4, 400.0), (4e4, 250.0), (4e4, 600.0), (1e4, 1e-3)])
def test_fdc_transition_closed_form_equals_expm(kp, kd):
    """Critically damped, under- and overdamped loops: the closed form is the matrix exponential."""
    from scipy.linalg import expm

    from aerobat_gym.physics.integrate import fdc_transition

    A = np.array([[0.0, 1.0], [-kp, -kd]])
    for tau in (1.0 / 6000.0, 1.0 / 3000.0, 0.02):
        np.testing.assert_allclose(
            fdc_transition(kp, kd, tau), expm(A * tau), rtol=1e-10, atol=1e-12
        )


def test_shipped_controller_reads_its_parameters() -> None:
    """The controller takes the zero path, gains and reference from ``params.pitch_control``
    and saturates to that model's box."""
    # on the v1 robot's zero path, where 0.1 rad of error moves L5b 1 mm and stays inside the
    # box (the as-built calibration's zero path may sit closer to an end of it)
    p = AerobatParams.paper_2021().replace(
        {
            "pitch_control.pitch_ref": 0.5,
            "pitch_control.K_c": [0.01, 0.0, 0.0, -0.01],
            "fdc.scale_max": [2.0, 1.4, 1.6, 1.1],
        }
    )
    c = shipped_pitch_controller(p)
    np.testing.assert_array_equal(c.l_ref_zp, p.pitch_control.l_ref_zp)
    np.testing.assert_array_equal(c.K_c, [0.01, 0.0, 0.0, -0.01])
    np.testing.assert_array_equal(c.fdc_max, p.fdc_max)
    assert c.pitch_ref == 0.5
    # at the reference the law gives the zero path; 0.1 rad below it, 0.1 K_c more (inside the box)
    np.testing.assert_allclose(c(0.5)[0], p.pitch_control.l_ref_zp, rtol=0, atol=1e-15)
    np.testing.assert_allclose(c(0.4)[0] - c(0.5)[0], [1e-3, 0.0, 0.0, -1e-3], rtol=0, atol=1e-15)
    shipped = shipped_pitch_controller()
    np.testing.assert_array_equal(shipped.K_c, AerobatParams().pitch_control.K_c)
