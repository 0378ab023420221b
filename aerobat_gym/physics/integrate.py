"""Fixed-step integration of the full robot: RKMK4 on R^n x SO(3), exact crank and FDC loops.

One step of length h (a brax-like pipeline: kinematic inputs -> linkage -> aero + dynamics ->
integrator):

1. The crank loop theta1'' = Kd1 (omega_ref - theta1') and the FDC loops
   l'' = Kp2 (l_ref - l) - Kd2 l' [paper eq. 7] are linear with the references held over the
   step, so they are integrated exactly (closed form and a 2x2 transition matrix) at t + h/2
   and t + h. An FDC may have a rate limit |l'| <= v_max (``FDCParams.v_max``, the actuator's
   top speed; docs/fdc_actuator.md): the loop is then piecewise, linear phases and
   constant-velocity phases, each in closed form, joined at event times found to round-off
   (:func:`fdc_propagate`). FDC lengths meet hard stops at the verified box (they can only
   overshoot it).
2. The KS is solved at those instants by Newton's method warm-started from the last solution,
   its rates (and, with rigid coupling, accelerations) from the constraint Jacobian
   (:mod:`.linkage`).
3. The massed state and R_world_body advance by the Runge-Kutta-Munthe-Kaas method of order 4:
   R = R0 exp([Theta]x) with Theta' = dexp^{-1}_{-Theta}(omega), so R stays on SO(3) to
   round-off (one polar re-projection per step removes the drift). The massed state is

   * ``spring`` coupling (the paper's, docs/model.md §6): y = (p, v, th, th', omega), 17 values; the
     wing links are free and spring-dampers pull them onto the KS;
   * ``rigid`` coupling (the stiff-spring limit): y = (p, v, omega), 9 values; the wing links
     follow the KS exactly (angles, rates and accelerations prescribed), so the body's
     generalized speeds obey M_bb u_b' = f_b - M_bw th''_KS, with the wings' mass and inertia
     in M and the constraint forces carried by the KS to the body.

Opt-in inflow (``InflowParams``, docs/inflow.md): the wings' aerodynamic force is averaged over
each crank revolution (its integral over the step is the RK4 quadrature of the stages' forces;
a step that completes the revolution is split at the crank angle), momentum theory turns the
last revolution's mean into a target induced velocity, and the induced velocity the wings'
elements see (on top of the wind) follows it through a first-order lag (Pitt-Peters),
integrated by the same RK4 stages.

The per-robot state is one float64 vector (layout ``S_*``); :mod:`.simulator` owns it and
exposes named quantities, so no caller indexes it. With rigid coupling the wing slots hold the
KS angles and rates.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from aerobat_gym.layout import XYZ, Codes, Layout
from aerobat_gym.params import FDC_NAMES
from aerobat_gym.physics.aero import AERO_WC_SIZE, AO_ROWS, AO_SIZE, EL_COUNT
from aerobat_gym.physics.dynamics import (
    MP,
    MP_SIZE,
    NU,
    assemble,
    assemble_body,
    cholesky_solve,
)
from aerobat_gym.physics.linkage import ks_solve_step
from aerobat_gym.physics.so3 import dexpinv_right, exp_so3, matmul3, reorthonormalize

WING_LINKS = ("humerus_left", "radius_left", "humerus_right", "radius_right")
#: The four plates (membranes) of the wings, each feathering about its bone.
PLATES = ("humerus_left", "radius_left", "humerus_right", "radius_right")
FDC8 = tuple(f"{n}_{w}" for w in ("left", "right") for n in FDC_NAMES)

#: One robot's packed state. The massed state y of the spring coupling is the leading block
#: (position .. omega_body, ``NY`` values), so the integrator treats it as one vector.
STATE = Layout(
    "robot state",
    [
        ("position", 3, "m", "body CoM position, world", XYZ),
        ("velocity", 3, "m/s", "body CoM velocity, world", XYZ),
        ("wing_angles", 4, "rad", "th_hL, th_rL, th_hR, th_rR", WING_LINKS),
        ("wing_rates", 4, "rad/s", "their rates", WING_LINKS),
        ("omega_body", 3, "rad/s", "body angular velocity, body coordinates", XYZ),
        ("R_world_body", 9, "1", "R_world_body, row-major"),
        ("crank_angle", 1, "rad", "theta1, wrapped to [-pi, pi)"),
        ("crank_rate", 1, "rad/s", "theta1'"),
        ("fdc_lengths", 8, "m", "FDC lengths, left wing L3b, L3c, L5a, L5b, then right", FDC8),
        ("fdc_rates", 8, "m/s", "their rates", FDC8),
        ("ks_angles", 12, "rad", "KS dependent angles, left wing then right (solver order)"),
        ("inflow_velocity", 3, "m/s", "induced velocity the wings see, body", XYZ),
        ("inflow_mean_force", 3, "N", "wings' aero force, mean of the last revolution, body", XYZ),
        ("inflow_sum", 3, "N s", "integral of that force over the current revolution, body", XYZ),
        ("inflow_time", 1, "s", "time into the current crank revolution"),
        ("feather_angles", 4, "rad", "feathering of the plates (> 0: trailing edge up)", PLATES),
        ("feather_rates", 4, "rad/s", "their rates", PLATES),
    ],
)
S = STATE.at
STATE_SIZE = STATE.size
#: Width of the state of the mechanisms that are always on: the fields after it belong to
#: opt-in mechanisms (the inflow, the feathering) and stay zero while those are off, so a
#: state of this width (saved without them) restores with them at zero.
CORE_STATE_SIZE = S.inflow_velocity
#: Size of the massed state y with spring coupling: p, v, th (4), th' (4), omega.
NY = S.R_world_body
#: Size of the massed state with rigid coupling: p, v, omega (the wings follow the KS).
NY_RIGID = 9

#: Status of a robot after a step; the texts are those of ``Simulator.status_reason``.
STATUS = Codes(
    "status",
    [
        ("ok", "ok"),
        ("non_finite", "non-finite state (NaN or inf)"),
        ("overspeed", "body speed above SimParams.max_speed"),
        ("overrate", "body angular rate above SimParams.max_rate"),
        ("linkage_failed", "the KS linkage could not close"),
        ("not_spd", "mass matrix not positive definite"),
    ],
)
ST = STATUS.at
#: {code: text} of :data:`STATUS`.
STATUS_REASONS = STATUS.as_dict()

#: Per-robot constants of the step kernel (from AerobatParams: dt, crank and FDC loops,
#: Newton solver, divergence limits, coupling model).
STEP_CONSTANTS = Layout(
    "step constants",
    [
        ("dt", 1, "s", "physics step"),
        ("crank_kd", 1, "1/s", "crank loop gain Kd1 (paper eq. 7)"),
        ("omega_ref", 1, "rad/s", "crank speed reference"),
        ("fdc_kp", 1, "1/s^2", "FDC loop gain Kp2 (paper eq. 7)"),
        ("fdc_kd", 1, "1/s", "FDC loop gain Kd2"),
        ("newton_tol", 1, "m", "KS closure tolerance"),
        ("newton_max_iter", 1, "", "Newton iterations at most"),
        ("max_speed", 1, "m/s", "divergence limit on the body speed"),
        ("max_rate", 1, "rad/s", "divergence limit on the body rate"),
        ("fdc_phi_half", 4, "", "FDC transition matrix over dt/2, row-major 2x2"),
        ("fdc_phi_full", 4, "", "FDC transition matrix over dt, row-major 2x2"),
        ("rigid", 1, "", "1.0: rigid coupling, 0.0: spring coupling"),
        ("fdc_vmax", 1, "m/s", "FDC rate limit |l'| <= v_max (inf: none)"),
        ("inflow_on", 1, "", "1.0: momentum-theory inflow on"),
        ("inflow_tau", 1, "s", "time constant of the induced velocity's lag"),
        ("inflow_area", 1, "m^2", "actuator-disk area of the inflow"),
        ("inflow_k", 1, "1", "induced-power factor: multiplies the momentum-theory velocity"),
        ("feather_on", 1, "", "1.0: passive feathering of the plates on"),
        ("feather_stiffness", 2, "N m/rad", "torsional spring of the humerus and radius plates"),
        ("feather_damping", 2, "N m s/rad", "their structural dampers"),
        ("feather_inertia", 2, "kg m^2", "their apparent (air) inertia about the bone"),
    ],
)
KIN = STEP_CONSTANTS.at
KIN_SIZE = STEP_CONSTANTS.size


def fdc_transition(kp: float, kd: float, tau: float) -> np.ndarray:
    """(2, 2) transition matrix of x'' = -kp x - kd x' over tau seconds (x = l - l_ref).

    Closed form of exp(A tau) for A = [[0, 1], [-kp, -kd]] (Cayley-Hamilton):
    exp(A t) = e^{m t} [(cosh(d t) - m sinh(d t)/d) I + sinh(d t)/d A], m = -kd/2,
    d = sqrt(m^2 - kp) (complex when underdamped; sinh(d t)/d -> t as d -> 0).
    """
    import cmath

    A = np.array([[0.0, 1.0], [-kp, -kd]])
    m = -0.5 * kd
    d = cmath.sqrt(m * m - kp)
    if abs(d * tau) < 1e-6:
        sh = tau * (1.0 + (d * tau) ** 2 / 6.0)
        ch = 1.0 + (d * tau) ** 2 / 2.0
    else:
        sh = cmath.sinh(d * tau) / d
        ch = cmath.cosh(d * tau)
    e = math.exp(m * tau)
    return (e * ((ch - m * sh).real * np.eye(2) + sh.real * A)).astype(float)


#: Largest natural frequency of a feathering plate times the step that the step accepts.
MAX_FEATHER_OMEGA_DT = 0.5


def pack_constants(dt, crank_kd, omega_ref, fdc_kp, fdc_kd, tol, max_iter, vmax, wmax, rigid,
                   *, fdc_vmax=math.inf, inflow=None, feathering=None,
                   feather_inertia=(1.0, 1.0)):  # fmt: skip
    """(KIN_SIZE,) constants of the step kernel (layout :data:`STEP_CONSTANTS`).

    ``fdc_vmax``: the FDC rate limit, m/s (inf: none); ``inflow``: an
    :class:`~aerobat_gym.params.InflowParams` (None: inflow off); ``feathering``: a
    :class:`~aerobat_gym.params.FeatheringParams` (None: rigid plates) with
    ``feather_inertia`` the humerus and radius plates' inertia about their bones, kg m^2
    (:func:`~aerobat_gym.physics.aero.feather_inertia`)."""
    on = inflow is not None and inflow.enabled
    fon = feathering is not None and feathering.enabled
    if fon:
        inertia = tuple(float(i) for i in feather_inertia)
        if not all(math.isfinite(i) and i > 0.0 for i in inertia):
            raise ValueError(f"feather_inertia must be two finite values > 0, got {inertia}")
        k, c = feathering.spring_and_damper(inertia)
        for name, kk, ii in zip(("humerus", "radius"), k, inertia, strict=True):
            # RK4 follows the plate's free oscillation to 1e-3 of its frequency per step up to
            # omega_n dt = 0.5 (and is stable to 2.8): past it the step, not the membrane,
            # would set the twist
            if math.sqrt(kk / ii) * dt > MAX_FEATHER_OMEGA_DT:
                raise ValueError(
                    f"FeatheringParams.stiffness_{name} = {kk!r} is too stiff for dt = {dt!r} "
                    f"s: its plate's natural frequency sqrt(k / I) = {math.sqrt(kk / ii):.4g} "
                    f"rad/s (I = {ii:.3g} kg m^2) needs omega_n dt <= {MAX_FEATHER_OMEGA_DT}; "
                    f"valid: k <= {ii * (MAX_FEATHER_OMEGA_DT / dt) ** 2:.4g} N m/rad at this "
                    "step, or a smaller sim.dt"
                )
    else:
        k, c, inertia = (0.0, 0.0), (0.0, 0.0), (1.0, 1.0)
    return STEP_CONSTANTS.pack(
        dt=dt, crank_kd=crank_kd, omega_ref=omega_ref, fdc_kp=fdc_kp, fdc_kd=fdc_kd,
        newton_tol=tol, newton_max_iter=max_iter, max_speed=vmax, max_rate=wmax,
        fdc_phi_half=fdc_transition(fdc_kp, fdc_kd, 0.5 * dt).ravel(),
        fdc_phi_full=fdc_transition(fdc_kp, fdc_kd, dt).ravel(), rigid=1.0 if rigid else 0.0,
        fdc_vmax=fdc_vmax, inflow_on=1.0 if on else 0.0,
        inflow_tau=inflow.time_constant if on else 1.0,
        inflow_area=inflow.disk_area if on else 1.0,
        inflow_k=inflow.induced_power_factor if on else 0.0,
        feather_on=1.0 if fon else 0.0, feather_stiffness=k, feather_damping=c,
        feather_inertia=inertia,
    )  # fmt: skip


@njit(cache=True)
def fdc_phi(kp, kd, tau):
    """exp(A tau) row-major, a 4-tuple, for A = [[0, 1], [-kp, -kd]] (as
    :func:`fdc_transition`, in real arithmetic: over-, critically or underdamped)."""
    m = -0.5 * kd
    disc = m * m - kp
    q = disc * tau * tau
    if abs(q) < 1e-12:  # near critical damping: the series of sinh(d t)/d and cosh(d t)
        sh = tau * (1.0 + q / 6.0)
        ch = 1.0 + 0.5 * q
    elif disc > 0.0:
        d = math.sqrt(disc)
        sh = math.sinh(d * tau) / d
        ch = math.cosh(d * tau)
    else:
        w = math.sqrt(-disc)
        sh = math.sin(w * tau) / w
        ch = math.cos(w * tau)
    e = math.exp(m * tau)
    a = ch - m * sh
    return e * a, e * sh, -e * kp * sh, e * (a - kd * sh)


@njit(cache=True)
def _next_extremum(v0, a0, kp, kd, t_min):
    """First time t > t_min at which the linear loop's velocity has an extremum (its
    acceleration a(t) = 0), starting from velocity v0 and acceleration a0 at t = 0; inf if none.

    (v, a) obeys the loop's own equation, so a(t) = e^{mt} (a0 c(t) + B s(t)) with m = -kd/2,
    B = m a0 - kp v0 and c, s the cosh/cos and sinh/sin parts of :func:`fdc_phi`."""
    m = -0.5 * kd
    disc = m * m - kp
    B = m * a0 - kp * v0
    if a0 == 0.0 and B == 0.0:
        return math.inf
    if -disc * 1e6 > kp:
        w = math.sqrt(-disc)
        # a0 cos(wt) + (B / w) sin(wt) = r cos(wt - phi): zeros at wt = phi + pi/2 + k pi
        phi = math.atan2(B / w, a0)
        t = (phi + 0.5 * math.pi) / w
        period = math.pi / w
        while t > t_min + period:
            t -= period
        while t <= t_min:
            t += period
        return t
    if disc * 1e6 > kp:
        d = math.sqrt(disc)
        if B == 0.0:
            return math.inf
        r = -a0 * d / B
        if abs(r) >= 1.0:
            return math.inf
        t = math.atanh(r) / d
    else:  # critical damping: a0 + B t = 0
        if B == 0.0:
            return math.inf
        t = -a0 / B
    return t if t > t_min else math.inf


@njit(cache=True)
def _linear_velocity(x0, v0, t, kp, kd):
    p = fdc_phi(kp, kd, t)
    return p[2] * x0 + p[3] * v0


@njit(cache=True)
def fdc_propagate(x0, v0, T, kp, kd, vmax):
    """Exact solution at T >= 0 of the rate-limited FDC loop from x0 = l - l_ref (m) and
    v0 = l' (m/s), the reference held: (x, v, acceleration) at T (m, m/s, m/s^2).

    The loop is x'' = -kp x - kd x' while |x'| < vmax. At |x'| = vmax it stays there (a
    constant-velocity phase, x'' = 0) while the loop pushes outward, until the linear
    acceleration -kp x - kd x' turns inward (at x = -kd x' / kp); then the linear loop resumes.
    The phases are in closed form; the time at which a linear phase reaches vmax is found by
    bisection between the velocity's extrema (where it is monotone) to round-off.
    """
    x = x0
    v = v0
    t = 0.0
    tol_v = vmax * (1.0 + 1e-12)
    released = False  # just left a constant-velocity phase: the linear loop comes next
    for _ in range(64):  # phase changes: a handful per step at most
        rem = T - t
        if rem <= 0.0:
            break
        if abs(v) >= vmax and not released:
            v = vmax if v > 0.0 else -vmax
            if (-kp * x - kd * v) * v >= 0.0:  # saturated: the loop pushes outward
                x_exit = -kd * v / kp
                t_exit = (x_exit - x) / v
                if t_exit >= rem:
                    return x + v * rem, v, 0.0
                x = x_exit
                t += t_exit
                released = True
                continue
        released = False
        # linear phase from (x, v): find the first time its speed exceeds vmax
        a = -kp * x - kd * v
        t_lo = 0.0
        cross = -1.0
        while True:
            t_ext = _next_extremum(v, a, kp, kd, t_lo)
            t_hi = min(t_ext, rem)
            vh = _linear_velocity(x, v, t_hi, kp, kd)
            if abs(vh) > tol_v:
                # |v| is monotone on [t_lo, t_hi] and crosses vmax there
                lo = t_lo
                hi = t_hi
                for _ in range(200):
                    mid = 0.5 * (lo + hi)
                    if mid <= lo or mid >= hi:
                        break
                    if abs(_linear_velocity(x, v, mid, kp, kd)) >= vmax:
                        hi = mid
                    else:
                        lo = mid
                cross = hi
                break
            if t_hi >= rem:
                break
            t_lo = t_hi
        if cross < 0.0:
            p = fdc_phi(kp, kd, rem)
            xn = p[0] * x + p[1] * v
            vn = p[2] * x + p[3] * v
            return xn, vn, -kp * xn - kd * vn
        p = fdc_phi(kp, kd, cross)
        xn = p[0] * x + p[1] * v
        vn = p[2] * x + p[3] * v
        x = xn
        v = vmax if vn > 0.0 else -vmax
        t += cross
    a = -kp * x - kd * v
    if abs(v) >= vmax and a * v > 0.0:
        a = 0.0
    return x, v, a


@njit(cache=True)
def kinematic_inputs(stage, state, ref, kin, lo, hi, crank_out, lens, lensd, lensdd):
    """Crank and FDC values at t (stage 0), t + h/2 (stage 1) or t + h (stage 2).

    Compiled callers pass ``stage`` as ``np.int64(k)``: numba specializes a jitted callee on a
    literal argument, so the literals 0, 1, 2 would compile three copies (docs/benchmarks.md,
    "Compile time").

    Args:
        ref: (8,) FDC references (inside the box), m; lo, hi: (8,) box, m.
        crank_out: (3,) receives theta1, theta1', theta1''.
        lens, lensd, lensdd: (2, 4) receive per wing l (m), l' (m/s), l'' (m/s^2).
    """
    kd = kin[KIN.crank_kd]
    wref = kin[KIN.omega_ref]
    tau = 0.0 if stage == 0 else (0.5 * kin[KIN.dt] if stage == 1 else kin[KIN.dt])
    ex = math.exp(-kd * tau)
    e0 = state[S.crank_rate] - wref
    crank_out[0] = state[S.crank_angle] + wref * tau + e0 * (1.0 - ex) / kd
    crank_out[1] = wref + e0 * ex
    crank_out[2] = -kd * e0 * ex
    kp = kin[KIN.fdc_kp]
    kdd = kin[KIN.fdc_kd]
    vmax = kin[KIN.fdc_vmax]
    limited = vmax < math.inf
    base = KIN.fdc_phi_half if stage == 1 else KIN.fdc_phi_full
    for j in range(8):
        x0 = state[S.fdc_lengths + j] - ref[j]
        v0 = state[S.fdc_rates + j]
        if limited:
            x, v, acc = fdc_propagate(x0, v0, tau, kp, kdd, vmax)
        else:
            if stage == 0:
                x = x0
                v = v0
            else:
                x = kin[base] * x0 + kin[base + 1] * v0
                v = kin[base + 2] * x0 + kin[base + 3] * v0
            acc = -kp * x - kdd * v
        lval = ref[j] + x
        if lval < lo[j]:  # hard stop
            lval = lo[j]
            v = max(v, 0.0)
            acc = max(acc, 0.0)
        elif lval > hi[j]:
            lval = hi[j]
            v = min(v, 0.0)
            acc = min(acc, 0.0)
        lens[j // 4, j % 4] = lval
        lensd[j // 4, j % 4] = v
        lensdd[j // 4, j % 4] = acc


@njit(cache=True)
def make_workspace():
    """Tuple of scratch arrays of one robot's step (allocated once per batch call and thread,
    not per robot or step)."""
    return (
        np.empty((NU, NU)),  # 0 M
        np.empty(NU),  # 1 f
        np.empty(NU),  # 2 u'
        np.empty((2, 10)),  # 3 link kinematics
        np.empty((3, NU)),  # 4 A
        np.empty((3, 3)),  # 5 inertia scratch
        np.empty(AO_SIZE),  # 6 aero element block
        np.empty(NU),  # 7 Qa
        np.empty((2, 2, 2)),  # 8 spring forces
        np.empty(6),  # 9 ks residual
        np.empty((6, 6)),  # 10 Jq
        np.empty(6),  # 11 Jth1
        np.empty((6, 4)),  # 12 Jl
        np.empty(6),  # 13 dq / rhs
        np.empty(6),  # 14 KS accelerations
        np.empty(4),  # 15 wing angles (rigid)
        np.empty(4),  # 16 wing rates (rigid)
        np.empty((6, 6)),  # 17 M_bb (rigid)
        np.empty(6),  # 18 body right-hand side (rigid)
        np.empty(6),  # 19 body accelerations (rigid)
        np.empty(AERO_WC_SIZE),  # 20 aero wing constants
        np.empty(6, np.int64),  # 21 KS pivots
        np.empty(MP_SIZE),  # 22 mass properties, aerodynamics off (initial state)
        np.zeros(3),  # 23 zero vector
        np.zeros((2, 4)),  # 24 zero FDC rates
        np.zeros((2, 4)),  # 25 KS angles and rates (initial state, readout)
        np.zeros((1, EL_COUNT + 1)),  # 26 element table stand-in (aerodynamics off)
        np.empty((2, 4)),  # 27 FDC lengths per wing (initial state)
        np.empty((2, AO_ROWS, 0)),  # 28 per-element aero loads: not kept
        np.empty(4),  # 29 wing accelerations (rigid)
    )


@njit(cache=True)
def solve_ks(crank, lens, lensd, lensdd, qks, ks, kin, g, ws, with_acc):
    """Solve both wings' KS in place (qks (12,) warm start) and fill ks (2, 6) = th5, th6, th5',
    th6', th5'', th6'' per wing (the accelerations only when ``with_acc``). The right wing reuses
    the left solution when their FDC inputs are equal (symmetric mode). Returns False if the
    linkage failed to close.

    ``with_acc`` is a run-time bool (``kin[KIN.rigid] != 0.0``), not a literal, so that one
    compiled copy serves both couplings."""
    tol = kin[KIN.newton_tol]
    maxit = int(kin[KIN.newton_max_iter])
    same = True
    for j in range(4):
        if lens[0, j] != lens[1, j] or lensd[0, j] != lensd[1, j] or lensdd[0, j] != lensdd[1, j]:
            same = False
    qdot = ws[2][0:6]
    qdd = ws[14]
    for w in range(2):
        q = qks[6 * w : 6 * w + 6]
        if w == 1 and same:
            q[:] = qks[0:6]
            ks[1, :] = ks[0, :]
            continue
        res = ks_solve_step(crank[0], crank[1], crank[2], lens[w], lensd[w], lensdd[w], g, q,
                            tol, maxit, qdot, qdd, with_acc, ws[9], ws[10], ws[11], ws[12],
                            ws[13], ws[21])  # fmt: skip
        if not res <= 1e3 * tol:
            return False
        ks[w, 0] = q[2]
        ks[w, 1] = q[3]
        ks[w, 2] = qdot[2]
        ks[w, 3] = qdot[3]
        if with_acc:
            ks[w, 4] = qdd[2]
            ks[w, 5] = qdd[3]
    return True


@njit(cache=True)
def induced_velocity(force, vx, vy, vz, rho, area, k, out):
    """Momentum-theory induced velocity of the wings' actuator disk (docs/inflow.md).

    Args:
        force: (3,) wingbeat-filtered aerodynamic force on the wings, body coordinates, N.
        vx, vy, vz: air velocity at the robot relative to it (wind minus body velocity), body
            coordinates, m/s.
        rho: air density, kg/m^3; area: disk area, m^2; k: induced-power factor.
        out: (3,) receives the induced velocity, body coordinates, m/s: -k v n with n the
            force's direction and v the root of Glauert's T = 2 rho A v |V - v n|.

    The axial part of V counts in climb (air from ahead of the disk) and not in descent, where
    momentum theory's normal working state fails (the vortex ring); the edgewise part always
    counts. v solves v^2 ((v + c)^2 + V_t^2) = (T / (2 rho A))^2 with c >= 0 the climb speed,
    which is convex and increasing for v > 0: Newton from an upper bound converges from above.
    """
    T = math.sqrt(force[0] ** 2 + force[1] ** 2 + force[2] ** 2)
    if not T > 0.0:
        out[0] = out[1] = out[2] = 0.0
        return
    n0 = force[0] / T
    n1 = force[1] / T
    n2 = force[2] / T
    vn = vx * n0 + vy * n1 + vz * n2
    vt2 = max(vx * vx + vy * vy + vz * vz - vn * vn, 0.0)
    c = max(-vn, 0.0)
    vh2 = T / (2.0 * rho * area)
    q = vh2 * vh2
    v = math.sqrt(vh2)
    edge = math.sqrt(c * c + vt2)
    if edge > 0.0:
        v = min(v, vh2 / edge)
    for _ in range(50):
        s2 = (v + c) ** 2 + vt2
        gval = v * v * s2 - q
        dg = 2.0 * v * s2 + 2.0 * v * v * (v + c)
        if not dg > 0.0:
            break
        dv = gval / dg
        v -= dv
        if abs(dv) <= 1e-15 * v:
            break
    out[0] = -k * v * n0
    out[1] = -k * v * n1
    out[2] = -k * v * n2


@njit(cache=True)
def derivative(y, R, ks, lens, lensd, lensdd, wind, g, mp, elements, ws, dy, inflow_body=None,
               feather=None, Qf=None):  # fmt: skip
    """dy (17,) = d/dt of y = (p, v, th, th', omega) for the massed subsystem; inflow_body
    (3,): the induced velocity the wings see, body coordinates, m/s (None: no inflow);
    feather (8,): the plates' feathering angles and rates, and Qf (4,) receives the
    aerodynamic moments on them, N m (None: rigid plates).

    Returns False if the mass matrix is not positive definite (or not finite)."""
    M = ws[0]
    f = ws[1]
    ud = ws[2]
    assemble(y[3:6], y[6:10], y[10:14], R, y[14:17], ks, lens, lensd, lensdd, wind, g, mp,
             elements, M, f, ws[3], ws[4], ws[5], ws[6], ws[7], ws[8], ws[20], ws[28],
             inflow_body, feather, Qf)  # fmt: skip
    if not cholesky_solve(M, f, ud):
        return False
    dy[0:3] = y[3:6]
    dy[3:6] = ud[0:3]
    dy[6:10] = y[10:14]
    dy[10:14] = ud[3:7]
    dy[14:17] = ud[7:10]
    return True


@njit(cache=True)
def derivative_rigid(yb, R, ks, lens, lensd, lensdd, wind, g, mp, elements, ws, dyb,
                     inflow_body=None, feather=None, Qf=None):  # fmt: skip
    """dyb (9,) = d/dt of yb = (p, v, omega) with the wings on the KS (rigid coupling).

    The wing angles, rates and accelerations are the KS's (``ks`` (2, 6)): the body rows of
    M u' = f, M_bb u_b' = f_b - M_bw th'' (:func:`~aerobat_gym.physics.dynamics.assemble_body`).
    Returns False if M_bb is not positive definite."""
    th = ws[15]
    thd = ws[16]
    thdd = ws[29]
    for w in range(2):
        th[2 * w] = ks[w, 0]
        th[2 * w + 1] = ks[w, 1]
        thd[2 * w] = ks[w, 2]
        thd[2 * w + 1] = ks[w, 3]
        thdd[2 * w] = ks[w, 4]
        thdd[2 * w + 1] = ks[w, 5]
    Mbb = ws[17]
    rhs = ws[18]
    ub = ws[19]
    assemble_body(yb[3:6], th, thd, thdd, R, yb[6:9], lens, lensd, lensdd, wind, g, mp,
                  elements, Mbb, rhs, ws[1], ws[3], ws[5], ws[6], ws[7], ws[20], ws[28],
                  inflow_body, feather, Qf)  # fmt: skip
    if not cholesky_solve(Mbb, rhs, ub):
        return False
    for i in range(3):
        dyb[i] = yb[3 + i]
        dyb[3 + i] = ub[i]
        dyb[6 + i] = ub[3 + i]
    return True


@njit(cache=True, inline="always")
def _stage_state(n, y0, dy, K, c, h, R0, yk, theta, Eh, Rk):
    """RKMK stage input: yk[:n] = y0 + c h dy, Rk = R0 exp([c h K]x) (theta holds c h K)."""
    for i in range(n):
        yk[i] = y0[i] + c * h * dy[i]
    for i in range(3):
        theta[i] = c * h * K[i]
    exp_so3(theta, Eh)
    matmul3(R0, Eh, Rk)


@njit(cache=True)
def _finish_step(state, kin, theta, R0, Eh, Rk, rs, crank, lens, lensd, ks, ks_cache):
    """Common end of a step: attitude update, independent coordinates at t + h, KS cache for
    the next step's first stage, health checks. Returns a status code."""
    exp_so3(theta, Eh)
    matmul3(R0, Eh, Rk)
    reorthonormalize(Rk, rs)
    for i in range(3):
        for j in range(3):
            state[S.R_world_body + 3 * i + j] = Rk[i, j]
    # independent coordinates at t + h (exact), KS solution at t + h is already in qks
    th1 = crank[0]
    if th1 >= math.pi:
        th1 -= 2.0 * math.pi
    state[S.crank_angle] = th1
    state[S.crank_rate] = crank[1]
    for j in range(8):
        state[S.fdc_lengths + j] = lens[j // 4, j % 4]
        state[S.fdc_rates + j] = lensd[j // 4, j % 4]
    for w in range(2):
        for j in range(6):
            ks_cache[6 * w + j] = ks[w, j]
    ks_cache[12] = 1.0
    # health checks
    speed2 = 0.0
    rate2 = 0.0
    for i in range(STATE_SIZE):
        if not math.isfinite(state[i]):
            return ST.non_finite
    for i in range(3):
        speed2 += state[S.velocity + i] ** 2
        rate2 += state[S.omega_body + i] ** 2
    if speed2 > kin[KIN.max_speed] ** 2:
        return ST.overspeed
    if rate2 > kin[KIN.max_rate] ** 2:
        return ST.overrate
    return ST.ok


@njit(cache=True)
def _first_stage_ks(state, ref, kin, lo, hi, g, ws, crank, lens, lensd, lensdd, ks, ks_cache,
                    with_acc):  # fmt: skip
    """Kinematic inputs and KS at t. Within one batch call the state changes only in the step,
    so the KS of the previous step's last stage is reused (ks_cache[12] == 1 marks it valid; a
    new call's scratch starts invalid, since the references and so the FDC accelerations may
    have changed). Returns False if the linkage failed to close."""
    kinematic_inputs(np.int64(0), state, ref, kin, lo, hi, crank, lens, lensd, lensdd)
    if ks_cache[12] == 1.0:
        for w in range(2):
            for j in range(6):
                ks[w, j] = ks_cache[6 * w + j]
        return True
    return solve_ks(
        crank, lens, lensd, lensdd, state[S.ks_angles : S.ks_angles + 12], ks, kin, g, ws, with_acc
    )


@njit(cache=True, inline="always")
def _inflow_target(y, R, wind, mp, kin, mean_force, target):
    """The induced velocity the inflow tends to at this stage, into target (3,), body
    coordinates: momentum theory (:func:`induced_velocity`) for the last revolution's mean
    wing force ``mean_force`` (3,) and the stage's air velocity (y[3:6]: v_world)."""
    a0 = wind[0] - y[3]
    a1 = wind[1] - y[4]
    a2 = wind[2] - y[5]
    vx = R[0, 0] * a0 + R[1, 0] * a1 + R[2, 0] * a2
    vy = R[0, 1] * a0 + R[1, 1] * a1 + R[2, 1] * a2
    vz = R[0, 2] * a0 + R[1, 2] * a1 + R[2, 2] * a2
    induced_velocity(mean_force, vx, vy, vz, mp[MP.rho], kin[KIN.inflow_area],
                     kin[KIN.inflow_k], target)  # fmt: skip


@njit(cache=True, inline="always")
def _inflow_rates(ws, kin, target, z, dz, force):
    """After a stage's derivative with the inflow z (3,): dz (3,) = (target - z) / tau (the
    disk's lag) and ``force`` (3,) the wings' aerodynamic force, body coordinates."""
    Qa = ws[7]  # the wings' aerodynamic force, body coordinates, in its first three entries
    tau = kin[KIN.inflow_tau]
    for i in range(3):
        dz[i] = (target[i] - z[i]) / tau
        force[i] = Qa[i]


@njit(cache=True, inline="always")
def _load_massed_state(rigid, state, y):
    """The massed state y of the coupling from the packed state: (p, v, omega) rigid, else
    (p, v, th, th', omega), the state's leading block."""
    if rigid:
        for i in range(3):
            y[i] = state[S.position + i]
            y[3 + i] = state[S.velocity + i]
            y[6 + i] = state[S.omega_body + i]
    else:
        y[:NY] = state[0:NY]


@njit(cache=True, inline="always")
def _store_massed_state(rigid, y, ks, state):
    """Write y back into the packed state; with rigid coupling the wings sit on the KS
    solution ``ks`` at the end of the step."""
    if rigid:
        for i in range(3):
            state[S.position + i] = y[i]
            state[S.velocity + i] = y[3 + i]
            state[S.omega_body + i] = y[6 + i]
        for w in range(2):
            state[S.wing_angles + 2 * w] = ks[w, 0]
            state[S.wing_angles + 2 * w + 1] = ks[w, 1]
            state[S.wing_rates + 2 * w] = ks[w, 2]
            state[S.wing_rates + 2 * w + 1] = ks[w, 3]
    else:
        state[0:NY] = y[:NY]


@njit(cache=True)
def _inflow_step(state, zs, c, h, th_start, th_end):
    """End of a step with the inflow on: the induced velocity's RK4 update (c = h / 6) and the
    revolution average of the wings' force. The step's force integral is the RK4 quadrature of
    the stage forces (zs rows 8..11); a step in which the crank passes pi (th_end, unwrapped,
    >= pi) is split in proportion to the crank angle before and after, closing the revolution:
    its mean becomes the force the next revolution's target velocity comes from."""
    for i in range(3):
        state[S.inflow_velocity + i] = zs[0, i] + c * (zs[2, i] + 2.0 * zs[3, i]
                                                       + 2.0 * zs[4, i] + zs[5, i])  # fmt: skip
    wrapped = th_end >= math.pi  # the same test as the crank's wrap in _finish_step
    after = (th_end - math.pi) / (th_end - th_start) if wrapped else 0.0
    before = 1.0 - after
    t_rev = state[S.inflow_time] + before * h
    for i in range(3):
        quad = c * (zs[8, i] + 2.0 * zs[9, i] + 2.0 * zs[10, i] + zs[11, i])
        total = state[S.inflow_sum + i] + before * quad
        if wrapped:
            state[S.inflow_mean_force + i] = total / t_rev
            state[S.inflow_sum + i] = after * quad
        else:
            state[S.inflow_sum + i] = total
    state[S.inflow_time] = after * h if wrapped else t_rev


@njit(cache=True, inline="always")
def _feather_rates(kin, fk, Qf, df):
    """After a stage's derivative with the plates at fk (8,) = (angles, rates): df (8,) their
    rates and accelerations, I theta'' = Qf - k theta - c theta' per plate (humerus plates at
    0 and 2, radius plates at 1 and 3)."""
    for j in range(4):
        p = j % 2
        spring = kin[KIN.feather_stiffness + p] * fk[j]
        damper = kin[KIN.feather_damping + p] * fk[4 + j]
        df[j] = fk[4 + j]
        df[4 + j] = (Qf[j] - spring - damper) / kin[KIN.feather_inertia + p]


@njit(cache=True, inline="always")
def _mech_stage(inflow, feather, a, h, zs, fs, dz, df):
    """Stage inputs of the opt-in mechanisms: zk = z0 + a h dz (the inflow), fk = f0 + a h df
    (the feathering); each holds its state at t at the first stage (a = 0) and while its
    mechanism is off. The scratch is shared by the robots of a batch, which may differ: at
    the first stage dz and df still hold the previous robot's rates, which must not enter
    (0 x NaN is NaN)."""
    step = a != 0.0
    for i in range(3):
        zs[1, i] = zs[0, i] + a * h * dz[i] if inflow and step else zs[0, i]
    for i in range(8):
        fs[1, i] = fs[0, i] + a * h * df[i] if feather and step else fs[0, i]


@njit(cache=True, inline="always")
def _rk_step(rigid, deriv, state, ref, wind, kin, lo, hi, g, mp, elements, ws, sc):
    """The RKMK4 step of :func:`rk_step` for one coupling: ``rigid`` a compile-time constant
    and ``deriv`` its derivative function. The skeleton calls ``deriv`` itself: chosen by a
    branch, or handed on to a helper, it cost 1.5-1.7 us a step (docs/benchmarks.md).

    The opt-in mechanisms (inflow, feathering) take a second path through the stages, so the
    rigid plates without inflow run the step as before, bit for bit."""
    h = kin[KIN.dt]
    n = NY_RIGID if rigid else NY
    w0 = n - 3  # omega_body's place in y
    (y0, yk, dy1, dy2, dy3, dy4, R0, Rk, Eh, theta, K1, K2, K3, K4, crank, lens, lensd, lensdd,
     ks, rs, ks_cache, zs, fs) = sc  # fmt: skip
    # inflow: zs rows z0 (induced velocity at t), stage input, dz1..dz4, target, mean force,
    # stage forces F1..F4 (rows 8..11); feathering: fs rows f0 (angles and rates at t), stage
    # input, df1..df4, the stage's aerodynamic moments (row 6)
    z0 = zs[0]
    zk = zs[1]
    vt = zs[6]
    fm = zs[7]
    fk = fs[1]
    Qf = fs[6]
    th_start = state[S.crank_angle]
    inflow = kin[KIN.inflow_on] != 0.0
    feather = kin[KIN.feather_on] != 0.0
    mech = inflow or feather
    # the KS accelerations are needed with rigid coupling only; read from the constants (equal
    # to ``rigid``), not the literal, so the KS solve compiles once for both couplings
    with_acc = kin[KIN.rigid] != 0.0
    for i in range(3):
        z0[i] = state[S.inflow_velocity + i]
        fm[i] = state[S.inflow_mean_force + i]
    for i in range(8):
        fs[0, i] = state[S.feather_angles + i]
    _load_massed_state(rigid, state, y0)
    for i in range(3):
        for j in range(3):
            R0[i, j] = state[S.R_world_body + 3 * i + j]
    qks = state[S.ks_angles : S.ks_angles + 12]
    # stage 1 at t
    if not _first_stage_ks(state, ref, kin, lo, hi, g, ws, crank, lens, lensd, lensdd, ks,
                           ks_cache, with_acc):  # fmt: skip
        return ST.linkage_failed
    if mech:
        _mech_stage(inflow, feather, 0.0, h, zs, fs, zs[2], fs[2])
        if inflow:
            _inflow_target(y0, R0, wind, mp, kin, fm, vt)
        ok = deriv(y0, R0, ks, lens, lensd, lensdd, wind, g, mp, elements, ws, dy1, zk, fk, Qf)
        if inflow:
            _inflow_rates(ws, kin, vt, zk, zs[2], zs[8])
        if feather:
            _feather_rates(kin, fk, Qf, fs[2])
    else:
        ok = deriv(y0, R0, ks, lens, lensd, lensdd, wind, g, mp, elements, ws, dy1)
    if not ok:
        return ST.not_spd
    K1[:] = y0[w0:n]
    # stages 2 and 3 at t + h/2
    kinematic_inputs(np.int64(1), state, ref, kin, lo, hi, crank, lens, lensd, lensdd)
    if not solve_ks(crank, lens, lensd, lensdd, qks, ks, kin, g, ws, with_acc):
        return ST.linkage_failed
    _stage_state(n, y0, dy1, K1, 0.5, h, R0, yk, theta, Eh, Rk)
    if mech:
        _mech_stage(inflow, feather, 0.5, h, zs, fs, zs[2], fs[2])
        if inflow:
            _inflow_target(yk, Rk, wind, mp, kin, fm, vt)
        ok = deriv(yk, Rk, ks, lens, lensd, lensdd, wind, g, mp, elements, ws, dy2, zk, fk, Qf)
        if inflow:
            _inflow_rates(ws, kin, vt, zk, zs[3], zs[9])
        if feather:
            _feather_rates(kin, fk, Qf, fs[3])
    else:
        ok = deriv(yk, Rk, ks, lens, lensd, lensdd, wind, g, mp, elements, ws, dy2)
    if not ok:
        return ST.not_spd
    dexpinv_right(theta, yk[w0:n], K2)
    _stage_state(n, y0, dy2, K2, 0.5, h, R0, yk, theta, Eh, Rk)
    if mech:
        _mech_stage(inflow, feather, 0.5, h, zs, fs, zs[3], fs[3])
        if inflow:
            _inflow_target(yk, Rk, wind, mp, kin, fm, vt)
        ok = deriv(yk, Rk, ks, lens, lensd, lensdd, wind, g, mp, elements, ws, dy3, zk, fk, Qf)
        if inflow:
            _inflow_rates(ws, kin, vt, zk, zs[4], zs[10])
        if feather:
            _feather_rates(kin, fk, Qf, fs[4])
    else:
        ok = deriv(yk, Rk, ks, lens, lensd, lensdd, wind, g, mp, elements, ws, dy3)
    if not ok:
        return ST.not_spd
    dexpinv_right(theta, yk[w0:n], K3)
    # stage 4 at t + h
    kinematic_inputs(np.int64(2), state, ref, kin, lo, hi, crank, lens, lensd, lensdd)
    if not solve_ks(crank, lens, lensd, lensdd, qks, ks, kin, g, ws, with_acc):
        return ST.linkage_failed
    _stage_state(n, y0, dy3, K3, 1.0, h, R0, yk, theta, Eh, Rk)
    if mech:
        _mech_stage(inflow, feather, 1.0, h, zs, fs, zs[4], fs[4])
        if inflow:
            _inflow_target(yk, Rk, wind, mp, kin, fm, vt)
        ok = deriv(yk, Rk, ks, lens, lensd, lensdd, wind, g, mp, elements, ws, dy4, zk, fk, Qf)
        if inflow:
            _inflow_rates(ws, kin, vt, zk, zs[5], zs[11])
        if feather:
            _feather_rates(kin, fk, Qf, fs[5])
    else:
        ok = deriv(yk, Rk, ks, lens, lensd, lensdd, wind, g, mp, elements, ws, dy4)
    if not ok:
        return ST.not_spd
    dexpinv_right(theta, yk[w0:n], K4)
    # combine
    c = h / 6.0
    for i in range(n):
        yk[i] = y0[i] + c * (dy1[i] + 2.0 * dy2[i] + 2.0 * dy3[i] + dy4[i])
    for i in range(3):
        theta[i] = c * (K1[i] + 2.0 * K2[i] + 2.0 * K3[i] + K4[i])
    _store_massed_state(rigid, yk, ks, state)
    if inflow:
        _inflow_step(state, zs, c, h, th_start, crank[0])
    if feather:
        for i in range(8):
            state[S.feather_angles + i] = fs[0, i] + c * (fs[2, i] + 2.0 * fs[3, i]
                                                          + 2.0 * fs[4, i] + fs[5, i])  # fmt: skip
    return _finish_step(state, kin, theta, R0, Eh, Rk, rs, crank, lens, lensd, ks, ks_cache)


@njit(cache=True)
def rk_step_rigid(state, ref, wind, kin, lo, hi, g, mp, elements, ws, sc):
    """:func:`rk_step` with rigid coupling (the 6-DOF body, the wings on the KS)."""
    return _rk_step(True, derivative_rigid, state, ref, wind, kin, lo, hi, g, mp, elements, ws, sc)


@njit(cache=True)
def rk_step_spring(state, ref, wind, kin, lo, hi, g, mp, elements, ws, sc):
    """:func:`rk_step` with spring coupling (the 10-DOF massed subsystem)."""
    return _rk_step(False, derivative, state, ref, wind, kin, lo, hi, g, mp, elements, ws, sc)


@njit(cache=True, inline="always")
def rk_step(state, ref, wind, kin, lo, hi, g, mp, elements, ws, sc):
    """Advance one robot's state (STATE_SIZE,) by one step of kin[KIN.dt] seconds, in place:
    RKMK4 on the massed state of the coupling (``kin[KIN.rigid]``) and R_world_body, the crank
    and FDC loops exact, the KS solved at t, t + h/2 and t + h. One skeleton serves both
    couplings (:func:`_rk_step`).

    ``sc`` is a tuple of stage scratch arrays from :func:`make_stage_scratch`. Returns a status
    code (``ST.ok``: 0)."""
    if kin[KIN.rigid] != 0.0:
        return rk_step_rigid(state, ref, wind, kin, lo, hi, g, mp, elements, ws, sc)
    return rk_step_spring(state, ref, wind, kin, lo, hi, g, mp, elements, ws, sc)


@njit(cache=True)
def make_stage_scratch():
    """Tuple of the stage arrays :func:`rk_step` uses."""
    return (
        np.empty(NY), np.empty(NY), np.empty(NY), np.empty(NY), np.empty(NY), np.empty(NY),
        np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.empty(3),
        np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty((2, 4)), np.empty((2, 4)),
        np.empty((2, 4)), np.empty((2, 6)), np.empty((2, 3, 3)), np.full(13, np.nan),
        np.zeros((12, 3)), np.zeros((7, 8)),
    )  # fmt: skip


@njit(cache=True, inline="always")
def advance(st, ref, wind, n_steps, kin, lo, hi, g, mp, elements, ws, sc, last_good):
    """Advance one robot's state (STATE_SIZE,) by n_steps in place, with its step constants
    kin, mass properties mp, references ref (8,) and wind (3,); ws, sc, last_good (STATE_SIZE,)
    are scratch (:func:`make_workspace`, :func:`make_stage_scratch`). Returns the status code:
    on a failure the robot is left at its last healthy state.

    Inlined into its callers: a thin loop compiled on its own re-emits the machine code of the
    whole step below it once more (docs/benchmarks.md, "Compile time")."""
    sc[20][12] = np.nan  # the KS cache starts invalid: the references may have changed
    for _ in range(n_steps):
        last_good[:] = st
        code = rk_step(st, ref, wind, kin, lo, hi, g, mp, elements, ws, sc)
        if code != ST.ok:
            # a failed step may have written NaN or a half-solved KS: freeze the robot at its
            # last healthy state, so the divergence is reported, not propagated
            st[:] = last_good
            return code
    return ST.ok


@njit(cache=True, inline="always")
def _run_rows(states, refs, winds, n_steps, kin, lo, hi, g, mp, elements, status, start, stop):
    """:func:`advance` for the robots start..stop-1 with their own scratch (inlined into the
    serial and the parallel kernel, as :func:`advance`)."""
    ws = make_workspace()
    sc = make_stage_scratch()
    last_good = np.empty(STATE_SIZE)
    for i in range(start, stop):
        if status[i] == ST.ok:
            status[i] = advance(states[i], refs[i], winds[i], n_steps, kin[i], lo, hi, g, mp[i],
                                elements, ws, sc, last_good)  # fmt: skip


@njit(cache=True)
def run_serial(states, refs, winds, n_steps, kin, lo, hi, g, mp, elements, status):
    """Advance every robot (rows of states (N, STATE_SIZE)) by n_steps, one after another.

    refs (N, 8) FDC references inside the box (m), winds (N, 3) world wind (m/s), kin (N,
    KIN_SIZE) step constants and mp (N, MP_SIZE) mass/coupling properties per robot (so a batch
    can carry domain-randomized robots); status (N,) int64 codes: robots with a non-zero status
    are frozen at their last healthy state."""
    _run_rows(states, refs, winds, n_steps, kin, lo, hi, g, mp, elements, status, 0,
              states.shape[0])  # fmt: skip


@njit(cache=True, parallel=True)
def run_parallel(states, refs, winds, n_steps, kin, lo, hi, g, mp, elements, status, chunks):
    """As :func:`run_serial`, the robots split into ``chunks`` contiguous chunks (one per thread
    of numba's pool: ``numba.get_num_threads()``) spread over the pool, each with its own
    scratch."""
    n = states.shape[0]
    chunks = max(1, min(n, chunks))
    for c in prange(chunks):
        _run_rows(states, refs, winds, n_steps, kin, lo, hi, g, mp, elements, status,
                  c * n // chunks, (c + 1) * n // chunks)  # fmt: skip
