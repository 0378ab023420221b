"""The default rigid coupling: the wings follow the KS exactly (docs/coupling.md).

What each test proves:

* conservation: with gravity and air off the KS's constraint forces are internal, so linear and
  angular momentum are conserved while the wings flap and the FDCs move, and the drift falls at
  RK4's 4th order as dt halves (a floor would mean a wrong term, not a large step);
* the wings sit on the KS at every step, by construction;
* closed forms: free fall; the momentum-free start of ``Simulator.reset``;
* accuracy: a flapping flight converges as dt halves, and the default step agrees with a fine
  one;
* the limit it is meant to be: the spring model with stiffer and stiffer springs approaches the
  rigid one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator
from tests.physics_settings import AIR_OFF, FREE, NO_RATE_LIMIT


def _params(overrides=None) -> AerobatParams:
    return AerobatParams().replace(overrides or {})


def _momentum_drift(
    dt: float, duration: float = 1.0, samples: int = 20, base: AerobatParams | None = None
) -> tuple[float, float]:
    """Max relative drift of linear and angular momentum (gravity and air off) while the wings
    flap at 10 Hz, with an FDC step halfway so the L3c-driven elbow motion acts too, of
    ``base`` (default the default robot)."""
    over = {**FREE, **NO_RATE_LIMIT, "sim.dt": dt}
    sim = Simulator((base or AerobatParams()).replace(over))
    sim.reset(velocity_world=(0.3, 0.1, -0.2), omega_body=(1.0, -2.0, 0.5), crank_angle=0.3)
    P0, L0 = sim.linear_momentum()[0], sim.angular_momentum()[0]
    late = sim.fdc_min + np.array([0.7, 0.3, 0.6, 0.4]) * (sim.fdc_max - sim.fdc_min)
    dP = dL = 0.0
    for k in range(samples):
        sim.step(sim.fdc_nominal if k < samples // 2 else late, duration / samples)
        dP = max(dP, np.linalg.norm(sim.linear_momentum()[0] - P0) / np.linalg.norm(P0))
        dL = max(dL, np.linalg.norm(sim.angular_momentum()[0] - L0) / np.linalg.norm(L0))
    assert not sim.diverged()[0]
    # the FDCs really moved: the default micro servo (5 Hz, 50 mm/s) covers most of the way in
    # the half second
    nominal = np.asarray(sim.fdc_nominal)
    moved = np.abs(sim.fdc_lengths()[0, :4] - nominal) / np.abs(late - nominal)
    assert np.all(moved > 0.9), moved
    return dP, dL


def test_momentum_conserved_while_flapping() -> None:
    dP, dL = _momentum_drift(2.5e-4)
    assert dP < 1e-6, f"linear momentum drift {dP:.3e}"
    assert dL < 1e-6, f"angular momentum drift {dL:.3e}"


def test_momentum_drift_converges_at_fourth_order() -> None:
    d1 = np.array(_momentum_drift(1e-3, duration=0.5))
    d2 = np.array(_momentum_drift(5e-4, duration=0.5))
    ratio = d1 / d2
    assert np.all(ratio > 10.0), f"drift ratios (P, L) {ratio}: {d1} at 1e-3, {d2} at 5e-4"


def test_wings_sit_on_the_ks_at_every_step() -> None:
    sim = Simulator()
    sim.reset(seed=3)
    refs = sim.fdc_min + 0.3 * (sim.fdc_max - sim.fdc_min)
    for _ in range(20):
        sim.step(refs, 0.01)
        np.testing.assert_array_equal(sim.wing_angles()[0], sim.ks_wing_angles()[0])


def test_free_fall() -> None:
    sim = Simulator(_params({**AIR_OFF, "crank.freq_hz": 1e-300}))
    v0 = np.array([0.5, -0.2, 1.0])
    sim.reset(pitch=0.3, roll=-0.5, yaw=0.2, velocity_world=v0, crank_angle=1.0)
    R0 = sim.rotation()[0]
    t = 0.3
    sim.step(sim.fdc_nominal, t)
    g = np.array([0.0, 0.0, -9.81])
    np.testing.assert_allclose(sim.position()[0], v0 * t + 0.5 * g * t * t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sim.body_velocity()[0], v0 + g * t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sim.rotation()[0], R0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("model", ["rigid", "spring"])
def test_momentum_free_start(model: str) -> None:
    # the wings off the CoM (10 mm behind the wing line): on the wing line, as at a zero
    # balance, the flapping carries no pitch momentum to cancel
    p = _params({"coupling.model": model, "mass.balance": -0.01})
    sim = Simulator(p, num_robots=3)
    sim.reset(pitch=[0.0, 0.4, -0.2], crank_angle=[-1.0, 0.5, 2.5])
    np.testing.assert_allclose(sim.linear_momentum(), 0.0, atol=1e-15)
    np.testing.assert_allclose(sim.angular_momentum(), 0.0, atol=1e-15)
    # the flapping wings do carry momentum: the body moves to cancel it
    assert np.min(np.abs(sim.omega_body()[:, 1])) > 0.5
    # a requested rigid motion is kept as the robot's, not the body's
    sim.reset(velocity_world=(1.0, 0.0, 0.5))
    m = p.mass.total_mass
    np.testing.assert_allclose(sim.linear_momentum(), np.tile([m, 0.0, 0.5 * m], (3, 1)),
                               atol=1e-15)  # fmt: skip
    # the start with the body itself at rest, an option, gives the wings' momentum to the robot
    sim.reset(momentum_free=False)
    assert np.max(np.abs(sim.angular_momentum())) > 1e-5
    np.testing.assert_array_equal(sim.omega_body(), 0.0)


def _flight(
    dt: float, duration: float = 1.0, model: str = "rigid", extra=None, base=None
) -> np.ndarray:
    """(K, 7) position, unfolded pitch, velocity every 20 ms of a flapping flight with the FDCs
    swept through the box (air and gravity on, CoM 10 mm behind the wing line), of ``base``
    (default the default robot)."""
    over = {"sim.dt": dt, "coupling.model": model, "mass.balance": -0.01, **(extra or {})}
    p = (base or AerobatParams()).replace(over)
    sim = Simulator(p)
    sim.reset()
    out = []
    phase = np.arange(4)
    for k in range(round(duration / 0.02)):
        u = 0.5 + 0.4 * np.sin(2 * math.pi * 0.7 * k * 0.02 + phase)
        sim.step(sim.fdc_min + u * (sim.fdc_max - sim.fdc_min), 0.02)
        out.append(np.concatenate([sim.position()[0], sim.pitch(), sim.body_velocity()[0]]))
    assert not sim.diverged()[0]
    out = np.array(out)
    out[:, 3] = np.unwrap(out[:, 3])
    return out


def test_flight_converges_as_dt_halves() -> None:
    # From 2.5 ms: the default robot's feathering plates are too stiff for a 5 ms step
    # (omega_n dt <= 0.5, Simulator refuses it). Without the FDC rate limit (see NO_RATE_LIMIT)
    # and without the inflow: with the inflow on, the error against 0.125 ms stops falling at
    # 2-3e-4 m (3.5, 3.0, 3.1e-4 m at 2.5, 1.25, 0.625 ms; feathering off: 1.6, 1.8, 1.9e-4 m),
    # a floor of the inflow's update, not of the integrator; without it it falls 97-fold.
    smooth = {**NO_RATE_LIMIT, "inflow.enabled": False}
    fine = _flight(1.25e-4, extra=smooth)
    err = []
    for dt in (2.5e-3, 1.25e-3, 6.25e-4):
        d = _flight(dt, extra=smooth) - fine
        err.append(max(np.max(np.linalg.norm(d[:, :3], axis=1)), np.max(np.abs(d[:, 3])) * 0.1))
    assert err[0] > err[1] > err[2]
    assert err[0] / err[2] > 8.0  # at least second order over two halvings (RK4 in smooth air)


def test_default_step_is_accurate() -> None:
    # docs/timestep.md: the default 2.5 ms against 1.25e-4 s over a 1 s flight of the v1 robot
    assert AerobatParams().dt == pytest.approx(2.5e-3)
    v1 = AerobatParams.paper_2021()
    d = _flight(2.5e-3, base=v1) - _flight(1.25e-4, base=v1)
    assert np.max(np.linalg.norm(d[:, :3], axis=1)) < 2e-3  # m, over a flight of metres
    assert np.degrees(np.max(np.abs(d[:, 3]))) < 0.2  # deg, over a pitch range of > 90 deg


@pytest.mark.slow
def test_stiffer_springs_approach_the_rigid_coupling() -> None:
    rigid = _flight(1e-4, duration=0.3)
    gaps = []
    for scale in (0.25, 1.0, 4.0):
        extra = AerobatParams().coupling.stiffened(scale)
        spring = _flight(1e-4 / math.sqrt(scale), duration=0.3, model="spring", extra=extra)
        gaps.append(np.degrees(np.max(np.abs(spring[:, 3] - rigid[:, 3]))))
    assert gaps[0] > gaps[1] > gaps[2], gaps
