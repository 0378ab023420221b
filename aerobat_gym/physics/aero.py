"""Quasi-steady blade-element aerodynamics of the four wing segments [paper eq. 5].

The model is docs/model.md §7 and §10; the plates as built are docs/wing_geometry.md.

Each wing has a proximal segment (membrane on the humerus) and a distal segment (on the
radius). Each segment is cut into spanwise strips and each strip into chordwise elements (the
paper's Fig. 4 loads "spanwise and chordwise strip elements"). For element e, with u the
airflow relative to its centre (wind minus point velocity) and the spanwise component of u
removed, u_n = u . n along the plate normal and u_c = u . e_x along the chord:

    alpha = atan2(|u_n|, |u_c|)                        in [0, pi/2]
    F_n   = 1/2 rho |u|^2 C_N(alpha) c_e ds sgn(u_n)   along the normal n
    F_c   = 1/2 rho |u| u_c (C_F + C_D0) c_e ds        along the chord e_x (friction, profile)
    C_N   = C_L(alpha) cos(alpha) + C_D(alpha) sin(alpha)

with Dickinson's C_L and C_D. His robofly data are essentially a force normal to the plate, so
the resultant of his lift and drag is taken along the normal; the chordwise part of that
resultant (C_D cos - C_L sin, which flips sign across alpha = 90 deg) is dropped, because in
hover every strip sits at alpha = 90 deg (the stroke is perpendicular to the chord) and that
flip made any pitch rate or surge switch on a finite force along the motion. Both parts are
continuous in u and odd in their own flow component. Below ``ALPHA_RAMP`` the normal
coefficient is ramped linearly to zero: an edge-on plate carries no normal force (the fit's
C_L(0) = 0.027 is a fitting offset and would make F_n jump where u_n changes sign).

Centre of pressure (Rayleigh's flat plate in separated flow, Lord Rayleigh, "On the resistance
of fluids", Phil. Mag. 1876; see Lamb, Hydrodynamics, §77): measured from the edge that meets
the chordwise flow,

    x_cp / c = 1/2 - (3/4) cos(alpha) / (4 + pi sin(alpha)),

5/16 of the chord at alpha = 0 and the mid-chord at alpha = 90 deg, so it is continuous when
the chordwise flow reverses (the edge meeting the flow flips exactly where the offset from the
mid-chord vanishes). Each element acts at its own centre shifted by the strip's offset
(x_cp - c/2) for its own alpha, so that a uniform flow reproduces the whole plate's centre of
pressure for any element count, and a pitch rate, which makes u_n vary along the chord, loads
the elements unevenly (pitch damping).

Flow from behind (u_c > 0: the chordwise flow meets the trailing edge first) has two models
(``AeroParams.reverse_flow``, docs/wing_geometry.md). ``"symmetric"``: the flat plate above,
the same both ways. ``"spar_led"``: a membrane held by a spar along its leading edge, whose free
trailing edge now leads and luffs: only the fraction

    eta = 1 - (1 - eta0) 4 cos(alpha) / (4 + pi sin(alpha))      (eta0 at alpha = 0, 1 at 90 deg)

of the chord next to the spar carries load, F_n is scaled by eta, and Rayleigh's centre of
pressure is taken on that part, eta c (1 - x_cp / c) behind the leading edge. At alpha = 90 deg
(where u_c changes sign) eta = 1, so the force and its point are continuous.

The profile drag of membrane and spars beyond skin friction, C_D0
(``AeroParams.profile_drag_coefficient``), adds to C_F along the chord: a chordwise term, so it
does not count again what C_N (the plate's pressure load, its own drag at 90 deg included)
carries along the normal.

Forces are mapped to generalized forces by virtual work at the point of action,
B_a = d p_a / d v_d.

The compiled element loop evaluates alpha and C_N(alpha) by polynomials that equal libm's atan2
and the sin/cos formula to round-off (``ATAN_POLY``, ``CN_POLY``) and works on blocks of a fixed
stride, so that it compiles to SIMD code; the Python functions below (:func:`normal_coefficient`
...) keep the formulas.

Geometry in the KS plane (left wing, mirrored for the right, see :mod:`.linkage`):
humerus elements lie along e_h = (cos th_h, sin th_h) from P5 + R(th_h)[L3c sin a3, L3c cos a3];
radius elements along e_r = (cos th_r, sin th_r) from the elbow E. Chordwise positions are body
x measured from the wing line (the KS plane, at body x = ``AerobatParams.ks_plane_x``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from aerobat_gym.layout import Layout
from aerobat_gym.params import AerobatParams, AeroParams
from aerobat_gym.physics.linkage import (
    G,
    pack_geometry,
)

DEG = math.pi / 180.0
# Dickinson's translational fits [docs/model.md §7, Sane & Dickinson 2002], alpha in degrees inside
_CL0, _CL1, _CL_W, _CL_PH = 0.225, 1.58, 2.13, -7.20 * DEG
_CD0, _CD1, _CD_W, _CD_PH = 1.92, 1.55, 2.04, -9.82 * DEG
#: Below this angle of attack the normal coefficient falls linearly to 0 at alpha = 0, rad [ours]
ALPHA_RAMP = 2.0 * DEG

#: Columns of :func:`element_table`: one row per chordwise element of one wing.
ELEMENT_TABLE = Layout(
    "element table",
    [
        ("segment", 1, "", "0 proximal (humerus), 1 distal (radius)"),
        ("span_position", 1, "m", "distance of the strip's centre along its segment"),
        ("strip_width", 1, "m", "spanwise width of the strip"),
        ("chord_position", 1, "m", "element centre, body x from the KS plane"),
        ("chord", 1, "m", "chord of the strip"),
        ("chordwise_width", 1, "m", "chordwise width of the element"),
        ("profile_drag", 1, "", "profile drag coefficient C_D0 beyond friction, along the chord"),
        ("reverse_loss", 1, "", "1 - eta0: luffed fraction of a spar-led chord at alpha -> 0"),
    ],
)
E = ELEMENT_TABLE.at
ELEMENT_COLS = ELEMENT_TABLE.size


def lift_coefficient(alpha):
    """Dickinson's C_L(alpha); alpha in radians (scalar or array), valid on [0, pi/2]."""
    a = np.asarray(alpha, dtype=float)
    return _CL0 + _CL1 * np.sin(_CL_W * a + _CL_PH)


def drag_coefficient(alpha):
    """Dickinson's C_D(alpha); alpha in radians (scalar or array), valid on [0, pi/2]."""
    a = np.asarray(alpha, dtype=float)
    return _CD0 - _CD1 * np.cos(_CD_W * a + _CD_PH)


def normal_coefficient(alpha):
    """C_N(alpha) = C_L cos(alpha) + C_D sin(alpha), ramped to 0 below :data:`ALPHA_RAMP`;
    alpha in radians on [0, pi/2] (scalar or array)."""
    a = np.asarray(alpha, dtype=float)
    full = lift_coefficient(a) * np.cos(a) + drag_coefficient(a) * np.sin(a)
    ar = ALPHA_RAMP
    at_ramp = float(lift_coefficient(ar) * math.cos(ar) + drag_coefficient(ar) * math.sin(ar))
    return np.where(a < ar, at_ramp * a / ar, full)


def centre_of_pressure(alpha):
    """Rayleigh's x_cp / c from the edge meeting the chordwise flow; alpha in radians on
    [0, pi/2] (scalar or array). 5/16 at alpha = 0, 1/2 at alpha = pi/2."""
    a = np.asarray(alpha, dtype=float)
    return 0.5 - 0.75 * np.cos(a) / (4.0 + math.pi * np.sin(a))


def spar_led_fraction(alpha, loaded_fraction):
    """eta, the loaded fraction of a spar-led chord in flow from behind (``"spar_led"``):
    1 - (1 - eta0) 4 cos(alpha) / (4 + pi sin(alpha)); alpha in radians on [0, pi/2] (scalar or
    array), eta0 = ``loaded_fraction`` in [0, 1]. eta0 at alpha = 0, 1 at alpha = pi/2."""
    a = np.asarray(alpha, dtype=float)
    return 1.0 - (1.0 - loaded_fraction) * 4.0 * np.cos(a) / (4.0 + math.pi * np.sin(a))


def planform_segments(ap: AeroParams):
    """Per segment (proximal, distal): span stations y (m) and edges x_front, x_rear (m, body x
    from the wing line) of the chosen planform. On the paper planform the bone (the link line,
    x = 0) sits ``plate_chord_ahead`` of the chord behind the leading edge (x_front)."""
    if ap.planform == "paper":
        front = ap.plate_chord_ahead * ap.plate_chord
        rear = front - ap.plate_chord
        return (
            ((0.0, ap.humerus_plate_span), (front, front), (rear, rear)),
            ((0.0, ap.radius_plate_span), (front, front), (rear, rear)),
        )
    return (
        (ap.proximal_y, ap.proximal_x_front, ap.proximal_x_rear),
        (ap.distal_y, ap.distal_x_front, ap.distal_x_rear),
    )


def element_table(ap: AeroParams) -> np.ndarray:
    """(n_strips * n_chordwise, ELEMENT_COLS) element layout of one wing, strips in span order
    (proximal first), the elements of a strip from the rear edge forward.

    Columns (:data:`ELEMENT_TABLE`): segment (0 proximal, 1 distal), spanwise centre y (m),
    strip width ds (m), body-x of the element centre from the wing line (m), the strip's chord
    c (m, for the centre of pressure), the element's chordwise width c / n_chordwise (m), the
    profile drag coefficient C_D0 and the reverse-flow loss 1 - eta0 (0 for the symmetric
    plate). Strips are of equal width; chord and edges are the planform interpolated at the
    strip centre.
    """
    rows = []
    nc = ap.n_chordwise
    cd0 = float(ap.profile_drag_coefficient)
    loss = 1.0 - float(ap.reverse_flow_loaded_fraction) if ap.reverse_flow == "spar_led" else 0.0
    for seg, (n, (ys, xf, xr)) in enumerate(
        zip((ap.n_strips_proximal, ap.n_strips_distal), planform_segments(ap), strict=True)
    ):
        ds = ys[-1] / n
        for k in range(n):
            y = (k + 0.5) * ds
            f = float(np.interp(y, ys, xf))
            r = float(np.interp(y, ys, xr))
            c = f - r
            for e in range(nc):
                rows.append((seg, y, ds, r + (e + 0.5) * c / nc, c, c / nc, cd0, loss))
    return np.array(rows, dtype=float)


def feather_inertia(ap: AeroParams) -> tuple[float, float]:
    """Apparent (air) inertia of the humerus and radius plates about their bones, kg m^2
    (docs/feathering.md): per strip pi rho (c/2)^4 (1/8 + a^2) ds, a plate of chord c pitching
    about the bone a semichords from its mid-chord (Theodorsen's apparent mass; 9 pi rho c^4 ds
    / 128 with the bone at the leading edge), summed over the strips of each plate."""
    t = element_table(ap)
    out = [0.0, 0.0]
    nc = ap.n_chordwise
    for first in range(0, t.shape[0], nc):
        row = t[first]
        c = row[E.chord]
        mid = float(np.mean(t[first : first + nc, E.chord_position]))
        a = mid / (0.5 * c) if c > 0.0 else 0.0
        out[int(row[E.segment])] += (
            math.pi * ap.rho * (0.5 * c) ** 4 * (0.125 + a * a) * row[E.strip_width]
        )
    return out[0], out[1]


# --- kernel ------------------------------------------------------------------------------------
# The element loop has no library calls, so that numba compiles it to SIMD code (numba ships no
# vector math library): atan2 and Dickinson's sin/cos are polynomials accurate to round-off
# (tools/aero_polynomials.py made them; tests/test_aero.py checks them against libm). Before
# this, libm's atan2, sin and cos (five calls per element) were 75 % of the kernel's time.

#: atan(u) / u as a polynomial in u^2 on |u| <= tan(pi/8): max error 6e-17 against atan.
ATAN_POLY = (
    1.0, -0.3333333333332844, 0.1999999999885511, -0.14285714180976467, 0.11111106180455946,
    -0.09090773074808414, 0.07689953496306857, -0.06640233930429408, 0.056883492268090106,
    -0.04348052215716462, 0.021135373157693246,
)  # fmt: skip
#: C_N(alpha) on [ALPHA_RAMP, pi/2] as a polynomial in z = (2 alpha - hi - lo) / (hi - lo):
#: max error 8e-16 against the libm formula (C_N from 0.19 to 3.46).
CN_POLY = (
    2.518729347158729, 1.6538592149784066, -0.7605730219356047, 0.07428665024022706,
    0.061403241855260894, -0.09037489028923018, -0.012402754387533231, 0.015477339514325056,
    0.0019740361191818564, -0.0014192635485932954, -0.000173357896216196,
    8.301132613037482e-05, 9.535935325676622e-06, -3.368831147976526e-06,
    -3.6109897730024773e-07, 1.0031486104263668e-07, 9.984732716758716e-09,
    -2.2779263392371844e-09, -1.9564558774359728e-10, 3.8143691676310916e-11,
)  # fmt: skip
_CN_SCALE = 2.0 / (0.5 * math.pi - ALPHA_RAMP)
_CN_SHIFT = -(0.5 * math.pi + ALPHA_RAMP) / (0.5 * math.pi - ALPHA_RAMP)
_TAN_PI8 = math.tan(math.pi / 8.0)
#: C_N at the ramp, from the libm formula.
_CN_AT_RAMP = float(normal_coefficient(ALPHA_RAMP))

# The kernel's element table is cut into blocks of at most EL_BLOCK elements, each block one
# contiguous row of EL_ROWS quantities at a fixed stride EL_BLOCK (and its element count last):
# with a stride known at compile time LLVM proves that the rows do not overlap and vectorizes
# the element loop without per-row views (which cost more than the loop).
#: Rows of a block of the kernel's element table (:func:`pack_elements`), each EL_BLOCK long.
ELEMENT_ROWS = Layout(
    "element rows",
    [
        ("proximal", 1, "", "1.0 for a proximal element"),
        ("span_position", 1, "m", "distance along the segment"),
        ("chord_position", 1, "m", "element centre, body x from the KS plane"),
        ("chord", 1, "m", "chord of the strip"),
        ("chordwise_width", 1, "m", "chordwise width of the element"),
        ("strip_width", 1, "m", "spanwise width of the strip"),
        ("profile_drag", 1, "", "profile drag coefficient C_D0 beyond friction"),
        # the spar-led loss per unit of Rayleigh's offset w = 0.75 c u_c / (4 |u| + pi |u_n|):
        # (1 - eta0) 4 cos / (4 + pi sin) = loss_per_offset * w, one division for both
        ("loss_per_offset", 1, "1/m", "(1 - eta0) 16 / (3 c), 0 for the symmetric plate"),
    ],
)
EL = ELEMENT_ROWS.at
EL_ROWS = ELEMENT_ROWS.size
EL_BLOCK = 128
EL_COUNT = EL_ROWS * EL_BLOCK  # column of a block's element count
#: Per-element outputs of the kernel, a block at a time, each row at stride EL_BLOCK.
AERO_OUT = Layout(
    "aero outputs",
    [
        ("force_x", 1, "N", "element force, body x"),
        ("force_y", 1, "N", "element force, body y"),
        ("force_z", 1, "N", "element force, body z"),
        ("point_x", 1, "m", "its point of application (centre of pressure), body x"),
        ("point_y", 1, "m", "body y"),
        ("point_z", 1, "m", "body z"),
        ("q_humerus", 1, "N m", "its generalized force on the humerus angle"),
        ("q_radius", 1, "N m", "its generalized force on the radius angle"),
        ("alpha", 1, "rad", "angle of attack, folded into [0, pi/2]"),
        ("q_feather", 1, "N m", "its generalized force on its plate's feathering angle"),
    ],
)
AO = AERO_OUT.at
AO_ROWS = AERO_OUT.size
AO_SIZE = AO_ROWS * EL_BLOCK


def pack_elements(ap: AeroParams) -> np.ndarray:
    """(n_blocks, EL_COUNT + 1) element table of the kernel (:func:`element_table` in blocks of
    EL_BLOCK elements): per block, at stride EL_BLOCK, 1.0 for a proximal element, span
    position y, chordwise centre x, chord, chordwise width, strip width (m), then the number of
    elements of the block (the profile drag coefficient and the spar-led loss per unit offset
    (1 - eta0) 16 / (3 c), 1/m, follow the strip width)."""
    t = element_table(ap)
    n = t.shape[0]
    blocks = -(-n // EL_BLOCK)
    out = np.zeros((blocks, EL_COUNT + 1))
    for j in range(blocks):
        rows = t[j * EL_BLOCK : (j + 1) * EL_BLOCK]
        m = rows.shape[0]
        for r, col in (
            (EL.proximal, None),
            (EL.span_position, E.span_position),
            (EL.chord_position, E.chord_position),
            (EL.chord, E.chord),
            (EL.chordwise_width, E.chordwise_width),
            (EL.strip_width, E.strip_width),
            (EL.profile_drag, E.profile_drag),
            (EL.loss_per_offset, None),
        ):
            if r == EL.proximal:
                values = rows[:, E.segment] == 0.0
            elif r == EL.loss_per_offset:
                chord = rows[:, E.chord]
                safe = np.where(chord > 0.0, chord, 1.0)
                values = np.where(chord > 0.0, rows[:, E.reverse_loss] * 16.0 / (3.0 * safe), 0.0)
            else:
                values = rows[:, col]
            out[j, r * EL_BLOCK : r * EL_BLOCK + m] = values
        out[j, EL_COUNT] = m
    return out


def element_count(el: np.ndarray) -> int:
    """Elements per wing in a :func:`pack_elements` table."""
    return int(el[:, EL_COUNT].sum())


@njit(cache=True, inline="always")
def _atan2_positive(y, x):
    """atan2(y, x) for y, x >= 0 (0 for both zero), rad: reduced to |u| <= tan(pi/8) with
    atan(u) = pi/4 + atan((t - 1) / (t + 1)) and atan(t) = pi/2 - atan(1 / t)."""
    big = max(y, x)
    small = min(y, x)
    mid = small > _TAN_PI8 * big
    num = small - big if mid else small
    den = small + big if mid else big
    u = num / (den if den > 0.0 else 1.0)
    w = u * u
    c = ATAN_POLY
    p = c[10]
    p = p * w + c[9]
    p = p * w + c[8]
    p = p * w + c[7]
    p = p * w + c[6]
    p = p * w + c[5]
    p = p * w + c[4]
    p = p * w + c[3]
    p = p * w + c[2]
    p = p * w + c[1]
    p = p * w + c[0]
    t = u * p + (0.25 * math.pi if mid else 0.0)
    return 0.5 * math.pi - t if y > x else t


@njit(cache=True, inline="always")
def _normal_coefficient(a):
    """C_N(alpha) of :func:`normal_coefficient` for alpha in [0, pi/2] rad (polynomial)."""
    if a < ALPHA_RAMP:
        return _CN_AT_RAMP * a / ALPHA_RAMP
    z = a * _CN_SCALE + _CN_SHIFT
    c = CN_POLY
    p = c[19]
    p = p * z + c[18]
    p = p * z + c[17]
    p = p * z + c[16]
    p = p * z + c[15]
    p = p * z + c[14]
    p = p * z + c[13]
    p = p * z + c[12]
    p = p * z + c[11]
    p = p * z + c[10]
    p = p * z + c[9]
    p = p * z + c[8]
    p = p * z + c[7]
    p = p * z + c[6]
    p = p * z + c[5]
    p = p * z + c[4]
    p = p * z + c[3]
    p = p * z + c[2]
    p = p * z + c[1]
    return p * z + c[0]


#: Per-wing constants of the element loop (:func:`_wing_constants`): side, the links' rotations,
#: elbow and FDC terms, body velocity and rates, air, and per plate (humerus h, radius r) the
#: feathering's cos(theta), side * sin(theta) and rate theta'.
WING_CONSTANTS = Layout(
    "wing constants",
    [(n, 1) for n in (
        "side", "ch", "sh", "cr", "sr", "p5x", "p5y", "dlx", "dly", "ex", "ey", "eb", "l3s", "x0",
        "wh", "wr", "l3cd", "v0", "v1", "v2", "o0", "o1", "o2", "u0", "u1", "u2", "half_rho",
        "cscale", "cfric", "cfh", "sfh", "wfh", "cfr", "sfr", "wfr",
    )],
)  # fmt: skip
W = WING_CONSTANTS.at
AERO_WC_SIZE = WING_CONSTANTS.size


@njit(cache=True)
def _element_loop(wc, e, o):
    """The element loop of :func:`aero_wing` over one block: e (EL_COUNT + 1,) a row of the
    table, o (AO_SIZE,) its outputs at stride EL_BLOCK (no library calls: it vectorizes)."""
    side, ch, sh, cr, sr = wc[W.side], wc[W.ch], wc[W.sh], wc[W.cr], wc[W.sr]
    p5x, p5y, dlx, dly = wc[W.p5x], wc[W.p5y], wc[W.dlx], wc[W.dly]
    ex, ey, eb, l3s, x0 = wc[W.ex], wc[W.ey], wc[W.eb], wc[W.l3s], wc[W.x0]
    w_h, w_r, l3c_dot = wc[W.wh], wc[W.wr], wc[W.l3cd]
    v0, v1, v2 = wc[W.v0], wc[W.v1], wc[W.v2]
    o0, o1, o2 = wc[W.o0], wc[W.o1], wc[W.o2]
    wb0, wb1, wb2 = wc[W.u0], wc[W.u1], wc[W.u2]
    half_rho, cscale, cfric = wc[W.half_rho], wc[W.cscale], wc[W.cfric]
    cfh, sfh, wfh = wc[W.cfh], wc[W.sfh], wc[W.wfh]
    cfr, sfr, wfr = wc[W.cfr], wc[W.sfr], wc[W.wfr]
    B = EL_BLOCK
    for k in range(min(int(e[EL_COUNT]), B)):
        y = e[EL.span_position * B + k]
        prox = e[EL.proximal * B + k] != 0.0
        # humerus point: p - P5 = R(th_h)[y + l3c s3, l3c c3]; radius point: E + y e_r
        ax = y + l3s
        rx = ch * ax - sh * eb
        ry = sh * ax + ch * eb
        p1 = p5x + rx if prox else p5x + ex + y * cr
        p2 = p5y + ry if prox else p5y + ey + y * sr
        dh1 = -ry if prox else -ey
        dh2 = rx if prox else ex
        dr1 = 0.0 if prox else -y * sr
        dr2 = 0.0 if prox else y * cr
        e1 = ch if prox else cr
        e2 = sh if prox else sr
        # KS-plane velocity of the point from joint motion
        vk1 = dh1 * w_h + dr1 * w_r + dlx * l3c_dot
        vk2 = dh2 * w_h + dr2 * w_r + dly * l3c_dot
        # span direction (0, side e1, e2); normal n = e_x x e_s = (0, -e2, side e1)
        esy = side * e1
        esz = e2
        # the plate feathered by theta about its bone: chord e_c = cf e_x - sf n and normal
        # n' = cf n + sf e_x (cf = cos theta, sf = side sin theta); the element centre sits d
        # along e_c from the bone (d = its chordwise position, < 0 behind the bone)
        cf = cfh if prox else cfr
        sf = sfh if prox else sfr
        wf = wfh if prox else wfr
        d = e[EL.chord_position * B + k]
        # body coordinates of the element centre
        xm = x0 + d * cf
        ym = side * p1 + d * sf * esz
        zm = p2 - d * sf * esy
        # velocity of the element centre (body coords): v_lin + omega x r + joint motion
        vx = v0 + o1 * zm - o2 * ym
        vy = v1 + o2 * xm - o0 * zm + side * vk1
        vz = v2 + o0 * ym - o1 * xm + vk2
        ux = wb0 - vx
        uy = wb1 - vy
        uz = wb2 - vz
        # u . n', u . e_c (the spanwise part drops out); the plate turning at theta' moves the
        # element at -side d theta' n', so the air meets it at +side d theta' along n'
        un0 = -uy * esz + uz * esy  # u . n
        un = cf * un0 + sf * ux + side * d * wf
        uc = cf * ux - sf * un0
        u2 = un * un + uc * uc
        umag = math.sqrt(u2)
        aun = abs(un)
        alpha = _atan2_positive(aun, abs(uc))
        qk = half_rho * e[EL.chordwise_width * B + k] * e[EL.strip_width * B + k]
        # Rayleigh's offset of the point of action toward the edge that meets the chordwise flow
        # (uc < 0: the flow meets the front edge, +x): 0.75 c (uc / |u|) / (4 + pi |un| / |u|),
        # written with one division (LLVM's cost model declines to vectorize the loop with three)
        den = 4.0 * umag + math.pi * aun
        c = e[EL.chord * B + k]
        w = 0.75 * c * uc / (den if den > 0.0 else 1.0)
        # spar-led plate in flow from behind (uc > 0, w > 0): the luffed fraction 1 - eta of the
        # chord; 0 for the symmetric plate and in flow from ahead, so keep = 1.0 exactly there
        loss = e[EL.loss_per_offset * B + k] * max(w, 0.0)
        keep = 1.0 - loss
        fn_mag = qk * u2 * cscale * _normal_coefficient(alpha) * keep
        fn = math.copysign(fn_mag, un) if un != 0.0 else 0.0
        fc = qk * (cfric + e[EL.profile_drag * B + k]) * umag * uc
        # F = fn n' + fc e_c in body axes: fn_n along n, the rest along e_x
        fn_n = fn * cf - fc * sf
        fy = -fn_n * esz
        fz = fn_n * esy
        o[AO.force_x * B + k] = fc * cf + fn * sf
        o[AO.force_y * B + k] = fy
        o[AO.force_z * B + k] = fz
        # the point of action lies delta along e_c from the element centre: the loaded part
        # eta c runs back from the leading edge, so its Rayleigh point lies (1 - eta) c / 2
        # ahead of where the whole plate's would
        delta = 0.5 * loss * c - keep * w
        o[AO.point_x * B + k] = xm + delta * cf
        o[AO.point_y * B + k] = ym + delta * sf * esz
        o[AO.point_z * B + k] = zm - delta * sf * esy
        # feathering: d r / d theta = -side s n' at the point s = d + delta along e_c
        o[AO.q_feather * B + k] = -side * (d + delta) * fn
        # joint torques: (d r / d th) . F with d r / d th = (0, side d1, d2) (wing links turn
        # about axes parallel to body x, so the chordwise position does not enter, and the
        # feathered point's offset along n adds a part along e_s, which F has none of)
        o[AO.q_humerus * B + k] = side * dh1 * fy + dh2 * fz
        o[AO.q_radius * B + k] = side * dr1 * fy + dr2 * fz
        o[AO.alpha * B + k] = alpha


@njit(cache=True, inline="always")
def _wing_constants(side, th_h, th_r, w_h, w_r, l3c, l3c_dot, v_lin_body, omega_body,
                    wind_body, g, rho, cscale, cfric, fh, fr, fhd, frd, wc):  # fmt: skip
    """The per-wing constants of the element loop into wc (WING_CONSTANTS.size,)."""
    s3 = g[G.sin_alpha3]
    c3 = g[G.cos_alpha3]
    ch = math.cos(th_h)
    sh = math.sin(th_h)
    wc[W.side] = side
    wc[W.ch], wc[W.sh] = ch, sh
    wc[W.cr], wc[W.sr] = math.cos(th_r), math.sin(th_r)
    wc[W.p5x], wc[W.p5y] = g[G.P5x], g[G.P5y]
    # d/dL3c of humerus-fixed points: R(th_h) [s3, c3]
    wc[W.dlx] = ch * s3 - sh * c3
    wc[W.dly] = sh * s3 + ch * c3
    # elbow relative to the shoulder
    ea = g[G.L3a] + l3c * s3
    eb = l3c * c3
    wc[W.ex] = ch * ea - sh * eb
    wc[W.ey] = sh * ea + ch * eb
    wc[W.eb] = eb
    wc[W.l3s] = l3c * s3
    wc[W.x0] = g[G.ks_plane_x]
    wc[W.wh], wc[W.wr], wc[W.l3cd] = w_h, w_r, l3c_dot
    for i in range(3):
        wc[W.v0 + i] = v_lin_body[i]
        wc[W.o0 + i] = omega_body[i]
        wc[W.u0 + i] = wind_body[i]
    half_rho = 0.5 * rho
    wc[W.half_rho] = half_rho
    wc[W.cscale], wc[W.cfric] = cscale, cfric
    # the rigid plate (theta = 0) without trigonometry: cos 0 = 1 and sin 0 = 0 exactly
    wc[W.cfh] = math.cos(fh) if fh != 0.0 else 1.0
    wc[W.sfh] = side * math.sin(fh) if fh != 0.0 else 0.0
    wc[W.cfr] = math.cos(fr) if fr != 0.0 else 1.0
    wc[W.sfr] = side * math.sin(fr) if fr != 0.0 else 0.0
    wc[W.wfh], wc[W.wfr] = fhd, frd


@njit(cache=True)
def aero_wing(
    side, th_h, th_r, w_h, w_r, l3c, l3c_dot, v_lin_body, omega_body, wind_body, g, el, rho,
    cscale, cfric, j_h, Q, wc, o, out, fh=0.0, fr=0.0, fhd=0.0, frd=0.0, Qf=None, j_f=0,
):  # fmt: skip
    """Element forces of one wing and their generalized forces (accumulated into ``Q``).

    Args:
        side: +1 left wing, -1 right wing.
        th_h, th_r: humerus and radius KS-plane angles, rad; w_h, w_r: their rates, rad/s.
        l3c, l3c_dot: FDC L3c (m) and its rate (m/s): it moves the humerus root and elbow.
        v_lin_body: (3,) body-CoM velocity in body coordinates, m/s.
        omega_body: (3,) body angular velocity, body coordinates, rad/s.
        wind_body: (3,) wind velocity in body coordinates, m/s.
        g: packed geometry; el: :func:`pack_elements` table.
        rho: air density, kg/m^3; cscale: scale of C_N; cfric: chordwise friction C_F.
        j_h: index of this wing's humerus coordinate in Q (3 for the left wing, 5 for the right,
            in the 10-vector layout [force_body(3), th_hL, th_rL, th_hR, th_rR, moment_body(3)]).
        Q: (10,) accumulator: [0:3] += force (body coords), [j_h], [j_h + 1] += joint torques
            (N m), [7:10] += moment about the body CoM (body coords).
        wc: (AERO_WC_SIZE,) and o: (AO_SIZE,) scratch.
        out: (AO_ROWS, n) receives per element the force (N, body coordinates), its point of
            action (m), the generalized forces on th_h and th_r (N m), the angle of attack
            (rad) and the generalized force on its plate's feathering angle (N m);
            (AO_ROWS, 0) to skip them.
        fh, fr: feathering angles of the humerus and radius plates, rad (> 0: trailing edge
            up); fhd, frd: their rates, rad/s (docs/feathering.md).
        Qf: accumulator of the aerodynamic moments on the feathering angles (N m): [j_f] +=
            the humerus plate's, [j_f + 1] += the radius plate's (None: not kept).
    """
    _wing_constants(side, th_h, th_r, w_h, w_r, l3c, l3c_dot, v_lin_body, omega_body,
                    wind_body, g, rho, cscale, cfric, fh, fr, fhd, frd, wc)  # fmt: skip
    B = EL_BLOCK
    first = 0
    for j in range(el.shape[0]):
        _element_loop(wc, el[j], o)
        m = int(el[j, EL_COUNT])
        for k in range(m):
            fx = o[AO.force_x * B + k]
            fy = o[AO.force_y * B + k]
            fz = o[AO.force_z * B + k]
            xq = o[AO.point_x * B + k]
            ym = o[AO.point_y * B + k]
            zm = o[AO.point_z * B + k]
            Q[0] += fx
            Q[1] += fy
            Q[2] += fz
            Q[j_h] += o[AO.q_humerus * B + k]
            Q[j_h + 1] += o[AO.q_radius * B + k]
            # moment about the body CoM: r_q x F
            Q[7] += ym * fz - zm * fy
            Q[8] += zm * fx - xq * fz
            Q[9] += xq * fy - ym * fx
        if Qf is not None:
            for k in range(m):
                if el[j, EL.proximal * B + k] != 0.0:
                    Qf[j_f] += o[AO.q_feather * B + k]
                else:
                    Qf[j_f + 1] += o[AO.q_feather * B + k]
        if out.shape[1] > 0:
            for r in range(AO_ROWS):
                for k in range(m):
                    out[r, first + k] = o[r * B + k]
        first += m


@dataclass(frozen=True)
class AeroResult:
    """Aerodynamic load on the robot at one instant.

    Attributes:
        force_body: (3,) total force, body coordinates, N.
        moment_body: (3,) total moment about the body CoM, body coordinates, N m.
        joint_torques: (4,) generalized forces on th_hL, th_rL, th_hR, th_rR, N m.
        element_forces_body: (2, n, 3) per wing (left, right) and element, N.
        element_points_body: (2, n, 3) points of action (centres of pressure), m.
        alpha: (2, n) angles of attack, rad.
        feather_moments: (4,) aerodynamic moments on the feathering angles of the humerus and
            radius plates, left wing then right, N m (docs/feathering.md).
    """

    force_body: np.ndarray
    moment_body: np.ndarray
    joint_torques: np.ndarray
    element_forces_body: np.ndarray
    element_points_body: np.ndarray
    alpha: np.ndarray
    feather_moments: np.ndarray

    def force_world(self, R_world_body: np.ndarray) -> np.ndarray:
        """(3,) total force in world coordinates, N."""
        return np.asarray(R_world_body) @ self.force_body

    def moment_about(self, point_body) -> np.ndarray:
        """(3,) total moment about a point given in body coordinates (m), N m."""
        return self.moment_body - np.cross(np.asarray(point_body, dtype=float), self.force_body)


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
    feather_angles=None,
    feather_rates=None,
    packed=None,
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
        feather_angles: (4,) feathering angles of the plates th_fhL, th_frL, th_fhR, th_frR,
            rad (> 0: trailing edge up; default 0, the rigid plate).
        feather_rates: (4,) their rates, rad/s (default 0).
        packed: (geometry, element table) of ``params`` (:func:`pack_geometry`,
            :func:`pack_elements`), to skip packing them when called in a loop.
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
    fa = vec(feather_angles, 4, np.zeros(4), "feather_angles")
    fr = vec(feather_rates, 4, np.zeros(4), "feather_rates")
    R = np.eye(3) if R_world_body is None else np.asarray(R_world_body, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ValueError("R_world_body must be a finite (3, 3) rotation matrix")
    g, el = packed if packed is not None else (pack_geometry(p), pack_elements(p.aero))
    out = np.zeros((2, AO_ROWS, element_count(el)))
    Q = np.zeros(10)
    Qf = np.zeros(4)
    v_body = R.T @ vw
    wind_body = R.T @ wind
    for w, side in enumerate((1, -1)):
        aero_wing(
            float(side), ang[2 * w], ang[2 * w + 1], rates[2 * w], rates[2 * w + 1], l3c[w],
            l3cd[w], v_body, om, wind_body, g, el, p.aero.rho, p.aero.coefficient_scale,
            p.aero.friction_coefficient, 3 + 2 * w, Q, np.empty(AERO_WC_SIZE),
            np.empty(AO_SIZE), out[w], fa[2 * w], fa[2 * w + 1], fr[2 * w], fr[2 * w + 1], Qf,
            2 * w,
        )  # fmt: skip
    return AeroResult(
        force_body=Q[0:3].copy(),
        moment_body=Q[7:10].copy(),
        joint_torques=Q[3:7].copy(),
        element_forces_body=np.ascontiguousarray(
            out[:, AO.force_x : AO.force_z + 1].transpose(0, 2, 1)
        ),
        element_points_body=np.ascontiguousarray(
            out[:, AO.point_x : AO.point_z + 1].transpose(0, 2, 1)
        ),
        alpha=out[:, AO.alpha].copy(),
        feather_moments=Qf,
    )
