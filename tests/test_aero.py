"""Blade-element aerodynamics: coefficients, a few-line reference, continuity, damping, geometry.

docs/model.md §7 and §10 (paper eq. 5, Fig. 4). Element geometry and forces are rebuilt here
independently of the kernel from the module's stated law: span direction
e_s = (0, side cos th, sin th) in body coordinates, normal n = e_x x e_s, chord along body x,
normal force 1/2 rho |u|^2 C_N c_e ds sgn(u.n) n, chordwise friction and profile drag
1/2 rho |u| u_c (C_F + C_D0) c_e ds, centre of pressure Rayleigh's x_cp from the edge the
chordwise flow meets; for the spar-led plate in flow from behind, the load times eta on the
part eta c of the chord behind the leading edge, with Rayleigh's point on that part
(docs/wing_geometry.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from aerobat_gym.params import AerobatParams, AeroParams
from aerobat_gym.physics import aero
from aerobat_gym.physics.aero import (
    ALPHA_RAMP,
    AeroResult,
    E,
    centre_of_pressure,
    drag_coefficient,
    element_table,
    evaluate_aero,
    lift_coefficient,
    normal_coefficient,
)
from aerobat_gym.physics.loads import held_body_loads, wing_cycle

#: The v1 robot: the centred, symmetric plate without profile drag, the one the formulas of
#: docs/aerodynamics.md are written for, and every other mechanism off (no feathering, no
#: inflow), so that the aerodynamics is tested alone; the as-built plates are AS_BUILT below.
PARAMS = AerobatParams.paper_2021()
LAB = AerobatParams.lab_configuration()
#: The plates as built: the bone at the leading edge, spar-led in flow from behind, profile drag.
AS_BUILT = PARAMS.replace(PARAMS.aero.as_built_overrides())
ALPHA_DEG = [0, 10, 20, 30, 45, 60, 90]
CL_CHECK = [0.027, 0.610, 1.140, 1.546, 1.805, 1.585, 0.101]  # docs/model.md §7
CD_CHECK = [0.393, 0.396, 0.591, 0.953, 1.704, 2.515, 3.461]  # docs/model.md §7
# exact planform area of both wings of the lab planform: trapezoids of the piecewise-linear
# chord [docs/model.md §7], m^2
_PROX = 50.0 * (159.1 + 187.5) / 2
_DIST = 8.5 * (187.5 + 195.7) / 2 + 75.5 * (195.7 + 100.95) / 2 + 48.0 * 100.95 / 2
EXACT_AREA_LAB = 2 * (_PROX + _DIST) * 1e-6
# the paper planform: two rectangular plates per wing, the default chord (0.12 m), 0.05 m and
# 0.12 m spans
EXACT_AREA_PAPER = 2 * PARAMS.aero.plate_chord * (0.05 + 0.12)
E_X_UNIT = np.array([1.0, 0.0, 0.0])


def _span_dir(th: float, side: int) -> np.ndarray:
    return np.array([0.0, side * math.cos(th), math.sin(th)])


def reference_element(u_body, e_s, chord, width, ds, x_centre, p: AerobatParams = PARAMS):
    """Force (3,) and point-of-action body x of one element in the flow u_body (3,), from the
    law stated in aerobat_gym.physics.aero (an independent few-line model)."""
    u = u_body - np.dot(u_body, e_s) * e_s
    n = np.cross(E_X_UNIT, e_s)
    un, uc = float(np.dot(u, n)), float(u[0])
    speed = math.hypot(un, uc)
    if speed == 0.0:
        return np.zeros(3), x_centre
    alpha = math.atan2(abs(un), abs(uc))
    ap = p.aero
    x_hat = 0.5 - 0.75 * math.cos(alpha) / (4.0 + math.pi * math.sin(alpha))  # Rayleigh
    from_behind = uc > 0.0  # the chordwise flow meets the rear (trailing) edge first
    eta = 1.0
    if ap.reverse_flow == "spar_led" and from_behind:
        eta = 1.0 - (1.0 - ap.reverse_flow_loaded_fraction) * 4.0 * math.cos(alpha) / (
            4.0 + math.pi * math.sin(alpha)
        )
    q = 0.5 * ap.rho * width * ds
    normal = q * speed**2 * float(normal_coefficient(alpha)) * eta * np.sign(un) * n
    drag = ap.friction_coefficient + ap.profile_drag_coefficient
    chordwise = q * drag * speed * uc * E_X_UNIT
    # the element's point is its centre shifted by the whole plate's offset from its mid-chord:
    # from ahead Rayleigh's x_cp behind the front edge; from behind x_cp ahead of the rear end
    # of the loaded part, which runs eta c back from the front edge
    if from_behind:
        shift = 0.5 * chord - eta * chord * (1.0 - x_hat)
    else:
        shift = (0.5 - x_hat) * chord
    return normal + chordwise, x_centre + shift


# ---- coefficients --------------------------------------------------------------------------
@pytest.mark.parametrize(("deg", "cl", "cd"), list(zip(ALPHA_DEG, CL_CHECK, CD_CHECK, strict=True)))
def test_coefficient_check_values(deg: float, cl: float, cd: float) -> None:
    a = math.radians(deg)
    assert round(float(lift_coefficient(a)), 3) == cl
    assert round(float(drag_coefficient(a)), 3) == cd


def test_coefficients_vectorized() -> None:
    alpha = np.radians(np.array(ALPHA_DEG * 2, dtype=float)).reshape(2, 7)
    cl, cd = lift_coefficient(alpha), drag_coefficient(alpha)
    assert cl.shape == cd.shape == (2, 7)
    np.testing.assert_allclose(cl[0], CL_CHECK, atol=5e-4)
    np.testing.assert_allclose(cd[1], CD_CHECK, atol=5e-4)
    assert lift_coefficient([0.1, 0.2]).shape == (2,)
    assert normal_coefficient([0.1, 0.2]).shape == centre_of_pressure([0.1, 0.2]).shape == (2,)


@pytest.mark.parametrize("deg", [2.5, 10, 30, 45, 60, 75, 90])
def test_normal_coefficient_is_the_resultant_along_the_normal(deg: float) -> None:
    a = math.radians(deg)
    cl, cd = float(lift_coefficient(a)), float(drag_coefficient(a))
    # lift perpendicular and drag along the flow, projected on the plate normal
    assert float(normal_coefficient(a)) == pytest.approx(cl * math.cos(a) + cd * math.sin(a))


def test_normal_coefficient_vanishes_edge_on_and_is_continuous() -> None:
    assert float(normal_coefficient(0.0)) == 0.0
    assert float(normal_coefficient(math.pi / 2)) == pytest.approx(3.461, abs=5e-4)
    a = np.linspace(0.0, math.pi / 2, 20001)
    cn = normal_coefficient(a)
    assert np.max(np.abs(np.diff(cn))) < 1e-3  # no jump anywhere, ramp end included
    left, right = normal_coefficient([ALPHA_RAMP * (1 - 1e-9), ALPHA_RAMP * (1 + 1e-9)])
    assert right == pytest.approx(left, rel=1e-6)


@njit(cache=False)
def _kernel_angles_and_coefficients(y, x, alpha):
    """The kernel's atan2 of each (y, x) and its C_N of each alpha (its polynomials)."""
    out_alpha = np.empty(y.shape[0])
    out_cn = np.empty(alpha.shape[0])
    for k in range(y.shape[0]):
        out_alpha[k] = aero._atan2_positive(y[k], x[k])
    for k in range(alpha.shape[0]):
        out_cn[k] = aero._normal_coefficient(alpha[k])
    return out_alpha, out_cn


def test_kernel_polynomials_equal_libm_to_round_off() -> None:
    """The element loop evaluates atan2 and C_N by polynomials (so that it vectorizes); they
    equal libm's atan2 and the sin/cos formula to round-off, edge cases included."""
    rng = np.random.default_rng(0)
    y = np.abs(rng.normal(size=20000)) * 10.0 ** rng.uniform(-6, 6, 20000)
    x = np.abs(rng.normal(size=20000)) * 10.0 ** rng.uniform(-6, 6, 20000)
    y[:4], x[:4] = [0.0, 1.0, 0.0, 2.0], [0.0, 0.0, 3.0, 2.0]  # 0, pi/2, 0, pi/4
    alpha = np.concatenate(
        [np.linspace(0.0, math.pi / 2, 20001), ALPHA_RAMP * (1 + np.array([-1e-12, 0, 1e-12]))]
    )
    got_alpha, got_cn = _kernel_angles_and_coefficients(y, x, alpha)
    np.testing.assert_allclose(got_alpha, np.arctan2(y, x), rtol=0, atol=5e-16)
    assert got_alpha[:4].tolist() == [0.0, math.pi / 2, 0.0, math.pi / 4]
    np.testing.assert_allclose(got_cn, normal_coefficient(alpha), rtol=0, atol=2e-15)


def test_kernel_polynomials_are_the_generators_output() -> None:
    """tools/aero_polynomials.py prints exactly the constants the kernel holds."""
    pytest.importorskip("mpmath")
    import subprocess
    import sys
    from pathlib import Path

    tool = Path(__file__).resolve().parent.parent / "tools" / "aero_polynomials.py"
    out = subprocess.run([sys.executable, str(tool)], capture_output=True, text=True, check=True)
    ns: dict = {}
    exec(out.stdout, ns)
    assert ns["ATAN_POLY"] == aero.ATAN_POLY
    assert ns["CN_POLY"] == aero.CN_POLY


def test_centre_of_pressure_moves_from_five_sixteenths_to_mid_chord() -> None:
    assert float(centre_of_pressure(0.0)) == pytest.approx(5.0 / 16.0)
    assert float(centre_of_pressure(math.pi / 2)) == pytest.approx(0.5)
    a = np.linspace(0.0, math.pi / 2, 1001)
    assert np.all(np.diff(centre_of_pressure(a)) > 0)


def test_kernel_alpha_agrees_with_the_flow_angle() -> None:
    # a wind along body x and normal to a flat wing at angles 0 gives a known alpha
    for deg in (5.0, 25.0, 50.0, 80.0):
        a = math.radians(deg)
        wind = 4.0 * np.array([math.cos(a), 0.0, math.sin(a)])
        res = evaluate_aero(np.zeros(4), wind_world=wind)
        np.testing.assert_allclose(res.alpha, a, rtol=0, atol=1e-14)


# ---- the kernel against the few-line reference ---------------------------------------------
@pytest.mark.parametrize(
    ("params", "angles", "wind"),
    [
        (PARAMS, [0.3, 0.3, 0.3, 0.3], [3.0, 0.0, 1.5]),
        (PARAMS, [0.4, -0.25, -0.1, 0.5], [3.0, -1.2, 2.1]),
        (PARAMS, [0.2, 0.1, 0.2, 0.1], [-2.5, 0.4, -1.5]),  # flow from behind
        (PARAMS, [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, -4.0]),  # hover-like: alpha = 90 deg
        (LAB, [0.4, -0.25, -0.1, 0.5], [3.0, -1.2, 2.1]),
        (AS_BUILT, [0.4, -0.25, -0.1, 0.5], [3.0, -1.2, 2.1]),  # from behind: spar-led
        (AS_BUILT, [0.2, 0.1, 0.2, 0.1], [-2.5, 0.4, -1.5]),
        (AS_BUILT, [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, -4.0]),
        (LAB.replace(PARAMS.aero.as_built_overrides()), [0.4, -0.25, -0.1, 0.5], [3.0, -1.2, 2.1]),
    ],
)
def test_element_forces_match_the_reference(params, angles, wind) -> None:
    wind = np.asarray(wind, dtype=float)
    res = evaluate_aero(angles, wind_world=wind, params=params)
    table = element_table(params.aero)
    x0 = params.ks_plane_x
    for w, side in enumerate((1, -1)):
        for k, row in enumerate(table):
            th = angles[2 * w] if row[E.segment] == 0 else angles[2 * w + 1]
            F, x = reference_element(
                wind,
                _span_dir(th, side),
                row[E.chord],
                row[E.chordwise_width],
                row[E.strip_width],
                x0 + row[E.chord_position],
                params,
            )
            np.testing.assert_allclose(res.element_forces_body[w, k], F, rtol=1e-12, atol=1e-16)
            assert res.element_points_body[w, k, 0] == pytest.approx(x, abs=1e-15)


def test_a_hovering_stroke_gives_a_force_along_the_normal_only() -> None:
    # with the body still the wings move in the body y-z plane, perpendicular to the chord:
    # every element sits at alpha = 90 deg and the force has no chordwise part
    res = evaluate_aero([0.2, -0.1, 0.2, -0.1], [20.0, -30.0, 20.0, -30.0], params=PARAMS)
    np.testing.assert_allclose(res.alpha, math.pi / 2, atol=1e-12)
    assert np.max(np.abs(res.element_forces_body[..., 0])) == 0.0
    table = element_table(PARAMS.aero)
    # and it acts at each element's centre (the plate's centre of pressure at 90 deg)
    np.testing.assert_allclose(
        res.element_points_body[0, :, 0], PARAMS.ks_plane_x + table[:, E.chord_position]
    )


# ---- continuity and parity -----------------------------------------------------------------
def _flat_wing_force(un: float, uc: float) -> np.ndarray:
    """(2, n, 3) element forces on flat wings in a uniform wind with normal and chordwise parts
    (the symmetric v1 plates: the spar-led plate as built is not odd in the chordwise flow)."""
    return evaluate_aero(np.zeros(4), wind_world=[uc, 0.0, un], params=PARAMS).element_forces_body


def _jump(un: float, uc: float, along: str, eps: float) -> float:
    """Largest element-force change across a sign flip of one flow component (size eps)."""
    if along == "chordwise":
        a, b = _flat_wing_force(un, eps), _flat_wing_force(un, -eps)
    else:
        a, b = _flat_wing_force(eps, uc), _flat_wing_force(-eps, uc)
    return float(np.max(np.abs(a - b)))


@pytest.mark.parametrize(
    ("un", "uc", "along"),
    [
        (-3.0, 0.0, "chordwise"),  # alpha = 90 deg, where a lift whose side flips would jump
        (0.0, 3.0, "normal"),  # alpha = 0, an edge-on plate (the fit's C_L(0) = 0.027)
    ],
)
def test_force_is_continuous_where_a_flow_component_reverses(un, uc, along) -> None:
    # a finite jump stays as eps shrinks; a continuous (Lipschitz) force shrinks with it
    big, small = _jump(un, uc, along, 1e-3), _jump(un, uc, along, 1e-6)
    scale = float(np.max(np.abs(_flat_wing_force(un if un else 0.3, uc if uc else 0.3))))
    assert small < 2e-3 * big + 1e-12 * scale
    assert small < 1e-4 * scale


def test_chordwise_force_is_odd_and_normal_force_even_in_the_chordwise_flow() -> None:
    a, b = _flat_wing_force(-2.0, 1.2), _flat_wing_force(-2.0, -1.2)
    assert np.max(np.abs(a[..., 0])) > 0
    np.testing.assert_allclose(b[..., 0], -a[..., 0], rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(b[..., 1:], a[..., 1:], rtol=1e-13, atol=1e-18)


def test_centre_of_pressure_is_continuous_where_the_chordwise_flow_reverses() -> None:
    for p in (PARAMS, AerobatParams()):
        pa = evaluate_aero(np.zeros(4), wind_world=[1e-7, 0.0, -3.0], params=p).element_points_body
        pb = evaluate_aero(np.zeros(4), wind_world=[-1e-7, 0.0, -3.0], params=p)
        np.testing.assert_allclose(pa, pb.element_points_body, atol=1e-9)


@pytest.mark.parametrize("n_chordwise", [1, 2, 4, 8])
@pytest.mark.parametrize("deg", [0.0, 20.0, 60.0, 89.0])
@pytest.mark.parametrize("from_behind", [False, True])
def test_uniform_flow_reproduces_the_plate_centre_of_pressure(n_chordwise, deg, from_behind):
    p = PARAMS.replace({"aero.n_chordwise": n_chordwise, "aero.friction_coefficient": 0.0})
    a = math.radians(deg)
    uc = 3.0 * math.cos(a) * (1.0 if from_behind else -1.0)
    res = evaluate_aero(np.zeros(4), wind_world=[uc, 0.0, 3.0 * math.sin(a) + 1e-12], params=p)
    table = element_table(p.aero)
    F = res.element_forces_body[0]
    x = res.element_points_body[0, :, 0] - p.ks_plane_x
    c = p.aero.plate_chord
    front = p.aero.plate_chord_ahead * c
    for k in range(0, len(table), n_chordwise):
        rows = slice(k, k + n_chordwise)
        x_cp = np.sum(F[rows, 2] * x[rows]) / np.sum(F[rows, 2])
        from_edge = (x_cp - (front - c)) if from_behind else (front - x_cp)
        assert from_edge / c == pytest.approx(float(centre_of_pressure(a)), abs=1e-9)


# ---- zero and scaled airflow ---------------------------------------------------------------
def test_zero_airflow_gives_exactly_zero_force() -> None:
    res = evaluate_aero([0.3, -0.2, 0.3, -0.2], wind_world=np.zeros(3))
    assert isinstance(res, AeroResult)
    for arr in (res.force_body, res.moment_body, res.joint_torques, res.element_forces_body):
        assert np.all(arr == 0.0)
    # moving with the wind is zero airflow too
    wind = np.array([1.5, -0.5, 0.25])
    res = evaluate_aero([0.3, -0.2, 0.1, 0.4], v_world=wind, wind_world=wind)
    assert np.all(res.element_forces_body == 0.0)
    assert np.all(res.force_body == 0.0) and np.all(res.moment_body == 0.0)


def test_force_scales_with_airspeed_squared() -> None:
    angles = [0.35, -0.25, 0.1, 0.5]
    w = np.array([2.0, -0.7, 1.1])
    r1 = evaluate_aero(angles, wind_world=w)
    r2 = evaluate_aero(angles, wind_world=2 * w)
    assert np.linalg.norm(r1.force_body) > 1e-4
    for a, b in (
        (r1.force_body, r2.force_body),
        (r1.moment_body, r2.moment_body),
        (r1.joint_torques, r2.joint_torques),
        (r1.element_forces_body, r2.element_forces_body),
    ):
        np.testing.assert_allclose(b, 4.0 * a, rtol=1e-12, atol=1e-12 * np.max(np.abs(b)))
    np.testing.assert_array_equal(r1.alpha, r2.alpha)


def test_wing_motion_alone_scales_with_rate_squared() -> None:
    angles, rates = [0.2, -0.1, 0.2, -0.1], np.array([15.0, -25.0, 15.0, -25.0])
    r1 = evaluate_aero(angles, rates)
    r2 = evaluate_aero(angles, 2 * rates)
    assert np.linalg.norm(r1.force_body) > 1e-3
    np.testing.assert_allclose(r2.element_forces_body, 4 * r1.element_forces_body, rtol=1e-12,
                               atol=1e-12 * np.max(np.abs(r2.element_forces_body)))  # fmt: skip


# ---- symmetry ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("th_h", "th_r", "w_h", "w_r"),
    [(0.3, -0.2, 20.0, -30.0), (-0.5, 0.4, -35.0, 10.0), (0.0, 0.0, 12.0, 40.0)],
)
def test_mirror_symmetry(th_h: float, th_r: float, w_h: float, w_r: float) -> None:
    res = evaluate_aero(
        [th_h, th_r, th_h, th_r],
        [w_h, w_r, w_h, w_r],
        fdc_l3c_rate=[0.01, 0.01],
        v_world=[1.0, 0.0, -0.3],  # a symmetric body motion too
        omega_body=[0.0, 2.0, 0.0],
    )
    assert np.linalg.norm(res.force_body) > 1e-3  # not vacuous
    assert abs(res.force_body[1]) < 1e-15
    assert abs(res.moment_body[0]) < 1e-15  # roll
    assert abs(res.moment_body[2]) < 1e-15  # yaw
    left, right = res.element_forces_body
    np.testing.assert_array_equal(right[:, 1], -left[:, 1])
    np.testing.assert_array_equal(right[:, [0, 2]], left[:, [0, 2]])
    pl, pr = res.element_points_body
    np.testing.assert_array_equal(pr[:, 1], -pl[:, 1])
    np.testing.assert_array_equal(pr[:, [0, 2]], pl[:, [0, 2]])
    np.testing.assert_array_equal(res.joint_torques[2:], res.joint_torques[:2])


def test_asymmetric_wings_give_roll() -> None:
    # the symmetry test above would pass for a model that ignored one wing's sign; this one not
    res = evaluate_aero([0.3, -0.2, 0.3, -0.2], [20.0, -30.0, 0.0, 0.0])
    assert abs(res.moment_body[0]) > 1e-5
    assert abs(res.force_body[1]) > 1e-5


# ---- flow direction ------------------------------------------------------------------------
def test_spanwise_flow_gives_no_force() -> None:
    # wings straight out: every span is along body +-y, so a wind along y is purely spanwise
    res = evaluate_aero(np.zeros(4), wind_world=[0.0, 5.0, 0.0])
    assert np.all(res.element_forces_body == 0.0)
    assert np.all(res.force_body == 0.0)


def test_flow_along_the_humerus_span_gives_no_force_on_humerus_elements() -> None:
    th_h, th_r = 0.35, -0.3
    wind = 6.0 * np.array([0.0, math.cos(th_h), math.sin(th_h)])  # along the left humerus
    res = evaluate_aero([th_h, th_r, th_h, th_r], wind_world=wind)
    prox = element_table(PARAMS.aero)[:, E.segment] == 0
    assert np.max(np.abs(res.element_forces_body[0, prox])) < 1e-15
    # the left radius and the right wing see a non-spanwise flow
    assert np.min(np.linalg.norm(res.element_forces_body[0, ~prox], axis=1)) > 1e-4
    assert np.min(np.linalg.norm(res.element_forces_body[1, prox], axis=1)) > 1e-4


def test_a_plate_in_a_rising_head_wind_lifts_and_is_pushed_back() -> None:
    # a flat wing at 10 deg angle of attack (wind from ahead and below)
    a = math.radians(10.0)
    res = evaluate_aero(np.zeros(4), wind_world=5.0 * np.array([-math.cos(a), 0.0, math.sin(a)]))
    assert res.force_body[2] > 0
    assert res.force_body[0] < 0  # friction along the flow
    total_q = 0.5 * PARAMS.aero.rho * 25.0 * EXACT_AREA_PAPER
    assert res.force_body[2] == pytest.approx(total_q * float(normal_coefficient(a)), rel=1e-9)


# ---- damping: the flight-dynamics checks (docs/flight_physics.md) ----------------------------
@pytest.fixture(scope="module")
def nominal_cycle():
    return wing_cycle(PARAMS.linkage.fdc_nominal, PARAMS, 48)


def test_pitch_rate_is_damped_about_the_system_com(nominal_cycle) -> None:
    # body held level in hover; a body-y rate (positive = nose down) must meet a body-y moment
    # of the opposite sign. A lift whose side flips across 90 deg anti-damps pitch
    # (docs/flight_physics.md has the figures).
    m = [
        held_body_loads(nominal_cycle, omega_body=(0.0, q, 0.0)).mean_moment_com_body[1]
        for q in (-0.5, 0.5)
    ]
    assert (m[1] - m[0]) / 1.0 < -1e-4  # N m per rad/s


def test_surge_is_damped(nominal_cycle) -> None:
    # forward speed must meet a backward force (a lift whose side flips across 90 deg pushes it
    # forward instead, docs/flight_physics.md)
    fx = [
        held_body_loads(nominal_cycle, v_world=(v, 0.0, 0.0)).mean_force_world[0]
        for v in (0.0, 0.5)
    ]
    assert fx[1] - fx[0] < -1e-4


def test_heave_is_damped(nominal_cycle) -> None:
    fz = [
        held_body_loads(nominal_cycle, v_world=(0.0, 0.0, v)).mean_force_world[2]
        for v in (0.0, 0.5)
    ]
    assert fz[1] - fz[0] < -1e-3


def test_pitch_damping_converges_with_chordwise_elements() -> None:
    def damping(nc: int) -> float:
        p = PARAMS.replace({"aero.n_chordwise": nc})
        cyc = wing_cycle(p.linkage.fdc_nominal, p, 24)
        m = [held_body_loads(cyc, omega_body=(0.0, q, 0.0), params=p).mean_moment_com_body[1]
             for q in (-0.5, 0.5)]  # fmt: skip
        return m[1] - m[0]

    d = np.array([damping(nc) for nc in (1, 2, 4, 8, 32)])
    assert np.all(d < 0)
    errors = np.abs(d[:-1] - d[-1])
    assert np.all(np.diff(errors) < 0)  # each doubling gets closer to the fine value
    assert errors[2] < 0.1 * abs(d[-1])  # the default 4 is within 10 %


# ---- elements and moments ------------------------------------------------------------------
@pytest.mark.parametrize(("params", "area"), [(PARAMS, EXACT_AREA_PAPER), (LAB, EXACT_AREA_LAB)])
def test_planform_area_both_wings(params, area) -> None:
    t = element_table(params.aero)
    assert 2 * float(np.sum(t[:, E.chordwise_width] * t[:, E.strip_width])) == pytest.approx(
        area, rel=0.02
    )
    assert EXACT_AREA_LAB == pytest.approx(0.048, rel=0.02)


def test_element_table_layout() -> None:
    ap = PARAMS.aero
    t = element_table(ap)
    nc = ap.n_chordwise
    assert t.shape == ((ap.n_strips_proximal + ap.n_strips_distal) * nc, aero.ELEMENT_COLS)
    assert np.all(t[:, E.profile_drag] == 0.0) and np.all(t[:, E.reverse_loss] == 0.0)
    prox, dist = t[t[:, E.segment] == 0], t[t[:, E.segment] == 1]
    assert len(prox) == 2 * nc and len(dist) == 6 * nc
    assert np.sum(prox[::nc, E.strip_width]) == pytest.approx(ap.humerus_plate_span, abs=1e-15)
    assert np.sum(dist[::nc, E.strip_width]) == pytest.approx(ap.radius_plate_span, abs=1e-15)
    np.testing.assert_allclose(t[:, E.chordwise_width] * nc, t[:, E.chord])
    # the elements of a strip tile its chord, centred plates straddle the bone
    strip = t[:nc]
    np.testing.assert_allclose(np.diff(strip[:, E.chord_position]), strip[0, E.chordwise_width])
    assert np.mean(strip[:, E.chord_position]) == pytest.approx(0.0, abs=1e-15)
    assert np.all(np.diff(prox[::nc, E.span_position]) > 0) and np.all(
        np.diff(dist[::nc, E.span_position]) > 0
    )


def test_plate_registration_moves_the_chord_against_the_bone() -> None:
    p = PARAMS.replace({"aero.plate_chord_ahead": 0.25})
    t = element_table(p.aero)
    nc = p.aero.n_chordwise
    c = p.aero.plate_chord
    assert t[0, E.chord_position] - 0.5 * t[0, E.chordwise_width] == pytest.approx(-0.75 * c)
    assert t[nc - 1, E.chord_position] + 0.5 * t[0, E.chordwise_width] == pytest.approx(0.25 * c)


def test_plates_as_built_run_backward_from_the_bone() -> None:
    t = element_table(AS_BUILT.aero)
    nc, c = AS_BUILT.aero.n_chordwise, AS_BUILT.aero.plate_chord
    for k in range(0, len(t), nc):
        strip = t[k : k + nc, E.chord_position]
        assert strip[-1] + 0.5 * c / nc == pytest.approx(0.0, abs=1e-15)  # leading edge on it
        assert strip[0] - 0.5 * c / nc == pytest.approx(-c, abs=1e-15)
    assert np.all(t[:, E.reverse_loss] == 0.5) and np.all(t[:, E.profile_drag] == 0.037)


@pytest.mark.parametrize(("n_prox", "n_dist", "nc"), [(1, 1, 1), (3, 5, 2), (10, 40, 3)])
def test_element_counts_configurable(n_prox: int, n_dist: int, nc: int) -> None:
    p = PARAMS.replace(
        {"aero.n_strips_proximal": n_prox, "aero.n_strips_distal": n_dist, "aero.n_chordwise": nc}
    )
    t = element_table(p.aero)
    assert (
        np.sum(t[:, E.segment] == 0) == n_prox * nc and np.sum(t[:, E.segment] == 1) == n_dist * nc
    )
    res = evaluate_aero([0.2, -0.1, 0.2, -0.1], wind_world=[2.0, 0.0, 1.0], params=p)
    assert res.element_forces_body.shape == (2, (n_prox + n_dist) * nc, 3)
    assert res.alpha.shape == (2, (n_prox + n_dist) * nc)


def test_lab_area_converges_as_strips_increase() -> None:
    errors = []
    for n in (1, 2, 4, 8, 16, 32, 64):
        p = LAB.replace({"aero.n_strips_proximal": n, "aero.n_strips_distal": n})
        t = element_table(p.aero)
        errors.append(
            abs(2 * np.sum(t[:, E.chordwise_width] * t[:, E.strip_width]) - EXACT_AREA_LAB)
        )
    assert errors[-1] < 1e-5 * EXACT_AREA_LAB
    # midpoint rule on a chord with kinks: second order, though not monotone in n
    for n, err in zip((1, 2, 4, 8, 16, 32, 64), errors, strict=True):
        assert err <= 0.01 / n**2
    assert errors[0] > errors[2] > errors[4] > errors[6]


def test_moment_is_sum_of_r_cross_f() -> None:
    res = evaluate_aero([0.4, -0.3, 0.1, 0.2], [10.0, -20.0, 5.0, 30.0],
                        v_world=[1.0, 0.2, -0.1], omega_body=[0.5, -1.0, 2.0],
                        wind_world=[0.3, 0.0, 0.5])  # fmt: skip
    r, F = res.element_points_body, res.element_forces_body
    expect = np.cross(r, F).sum(axis=(0, 1))
    assert np.linalg.norm(res.moment_body) > 1e-5
    np.testing.assert_allclose(res.moment_body, expect, rtol=1e-12, atol=1e-17)
    np.testing.assert_allclose(res.force_body, F.sum(axis=(0, 1)), rtol=1e-12, atol=1e-17)
    c = np.array([0.01, -0.002, 0.03])
    np.testing.assert_allclose(res.moment_about(c), np.cross(r - c, F).sum(axis=(0, 1)),
                               rtol=1e-12, atol=1e-17)  # fmt: skip


def test_element_points_follow_the_wing() -> None:
    lp = PARAMS.linkage
    th_h, th_r = 0.3, -0.4
    res = evaluate_aero([th_h, th_r, th_h, th_r], wind_world=[0.0, 0.0, -2.0], params=PARAMS)
    t = element_table(PARAMS.aero)
    s3, c3 = math.sin(lp.alpha3), math.cos(lp.alpha3)
    p5 = np.array(lp.P5)

    def rot(a, v):
        return np.array([math.cos(a) * v[0] - math.sin(a) * v[1],
                         math.sin(a) * v[0] + math.cos(a) * v[1]])  # fmt: skip

    elbow = p5 + rot(th_h, [lp.L3a + lp.L3c * s3, lp.L3c * c3])
    for k, row in enumerate(t):
        if row[E.segment] == 0:
            pk = p5 + rot(th_h, [lp.L3c * s3 + row[E.span_position], lp.L3c * c3])
        else:
            pk = elbow + row[E.span_position] * np.array([math.cos(th_r), math.sin(th_r)])
        # flow normal to the plate: the point of action is the element centre
        expect = np.array([PARAMS.ks_plane_x + row[E.chord_position], pk[0], pk[1]])
        np.testing.assert_allclose(res.element_points_body[0, k], expect, rtol=0, atol=1e-15)


def test_force_world_rotates_body_force() -> None:
    c, s = math.cos(0.6), math.sin(0.6)
    R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    res = evaluate_aero(np.zeros(4), R_world_body=R, wind_world=[-3.0, 0.0, 0.5])
    np.testing.assert_allclose(res.force_world(R), R @ res.force_body, rtol=1e-15)


# ---- bad inputs ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"wing_angles": [0.0, math.nan, 0.0, 0.0]}, "wing_angles"),
        ({"wing_angles": [0.0, 0.0, 0.0]}, "wing_angles"),
        ({"wing_angles": None}, "wing_angles"),
        ({"wing_rates": [0.0, 0.0, math.inf, 0.0]}, "wing_rates"),
        ({"fdc_l3c": [6e-3]}, "fdc_l3c"),
        ({"fdc_l3c_rate": [0.0, math.nan]}, "fdc_l3c_rate"),
        ({"v_world": [0.0, 0.0]}, "v_world"),
        ({"omega_body": [0.0, math.nan, 0.0]}, "omega_body"),
        ({"wind_world": np.zeros((3, 1))}, "wind_world"),
        ({"R_world_body": np.eye(2)}, "R_world_body"),
        ({"R_world_body": np.full((3, 3), math.nan)}, "R_world_body"),
    ],
)
def test_evaluate_aero_bad_inputs_raise(kwargs: dict, name: str) -> None:
    args = {"wing_angles": np.zeros(4), **kwargs}
    with pytest.raises(ValueError, match=name):
        evaluate_aero(**args)


@pytest.mark.parametrize(
    ("override", "name"),
    [
        ({"aero.planform": "delta"}, "planform"),
        ({"aero.plate_chord_ahead": 1.5}, "plate_chord_ahead"),
        ({"aero.n_chordwise": 0}, "n_chordwise"),
        ({"aero.plate_chord": -0.1}, "plate_chord"),
        ({"aero.friction_coefficient": -0.01}, "friction_coefficient"),
        ({"aero.reverse_flow": "flag"}, "reverse_flow"),
        ({"aero.reverse_flow_loaded_fraction": 1.5}, "reverse_flow_loaded_fraction"),
        ({"aero.reverse_flow_loaded_fraction": -0.1}, "reverse_flow_loaded_fraction"),
        ({"aero.profile_drag_coefficient": -0.01}, "profile_drag_coefficient"),
        ({"aero.profile_drag_coefficient": 0.6}, "profile_drag_coefficient"),
    ],
)
def test_bad_aero_parameters_are_refused(override, name) -> None:
    from aerobat_gym.params import ParameterError

    with pytest.raises(ParameterError, match=name):
        PARAMS.replace(override)


# ---- the plates as built: registration, flow from behind, profile drag (docs/wing_geometry.md)
def _strip_model(alpha: float, from_behind: bool, ap) -> tuple[float, float]:
    """(eta, x_cp) of one whole strip of the paper planform in a uniform flow at ``alpha``: the
    loaded fraction of its normal force and its centre of pressure, body x from the bone (m).
    The plate runs from x_f = plate_chord_ahead c (its leading edge) to x_f - c."""
    c = ap.plate_chord
    x_front = ap.plate_chord_ahead * c
    x_hat = 0.5 - 0.75 * np.cos(alpha) / (4.0 + np.pi * np.sin(alpha))
    if not from_behind:
        return 1.0, x_front - x_hat * c
    if ap.reverse_flow == "symmetric":
        return 1.0, x_front - c + x_hat * c
    eta = 1.0 - (1.0 - ap.reverse_flow_loaded_fraction) * 4.0 * np.cos(alpha) / (
        4.0 + np.pi * np.sin(alpha)
    )
    return eta, x_front - eta * c + x_hat * eta * c


def _strip_loads(params, alpha: float, from_behind: bool, speed: float = 3.0):
    """Per strip of the left wing (flat wings in a uniform flow at ``alpha``): the normal force
    (body z, N) and its centre of pressure (body x from the bone, m)."""
    uc = speed * math.cos(alpha) * (1.0 if from_behind else -1.0)
    un = speed * math.sin(alpha)
    res = evaluate_aero(np.zeros(4), wind_world=[uc, 0.0, un], params=params)
    nc = params.aero.n_chordwise
    F = res.element_forces_body[0, :, 2].reshape(-1, nc)
    x = (res.element_points_body[0, :, 0] - params.ks_plane_x).reshape(-1, nc)
    return F.sum(axis=1), (F * x).sum(axis=1) / F.sum(axis=1)


@pytest.mark.parametrize("n_chordwise", [1, 4, 8])
@pytest.mark.parametrize("deg", [3.0, 10.0, 45.0, 80.0, 89.5])
@pytest.mark.parametrize("from_behind", [False, True])
@pytest.mark.parametrize("model", ["symmetric", "spar_led"])
def test_strip_centre_of_pressure_and_load_match_a_strip_model(
    n_chordwise, deg, from_behind, model
) -> None:
    p = AS_BUILT.replace({"aero.n_chordwise": n_chordwise, "aero.reverse_flow": model})
    a = math.radians(deg)
    fz, x_cp = _strip_loads(p, a, from_behind)
    eta, want = _strip_model(a, from_behind, p.aero)
    np.testing.assert_allclose(x_cp, want, rtol=0, atol=1e-12)
    # the same strip, flow from ahead: the force of the loaded part is eta times the plate's
    fz_ahead, _ = _strip_loads(p, a, False)
    np.testing.assert_allclose(fz, eta * fz_ahead, rtol=1e-12)


def test_centre_of_pressure_as_built_behind_the_bone_both_ways() -> None:
    """The bone at the leading edge: from ahead Rayleigh's 5/16 -> 1/2 of the chord behind the
    bone; from behind 11/16 -> 1/2 for the symmetric plate, and for the spar-led one the
    loaded half's 0.5 x 11/16 near alpha = 0 (the centre of pressure never crosses the bone,
    so the plate balances on it at no alpha)."""
    c = AS_BUILT.aero.plate_chord
    sym = AS_BUILT.replace({"aero.reverse_flow": "symmetric"})
    small, large = math.radians(0.2), math.radians(89.99)
    ahead = [-_strip_loads(AS_BUILT, a, False)[1][0] / c for a in (small, large)]
    behind_sym = [-_strip_loads(sym, a, True)[1][0] / c for a in (small, large)]
    behind_spar = [-_strip_loads(AS_BUILT, a, True)[1][0] / c for a in (small, large)]
    assert ahead == pytest.approx([5 / 16, 0.5], abs=2e-3)
    assert behind_sym == pytest.approx([11 / 16, 0.5], abs=2e-3)
    assert behind_spar == pytest.approx([0.5 * 11 / 16, 0.5], abs=2e-3)
    # and with today's centred plate the symmetric plate's point crosses the bone
    x = [_strip_loads(PARAMS, small, fb)[1][0] / c for fb in (False, True)]
    assert x == pytest.approx([3 / 16, -3 / 16], abs=2e-3)


@pytest.mark.parametrize("params", [AS_BUILT, AS_BUILT.replace({"aero.n_chordwise": 1})])
def test_spar_led_force_and_point_are_continuous_where_the_flow_reverses(params) -> None:
    def loads(uc):
        r = evaluate_aero(np.zeros(4), wind_world=[uc, 0.0, -3.0], params=params)
        return r.element_forces_body, r.element_points_body

    (fa, pa), (fb, pb) = loads(1e-3), loads(-1e-3)
    (fa6, pa6), (fb6, pb6) = loads(1e-6), loads(-1e-6)
    big, small = np.max(np.abs(fa - fb)), np.max(np.abs(fa6 - fb6))
    assert big > 0.0  # the model does see the sign of u_c
    assert small < 2e-3 * big + 1e-12 * np.max(np.abs(fa))
    assert np.max(np.abs(pa6 - pb6)) < 2e-3 * np.max(np.abs(pa - pb)) + 1e-15
    assert np.max(np.abs(pa6 - pb6)) < 1e-7


def test_spar_led_plate_equals_the_symmetric_one_in_flow_from_ahead_and_at_eta0_one() -> None:
    sym = AS_BUILT.replace({"aero.reverse_flow": "symmetric"})
    full = AS_BUILT.replace({"aero.reverse_flow_loaded_fraction": 1.0})
    kw = {"wing_rates": [20.0, -30.0, 20.0, -30.0], "omega_body": [0.3, -2.0, 0.5]}
    ahead = {"wind_world": [-3.0, 0.2, 1.0], "wing_angles": [0.3, -0.2, 0.3, -0.2]}
    behind = {"wind_world": [3.0, 0.2, 1.0], "wing_angles": [0.3, -0.2, 0.3, -0.2]}
    a, b = evaluate_aero(**ahead, params=AS_BUILT), evaluate_aero(**ahead, params=sym)
    np.testing.assert_array_equal(a.element_forces_body, b.element_forces_body)
    np.testing.assert_array_equal(a.element_points_body, b.element_points_body)
    c, d = evaluate_aero(**behind, **kw, params=full), evaluate_aero(**behind, **kw, params=sym)
    np.testing.assert_array_equal(c.element_forces_body, d.element_forces_body)
    np.testing.assert_array_equal(c.element_points_body, d.element_points_body)
    # and from behind the spar-led plate carries less
    e = evaluate_aero(**behind, params=AS_BUILT)
    f = evaluate_aero(**behind, params=sym)
    assert abs(e.force_body[2]) < 0.95 * abs(f.force_body[2])


def test_v1_is_the_centred_symmetric_plate_without_profile_drag() -> None:
    # the default plates are the ones as built
    assert AerobatParams().aero == AerobatParams().replace(AeroParams.as_built_overrides()).aero
    assert AerobatParams().aero.plate_chord_ahead == 0.0
    ap = PARAMS.aero
    assert (ap.plate_chord_ahead, ap.reverse_flow, ap.profile_drag_coefficient) == (
        0.5, "symmetric", 0.0,
    )  # fmt: skip
    # spelled out, the same settings give the same physics bit for bit
    explicit = PARAMS.replace({"aero.plate_chord_ahead": 0.5, "aero.reverse_flow": "symmetric",
                               "aero.profile_drag_coefficient": 0.0,
                               "aero.reverse_flow_loaded_fraction": 0.3})  # fmt: skip
    kw = {"wing_angles": [0.4, -0.3, 0.1, 0.2], "wing_rates": [10.0, -20.0, 5.0, 30.0],
          "v_world": [1.0, 0.2, -0.1], "omega_body": [0.5, -1.0, 2.0],
          "wind_world": [2.3, 0.0, 0.5]}  # fmt: skip
    a, b = evaluate_aero(**kw, params=PARAMS), evaluate_aero(**kw, params=explicit)
    np.testing.assert_array_equal(a.element_forces_body, b.element_forces_body)
    np.testing.assert_array_equal(a.element_points_body, b.element_points_body)


def test_profile_drag_is_a_chordwise_term_of_its_hand_calculated_size() -> None:
    cd0 = 0.04
    p = PARAMS.replace({"aero.profile_drag_coefficient": cd0})
    wind = [2.0, 0.3, 1.2]
    angles = [0.3, -0.2, 0.1, 0.4]
    a = evaluate_aero(angles, wind_world=wind, params=p)
    b = evaluate_aero(angles, wind_world=wind, params=PARAMS)
    # the normal force and every point are untouched
    np.testing.assert_array_equal(a.element_forces_body[..., 1:], b.element_forces_body[..., 1:])
    np.testing.assert_array_equal(a.element_points_body, b.element_points_body)
    # the extra chordwise force is 1/2 rho C_D0 |u| u_c c_e ds, u the in-plane flow
    t = element_table(p.aero)
    for w, side in enumerate((1, -1)):
        for k, row in enumerate(t):
            th = angles[2 * w] if row[E.segment] == 0 else angles[2 * w + 1]
            e_s = _span_dir(th, side)
            u = np.asarray(wind) - np.dot(wind, e_s) * e_s
            area = row[E.chordwise_width] * row[E.strip_width]
            want = 0.5 * p.aero.rho * cd0 * np.linalg.norm(u) * u[0] * area
            got = a.element_forces_body[w, k, 0] - b.element_forces_body[w, k, 0]
            assert got == pytest.approx(want, rel=1e-9)
    # none in hover, where the stroke is normal to the chord
    h = evaluate_aero([0.2, -0.1, 0.2, -0.1], [20.0, -30.0, 20.0, -30.0], params=p)
    assert np.max(np.abs(h.element_forces_body[..., 0])) == 0.0


def test_profile_drag_adds_surge_damping(nominal_cycle) -> None:
    p = PARAMS.replace({"aero.profile_drag_coefficient": 0.037})

    def dfx(params):
        fx = [held_body_loads(nominal_cycle, v_world=(v, 0.0, 0.0), params=params)
              .mean_force_world[0] for v in (-0.25, 0.25)]  # fmt: skip
        return (fx[1] - fx[0]) / 0.5

    today, more = dfx(PARAMS), dfx(p)
    assert today < 0.0 and more < today
    # friction and profile drag share one law: C_D0 acts as C_F + C_D0 would
    c_f = PARAMS.aero.friction_coefficient
    both = dfx(PARAMS.replace({"aero.friction_coefficient": c_f + 0.037}))
    assert more == pytest.approx(both, rel=1e-9)


@pytest.mark.parametrize("params", [AS_BUILT, AS_BUILT.replace({"aero.plate_chord_ahead": 0.5})])
def test_plates_as_built_keep_pitch_damping_and_mirror_symmetry(params) -> None:
    cyc = wing_cycle(params.linkage.fdc_nominal, params, 48)
    m = [held_body_loads(cyc, omega_body=(0.0, q, 0.0), params=params).mean_moment_com_body[1]
         for q in (-0.5, 0.5)]  # fmt: skip
    assert m[1] - m[0] < -1e-4  # N m per rad/s: damped
    res = evaluate_aero([0.3, -0.2, 0.3, -0.2], [20.0, -30.0, 20.0, -30.0],
                        v_world=[2.0, 0.0, -0.5], omega_body=[0.0, 2.0, 0.0],
                        params=params)  # fmt: skip
    assert np.linalg.norm(res.force_body) > 1e-3
    assert abs(res.force_body[1]) < 1e-15
    assert abs(res.moment_body[0]) < 1e-15 and abs(res.moment_body[2]) < 1e-15
