"""Blade-element aerodynamics: coefficients, zero and scaled airflow, symmetry, geometry.

MODEL §7 (paper eq. 5). Strip geometry is rebuilt here independently of the kernel from the
spec: span direction e_s = (0, side cos th, sin th) in body coordinates, normal
n = e_x x e_s, chord along body x.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics.aero import (
    S_CHORD,
    S_DS,
    S_SEG,
    S_XMID,
    S_XQ,
    S_Y,
    AeroResult,
    drag_coefficient,
    evaluate_aero,
    lift_coefficient,
    strip_table,
)

PARAMS = AerobatParams()
ALPHA_DEG = [0, 10, 20, 30, 45, 60, 90]
CL_CHECK = [0.027, 0.610, 1.140, 1.546, 1.805, 1.585, 0.101]  # MODEL §7
CD_CHECK = [0.393, 0.396, 0.591, 0.953, 1.704, 2.515, 3.461]  # MODEL §7
# exact planform area of both wings: trapezoids of the piecewise-linear chord [MODEL §7], m^2
_PROX = 50.0 * (159.1 + 187.5) / 2
_DIST = 8.5 * (187.5 + 195.7) / 2 + 75.5 * (195.7 + 100.95) / 2 + 48.0 * 100.95 / 2
EXACT_AREA = 2 * (_PROX + _DIST) * 1e-6


def _span_dirs(angles) -> np.ndarray:
    """(2, n, 3) unit span direction of every strip, body coordinates (robot at rest)."""
    strips = strip_table(PARAMS.aero)
    out = np.empty((2, len(strips), 3))
    for w, side in enumerate((1, -1)):
        th_h, th_r = angles[2 * w], angles[2 * w + 1]
        for k, row in enumerate(strips):
            th = th_h if row[S_SEG] == 0 else th_r
            out[w, k] = (0.0, side * math.cos(th), math.sin(th))
    return out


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
    for a, c, d in zip(alpha.ravel(), cl.ravel(), cd.ravel(), strict=True):
        assert c == lift_coefficient(float(a))
        assert d == drag_coefficient(float(a))
    assert lift_coefficient([0.1, 0.2]).shape == (2,)


def test_kernel_coefficients_agree_with_python_ones() -> None:
    # in still air, a wind along body x and normal to a flat wing at angles 0 gives a known alpha
    for deg in (5.0, 25.0, 50.0, 80.0):
        a = math.radians(deg)
        wind = 4.0 * np.array([math.cos(a), 0.0, math.sin(a)])
        res = evaluate_aero(np.zeros(4), wind_world=wind)
        np.testing.assert_allclose(res.alpha, a, rtol=0, atol=1e-14)


# ---- zero and scaled airflow ---------------------------------------------------------------
def test_zero_airflow_gives_exactly_zero_force() -> None:
    res = evaluate_aero([0.3, -0.2, 0.3, -0.2], wind_world=np.zeros(3))
    assert isinstance(res, AeroResult)
    for arr in (res.force_body, res.moment_body, res.joint_torques, res.strip_forces_body):
        assert np.all(arr == 0.0)
    # moving with the wind is zero airflow too
    wind = np.array([1.5, -0.5, 0.25])
    res = evaluate_aero([0.3, -0.2, 0.1, 0.4], v_world=wind, wind_world=wind)
    assert np.all(res.strip_forces_body == 0.0)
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
        (r1.strip_forces_body, r2.strip_forces_body),
    ):
        np.testing.assert_allclose(b, 4.0 * a, rtol=1e-12, atol=1e-12 * np.max(np.abs(b)))
    np.testing.assert_array_equal(r1.alpha, r2.alpha)


def test_wing_motion_alone_scales_with_rate_squared() -> None:
    angles, rates = [0.2, -0.1, 0.2, -0.1], np.array([15.0, -25.0, 15.0, -25.0])
    r1 = evaluate_aero(angles, rates)
    r2 = evaluate_aero(angles, 2 * rates)
    assert np.linalg.norm(r1.force_body) > 1e-3
    np.testing.assert_allclose(r2.strip_forces_body, 4 * r1.strip_forces_body, rtol=1e-12,
                               atol=1e-12 * np.max(np.abs(r2.strip_forces_body)))  # fmt: skip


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
    left, right = res.strip_forces_body
    np.testing.assert_array_equal(right[:, 1], -left[:, 1])
    np.testing.assert_array_equal(right[:, [0, 2]], left[:, [0, 2]])
    pl, pr = res.strip_points_body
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
    assert np.all(res.strip_forces_body == 0.0)
    assert np.all(res.force_body == 0.0)


def test_flow_along_the_humerus_span_gives_no_force_on_humerus_strips() -> None:
    th_h, th_r = 0.35, -0.3
    wind = 6.0 * np.array([0.0, math.cos(th_h), math.sin(th_h)])  # along the left humerus
    res = evaluate_aero([th_h, th_r, th_h, th_r], wind_world=wind)
    prox = strip_table(PARAMS.aero)[:, S_SEG] == 0
    assert np.max(np.abs(res.strip_forces_body[0, prox])) < 1e-15
    # the left radius and the right wing see a non-spanwise flow
    assert np.min(np.linalg.norm(res.strip_forces_body[0, ~prox], axis=1)) > 1e-4
    assert np.min(np.linalg.norm(res.strip_forces_body[1, prox], axis=1)) > 1e-4


@pytest.mark.parametrize(
    ("angles", "wind"),
    [
        ([0.3, 0.3, 0.3, 0.3], "in_plane"),  # left wing flat: wind has no spanwise part there
        ([0.4, -0.25, -0.1, 0.5], [3.0, -1.2, 2.1]),  # generic: spanwise part removed
        ([0.2, 0.1, 0.2, 0.1], [-2.5, 0.4, -1.5]),  # flow from behind
    ],
)
def test_drag_along_flow_and_lift_perpendicular(angles, wind) -> None:
    th = angles[0]
    e_s = np.array([0.0, math.cos(th), math.sin(th)])
    n = np.cross([1.0, 0.0, 0.0], e_s)
    if isinstance(wind, str):
        wind = 3.0 * np.array([1.0, 0.0, 0.0]) + 1.5 * n  # chordwise and normal components
    wind = np.asarray(wind, dtype=float)
    res = evaluate_aero(angles, wind_world=wind)
    strips = strip_table(PARAMS.aero)
    span = _span_dirs(angles)
    rho = PARAMS.aero.rho
    for w in range(2):
        for k, row in enumerate(strips):
            es = span[w, k]
            u = wind - np.dot(wind, es) * es  # spanwise part removed
            speed = np.linalg.norm(u)
            uhat = u / speed
            ex = np.array([1.0, 0.0, 0.0])
            nrm = np.cross(ex, es)
            alpha = math.atan2(abs(np.dot(u, nrm)), abs(u[0]))
            assert res.alpha[w, k] == pytest.approx(alpha, abs=1e-14)
            q = 0.5 * rho * speed**2 * row[S_CHORD] * row[S_DS]
            F = res.strip_forces_body[w, k]
            lift_dir = np.cross(es, uhat)  # perpendicular to u, in the section plane
            assert np.dot(F, es) == pytest.approx(0.0, abs=1e-15)
            assert np.dot(F, uhat) == pytest.approx(q * drag_coefficient(alpha), rel=1e-12)
            lift = np.dot(F, lift_dir)
            assert abs(lift) == pytest.approx(q * abs(lift_coefficient(alpha)), rel=1e-12)
            # the lift pushes the plate along the normal component of the flow
            assert np.sign(lift * np.dot(lift_dir, nrm)) == np.sign(np.dot(u, nrm))
            np.testing.assert_allclose(F, np.dot(F, uhat) * uhat + lift * lift_dir,
                                       rtol=0, atol=1e-15)  # fmt: skip


def test_lift_on_a_plate_in_head_wind() -> None:
    # a flat wing at a small positive angle of attack (wind from ahead and below) lifts up
    a = math.radians(10.0)
    res = evaluate_aero(np.zeros(4), wind_world=5.0 * np.array([-math.cos(a), 0.0, math.sin(a)]))
    assert res.force_body[2] > 0
    assert res.force_body[0] < 0  # drag is backwards, along the flow
    total_q = 0.5 * PARAMS.aero.rho * 25.0 * EXACT_AREA
    assert res.force_body[2] == pytest.approx(
        total_q * (lift_coefficient(a) * math.cos(a) + drag_coefficient(a) * math.sin(a)),
        rel=0.01,
    )


# ---- strips and moments --------------------------------------------------------------------
def test_planform_area_both_wings() -> None:
    t = strip_table(PARAMS.aero)
    area = 2 * float(np.sum(t[:, S_CHORD] * t[:, S_DS]))
    assert area == pytest.approx(0.048, rel=0.02)
    assert EXACT_AREA == pytest.approx(0.048, rel=0.02)


def test_strip_table_layout() -> None:
    ap = PARAMS.aero
    t = strip_table(ap)
    assert t.shape == (ap.n_strips_proximal + ap.n_strips_distal, 6)
    prox, dist = t[t[:, S_SEG] == 0], t[t[:, S_SEG] == 1]
    assert len(prox) == 2 and len(dist) == 6
    assert np.sum(prox[:, S_DS]) == pytest.approx(0.050, abs=1e-15)
    assert np.sum(dist[:, S_DS]) == pytest.approx(0.132, abs=1e-15)
    # quarter chord is ahead of mid-chord by c/4
    np.testing.assert_allclose(t[:, S_XQ] - t[:, S_XMID], 0.25 * t[:, S_CHORD], atol=1e-15)
    assert np.all(t[:, S_CHORD] > 0)
    assert np.all(np.diff(prox[:, S_Y]) > 0) and np.all(np.diff(dist[:, S_Y]) > 0)


@pytest.mark.parametrize(("n_prox", "n_dist"), [(1, 1), (3, 5), (4, 12), (10, 40)])
def test_strip_counts_configurable(n_prox: int, n_dist: int) -> None:
    p = PARAMS.replace({"aero.n_strips_proximal": n_prox, "aero.n_strips_distal": n_dist})
    t = strip_table(p.aero)
    assert np.sum(t[:, S_SEG] == 0) == n_prox and np.sum(t[:, S_SEG] == 1) == n_dist
    res = evaluate_aero([0.2, -0.1, 0.2, -0.1], wind_world=[2.0, 0.0, 1.0], params=p)
    assert res.strip_forces_body.shape == (2, n_prox + n_dist, 3)
    assert res.alpha.shape == (2, n_prox + n_dist)


def test_area_converges_as_strips_increase() -> None:
    errors = []
    for n in (1, 2, 4, 8, 16, 32, 64):
        p = PARAMS.replace({"aero.n_strips_proximal": n, "aero.n_strips_distal": n})
        t = strip_table(p.aero)
        errors.append(abs(2 * np.sum(t[:, S_CHORD] * t[:, S_DS]) - EXACT_AREA))
    assert errors[-1] < 1e-5 * EXACT_AREA
    # midpoint rule on a chord with kinks: second order, though not monotone in n
    for n, err in zip((1, 2, 4, 8, 16, 32, 64), errors, strict=True):
        assert err <= 0.01 / n**2
    assert errors[0] > errors[2] > errors[4] > errors[6]


def test_moment_is_sum_of_r_cross_f() -> None:
    res = evaluate_aero([0.4, -0.3, 0.1, 0.2], [10.0, -20.0, 5.0, 30.0],
                        v_world=[1.0, 0.2, -0.1], omega_body=[0.5, -1.0, 2.0],
                        wind_world=[0.3, 0.0, 0.5])  # fmt: skip
    r, F = res.strip_points_body, res.strip_forces_body
    expect = np.cross(r, F).sum(axis=(0, 1))
    assert np.linalg.norm(res.moment_body) > 1e-5
    np.testing.assert_allclose(res.moment_body, expect, rtol=1e-12, atol=1e-17)
    np.testing.assert_allclose(res.force_body, F.sum(axis=(0, 1)), rtol=1e-12, atol=1e-17)


def test_strip_points_follow_the_wing() -> None:
    lp = PARAMS.linkage
    th_h, th_r = 0.3, -0.4
    res = evaluate_aero([th_h, th_r, th_h, th_r], wind_world=[1.0, 0.0, 0.0])
    t = strip_table(PARAMS.aero)
    s3, c3 = math.sin(lp.alpha3), math.cos(lp.alpha3)
    p5 = np.array(lp.P5)

    def rot(a, v):
        return np.array([math.cos(a) * v[0] - math.sin(a) * v[1],
                         math.sin(a) * v[0] + math.cos(a) * v[1]])  # fmt: skip

    elbow = p5 + rot(th_h, [lp.L3a + lp.L3c * s3, lp.L3c * c3])
    for k, row in enumerate(t):
        if row[S_SEG] == 0:
            pk = p5 + rot(th_h, [lp.L3c * s3 + row[S_Y], lp.L3c * c3])
        else:
            pk = elbow + row[S_Y] * np.array([math.cos(th_r), math.sin(th_r)])
        expect = np.array([lp.offset_x + row[S_XQ], pk[0], pk[1]])
        np.testing.assert_allclose(res.strip_points_body[0, k], expect, rtol=0, atol=1e-15)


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
