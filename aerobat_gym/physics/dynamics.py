"""The massed 10-DOF subsystem: body on SO(3) plus humerus and radius of each wing [paper eq. 4].

Generalized speeds (10,)  u = [v_world (3), th_hL', th_rL', th_hR', th_rR', omega_body (3)]
with v_world the body-CoM velocity (world coordinates) and omega_body the body angular velocity
(body coordinates); configuration (p_world, th (4), R_world_body).

Derivation (Kane's method, equivalent to the Euler-Lagrange / Lee-Leok-McClamroch SO(3) form
for these quasi-velocities): for every rigid body i with mass m_i, inertia I_i (body coords),
CoM velocity v_i = A_i u + v_i^rheo and angular velocity w_i = W_i u (body coordinates),

    sum_i A_i^T (F_i - m_i a_i) + W_i^T (T_i - I_i alpha_i - w_i x I_i w_i) + Q_ext = 0,

with a_i = A_i u' + (bias), alpha_i = W_i u' + (bias). Hence M(q) u' = f(q, u) with the
mass matrix M = sum_i m_i A_i^T A_i + W_i^T I_i W_i (symmetric positive definite) and the
bias, gravity, spring-damper (docs/model.md §6), aerodynamic (docs/model.md §7) and body-drag
(docs/body_drag.md) terms in f. Forces act by virtual work: a force F (body coordinates) at a
point r on link i adds A_r^T F.

Each wing link turns about an axis parallel to body x (side s = +1 left, -1 right): its angular
velocity is omega_body + s e_x th', its points live in the KS plane at body x = offset_x, with KS
coordinates (p1, p2) -> body (offset_x + chordwise, s p1, p2). L3c (an FDC) moves the elbow, so
radius points have a rheonomic velocity R(th_h)[sin a3, cos a3] L3c'.

The spring-dampers at KS joints 4 and 10 act between the KS joint and the same point of the
massed link, with the reaction on the body at that point: the net generalized force lies only on
the wing coordinates, (d p_m / d th)^T F, and internal forces cancel.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from aerobat_gym.layout import Layout
from aerobat_gym.params import AerobatParams
from aerobat_gym.physics.aero import aero_wing
from aerobat_gym.physics.linkage import (
    G,
)

#: Per-robot mass, inertia, coupling and environment properties of the kernels (one row per
#: robot, so a batch can carry domain-randomized robots). Link inertias are principal moments in
#: the link frame: about body x, about the link's span axis, about the plate normal.
MASS_PROPERTIES = Layout(
    "mass properties",
    [
        ("body_mass", 1, "kg", "body"),
        ("body_ixx", 1, "kg m^2", "body inertia about body x (solid cylinder)"),
        ("body_iyy", 1, "kg m^2", "body inertia about body y"),
        ("body_izz", 1, "kg m^2", "body inertia about body z"),
        ("humerus_mass", 1, "kg", "one humerus"),
        ("humerus_ix", 1, "kg m^2", "humerus inertia about body x"),
        ("humerus_is", 1, "kg m^2", "humerus inertia about its span axis"),
        ("humerus_in", 1, "kg m^2", "humerus inertia about its plate normal"),
        ("humerus_com_along", 1, "m", "humerus CoM from P5 along the humerus frame's first axis"),
        ("humerus_com_across", 1, "m", "humerus CoM from P5 along its second axis"),
        ("radius_mass", 1, "kg", "one radius (carries the distal wing)"),
        ("radius_ix", 1, "kg m^2", "radius inertia about body x"),
        ("radius_is", 1, "kg m^2", "radius inertia about its span axis"),
        ("radius_in", 1, "kg m^2", "radius inertia about its plate normal"),
        ("radius_com", 1, "m", "radius CoM from the elbow along the radius"),
        ("k_joint4", 1, "N/m", "coupling spring at KS joint 4"),
        ("c_joint4", 1, "N s/m", "coupling damper at KS joint 4 (0 with dampers off)"),
        ("k_joint10", 1, "N/m", "coupling spring at KS joint 10"),
        ("c_joint10", 1, "N s/m", "coupling damper at KS joint 10"),
        ("gravity", 1, "m/s^2", "gravitational acceleration"),
        ("rho", 1, "kg/m^3", "air density"),
        ("coefficient_scale", 1, "1", "scale of the aerodynamic coefficients"),
        ("aero_on", 1, "", "1.0: aerodynamics on"),
        ("friction_coefficient", 1, "1", "skin-friction coefficient of the plates"),
        ("springs_on", 1, "", "1.0: spring coupling (the springs carry load)"),
        ("body_cda_axial", 1, "m^2", "body drag area along body x (0: no axial drag)"),
        ("body_cda_y", 1, "m^2", "body side drag area, flow along body y"),
        ("body_cda_z", 1, "m^2", "body side drag area, flow along body z"),
        ("body_drag_stations", 1, "1", "side-drag stations along the body (an integer)"),
        ("body_length", 1, "m", "body length over which the side-drag stations are spread"),
    ],
)
MP = MASS_PROPERTIES.at
MP_SIZE = MASS_PROPERTIES.size

#: index of the first wing coordinate of the left and right wing in u
WING_COL = (3, 5)
NU = 10


def pack_mass_properties(p: AerobatParams) -> np.ndarray:
    """(MP_SIZE,) float64 vector of masses, inertias (principal, link frames), springs, switches."""
    m = p.mass
    mp = np.zeros(MP_SIZE)
    mb, a, L = m.body_mass, m.body_radius, m.body_length
    mp[MP.body_mass] = mb
    mp[MP.body_ixx] = 0.5 * mb * a * a  # solid cylinder about its axis
    mp[MP.body_iyy] = mp[MP.body_izz] = mb * (3 * a * a + L * L) / 12.0
    t = m.plate_thickness

    def plate(mass, chord, span):
        # thin plate: chord along body x, span along the link, thickness along the normal
        return (
            mass * (span**2 + t**2) / 12.0,  # about body x (through the CoM)
            mass * (chord**2 + t**2) / 12.0,  # about the span axis
            mass * (chord**2 + span**2) / 12.0,  # about the plate normal
        )

    mp[MP.humerus_mass] = m.humerus_mass
    mp[MP.humerus_ix], mp[MP.humerus_is], mp[MP.humerus_in] = plate(
        m.humerus_mass, m.humerus_chord, m.humerus_span
    )
    lp = p.linkage
    # humerus CoM in the humerus frame (KS plane, relative to P5): mid-span of the proximal
    # membrane at nominal L3c; the link's mass does not move with the FDC [ours]
    mp[MP.humerus_com_along] = m.humerus_com + lp.L3c * math.sin(lp.alpha3)
    mp[MP.humerus_com_across] = lp.L3c * math.cos(lp.alpha3)
    mp[MP.radius_mass] = m.radius_mass
    mp[MP.radius_ix], mp[MP.radius_is], mp[MP.radius_in] = plate(
        m.radius_mass, m.radius_chord, m.radius_span
    )
    mp[MP.radius_com] = m.radius_com
    c = p.coupling
    mp[MP.k_joint4], mp[MP.k_joint10] = c.k_joint4, c.k_joint10
    mp[MP.c_joint4] = c.c_joint4 if c.dampers else 0.0
    mp[MP.c_joint10] = c.c_joint10 if c.dampers else 0.0
    mp[MP.gravity] = p.world.gravity
    mp[MP.rho] = p.aero.rho
    mp[MP.coefficient_scale] = p.aero.coefficient_scale
    mp[MP.aero_on] = 1.0 if p.aero.enabled else 0.0
    mp[MP.friction_coefficient] = p.aero.friction_coefficient
    # rigid coupling: the wings sit on the KS and the springs carry nothing
    mp[MP.springs_on] = 1.0 if p.coupling.model == "spring" else 0.0
    d = p.body_drag
    mp[MP.body_cda_axial] = d.cda_axial
    mp[MP.body_cda_y] = d.cda_y
    mp[MP.body_cda_z] = d.cda_z
    mp[MP.body_drag_stations] = d.n_stations
    mp[MP.body_length] = m.body_length
    return mp


@njit(cache=True, inline="always")
def _link_inertia_body(Ix, Is, In, side, th, out):
    """Inertia (3, 3) in body coordinates of a link at KS angle th (principal moments given)."""
    c = math.cos(th)
    s = math.sin(th)
    out[0, 0] = Ix
    out[0, 1] = out[0, 2] = out[1, 0] = out[2, 0] = 0.0
    out[1, 1] = Is * c * c + In * s * s
    out[2, 2] = Is * s * s + In * c * c
    out[1, 2] = out[2, 1] = side * c * s * (Is - In)


@njit(cache=True, inline="always")
def _link_mass_inertia(link, side, th_h, th_r, mp, Ib):
    """Mass (kg) of link 0 (humerus) or 1 (radius) of one wing; its inertia (3, 3) in body
    coordinates into Ib (:func:`_link_inertia_body`)."""
    if link == 0:
        _link_inertia_body(mp[MP.humerus_ix], mp[MP.humerus_is], mp[MP.humerus_in], side, th_h,
                           Ib)  # fmt: skip
        return mp[MP.humerus_mass]
    _link_inertia_body(mp[MP.radius_ix], mp[MP.radius_is], mp[MP.radius_in], side, th_r, Ib)
    return mp[MP.radius_mass]


@njit(cache=True)
def wing_links(side, th_h, th_r, w_h, w_r, l3c, l3cd, l3cdd, g, mp, out):
    """Kinematics of the two massed links of one wing, in the KS plane.

    Fills out (2, 10): per link (0 humerus, 1 radius) the CoM (p1, p2) [0:2], d/d th_h [2:4],
    d/d th_r [4:6], CoM rate [6:8] and the velocity-quadratic CoM acceleration [8:10] (all
    KS-plane components, m, m/s, m/s^2).
    """
    s3 = g[G.sin_alpha3]
    c3 = g[G.cos_alpha3]
    ch = math.cos(th_h)
    sh = math.sin(th_h)
    # humerus CoM: P5 + R(th_h) a_h
    hx = ch * mp[MP.humerus_com_along] - sh * mp[MP.humerus_com_across]
    hy = sh * mp[MP.humerus_com_along] + ch * mp[MP.humerus_com_across]
    out[0, 0] = g[G.P5x] + hx
    out[0, 1] = g[G.P5y] + hy
    out[0, 2], out[0, 3] = -hy, hx
    out[0, 4] = out[0, 5] = 0.0
    out[0, 6], out[0, 7] = -hy * w_h, hx * w_h
    out[0, 8], out[0, 9] = -hx * w_h * w_h, -hy * w_h * w_h
    # elbow E - P5 = R(th_h)[L3a + l3c s3, l3c c3]; dE/dl3c = R(th_h)[s3, c3]
    ea = g[G.L3a] + l3c * s3
    eb = l3c * c3
    ex = ch * ea - sh * eb
    ey = sh * ea + ch * eb
    dlx = ch * s3 - sh * c3
    dly = sh * s3 + ch * c3
    rc = mp[MP.radius_com]
    bx = rc * math.cos(th_r)
    by = rc * math.sin(th_r)
    out[1, 0] = g[G.P5x] + ex + bx
    out[1, 1] = g[G.P5y] + ey + by
    out[1, 2], out[1, 3] = -ey, ex
    out[1, 4], out[1, 5] = -by, bx
    out[1, 6] = -ey * w_h - by * w_r + dlx * l3cd
    out[1, 7] = ex * w_h + bx * w_r + dly * l3cd
    # -(E-P5) w_h^2 - b w_r^2 + 2 J dE/dl3c w_h l3c' + dE/dl3c l3c''
    out[1, 8] = -ex * w_h * w_h - bx * w_r * w_r - 2.0 * dly * w_h * l3cd + dlx * l3cdd
    out[1, 9] = -ey * w_h * w_h - by * w_r * w_r + 2.0 * dlx * w_h * l3cd + dly * l3cdd


@njit(cache=True)
def system_com_body(th, l3c, g, mp):
    """(3,) CoM of body and both wings in body coordinates, m.

    Args:
        th: (4,) wing angles th_hL, th_rL, th_hR, th_rR, rad; l3c: (2,) L3c per wing, m.
        g, mp: packed geometry and mass properties.
    """
    links = np.empty((2, 10))
    out = np.zeros(3)
    mtot = mp[MP.body_mass]
    for w in range(2):
        side = 1.0 if w == 0 else -1.0
        wing_links(side, th[2 * w], th[2 * w + 1], 0.0, 0.0, l3c[w], 0.0, 0.0, g, mp, links)
        for link in range(2):
            m = mp[MP.humerus_mass] if link == 0 else mp[MP.radius_mass]
            out[0] += m * g[G.ks_plane_x]
            out[1] += m * side * links[link, 0]
            out[2] += m * links[link, 1]
            mtot += m
    return out / mtot


@njit(cache=True)
def spring_forces(th_h, th_r, w_h, w_r, ks, lens, lensd, g, mp, Qw, F_out):
    """Spring-damper coupling at KS joints 4 and 10 for one wing [docs/model.md §6].

    Worked in the wing's own KS plane, where both wings are alike (mirroring keeps distances
    and dot products), so the side does not enter.

    Args:
        ks: (4,) KS humerus and radius angles th5, th6 (rad) and their rates (rad/s).
        lens, lensd: (4,) FDC lengths (m) and rates (m/s) of this wing.
        Qw: (2,) += generalized forces on th_h, th_r (N m).
        F_out: (2, 2) KS-plane force on the massed link at joint 4 and joint 10 (N).

    Returns the spring potential energy (J).
    """
    a3 = g[G.alpha3]
    s3 = g[G.sin_alpha3]
    c3 = g[G.cos_alpha3]
    l3b, l3c = lens[0], lens[1]
    d3b, d3c = lensd[0], lensd[1]
    th5, th6, w5, w6 = ks[0], ks[1], ks[2], ks[3]
    energy = 0.0
    # joint 4: P5 + R(th - a3)[-l3b, l3c] on the humerus (KS) and on the massed humerus
    for which in range(2):
        th = th5 if which == 0 else th_h
        w = w5 if which == 0 else w_h
        c = math.cos(th - a3)
        s = math.sin(th - a3)
        px = -c * l3b - s * l3c
        py = -s * l3b + c * l3c
        vx = -py * w + (-c * d3b - s * d3c)
        vy = px * w + (-s * d3b + c * d3c)
        if which == 0:
            kx, ky, kvx, kvy = px, py, vx, vy
        else:
            mx, my, mvx, mvy = px, py, vx, vy
    fx = mp[MP.k_joint4] * (kx - mx) + mp[MP.c_joint4] * (kvx - mvx)
    fy = mp[MP.k_joint4] * (ky - my) + mp[MP.c_joint4] * (kvy - mvy)
    energy += 0.5 * mp[MP.k_joint4] * ((kx - mx) ** 2 + (ky - my) ** 2)
    Qw[0] += -my * fx + mx * fy
    F_out[0, 0], F_out[0, 1] = fx, fy
    # joint 10: E(th_h) + R(th_r)[L7b, L7c]; relative to P5
    L7b = g[G.L7b]
    L7c = g[G.L7c]
    for which in range(2):
        thh = th5 if which == 0 else th_h
        thr = th6 if which == 0 else th_r
        wh = w5 if which == 0 else w_h
        wr = w6 if which == 0 else w_r
        ch = math.cos(thh)
        sh = math.sin(thh)
        ea = g[G.L3a] + l3c * s3
        eb = l3c * c3
        ex = ch * ea - sh * eb
        ey = sh * ea + ch * eb
        cr = math.cos(thr)
        sr = math.sin(thr)
        bx = cr * L7b - sr * L7c
        by = sr * L7b + cr * L7c
        vx = -ey * wh - by * wr + (ch * s3 - sh * c3) * d3c
        vy = ex * wh + bx * wr + (sh * s3 + ch * c3) * d3c
        if which == 0:
            kx, ky, kvx, kvy = ex + bx, ey + by, vx, vy
        else:
            mx, my, mvx, mvy = ex + bx, ey + by, vx, vy
            mex, mey, mbx, mby = ex, ey, bx, by
    fx = mp[MP.k_joint10] * (kx - mx) + mp[MP.c_joint10] * (kvx - mvx)
    fy = mp[MP.k_joint10] * (ky - my) + mp[MP.c_joint10] * (kvy - mvy)
    energy += 0.5 * mp[MP.k_joint10] * ((kx - mx) ** 2 + (ky - my) ** 2)
    Qw[0] += -mey * fx + mex * fy
    Qw[1] += -mby * fx + mbx * fy
    F_out[1, 0], F_out[1, 1] = fx, fy
    return energy


@njit(cache=True)
def cholesky_solve(M, b, x):
    """Solve M x = b for symmetric positive definite M (n, n) in place (M is overwritten by its
    Cholesky factor). Returns False if M is not positive definite."""
    n = b.shape[0]
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= M[j, k] * M[j, k]
        if d <= 0.0:
            return False
        d = math.sqrt(d)
        M[j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            acc = M[i, j]
            for k in range(j):
                acc -= M[i, k] * M[j, k]
            M[i, j] = acc * inv
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= M[i, k] * x[k]
        x[i] = acc / M[i, i]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, n):
            acc -= M[k, i] * x[k]
        x[i] = acc / M[i, i]
    return True


@njit(cache=True, inline="always")
def _add_springs(th, thd, ks, lens, lensd, g, mp, Qs, spring_F, f):
    """The coupling springs' generalized forces on the wing coordinates (their reactions
    cancel on the body, docs/model.md §6). Returns their potential energy, J."""
    energy = 0.0
    for w in range(2 if mp[MP.springs_on] != 0.0 else 0):
        jh = WING_COL[w]
        Qs[0] = 0.0
        Qs[1] = 0.0
        energy += spring_forces(th[2 * w], th[2 * w + 1], thd[2 * w], thd[2 * w + 1],
                                ks[w], lens[w], lensd[w], g, mp, Qs, spring_F[w])  # fmt: skip
        f[jh] += Qs[0]
        f[jh + 1] += Qs[1]
    return energy


@njit(cache=True, inline="always")
def _add_aero(v_world, th, thd, R, omega, lens, lensd, wind_world, g, mp, elements, f, ws_I, Qa,
              aero_wc, aero_o, aero_out, inflow_body=None, feather=None, Qf=None):  # fmt: skip
    """The aerodynamic generalized forces (docs/model.md §7) into Qa (NU,) and f.

    ``inflow_body`` (3,): the induced velocity of the wings' disk, body coordinates, m/s
    (docs/inflow.md), added to the air velocity the wings' elements see (not the body's).
    ``feather`` (8,): the plates' feathering angles (rad) and rates (rad/s), th_fhL, th_frL,
    th_fhR, th_frR each (docs/feathering.md); ``Qf`` (4,) receives the aerodynamic moments on
    them (N m). None: rigid plates."""
    v_body = ws_I[1]
    wind_body = ws_I[2]
    for i in range(3):
        v_body[i] = R[0, i] * v_world[0] + R[1, i] * v_world[1] + R[2, i] * v_world[2]
        wind_body[i] = R[0, i] * wind_world[0] + R[1, i] * wind_world[1] + R[2, i] * wind_world[2]
    if inflow_body is not None:
        for i in range(3):
            wind_body[i] += inflow_body[i]
    for w in range(2):
        side = 1.0 if w == 0 else -1.0
        if feather is not None:
            aero_wing(
                side, th[2 * w], th[2 * w + 1], thd[2 * w], thd[2 * w + 1], lens[w, 1],
                lensd[w, 1], v_body, omega, wind_body, g, elements, mp[MP.rho],
                mp[MP.coefficient_scale], mp[MP.friction_coefficient], WING_COL[w], Qa, aero_wc,
                aero_o, aero_out[w], feather[2 * w], feather[2 * w + 1], feather[4 + 2 * w],
                feather[5 + 2 * w], Qf, 2 * w,
            )  # fmt: skip
            continue
        aero_wing(
            side,
            th[2 * w],
            th[2 * w + 1],
            thd[2 * w],
            thd[2 * w + 1],
            lens[w, 1],
            lensd[w, 1],
            v_body,
            omega,
            wind_body,
            g,
            elements,
            mp[MP.rho],
            mp[MP.coefficient_scale],
            mp[MP.friction_coefficient],
            WING_COL[w],
            Qa,
            aero_wc,
            aero_o,
            aero_out[w],
        )
    for i in range(3):
        f[i] += R[i, 0] * Qa[0] + R[i, 1] * Qa[1] + R[i, 2] * Qa[2]
    for j in range(3, 10):
        f[j] += Qa[j]


@njit(cache=True)
def body_drag(v_world, R, omega, wind_world, mp):
    """Parasitic drag of the body (docs/body_drag.md, ``params.BodyDragParams``).

    The axial drag acts on the body axis; the side drag is shared by ``body_drag_stations``
    points at the midpoints of equal slices of the body length (centred on the body CoM), each
    meeting its own crossflow, wind minus (v + omega x r), so a turning body is damped.

    Args:
        v_world: (3,) body-CoM velocity, world, m/s; R: (3, 3) R_world_body;
        omega: (3,) body rates, body coordinates, rad/s; wind_world: (3,) wind, m/s;
        mp: packed mass properties (drag areas, stations, body length, rho).

    Returns:
        (F0, F1, F2, M0, M1, M2): the force in world coordinates (N) and its moment about the
        body CoM in body coordinates (N m), the body's generalized forces on v_world and
        omega_body.
    """
    rho = mp[MP.rho]
    # airflow at the body CoM, body coordinates
    u0 = u1 = u2 = 0.0
    for i in range(3):
        d = wind_world[i] - v_world[i]
        u0 += R[i, 0] * d
        u1 += R[i, 1] * d
        u2 += R[i, 2] * d
    # every point of the axis meets the same axial flow, and an axial force on it has no arm
    Fx = 0.5 * rho * mp[MP.body_cda_axial] * abs(u0) * u0
    Fy = Fz = My = Mz = 0.0
    n = int(mp[MP.body_drag_stations])
    length = mp[MP.body_length]
    cy = 0.5 * rho * mp[MP.body_cda_y] / n
    cz = 0.5 * rho * mp[MP.body_cda_z] / n
    for k in range(n):
        x = length * ((k + 0.5) / n - 0.5)
        # the station at r = (x, 0, 0) moves at v + omega x r = v + (0, w2 x, -w1 x)
        uy = u1 - omega[2] * x
        uz = u2 + omega[1] * x
        s = math.sqrt(uy * uy + uz * uz)
        fy = cy * s * uy
        fz = cz * s * uz
        Fy += fy
        Fz += fz
        # r x F = (0, -x fz, x fy)
        My -= x * fz
        Mz += x * fy
    F0 = R[0, 0] * Fx + R[0, 1] * Fy + R[0, 2] * Fz
    F1 = R[1, 0] * Fx + R[1, 1] * Fy + R[1, 2] * Fz
    F2 = R[2, 0] * Fx + R[2, 1] * Fy + R[2, 2] * Fz
    return F0, F1, F2, 0.0, My, Mz


@njit(cache=True, inline="always")
def _add_body_drag(v_world, R, omega, wind_world, mp, f):
    """The body drag's generalized forces (:func:`body_drag`) into f; nothing when every drag
    area is zero (the default: no body drag, bit for bit)."""
    if mp[MP.body_cda_axial] == 0.0 and mp[MP.body_cda_y] == 0.0 and mp[MP.body_cda_z] == 0.0:
        return
    F0, F1, F2, M0, M1, M2 = body_drag(v_world, R, omega, wind_world, mp)
    f[0] += F0
    f[1] += F1
    f[2] += F2
    f[7] += M0
    f[8] += M1
    f[9] += M2


@njit(cache=True)
def assemble(
    v_world, th, thd, R, omega, ks, lens, lensd, lensdd, wind_world, g, mp, elements, M, f,
    ws_links, ws_A, ws_I, aero_o, Qa, spring_F, aero_wc, aero_out, inflow_body=None,
    feather=None, Qf=None,
):  # fmt: skip
    """Mass matrix M (10, 10) and right-hand side f (10,) of M u' = f.

    Args:
        v_world (3,), th (4,), thd (4,), R (3, 3), omega (3,): massed state.
        ks: (2, 4) per wing (left, right) the KS th5, th6 and their rates.
        lens, lensd, lensdd: (2, 4) per wing the FDC lengths, rates, accelerations.
        wind_world: (3,) wind, m/s.
        g, mp, elements: packed geometry, mass properties, aerodynamic element table
            (:func:`~aerobat_gym.physics.aero.pack_elements`).
        ws_*: scratch arrays; Qa (10,) and spring_F (2, 2, 2) receive the aerodynamic
            generalized forces and the spring forces; aero_o (AO_SIZE,) and aero_wc
            (AERO_WC_SIZE,) are scratch of :func:`~aerobat_gym.physics.aero.aero_wing`;
            aero_out (2, AO_ROWS, n) receives its per-element loads ((2, AO_ROWS, 0) skips
            them).
        inflow_body: (3,) induced velocity the wings see, body coordinates, m/s (None: none).
        feather: (8,) the plates' feathering angles (rad) and rates (rad/s); Qf (4,) receives
            the aerodynamic moments on them, N m (None: rigid plates, docs/feathering.md).

    Returns the spring potential energy, J.
    """
    M[:, :] = 0.0
    f[:] = 0.0
    x0 = g[G.ks_plane_x]
    grav = mp[MP.gravity]
    # body: A = [R^T, 0, 0], W = [0, 0, I]
    mb = mp[MP.body_mass]
    for i in range(3):
        M[i, i] += mb
    M[7, 7] += mp[MP.body_ixx]
    M[8, 8] += mp[MP.body_iyy]
    M[9, 9] += mp[MP.body_izz]
    f[2] += -mb * grav
    # gyroscopic term of the body
    Iw0 = mp[MP.body_ixx] * omega[0]
    Iw1 = mp[MP.body_iyy] * omega[1]
    Iw2 = mp[MP.body_izz] * omega[2]
    f[7] -= omega[1] * Iw2 - omega[2] * Iw1
    f[8] -= omega[2] * Iw0 - omega[0] * Iw2
    f[9] -= omega[0] * Iw1 - omega[1] * Iw0
    # gravity in body coordinates
    gb0 = -grav * R[2, 0]
    gb1 = -grav * R[2, 1]
    gb2 = -grav * R[2, 2]
    Ib = ws_I
    for w in range(2):
        side = 1.0 if w == 0 else -1.0
        jh = WING_COL[w]
        th_h = th[2 * w]
        th_r = th[2 * w + 1]
        w_h = thd[2 * w]
        w_r = thd[2 * w + 1]
        wing_links(side, th_h, th_r, w_h, w_r, lens[w, 1], lensd[w, 1], lensdd[w, 1], g, mp,
                   ws_links)  # fmt: skip
        for link in range(2):  # humerus, then radius
            m = _link_mass_inertia(link, side, th_h, th_r, mp, Ib)
            wj = w_h if link == 0 else w_r
            jown = jh + link
            L = ws_links[link]
            A = ws_A
            rx = x0
            ry = side * L[0]
            rz = L[1]
            # body-frame rate of r and its velocity-quadratic acceleration
            rdx = 0.0
            rdy = side * L[6]
            rdz = L[7]
            bx = 0.0
            by = side * L[8]
            bz = L[9]
            # A (3, 10): [R^T | d r/d th | -[r]x]
            A[:, :] = 0.0
            for i in range(3):
                for j in range(3):
                    A[i, j] = R[j, i]
            A[1, jh] = side * L[2]
            A[2, jh] = L[3]
            A[1, jh + 1] = side * L[4]
            A[2, jh + 1] = L[5]
            A[0, 8] = rz
            A[0, 9] = -ry
            A[1, 7] = -rz
            A[1, 9] = rx
            A[2, 7] = ry
            A[2, 8] = -rx
            # M += m A^T A over the 8 non-zero columns of A (upper triangle)
            cols = (0, 1, 2, jh, jh + 1, 7, 8, 9)
            for ia in range(8):
                a = cols[ia]
                for ib in range(ia, 8):
                    b = cols[ib]
                    M[a, b] += m * (A[0, a] * A[0, b] + A[1, a] * A[1, b] + A[2, a] * A[2, b])
            # angular part: W has I3 at columns 7..9 and side e_x at the link's own column
            # M += W^T I W
            for a in range(3):
                for b in range(a, 3):
                    M[7 + a, 7 + b] += Ib[a, b]
            # own column: (s e_x)^T I (s e_x) = Ixx; cross with omega: s I[0, :]
            M[jown, jown] += Ib[0, 0]
            for a in range(3):
                M[jown, 7 + a] += side * Ib[a, 0]  # upper triangle (jown < 7)
            # bias acceleration of the CoM (body coords):
            # omega x (omega x r) + 2 omega x r_dot + b
            wxr0 = omega[1] * rz - omega[2] * ry
            wxr1 = omega[2] * rx - omega[0] * rz
            wxr2 = omega[0] * ry - omega[1] * rx
            ab0 = omega[1] * wxr2 - omega[2] * wxr1 + 2.0 * (omega[1] * rdz - omega[2] * rdy) + bx
            ab1 = omega[2] * wxr0 - omega[0] * wxr2 + 2.0 * (omega[2] * rdx - omega[0] * rdz) + by
            ab2 = omega[0] * wxr1 - omega[1] * wxr0 + 2.0 * (omega[0] * rdy - omega[1] * rdx) + bz
            # applied minus inertial bias force, body coords
            F0 = m * (gb0 - ab0)
            F1 = m * (gb1 - ab1)
            F2 = m * (gb2 - ab2)
            for ia in range(8):
                a = cols[ia]
                f[a] += A[0, a] * F0 + A[1, a] * F1 + A[2, a] * F2
            # angular: w_i = omega + s e_x wj; bias alpha = omega x (s e_x wj) = s wj (0, w2, -w1)
            wi0 = omega[0] + side * wj
            wi1 = omega[1]
            wi2 = omega[2]
            al1 = side * wj * omega[2]
            al2 = -side * wj * omega[1]
            Iw0 = Ib[0, 0] * wi0 + Ib[0, 1] * wi1 + Ib[0, 2] * wi2
            Iw1 = Ib[1, 0] * wi0 + Ib[1, 1] * wi1 + Ib[1, 2] * wi2
            Iw2 = Ib[2, 0] * wi0 + Ib[2, 1] * wi1 + Ib[2, 2] * wi2
            T0 = -(Ib[0, 1] * al1 + Ib[0, 2] * al2) - (wi1 * Iw2 - wi2 * Iw1)
            T1 = -(Ib[1, 1] * al1 + Ib[1, 2] * al2) - (wi2 * Iw0 - wi0 * Iw2)
            T2 = -(Ib[2, 1] * al1 + Ib[2, 2] * al2) - (wi0 * Iw1 - wi1 * Iw0)
            f[7] += T0
            f[8] += T1
            f[9] += T2
            f[jown] += side * T0
    energy = _add_springs(th, thd, ks, lens, lensd, g, mp, ws_I[0, 0:2], spring_F, f)
    Qa[:] = 0.0
    if Qf is not None:
        Qf[:] = 0.0
    if mp[MP.aero_on] != 0.0:
        _add_aero(v_world, th, thd, R, omega, lens, lensd, wind_world, g, mp, elements, f, ws_I,
                  Qa, aero_wc, aero_o, aero_out, inflow_body, feather, Qf)  # fmt: skip
    _add_body_drag(v_world, R, omega, wind_world, mp, f)
    # symmetrize
    for a in range(NU):
        for b in range(a + 1, NU):
            M[b, a] = M[a, b]
    return energy


@njit(cache=True)
def assemble_body(
    v_world, th, thd, thdd, R, omega, lens, lensd, lensdd, wind_world, g, mp, elements, Mbb, fb,
    f, ws_links, ws_I, aero_o, Qa, aero_wc, aero_out, inflow_body=None, feather=None, Qf=None,
):  # fmt: skip
    """The body rows of M u' = f with the wing motion prescribed (rigid coupling):
    ``Mbb u_b' = fb``, u_b = (v_world, omega_body), from the same model as :func:`assemble`.

    With the wing angles, rates and accelerations given, the body rows are Newton-Euler for
    the whole robot: Mbb = [[m I, -R [s]x], [[s]x R^T, J]] with m the total mass, s the first
    mass moment about the body CoM and J the body's and links' inertia about it (body
    coordinates), and fb the applied forces less the links' bias accelerations, the wings'
    angular accelerations included (``fb = f_b - M_bw th''`` of the full system). It needs
    none of the wing rows, so it costs about three quarters of :func:`assemble`
    (docs/benchmarks.md, "Found back").

    Args:
        v_world (3,), th (4,), thd (4,), thdd (4,): body-CoM velocity (m/s) and the wing
            angles, rates and accelerations th_hL, th_rL, th_hR, th_rR (rad, /s, /s^2).
        R (3, 3), omega (3,): R_world_body and the body rates, rad/s.
        lens, lensd, lensdd: (2, 4) per wing the FDC lengths (m), rates (m/s) and
            accelerations (m/s^2); L3c moves the radius' CoM along the humerus.
        wind_world (3,), g, mp, elements: as :func:`assemble`.
        Mbb (6, 6), fb (6,): outputs. f (NU,): scratch (the aerodynamic and drag forces on
            every coordinate). ws_links, ws_I, aero_o, Qa, aero_wc, aero_out, inflow_body,
            feather, Qf: as :func:`assemble` (Qa receives the aerodynamic generalized forces).
    """
    f[:] = 0.0
    # the loads, as in assemble: aerodynamics on every coordinate, then the body drag
    Qa[:] = 0.0
    if Qf is not None:
        Qf[:] = 0.0
    if mp[MP.aero_on] != 0.0:
        _add_aero(v_world, th, thd, R, omega, lens, lensd, wind_world, g, mp, elements, f, ws_I,
                  Qa, aero_wc, aero_o, aero_out, inflow_body, feather, Qf)  # fmt: skip
    _add_body_drag(v_world, R, omega, wind_world, mp, f)
    x0 = g[G.ks_plane_x]
    grav = mp[MP.gravity]
    mb = mp[MP.body_mass]
    gb0 = -grav * R[2, 0]
    gb1 = -grav * R[2, 1]
    gb2 = -grav * R[2, 2]
    # body: its gyroscopic moment (its weight is added in world coordinates at the end)
    mtot = mb
    F0 = F1 = F2 = 0.0  # sum of the links' applied-minus-inertial forces, body coordinates
    s0 = s1 = s2 = 0.0  # first mass moment of the links about the body CoM
    J00 = mp[MP.body_ixx]
    J11 = mp[MP.body_iyy]
    J22 = mp[MP.body_izz]
    J01 = J02 = J12 = 0.0
    T0 = -(omega[1] * J22 * omega[2] - omega[2] * J11 * omega[1])
    T1 = -(omega[2] * J00 * omega[0] - omega[0] * J22 * omega[2])
    T2 = -(omega[0] * J11 * omega[1] - omega[1] * J00 * omega[0])
    Ib = ws_I
    for w in range(2):
        side = 1.0 if w == 0 else -1.0
        th_h = th[2 * w]
        th_r = th[2 * w + 1]
        w_h = thd[2 * w]
        w_r = thd[2 * w + 1]
        a_h = thdd[2 * w]
        a_r = thdd[2 * w + 1]
        wing_links(side, th_h, th_r, w_h, w_r, lens[w, 1], lensd[w, 1], lensdd[w, 1], g, mp,
                   ws_links)  # fmt: skip
        for link in range(2):  # humerus, then radius
            m = _link_mass_inertia(link, side, th_h, th_r, mp, Ib)
            wj = w_h if link == 0 else w_r
            aj = a_h if link == 0 else a_r
            L = ws_links[link]
            rx = x0
            ry = side * L[0]
            rz = L[1]
            rdy = side * L[6]
            rdz = L[7]
            # CoM acceleration relative to the body, body coordinates: the velocity-quadratic
            # part (with L3c'', which moves the elbow: wing_links' L[8:10]) and the wings'
            # angular accelerations
            by = side * L[8] + side * L[2] * a_h + side * L[4] * a_r
            bz = L[9] + L[3] * a_h + L[5] * a_r
            wxr0 = omega[1] * rz - omega[2] * ry
            wxr1 = omega[2] * rx - omega[0] * rz
            wxr2 = omega[0] * ry - omega[1] * rx
            ab0 = omega[1] * wxr2 - omega[2] * wxr1 + 2.0 * (omega[1] * rdz - omega[2] * rdy)
            ab1 = omega[2] * wxr0 - omega[0] * wxr2 + 2.0 * (-omega[0] * rdz) + by
            ab2 = omega[0] * wxr1 - omega[1] * wxr0 + 2.0 * (omega[0] * rdy) + bz
            Fl0 = m * (gb0 - ab0)
            Fl1 = m * (gb1 - ab1)
            Fl2 = m * (gb2 - ab2)
            F0 += Fl0
            F1 += Fl1
            F2 += Fl2
            # moment of the link's force about the body CoM: r x F
            T0 += ry * Fl2 - rz * Fl1
            T1 += rz * Fl0 - rx * Fl2
            T2 += rx * Fl1 - ry * Fl0
            # the link's rotation: omega + s e_x wj, angular acceleration s e_x aj plus the
            # bias omega x (s e_x wj) = s wj (0, w2, -w1)
            wi0 = omega[0] + side * wj
            wi1 = omega[1]
            wi2 = omega[2]
            al0 = side * aj
            al1 = side * wj * omega[2]
            al2 = -side * wj * omega[1]
            Iw0 = Ib[0, 0] * wi0 + Ib[0, 1] * wi1 + Ib[0, 2] * wi2
            Iw1 = Ib[1, 0] * wi0 + Ib[1, 1] * wi1 + Ib[1, 2] * wi2
            Iw2 = Ib[2, 0] * wi0 + Ib[2, 1] * wi1 + Ib[2, 2] * wi2
            T0 -= Ib[0, 0] * al0 + Ib[0, 1] * al1 + Ib[0, 2] * al2 + (wi1 * Iw2 - wi2 * Iw1)
            T1 -= Ib[1, 0] * al0 + Ib[1, 1] * al1 + Ib[1, 2] * al2 + (wi2 * Iw0 - wi0 * Iw2)
            T2 -= Ib[2, 0] * al0 + Ib[2, 1] * al1 + Ib[2, 2] * al2 + (wi0 * Iw1 - wi1 * Iw0)
            # mass properties about the body CoM: m, m r, m (|r|^2 I - r r^T) + I_link
            mtot += m
            s0 += m * rx
            s1 += m * ry
            s2 += m * rz
            J00 += m * (ry * ry + rz * rz) + Ib[0, 0]
            J11 += m * (rx * rx + rz * rz) + Ib[1, 1]
            J22 += m * (rx * rx + ry * ry) + Ib[2, 2]
            J01 += -m * rx * ry + Ib[0, 1]
            J02 += -m * rx * rz + Ib[0, 2]
            J12 += -m * ry * rz + Ib[1, 2]
    # Mbb: [[m I, -R [s]x], [[s]x R^T, J]]; -R [s]x = R [[0, s2, -s1], [-s2, 0, s0], [s1, -s0, 0]]
    for i in range(3):
        for j in range(3):
            Mbb[i, j] = mtot if i == j else 0.0
        c0 = -R[i, 1] * s2 + R[i, 2] * s1
        c1 = R[i, 0] * s2 - R[i, 2] * s0
        c2 = -R[i, 0] * s1 + R[i, 1] * s0
        Mbb[i, 3] = Mbb[3, i] = c0
        Mbb[i, 4] = Mbb[4, i] = c1
        Mbb[i, 5] = Mbb[5, i] = c2
    Mbb[3, 3] = J00
    Mbb[4, 4] = J11
    Mbb[5, 5] = J22
    Mbb[3, 4] = Mbb[4, 3] = J01
    Mbb[3, 5] = Mbb[5, 3] = J02
    Mbb[4, 5] = Mbb[5, 4] = J12
    # fb: the forces in world coordinates (v rows), the moments in body coordinates
    for i in range(3):
        fb[i] = f[i] + R[i, 0] * F0 + R[i, 1] * F1 + R[i, 2] * F2
    fb[2] -= mb * grav
    fb[3] = f[7] + T0
    fb[4] = f[8] + T1
    fb[5] = f[9] + T2


@njit(cache=True)
def energetics(p_world, v_world, th, thd, R, omega, ks, lens, lensd, g, mp, out, links, Ib):
    """Momenta and energies of the massed system, written to out (8,).

    out[0:3] linear momentum (world, kg m/s); out[3:6] angular momentum about the system CoM
    (world, kg m^2/s); out[6] kinetic energy (J); out[7] potential energy, gravity plus springs
    (J). ``ks`` (2, 4) gives the KS angles and rates (for the springs); links (2, 10) and
    Ib (3, 3) are scratch (no allocation).

    With d_i the body-CoM-relative position of body i (world) and D = sum m_i d_i / m, the
    angular momentum about the system CoM is sum m_i (d_i - D) x v_i + R I_i w_i
    = sum m_i d_i x v_i - D x P + sum R I_i w_i (relative positions: no cancellation of the
    world position).
    """
    x0 = g[G.ks_plane_x]
    grav = mp[MP.gravity]
    mb = mp[MP.body_mass]
    mtot = mb
    P0, P1, P2 = mb * v_world[0], mb * v_world[1], mb * v_world[2]
    D0 = D1 = D2 = 0.0  # sum m_i d_i
    S0 = S1 = S2 = 0.0  # sum m_i d_i x v_i
    # body: its own spin R I w
    Iw0 = mp[MP.body_ixx] * omega[0]
    Iw1 = mp[MP.body_iyy] * omega[1]
    Iw2 = mp[MP.body_izz] * omega[2]
    H0 = R[0, 0] * Iw0 + R[0, 1] * Iw1 + R[0, 2] * Iw2
    H1 = R[1, 0] * Iw0 + R[1, 1] * Iw1 + R[1, 2] * Iw2
    H2 = R[2, 0] * Iw0 + R[2, 1] * Iw1 + R[2, 2] * Iw2
    vv = v_world[0] * v_world[0] + v_world[1] * v_world[1] + v_world[2] * v_world[2]
    kin = 0.5 * (mb * vv + (omega[0] * Iw0 + omega[1] * Iw1 + omega[2] * Iw2))
    pot = mb * grav * p_world[2]
    for w in range(2):
        side = 1.0 if w == 0 else -1.0
        wing_links(side, th[2 * w], th[2 * w + 1], thd[2 * w], thd[2 * w + 1], lens[w, 1],
                   lensd[w, 1], 0.0, g, mp, links)  # fmt: skip
        for link in range(2):
            if link == 0:
                m = mp[MP.humerus_mass]
                _link_inertia_body(
                    mp[MP.humerus_ix], mp[MP.humerus_is], mp[MP.humerus_in], side, th[2 * w], Ib
                )
                wj = thd[2 * w]
            else:
                m = mp[MP.radius_mass]
                _link_inertia_body(
                    mp[MP.radius_ix], mp[MP.radius_is], mp[MP.radius_in], side, th[2 * w + 1], Ib
                )
                wj = thd[2 * w + 1]
            L = links[link]
            r0, r1, r2 = x0, side * L[0], L[1]
            # body-frame velocity of the link CoM: omega x r + r_dot
            b0 = omega[1] * r2 - omega[2] * r1
            b1 = omega[2] * r0 - omega[0] * r2 + side * L[6]
            b2 = omega[0] * r1 - omega[1] * r0 + L[7]
            # world: d = R r, v = v_body_com + R b
            d0 = R[0, 0] * r0 + R[0, 1] * r1 + R[0, 2] * r2
            d1 = R[1, 0] * r0 + R[1, 1] * r1 + R[1, 2] * r2
            d2 = R[2, 0] * r0 + R[2, 1] * r1 + R[2, 2] * r2
            u0 = v_world[0] + (R[0, 0] * b0 + R[0, 1] * b1 + R[0, 2] * b2)
            u1 = v_world[1] + (R[1, 0] * b0 + R[1, 1] * b1 + R[1, 2] * b2)
            u2 = v_world[2] + (R[2, 0] * b0 + R[2, 1] * b1 + R[2, 2] * b2)
            # angular velocity omega + s e_x w_j, its spin I w and R I w
            wi0 = omega[0] + side * wj
            wi1 = omega[1]
            wi2 = omega[2]
            J0 = Ib[0, 0] * wi0 + Ib[0, 1] * wi1 + Ib[0, 2] * wi2
            J1 = Ib[1, 0] * wi0 + Ib[1, 1] * wi1 + Ib[1, 2] * wi2
            J2 = Ib[2, 0] * wi0 + Ib[2, 1] * wi1 + Ib[2, 2] * wi2
            H0 += R[0, 0] * J0 + R[0, 1] * J1 + R[0, 2] * J2
            H1 += R[1, 0] * J0 + R[1, 1] * J1 + R[1, 2] * J2
            H2 += R[2, 0] * J0 + R[2, 1] * J1 + R[2, 2] * J2
            mtot += m
            P0 += m * u0
            P1 += m * u1
            P2 += m * u2
            D0 += m * d0
            D1 += m * d1
            D2 += m * d2
            S0 += m * (d1 * u2 - d2 * u1)
            S1 += m * (d2 * u0 - d0 * u2)
            S2 += m * (d0 * u1 - d1 * u0)
            kin += 0.5 * (m * (u0 * u0 + u1 * u1 + u2 * u2) + (wi0 * J0 + wi1 * J1 + wi2 * J2))
            pot += m * grav * (p_world[2] + d2)
    D0 /= mtot
    D1 /= mtot
    D2 /= mtot
    # the springs' forces are scratch here; the links' block is free after the loop above and
    # its C-contiguous (2, 2) view keeps spring_forces at the one specialization assemble uses
    Qs = Ib[0, 0:2]
    Fs = links[0, 0:4].reshape(2, 2)
    for w in range(2):
        pot += spring_forces(th[2 * w], th[2 * w + 1], thd[2 * w], thd[2 * w + 1], ks[w],
                             lens[w], lensd[w], g, mp, Qs, Fs)  # fmt: skip
    out[0], out[1], out[2] = P0, P1, P2
    out[3] = S0 - (D1 * P2 - D2 * P1) + H0
    out[4] = S1 - (D2 * P0 - D0 * P2) + H1
    out[5] = S2 - (D0 * P1 - D1 * P0) + H2
    out[6] = kin
    out[7] = pot
