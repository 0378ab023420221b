"""Momentum-theory inflow of the wings' actuator disk (docs/inflow.md): off by default, zero
with the aerodynamics off, the momentum-theory value at the blade-element equilibrium in hover
with the body held, Glauert's forms in climb and edgewise flight, and mirror symmetric."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams, ParameterError
from aerobat_gym.physics import Simulator
from aerobat_gym.physics import integrate as it
from aerobat_gym.physics.loads import held_body_loads, wing_cycle

RHO = 1.225
ON = {"inflow.enabled": True}


#: The inflow alone: the v1 robot (rigid plates centred on their bones, no body drag, the fast
#: FDC loop), whose inflow is off until a test switches it on. The default robot (as built) has
#: it on; test_mirror_symmetry also flies it.
BASE = AerobatParams.paper_2021()


def _vi(force, v_air, area=0.1146, k=1.2):
    out = np.empty(3)
    it.induced_velocity(np.asarray(force, float), *v_air, RHO, area, k, out)
    return out


def test_defaults_and_bad_values():
    v1 = AerobatParams.paper_2021()
    assert v1.inflow.enabled is False
    assert Simulator(v1).named.step_constants.inflow_on[0] == 0.0
    p = AerobatParams()
    assert p.inflow.enabled is True  # as built
    assert Simulator(p).named.step_constants.inflow_on[0] == 1.0
    assert p.inflow.disk_area == pytest.approx(math.pi * 0.382**2 / 4)
    with pytest.raises(ParameterError, match=r"induced_power_factor = 3.0.*\[0.5, 2\]"):
        p.replace({"inflow.induced_power_factor": 3.0})
    with pytest.raises(ParameterError, match=r"InflowParams.time_constant = -1.0"):
        p.replace({"inflow.time_constant": -1.0})


def test_hover_value_of_momentum_theory():
    """Hand calculation: v = k sqrt(T / (2 rho A)), opposite to the force. For the robot's
    weight (20 g) on the span disk: 0.84 m/s, 1.0 m/s with k = 1.2."""
    W = 0.02 * 9.81
    A = math.pi * 0.382**2 / 4
    v = _vi([0.0, 0.0, W], (0.0, 0.0, 0.0), A, 1.0)
    assert v[2] == pytest.approx(-math.sqrt(W / (2 * RHO * A)), rel=1e-14)
    assert -v[2] == pytest.approx(0.836, abs=1e-3)
    assert v[0] == 0.0 and v[1] == 0.0
    assert -_vi([0.0, 0.0, W], (0.0, 0.0, 0.0), A, 1.2)[2] == pytest.approx(1.003, abs=1e-3)
    # any direction: along -F
    F = np.array([0.1, -0.05, 0.2])
    v = _vi(F, (0.0, 0.0, 0.0), A, 1.0)
    np.testing.assert_allclose(v / np.linalg.norm(v), -F / np.linalg.norm(F), rtol=1e-14)
    assert np.all(_vi([0.0, 0.0, 0.0], (3.0, 0.0, -1.0)) == 0.0)


@pytest.mark.parametrize("speed", [0.5, 2.0, 10.0])
def test_glauert_climb_and_edgewise_flight(speed):
    """Axial climb at V_c: v = -V_c / 2 + sqrt(V_c^2 / 4 + v_h^2); edgewise at V: the root of
    v^4 + V^2 v^2 = v_h^4, about v_h^2 / V when fast. Descent counts as hover (the vortex-ring
    state is outside momentum theory; docs/inflow.md)."""
    T, A = 0.2, 0.1146
    vh2 = T / (2 * RHO * A)
    climb = -_vi([0, 0, T], (0.0, 0.0, -speed), A, 1.0)[2]
    assert climb == pytest.approx(-speed / 2 + math.sqrt(speed**2 / 4 + vh2), rel=1e-12)
    edge = -_vi([0, 0, T], (speed, 0.0, 0.0), A, 1.0)[2]
    assert edge == pytest.approx(math.sqrt(-(speed**2) / 2 + math.sqrt(speed**4 / 4 + vh2**2)))
    descent = -_vi([0, 0, T], (0.0, 0.0, speed), A, 1.0)[2]
    assert descent == pytest.approx(math.sqrt(vh2), rel=1e-14)


def _held(extra=None, dt=None):
    """The default robot with its body held: 10 t of body (no measurable motion in 1.5 s), no
    gravity, the KS plane where the default balance puts it."""
    b = BASE
    p = b.replace(
        {"linkage.offset_x": b.ks_plane_x, "mass.balance": None, "mass.body_mass": 1e4,
         "world.gravity": 0.0, **(extra or {})}
    )  # fmt: skip
    if dt is not None:
        p = p.replace({"sim.dt": dt})
    sim = Simulator(p)
    sim.reset(momentum_free=False)
    return sim


def test_off_changes_nothing_and_aerodynamics_off_gives_no_inflow():
    off = _held()
    on_no_aero = _held({**ON, "aero.enabled": False})
    no_aero = _held({"aero.enabled": False})
    for sim in (off, on_no_aero, no_aero):
        sim.step(sim.fdc_nominal, 0.3)
    st = on_no_aero.named.state
    assert np.all(st.inflow_velocity == 0.0) and np.all(st.inflow_mean_force == 0.0)
    core = slice(0, it.CORE_STATE_SIZE)  # beyond it only the revolution clock runs
    np.testing.assert_array_equal(on_no_aero.get_state()[:, core], no_aero.get_state()[:, core])
    assert np.all(off.named.state.inflow_velocity == 0.0)


def test_hover_inflow_is_the_blade_element_momentum_equilibrium():
    """Body held, nominal FDCs: the simulated induced velocity settles where momentum theory for
    the revolution-mean force meets the blade-element force in that inflow. The independent
    reference is the held-body loads (loads.held_body_loads) in a uniform downwash, iterated by
    hand: v <- k sqrt(T(v) / (2 rho A)). The inflow removes 56 % of the hover lift (0.248 N
    -> 0.110 N at nominal FDCs; docs/inflow.md)."""
    sim = _held(ON)
    sim.step(sim.fdc_nominal, 1.5)
    st = sim.named.state
    F = st.inflow_mean_force[0]
    vi = st.inflow_velocity[0]
    p = sim.params
    k, A = p.inflow.induced_power_factor, p.inflow.disk_area
    T = np.linalg.norm(F)
    # the induced velocity is momentum theory's for the mean force (the lag has settled to 1e-5)
    assert np.linalg.norm(vi) == pytest.approx(k * math.sqrt(T / (2 * RHO * A)), rel=1e-4)
    np.testing.assert_allclose(vi / np.linalg.norm(vi), -F / T, atol=1e-6)
    # the independent blade-element-momentum equilibrium
    q = BASE
    cyc = wing_cycle(q.linkage.fdc_nominal, q, 72)
    lift0 = held_body_loads(cyc, params=q).mean_force_world
    n = lift0 / np.linalg.norm(lift0)
    v = 1.0
    for _ in range(40):
        f = held_body_loads(cyc, params=q, wind_world=-v * n).mean_force_world
        n = f / np.linalg.norm(f)
        v = k * math.sqrt(np.linalg.norm(f) / (2 * RHO * A))
    assert np.linalg.norm(vi) == pytest.approx(v, rel=1e-3)
    assert T == pytest.approx(np.linalg.norm(f), rel=2e-3)
    removed = 1.0 - T / lift0[2]
    assert removed == pytest.approx(0.557, abs=0.01)


def test_hover_inflow_converges_as_dt_halves():
    got = []
    for dt in (2.5e-3, 1.25e-3):
        sim = _held(ON, dt)
        sim.step(sim.fdc_nominal, 1.0)
        got.append(sim.named.state.inflow_velocity[0].copy())
    assert np.linalg.norm(got[1] - got[0]) <= 1e-4 * np.linalg.norm(got[0])


@pytest.mark.parametrize("robot", ["inflow alone", "default"])
def test_mirror_symmetry(robot):
    """Symmetric FDCs, body pitched and flying forward and down: the inflow has no side
    component and the robot no roll or yaw rate, with the inflow alone and on the default
    robot (as built: its feathering, body drag and servo are mirror symmetric too)."""
    p = BASE.replace(ON) if robot == "inflow alone" else AerobatParams()
    sim = Simulator(p)
    sim.reset(pitch=0.4, velocity_world=(2.0, 0.0, -0.5))
    ref = sim.fdc_min + 0.6 * (sim.fdc_max - sim.fdc_min)
    sim.step(ref, 0.5)
    st = sim.named.state
    assert np.linalg.norm(st.inflow_velocity[0]) > (0.1 if robot == "inflow alone" else 0.0)
    assert abs(st.inflow_velocity[0, 1]) <= 1e-12
    assert abs(st.inflow_mean_force[0, 1]) <= 1e-12
    w = sim.omega_body()[0]
    assert abs(w[0]) <= 1e-9 and abs(w[2]) <= 1e-9
    assert abs(sim.body_velocity()[0, 1]) <= 1e-9


def test_a_state_without_the_inflow_fields_restores_with_them_at_zero():
    sim = Simulator(BASE.replace(ON))
    sim.step(sim.fdc_nominal, 0.3)
    full = sim.get_state()
    assert np.any(full[:, it.CORE_STATE_SIZE :] != 0.0)
    sim.set_state(full[:, : it.CORE_STATE_SIZE])
    np.testing.assert_array_equal(sim.get_state()[:, : it.CORE_STATE_SIZE],
                                  full[:, : it.CORE_STATE_SIZE])  # fmt: skip
    assert np.all(sim.get_state()[:, it.CORE_STATE_SIZE :] == 0.0)
    with pytest.raises(ValueError, match="state must be finite with shape"):
        sim.set_state(full[:, :10])


def test_held_body_loads_take_the_momentum_theory_inflow_of_their_own_mean_force():
    """With the inflow on, the held body's wings see the induced velocity that momentum
    theory gives for the cycle-mean force they then make (a fixed point, to 1e-3 m/s), and it
    takes lift away."""
    off = BASE
    on = off.replace({"inflow.enabled": True})
    cyc = wing_cycle(off.linkage.fdc_nominal, off, 36)
    a = held_body_loads(cyc, params=off)
    b = held_body_loads(cyc, params=on)
    np.testing.assert_array_equal(a.inflow_world, 0.0)
    v = np.zeros(3)
    it.induced_velocity(b.mean_force_world, 0.0, 0.0, 0.0, on.aero.rho, on.inflow.disk_area,
                     on.inflow.induced_power_factor, v)  # fmt: skip
    np.testing.assert_allclose(b.inflow_world, v, atol=2e-3)
    assert b.inflow_world[2] < -0.5  # a downwash of the order of 1 m/s
    assert b.lift < 0.9 * a.lift
