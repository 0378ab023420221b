"""The body's parasitic drag (``params.BodyDragParams``, ``dynamics.body_drag``,
docs/body_drag.md), proved by properties.

* off (every drag area zero, the default) the equations are today's: the drag never touches f;
  on, it adds only to the body's rows of f, never to M or the wing rows;
* a body translating in still air sees F = -1/2 rho CdA |v| v along each body axis (hand
  numbers), and the same in a wind (only the relative air velocity counts);
* the loads equal an independent few-line NumPy model of the distributed side drag at random
  states; the pitch and yaw damping derivatives with the body held, about the system CoM, are
  negative and equal the model's closed forms; they converge in the station count as 1 - 1/n^2;
* the mirror: a symmetric flight meets no side force and no roll or yaw moment, and a mirrored
  state meets the mirrored loads;
* energy: with drag on and the robot rigid (crank held), the total energy falls monotonically and
  its loss equals the work of the drag; a bare body falls at the hand-calculated terminal speed.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from aerobat_gym.params import (
    BODY_DRAG_PRESETS,
    AerobatParams,
    BodyDragParams,
    MassParams,
    ParameterError,
)
from aerobat_gym.physics import integrate as it
from aerobat_gym.physics.aero import pack_elements
from aerobat_gym.physics.dynamics import (
    MP,
    assemble,
    body_drag,
    pack_mass_properties,
    system_com_body,
)
from aerobat_gym.physics.linkage import pack_geometry
from aerobat_gym.physics.simulator import Simulator
from aerobat_gym.physics.so3 import rotation_from_euler

RHO = AerobatParams().aero.rho
#: distinct areas per axis, so that a mixed-up axis fails
AREAS = {"body_drag.cda_axial": 1.7e-3, "body_drag.cda_y": 6.0e-3, "body_drag.cda_z": 8.0e-3}
CRANK_HELD = {"crank.freq_hz": 1e-300}  # the KS is still to round-off (tests/test_dynamics.py)
#: no body drag (the default robot has the streamlined body's)
NO_DRAG = {"body_drag.cda_axial": 0.0, "body_drag.cda_y": 0.0, "body_drag.cda_z": 0.0}


def _params(overrides=None) -> AerobatParams:
    """The body drag alone, on the v1 robot (no feathering, no inflow, the wings 22 mm off the
    body's centre), wings' aerodynamics off."""
    return AerobatParams.paper_2021().replace({"aero.enabled": False, **AREAS, **(overrides or {})})


def _random_rotation(rng) -> np.ndarray:
    return rotation_from_euler(*rng.uniform([-1.2, -1.4, -3.0], [1.2, 1.4, 3.0]))


# the independent model: a cylinder of n equal slices, each meeting its own crossflow
def _model(p: AerobatParams, u_body, omega, com=(0.0, 0.0, 0.0)):
    """(F (3,), M (3,)) body coordinates, moment about ``com``: the axial drag on the axis, the
    side drag CdA/n per slice at the slice's midpoint x_k, crossflow u - omega x (x_k, 0, 0)."""
    d, n, L = p.body_drag, p.body_drag.n_stations, p.mass.body_length
    u = np.asarray(u_body, float)
    x = L * ((np.arange(n) + 0.5) / n - 0.5)
    r = np.column_stack([x, np.zeros(n), np.zeros(n)])
    uk = u - np.cross(omega, r)
    s = np.hypot(uk[:, 1], uk[:, 2])
    fk = (
        0.5
        * RHO
        * np.column_stack([np.zeros(n), d.cda_y / n * s * uk[:, 1], d.cda_z / n * s * uk[:, 2]])
    )
    F = fk.sum(axis=0) + np.array([0.5 * RHO * d.cda_axial * abs(u[0]) * u[0], 0.0, 0.0])
    M = np.cross(r, fk).sum(axis=0) - np.cross(com, F)
    return F, M


def _kernel(p: AerobatParams, v_world, R, omega, wind=(0.0, 0.0, 0.0)):
    """(F world (3,), M about the body CoM, body (3,)) from dynamics.body_drag."""
    out = body_drag(np.asarray(v_world, float), np.ascontiguousarray(R), np.asarray(omega, float),
                    np.asarray(wind, float), pack_mass_properties(p))  # fmt: skip
    return np.array(out[:3]), np.array(out[3:])


def _assemble(p: AerobatParams, s: dict):
    """(M (10, 10), f (10,)) of dynamics.assemble at state s."""
    ws = it.make_workspace()
    M, f = ws[0], ws[1]
    assemble(
        s["v"], s["th"], s["thd"], s["R"], s["omega"], np.zeros((2, 4)), s["lens"],
        np.zeros((2, 4)), np.zeros((2, 4)), s["wind"], pack_geometry(p), pack_mass_properties(p),
        pack_elements(p.aero), M, f, ws[3], ws[4], ws[5], ws[6], ws[7], ws[8], ws[20], ws[28],
    )  # fmt: skip
    return M.copy(), f.copy()


def _state(rng, p: AerobatParams) -> dict:
    return {
        "v": rng.normal(scale=4.0, size=3),
        "th": rng.uniform(-1.0, 1.0, 4),
        "thd": rng.normal(scale=30.0, size=4),
        "R": np.ascontiguousarray(_random_rotation(rng)),
        "omega": rng.normal(scale=8.0, size=3),
        "wind": rng.normal(scale=2.0, size=3),
        "lens": np.tile(p.linkage.fdc_nominal, (2, 1)),
    }


# 1. off is today's; on adds only the body's generalized force
def test_v1_is_off_and_the_default_is_the_streamlined_body() -> None:
    d = AerobatParams.paper_2021().body_drag
    assert (d.cda_axial, d.cda_y, d.cda_z) == (0.0, 0.0, 0.0) and not d.enabled
    p = AerobatParams()
    assert p.body_drag.enabled
    assert p == p.replace(BodyDragParams.preset("streamlined", p.mass))


def test_off_never_touches_the_flight() -> None:
    """With every area zero the station count cannot matter: the drag step is skipped. (The
    recorded references, tests/test_physics_reference.py, prove the default is today's.)"""
    runs = []
    for stations in (8, 3):
        sim = Simulator(AerobatParams().replace({**NO_DRAG, "body_drag.n_stations": stations}))
        sim.reset(velocity_world=(2.0, 0.5, -1.0), omega_body=(1.0, -2.0, 3.0))
        sim.step(sim.fdc_nominal, 0.1)
        runs.append(sim.get_state())
    assert np.array_equal(runs[0], runs[1])


def test_drag_adds_only_to_the_body_rows_of_f() -> None:
    rng = np.random.default_rng(0)
    on = AerobatParams().replace(AREAS)  # the wings' aerodynamics on too
    off = AerobatParams().replace(NO_DRAG)
    for _ in range(5):
        s = _state(rng, on)
        M_on, f_on = _assemble(on, s)
        M_off, f_off = _assemble(off, s)
        F, Mb = _kernel(on, s["v"], s["R"], s["omega"], s["wind"])
        assert np.array_equal(M_on, M_off)
        np.testing.assert_allclose(f_on[0:3] - f_off[0:3], F, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(f_on[7:10] - f_off[7:10], Mb, rtol=1e-12, atol=1e-15)
        assert np.array_equal(f_on[3:7], f_off[3:7])  # the wings feel nothing
        assert np.linalg.norm(F) > 1e-3  # the drag was not trivially small


# 2. translation in still air: the hand calculation
@pytest.mark.parametrize("speed", [3.0, -5.0])
@pytest.mark.parametrize(("axis", "key"), [(0, "cda_axial"), (1, "cda_y"), (2, "cda_z")])
def test_translating_body_sees_quadratic_drag_per_axis(axis: int, key: str, speed: float) -> None:
    p = _params()
    rng = np.random.default_rng(axis)
    R = _random_rotation(rng)
    v_body = np.zeros(3)
    v_body[axis] = speed
    F, Mb = _kernel(p, R @ v_body, R, np.zeros(3))
    expected = np.zeros(3)
    expected[axis] = -0.5 * RHO * AREAS[f"body_drag.{key}"] * abs(speed) * speed
    np.testing.assert_allclose(R.T @ F, expected, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(Mb, 0.0, atol=1e-16)  # the stations are symmetric about the CoM
    # a body at rest in the opposite wind meets the same force
    F_wind, _ = _kernel(p, np.zeros(3), R, np.zeros(3), wind=-(R @ v_body))
    np.testing.assert_allclose(F_wind, F, rtol=1e-13, atol=1e-16)


def test_hand_numbers() -> None:
    p = _params()
    # 3 m/s along the nose: 1/2 * 1.225 * 1.7e-3 * 3^2 = 9.37125e-3 N backward
    F, _ = _kernel(p, (3.0, 0.0, 0.0), np.eye(3), np.zeros(3))
    assert F == pytest.approx([-9.37125e-3, 0.0, 0.0], rel=1e-12, abs=1e-18)
    # a (0, 3, 4) m/s crossflow meets the side drag on its own magnitude, 5 m/s, along itself:
    # 1/2 * 1.225 * 5 * (6e-3 * 3, 8e-3 * 4) = (0.055125, 0.098) N
    F, _ = _kernel(p, (0.0, 3.0, 4.0), np.eye(3), np.zeros(3))
    assert F == pytest.approx([0.0, -0.055125, -0.098], rel=1e-12, abs=1e-18)


def test_kernel_matches_the_slice_model_at_random_states() -> None:
    rng = np.random.default_rng(1)
    for stations in (1, 2, 5, 8):
        p = _params({"body_drag.n_stations": stations})
        for _ in range(10):
            R = _random_rotation(rng)
            v, om, wind = (
                rng.normal(scale=5.0, size=3),
                rng.normal(scale=20.0, size=3),
                rng.normal(size=3),
            )
            F, Mb = _kernel(p, v, R, om, wind)
            F_ref, M_ref = _model(p, R.T @ (wind - v), om)
            np.testing.assert_allclose(R.T @ F, F_ref, rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(Mb, M_ref, rtol=1e-12, atol=1e-15)


# 3. pitch and yaw damping with the body held, about the system CoM
def _held_moment_com(p, u_body, omega, th):
    """Drag moment about the system CoM (body coordinates) of the body held at R = I with the
    wings at angles th (nominal L3c)."""
    com = system_com_body(th, np.full(2, p.linkage.L3c), pack_geometry(p), pack_mass_properties(p))
    F, Mb = _kernel(p, -np.asarray(u_body, float), np.eye(3), omega)
    return Mb - np.cross(com, F), com


#: a forward, sinking flight: airflow at the body (-2, 0, 3) m/s
U_FLIGHT = np.array([-2.0, 0.0, 3.0])
TH = np.array([0.4, -0.3, 0.4, -0.3])


def _rate_derivative(p, axis, u_body=U_FLIGHT, h=1e-4):
    """d M_axis / d omega_axis about the system CoM, central differences, N m s."""
    e = np.zeros(3)
    e[axis] = h
    return (
        _held_moment_com(p, u_body, e, TH)[0][axis] - _held_moment_com(p, u_body, -e, TH)[0][axis]
    ) / (2 * h)


def test_pitch_and_yaw_damping_derivatives_are_negative_and_match_the_model() -> None:
    p = _params()
    n, L = p.body_drag.n_stations, p.mass.body_length
    x = L * ((np.arange(n) + 0.5) / n - 0.5)
    w = abs(U_FLIGHT[2])
    # the slice model linearized at no sideslip:
    # d(|u_perp| u_z)/du_z = 2 |u_z|, d(|u_perp| u_y)/du_y = |u_z|
    m_q = -RHO * w * AREAS["body_drag.cda_z"] / n * np.sum(x**2)
    n_r = -0.5 * RHO * w * AREAS["body_drag.cda_y"] / n * np.sum(x**2)
    dq, dr = _rate_derivative(p, 1), _rate_derivative(p, 2)
    assert dq < 0.0 and dr < 0.0
    assert dq == pytest.approx(m_q, rel=1e-7)
    assert dr == pytest.approx(n_r, rel=1e-7)
    # the system CoM is off the body centre (wings), yet the damping is the same about it: the
    # force's rate derivative vanishes over stations symmetric about the centre
    _, com = _held_moment_com(p, U_FLIGHT, np.zeros(3), TH)
    assert abs(com[0]) > 0.01
    # and roll is not damped by the body (the side drag passes through the axis)
    assert _rate_derivative(p, 0) == pytest.approx(0.0, abs=1e-15)


def test_hover_rotation_is_damped_quadratically() -> None:
    """Still air, no translation: M_y = -1/2 rho CdA/n |q| q sum |x_k|^3, nose-down rate
    opposed; -rho CdA |q| q L^3 / 64 for the continuous body."""
    p = _params()
    n, L = p.body_drag.n_stations, p.mass.body_length
    x = L * ((np.arange(n) + 0.5) / n - 0.5)
    for q in (2.0, -3.0):
        M, _ = _held_moment_com(p, np.zeros(3), np.array([0.0, q, 0.0]), TH)
        expected = -0.5 * RHO * AREAS["body_drag.cda_z"] / n * abs(q) * q * np.sum(np.abs(x) ** 3)
        assert M[1] == pytest.approx(expected, rel=1e-12)
        assert M[1] * q < 0.0
        continuum = -RHO * AREAS["body_drag.cda_z"] * abs(q) * q * L**3 / 64.0
        assert M[1] == pytest.approx(continuum, rel=0.035)  # 8 stations: 3.1 % short


def test_damping_converges_in_the_station_count() -> None:
    """Midpoint stations give (1 - 1/n^2) of the continuous body's pitch damping
    -rho |u_z| CdA_z L^2 / 12: the error falls 4x per doubling; one station (at the CoM) damps
    nothing."""
    L = MassParams().body_length
    continuum = -RHO * abs(U_FLIGHT[2]) * AREAS["body_drag.cda_z"] * L**2 / 12.0
    errors = {}
    for n in (1, 2, 4, 8, 16, 32):
        d = _rate_derivative(_params({"body_drag.n_stations": n}), 1)
        errors[n] = 1.0 - d / continuum
        assert errors[n] == pytest.approx(1.0 / n**2, rel=1e-6, abs=1e-9)
    for n in (2, 4, 8, 16):
        assert errors[n] / errors[2 * n] == pytest.approx(4.0, rel=1e-5)
    assert errors[BodyDragParams().n_stations] < 0.02


# 4. the mirror y -> -y
def test_symmetric_flight_has_no_side_force_roll_or_yaw() -> None:
    p = _params()
    R = rotation_from_euler(0.0, 0.6, 0.0)
    F, Mb = _kernel(p, (3.0, 0.0, -2.0), R, (0.0, 1.5, 0.0), wind=(1.0, 0.0, 0.5))
    assert F[1] == 0.0 and Mb[0] == 0.0 and Mb[2] == 0.0
    assert abs(F[0]) > 1e-3 and abs(Mb[1]) > 1e-5


def test_mirrored_state_meets_mirrored_loads() -> None:
    p = _params()
    S = np.diag([1.0, -1.0, 1.0])
    rng = np.random.default_rng(2)
    for _ in range(10):
        R = _random_rotation(rng)
        v, om, wind = (
            rng.normal(scale=4.0, size=3),
            rng.normal(scale=10.0, size=3),
            rng.normal(size=3),
        )
        F, Mb = _kernel(p, v, R, om, wind)
        # mirror: positions and velocities S x, attitude S R S, rates (a pseudovector) -S omega
        Fm, Mm = _kernel(p, S @ v, S @ R @ S, -S @ om, S @ wind)
        np.testing.assert_allclose(Fm, S @ F, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(Mm, -S @ Mb, rtol=1e-12, atol=1e-15)


def test_symmetric_flapping_flight_with_drag_stays_symmetric() -> None:
    p = AerobatParams().replace(BodyDragParams.preset("blunt"))
    sim = Simulator(p)
    sim.reset(pitch=0.5, velocity_world=(2.0, 0.0, -1.0))
    for _ in range(10):
        sim.step(sim.fdc_nominal, 0.05)
        assert abs(sim.roll()[0]) < 1e-12 and abs(sim.yaw()[0]) < 1e-12
        assert abs(sim.body_velocity()[0, 1]) < 1e-12
        np.testing.assert_allclose(sim.omega_body()[0, [0, 2]], 0.0, atol=1e-10)
    assert not sim.diverged()[0]


# 5. energy
def _power(p, sim) -> float:
    """Work rate of the drag in still air, W: sum over the slices of F_k . v_k (the model)."""
    R = sim.rotation()[0]
    om = sim.omega_body()[0]
    u = -(R.T @ sim.body_velocity()[0])
    F, M = _model(p, u, om)
    return float(F @ -u + M @ om)


def test_energy_falls_by_the_work_of_the_drag() -> None:
    """Rigid coupling with the crank held: the robot is one rigid body, and without drag its
    energy is conserved to the integrator's error; with drag it falls at every step, by the
    integrated drag power."""
    start = {"velocity_world": (3.0, 1.0, -2.0), "omega_body": (2.0, -3.0, 4.0), "pitch": 0.3,
             "roll": 0.2, "crank_angle": 0.7}  # fmt: skip
    free = Simulator(_params({**CRANK_HELD, **NO_DRAG}))
    free.reset(**start)
    E0 = free.total_energy()[0]
    free.step(free.fdc_nominal, 1.0)
    drift = abs(free.total_energy()[0] - E0)
    p = _params({**CRANK_HELD, **BodyDragParams.preset("blunt")})
    sim = Simulator(p)
    sim.reset(**start)
    E = [sim.total_energy()[0]]
    P = [_power(p, sim)]
    for _ in range(400):
        sim.step(sim.fdc_nominal, sim.dt)
        E.append(sim.total_energy()[0])
        P.append(_power(p, sim))
    E, P = np.array(E), np.array(P)
    assert np.all(np.diff(E) < 0.0) and np.all(P < 0.0)
    work = np.trapezoid(P, dx=sim.dt)
    loss = E[-1] - E[0]
    assert loss < -100 * drift  # far above the integrator's error
    assert loss == pytest.approx(work, rel=2e-3)


#: a bare body: wings of a milligram, so that the CoM lies within 0.01 mm of the body centre
BARE = {"mass.humerus_mass": 1e-6, "mass.radius_mass": 1e-6}


@pytest.mark.parametrize(("pitch", "key"), [(-0.5 * math.pi, "cda_axial"), (0.0, "cda_z")])
def test_terminal_speed(pitch: float, key: str) -> None:
    """A bare body falling along (nose down) or across its axis, its attitude held, reaches
    v_t = sqrt(2 m g / (rho CdA)): 9.80 m/s and 4.62 m/s for the blunt body (10.004 g).

    The attitude is held (reset after every step) because a free fall is not straight: an axial
    or side force whose line misses the CoM by micrometres turns the body until the crossflow,
    whose moment is quadratic in the angle, balances it (docs/body_drag.md)."""
    p = AerobatParams().replace(
        {"aero.enabled": False, **CRANK_HELD, **BARE, **BodyDragParams.preset("blunt")}
    )
    cda = getattr(p.body_drag, key)
    v_t = math.sqrt(2 * p.mass.total_mass * p.world.gravity / (RHO * cda))
    sim = Simulator(p)
    sim.reset(pitch=pitch)
    R0 = sim.rotation()[0].copy()
    for _ in range(math.ceil(10 * v_t / p.world.gravity / sim.dt)):  # ten time constants v_t / g
        sim.step(sim.fdc_nominal, sim.dt)
        sim.set_motion(0, rotation=R0, omega_body=np.zeros(3))
    v = sim.body_velocity()[0]
    assert v[2] == pytest.approx(-v_t, rel=1e-6)
    assert abs(v[0]) < 1e-6 * v_t and abs(v[1]) < 1e-12


# 6. parameters
def test_presets_are_sized_from_the_body_and_lie_in_the_sources_ranges() -> None:
    ranges = {  # docs/as_built_wing_sources.md §3, m^2
        "blunt": ((1.6e-3, 1.8e-3), (7e-3, 8e-3)),
        "streamlined": ((1e-4, 4e-4), (4.5e-3, 6e-3)),
    }
    for name, (axial, side) in ranges.items():
        o = BodyDragParams.preset(name)
        assert axial[0] <= o["body_drag.cda_axial"] <= axial[1]
        assert side[0] <= o["body_drag.cda_y"] == o["body_drag.cda_z"] <= side[1]
        p = AerobatParams().replace(o)
        assert p.body_drag.enabled
        # a longer body has proportionally more side area and the same frontal area
        long = BodyDragParams.preset(name, MassParams(body_length=0.3))
        assert long["body_drag.cda_y"] == pytest.approx(1.5 * o["body_drag.cda_y"], rel=1e-12)
        assert long["body_drag.cda_axial"] == o["body_drag.cda_axial"]
        half = BodyDragParams.preset(name, scale=0.5)
        assert half["body_drag.cda_z"] == pytest.approx(0.5 * o["body_drag.cda_z"], rel=1e-12)
    assert set(BODY_DRAG_PRESETS) == set(ranges)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            {"body_drag.cda_axial": -1e-3},
            r"BodyDragParams.cda_axial = -0.001 is invalid; valid: a drag area in \[0, 1\] m\^2",
        ),
        ({"body_drag.cda_y": math.inf}, r"BodyDragParams.cda_y = inf is invalid"),
        ({"body_drag.cda_z": 2.0}, r"BodyDragParams.cda_z = 2.0 is invalid"),
        (
            {"body_drag.n_stations": 0},
            r"BodyDragParams.n_stations = 0 is invalid; valid: an integer in \[1, 64\]",
        ),
        (
            {"body_drag.n_stations": 8.0},
            r"body_drag.n_stations = 8.0 is invalid; valid: an integer",
        ),
    ],
)
def test_bad_values_name_the_field_and_the_range(overrides, message) -> None:
    with pytest.raises(ParameterError, match=message):
        AerobatParams().replace(overrides)


def test_bad_presets_name_the_value() -> None:
    with pytest.raises(ParameterError, match=re.escape("body drag preset = 'brick' is invalid")):
        BodyDragParams.preset("brick")
    with pytest.raises(
        ParameterError,
        match=r"body drag preset scale = 0.0 is invalid; valid: a number in \(0, 10\]",
    ):
        BodyDragParams.preset("blunt", scale=0.0)


def test_layout_has_every_drag_field() -> None:
    mp = pack_mass_properties(_params({"body_drag.n_stations": 5}))
    assert mp[MP.body_cda_axial] == AREAS["body_drag.cda_axial"]
    assert mp[MP.body_cda_y] == AREAS["body_drag.cda_y"]
    assert mp[MP.body_cda_z] == AREAS["body_drag.cda_z"]
    assert mp[MP.body_drag_stations] == 5.0
    assert mp[MP.body_length] == MassParams().body_length
