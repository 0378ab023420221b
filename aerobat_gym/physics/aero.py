"""Quasi-steady blade-element aerodynamics of the four wing segments [paper eq. 5, MODEL §7].

Each wing has a proximal segment (membrane on the humerus) and a distal segment (on the
radius), each cut into spanwise strips. For strip k, with u the airflow relative to its
mid-chord point (wind minus point velocity) and the spanwise component of u removed:

    alpha_k = angle between u and the chord line (body x), folded into [0, pi/2]
    q_k     = 1/2 rho |u|^2 c_k ds_k
    F_k     = q_k (C_L(alpha_k) e_lift + C_D(alpha_k) u/|u|)

The drag acts along u, the lift is perpendicular to u in the strip's section plane, on the
side that pushes the plate along the normal component of u. F_k acts at the quarter-chord
point and is mapped to generalized forces by virtual work, B_a,k = d p_a,k / d v_d.

Geometry in the KS plane (left wing, mirrored for the right, see :mod:`.linkage`):
humerus strips lie along e_h = (cos th_h, sin th_h) from P5 + R(th_h)[L3c sin a3, L3c cos a3];
radius strips along e_r = (cos th_r, sin th_r) from the elbow E. Chordwise positions are body x
measured from the KS plane (``offset_x``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from aerobat_gym.params import AerobatParams, AeroParams
from aerobat_gym.physics.linkage import (
    G_ALPHA3,
    G_L3A,
    G_OFFSET_X,
    G_P5X,
    G_P5Y,
    pack_geometry,
)

DEG = math.pi / 180.0
# Dickinson's translational fits [MODEL §7, Sane & Dickinson 2002], alpha in degrees inside
_CL0, _CL1, _CL_W, _CL_PH = 0.225, 1.58, 2.13, -7.20 * DEG
_CD0, _CD1, _CD_W, _CD_PH = 1.92, 1.55, 2.04, -9.82 * DEG

# strip table columns
S_SEG, S_Y, S_DS, S_XMID, S_XQ, S_CHORD = range(6)
STRIP_COLS = 6


def lift_coefficient(alpha):
    """Dickinson's C_L(alpha); alpha in radians (scalar or array), valid on [0, pi/2]."""
    a = np.asarray(alpha, dtype=float)
    return _CL0 + _CL1 * np.sin(_CL_W * a + _CL_PH)


def drag_coefficient(alpha):
    """Dickinson's C_D(alpha); alpha in radians (scalar or array), valid on [0, pi/2]."""
    a = np.asarray(alpha, dtype=float)
    return _CD0 - _CD1 * np.cos(_CD_W * a + _CD_PH)


def strip_table(ap: AeroParams) -> np.ndarray:
    """(n_strips_proximal + n_strips_distal, 6) strip layout of one wing.

    Columns: segment (0 proximal, 1 distal), spanwise centre y (m), width ds (m), body-x of the
    mid-chord and of the quarter-chord point measured from the KS plane (m), chord (m).
    Strips are of equal width; chord and edges are the planform interpolated at the centre.
    """
    rows = []
    for seg, n, ys, xf, xr in (
        (0, ap.n_strips_proximal, ap.proximal_y, ap.proximal_x_front, ap.proximal_x_rear),
        (1, ap.n_strips_distal, ap.distal_y, ap.distal_x_front, ap.distal_x_rear),
    ):
        span = ys[-1]
        ds = span / n
        for k in range(n):
            y = (k + 0.5) * ds
            f = float(np.interp(y, ys, xf))
            r = float(np.interp(y, ys, xr))
            c = f - r
            rows.append((seg, y, ds, 0.5 * (f + r), f - 0.25 * c, c))
    return np.array(rows, dtype=float)


@njit(cache=True, inline="always")
def _cl(a):
    return _CL0 + _CL1 * math.sin(_CL_W * a + _CL_PH)


@njit(cache=True, inline="always")
def _cd(a):
    return _CD0 - _CD1 * math.cos(_CD_W * a + _CD_PH)


@njit(cache=True)
def aero_wing(
    side, th_h, th_r, w_h, w_r, l3c, l3c_dot, v_lin_body, omega_body, wind_body, g, strips,
    rho, cscale, j_h, F_out, r_out, alpha_out, Q,
):  # fmt: skip
    """Strip forces of one wing and their generalized forces (accumulated into ``Q``).

    Args:
        side: +1 left wing, -1 right wing.
        th_h, th_r: humerus and radius KS-plane angles, rad; w_h, w_r: their rates, rad/s.
        l3c, l3c_dot: FDC L3c (m) and its rate (m/s): it moves the humerus root and elbow.
        v_lin_body: (3,) body-CoM velocity in body coordinates, m/s.
        omega_body: (3,) body angular velocity, body coordinates, rad/s.
        wind_body: (3,) wind velocity in body coordinates, m/s.
        g: packed linkage geometry; strips: (n, 6) :func:`strip_table`.
        rho: air density, kg/m^3; cscale: coefficient scale.
        j_h: index of this wing's humerus coordinate in Q (3 for the left wing, 5 for the right,
            in the 10-vector layout [force_body(3), th_hL, th_rL, th_hR, th_rR, moment_body(3)]).
        F_out, r_out: (n, 3) strip force (N) and quarter-chord point (m), body coordinates.
        alpha_out: (n,) angle of attack, rad.
        Q: (10,) accumulator: [0:3] += force (body coords), [j_h], [j_h + 1] += joint torques
            (N m), [7:10] += moment about the body CoM (body coords).
    """
    s3 = math.sin(g[G_ALPHA3])
    c3 = math.cos(g[G_ALPHA3])
    ch = math.cos(th_h)
    sh = math.sin(th_h)
    cr = math.cos(th_r)
    sr = math.sin(th_r)
    p5x = g[G_P5X]
    p5y = g[G_P5Y]
    # d/dL3c of humerus-fixed points: R(th_h) [s3, c3]
    dlx = ch * s3 - sh * c3
    dly = sh * s3 + ch * c3
    # elbow relative to the shoulder
    ea = g[G_L3A] + l3c * s3
    eb = l3c * c3
    ex = ch * ea - sh * eb
    ey = sh * ea + ch * eb
    x0 = g[G_OFFSET_X]
    half_rho = 0.5 * rho * cscale
    for k in range(strips.shape[0]):
        y = strips[k, S_Y]
        if strips[k, S_SEG] == 0.0:
            # humerus strip: p - P5 = R(th_h)[y + l3c s3, l3c c3]
            ax = y + l3c * s3
            rx = ch * ax - sh * eb
            ry = sh * ax + ch * eb
            p1 = p5x + rx
            p2 = p5y + ry
            # velocity of the point in the KS plane from joint motion: J (p - P5) w_h
            v1 = -ry * w_h + dlx * l3c_dot
            v2 = rx * w_h + dly * l3c_dot
            # partials wrt th_h (and none wrt th_r)
            dh1, dh2 = -ry, rx
            dr1 = 0.0
            dr2 = 0.0
            e1, e2 = ch, sh
        else:
            p1 = p5x + ex + y * cr
            p2 = p5y + ey + y * sr
            dh1, dh2 = -ey, ex
            dr1, dr2 = -y * sr, y * cr
            v1 = dh1 * w_h + dr1 * w_r + dlx * l3c_dot
            v2 = dh2 * w_h + dr2 * w_r + dly * l3c_dot
            e1, e2 = cr, sr
        # body coordinates of the mid-chord point and the quarter-chord point
        xm = x0 + strips[k, S_XMID]
        xq = x0 + strips[k, S_XQ]
        ym = side * p1
        zm = p2
        # velocity of the mid-chord point (body coords): v_lin + omega x r + joint motion
        vx = v_lin_body[0] + omega_body[1] * zm - omega_body[2] * ym
        vy = v_lin_body[1] + omega_body[2] * xm - omega_body[0] * zm + side * v1
        vz = v_lin_body[2] + omega_body[0] * ym - omega_body[1] * xm + v2
        ux = wind_body[0] - vx
        uy = wind_body[1] - vy
        uz = wind_body[2] - vz
        # span direction (0, side e1, e2); normal n = e_x x e_s = (0, -e2, side e1)
        esy = side * e1
        esz = e2
        un = -uy * esz + uz * esy  # u . n  (the spanwise part drops out)
        uc = ux  # u . e_x
        umag = math.sqrt(un * un + uc * uc)
        alpha = math.atan2(abs(un), abs(uc))
        alpha_out[k] = alpha
        qk = half_rho * umag * strips[k, S_CHORD] * strips[k, S_DS]
        cl = _cl(alpha)
        cd = _cd(alpha)
        sgn = 0.0
        prod = uc * un
        if prod > 0.0:
            sgn = 1.0
        elif prod < 0.0:
            sgn = -1.0
        # F = q |u| [C_L sgn(uc un)(uc n - un e_x) + C_D (uc e_x + un n)] / |u|  (q has one |u|)
        fc = qk * (-cl * sgn * un + cd * uc)  # along e_x
        fn = qk * (cl * sgn * uc + cd * un)  # along n
        fx = fc
        fy = -fn * esz
        fz = fn * esy
        F_out[k, 0] = fx
        F_out[k, 1] = fy
        F_out[k, 2] = fz
        r_out[k, 0] = xq
        r_out[k, 1] = ym
        r_out[k, 2] = zm
        Q[0] += fx
        Q[1] += fy
        Q[2] += fz
        # joint torques: (d r / d th) . F with d r / d th = (0, side d1, d2)
        Q[j_h] += side * dh1 * fy + dh2 * fz
        Q[j_h + 1] += side * dr1 * fy + dr2 * fz
        # moment about the body CoM: r_q x F
        Q[7] += ym * fz - zm * fy
        Q[8] += zm * fx - xq * fz
        Q[9] += xq * fy - ym * fx


@dataclass(frozen=True)
class AeroResult:
    """Aerodynamic load on the robot at one instant.

    Attributes:
        force_body: (3,) total force, body coordinates, N.
        moment_body: (3,) total moment about the body CoM, body coordinates, N m.
        joint_torques: (4,) generalized forces on th_hL, th_rL, th_hR, th_rR, N m.
        strip_forces_body: (2, n, 3) per wing (left, right) and strip, N.
        strip_points_body: (2, n, 3) quarter-chord points, m.
        alpha: (2, n) angles of attack, rad.
    """

    force_body: np.ndarray
    moment_body: np.ndarray
    joint_torques: np.ndarray
    strip_forces_body: np.ndarray
    strip_points_body: np.ndarray
    alpha: np.ndarray

    def force_world(self, R_world_body: np.ndarray) -> np.ndarray:
        """(3,) total force in world coordinates, N."""
        return np.asarray(R_world_body) @ self.force_body


def evaluate_aero(
    wing_angles,
    wing_rates=None,
    fdc_l3c=None,
    fdc_l3c_rate=None,
    v_world=None,
    omega_body=None,
    R_world_body=None,
    wind_world=None,
    params: AerobatParams | None = None,
) -> AeroResult:
    """Evaluate the blade-element model for both wings (Python entry; for tests and studies).

    Args:
        wing_angles: (4,) th_hL, th_rL, th_hR, th_rR, rad (each in its own wing's KS plane).
        wing_rates: (4,) their rates, rad/s (default 0).
        fdc_l3c: (2,) L3c of the left and right wing, m (default nominal).
        fdc_l3c_rate: (2,) their rates, m/s (default 0).
        v_world: (3,) body-CoM velocity, world coordinates, m/s (default 0).
        omega_body: (3,) body angular velocity, body coordinates, rad/s (default 0).
        R_world_body: (3, 3) attitude (default identity).
        wind_world: (3,) wind, world coordinates, m/s (default the parameters' wind).
        params: model parameters.
    """
    p = params or AerobatParams()

    def vec(v, n, default, name):
        a = np.array(default if v is None else v, dtype=float)
        if a.shape != (n,) or not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be {n} finite values, got {np.asarray(v).tolist()}")
        return a

    ang = vec(wing_angles, 4, None, "wing_angles")
    rates = vec(wing_rates, 4, np.zeros(4), "wing_rates")
    l3c = vec(fdc_l3c, 2, [p.linkage.L3c] * 2, "fdc_l3c")
    l3cd = vec(fdc_l3c_rate, 2, np.zeros(2), "fdc_l3c_rate")
    vw = vec(v_world, 3, np.zeros(3), "v_world")
    om = vec(omega_body, 3, np.zeros(3), "omega_body")
    wind = vec(wind_world, 3, p.world.wind_world, "wind_world")
    R = np.eye(3) if R_world_body is None else np.asarray(R_world_body, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ValueError("R_world_body must be a finite (3, 3) rotation matrix")
    g = pack_geometry(p.linkage)
    strips = strip_table(p.aero)
    n = strips.shape[0]
    F = np.zeros((2, n, 3))
    r = np.zeros((2, n, 3))
    al = np.zeros((2, n))
    Q = np.zeros(10)
    v_body = R.T @ vw
    wind_body = R.T @ wind
    for w, side in enumerate((1, -1)):
        aero_wing(
            float(side), ang[2 * w], ang[2 * w + 1], rates[2 * w], rates[2 * w + 1], l3c[w],
            l3cd[w], v_body, om, wind_body, g, strips, p.aero.rho, p.aero.coefficient_scale,
            3 + 2 * w, F[w], r[w], al[w], Q,
        )  # fmt: skip
    return AeroResult(
        force_body=Q[0:3].copy(), moment_body=Q[7:10].copy(), joint_torques=Q[3:7].copy(),
        strip_forces_body=F, strip_points_body=r, alpha=al,
    )  # fmt: skip
