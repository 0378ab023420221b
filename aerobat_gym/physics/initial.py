"""Initial states of robots, compiled and batched (:meth:`Simulator.reset` and
:meth:`Simulator.reset_robots`).

Per robot: the attitude from its angles, the KS closed at the initial crank angle and FDC
lengths by continuation from the check-value pose (:func:`~.linkage.ks_solve_cold`: the same
assembly branch every time), the massed wings on the KS at its rates (the crank turning at
omega_ref, the FDCs at rest), and optionally the body speeds corrected so that the flapping
wings carry no net momentum. The first half of the continuation (the lengths moved at
theta1 = -90 deg) depends on the lengths only and is cached per wing: an env resets to the same
lengths every episode.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from aerobat_gym.layout import Layout
from aerobat_gym.physics import integrate as it
from aerobat_gym.physics.dynamics import MP, assemble, cholesky_solve
from aerobat_gym.physics.integrate import KIN, S
from aerobat_gym.physics.linkage import ks_continue_crank, ks_continue_lengths, ks_velocity
from aerobat_gym.physics.so3 import euler_to_rotation

#: One wing's cache of the length continuation (a row per wing).
CONTINUATION_CACHE = Layout(
    "continuation cache",
    [
        ("valid", 1, "", "1.0: the row holds a solution"),
        ("lengths", 4, "m", "the FDC lengths it was solved for"),
        ("q", 6, "rad", "the KS dependent angles at the check crank angle"),
    ],
)
CC = CONTINUATION_CACHE.at
CACHE_SIZE = CONTINUATION_CACHE.size


def make_cache() -> np.ndarray:
    """(2, CACHE_SIZE) empty cache (one row per wing)."""
    return np.zeros((2, CACHE_SIZE))


@njit(cache=True)
def cancel_flapping_momentum(th, thd, R, lens, g, mp, out, ws):
    """Body speeds that cancel the momentum of the flapping wings: out (6,) = (dv_world (3),
    domega_body (3)) such that, added to any body velocity and rate, the total linear momentum
    and the angular momentum about the system CoM equal those of the robot moving rigidly with
    the wings frozen. The FDCs are taken at rest.

    With u_b the body speeds and th' the wing rates, the generalized momenta of the body speeds
    are p_b = M_bb u_b + M_bw th' (the total linear momentum, world, and the angular momentum
    about the body CoM, body coordinates); out = -M_bb^-1 M_bw th'. When both vanish the angular
    momentum about any point vanishes, the system CoM included.

    Args:
        th, thd: (4,) wing angles (rad) and rates (rad/s); R: (3, 3) attitude.
        lens: (2, 4) FDC lengths per wing, m; g, mp: packed geometry and mass properties.
        ws: scratch, :func:`~.integrate.make_workspace` (no allocation).
    """
    M, f = ws[0], ws[1]
    mp_inert = ws[22]
    mp_inert[:] = mp
    mp_inert[MP.aero_on] = 0.0  # only the mass matrix is needed
    zeros3, zeros24, ks = ws[23], ws[24], ws[25]
    zeros3[:] = 0.0
    zeros24[:, :] = 0.0
    ks[:, :] = 0.0
    for w in range(2):
        ks[w, 0] = th[2 * w]
        ks[w, 1] = th[2 * w + 1]
    # inflow, feathering and their moments passed as None, as the step's derivative passes
    # them: left out, they would compile a third copy of assemble
    assemble(zeros3, th, thd, R, zeros3, ks, lens, zeros24, zeros24, zeros3, g,
             mp_inert, ws[26], M, f, ws[3], ws[4], ws[5], ws[6], ws[7], ws[8], ws[20],
             ws[28], None, None, None)  # fmt: skip
    Mbb, rhs = ws[17], ws[18]
    for a in range(6):
        ia = a if a < 3 else a + 4
        acc = 0.0
        for j in range(4):
            acc += M[ia, 3 + j] * thd[j]
        rhs[a] = -acc
        for b in range(6):
            Mbb[a, b] = M[ia, b if b < 3 else b + 4]
    cholesky_solve(Mbb, rhs, out)


@njit(cache=True)
def _close_ks(th1, lens, g, nominal, tol, max_iter, q, cache, ws):
    """KS pose at (th1, lens) by continuation into q (6,), the length half from the cache row
    when it holds these lengths. Returns the final residual (inf on failure)."""
    hit = cache[CC.valid] == 1.0
    for j in range(4):
        hit = hit and cache[CC.lengths + j] == lens[j]
    if hit:
        q[:] = cache[CC.q : CC.q + 6]
    else:
        cache[CC.valid] = 0.0
        res = ks_continue_lengths(lens, g, nominal, q, tol, max_iter, ws[14][0:4], ws[9],
                                  ws[10], ws[11], ws[12], ws[13])  # fmt: skip
        if not res <= tol:
            return np.inf
        cache[CC.valid] = 1.0
        cache[CC.lengths : CC.lengths + 4] = lens
        cache[CC.q : CC.q + 6] = q
    return ks_continue_crank(th1, lens, g, q, tol, max_iter, ws[9], ws[10], ws[11], ws[12],
                             ws[13])  # fmt: skip


@njit(cache=True)
def reset_robot(st, kin, mp, g, nominal, roll, pitch, yaw, vel, om, crank, fdc, momentum_free,
                cache, ws, R, du):  # fmt: skip
    """Write the initial state of one robot into st (STATE_SIZE,) (see the module docstring).

    Args:
        kin, mp: the robot's step constants and mass properties; g: packed geometry;
        nominal: (4,) nominal FDC lengths (the continuation's start).
        roll, pitch, yaw: attitude, rad; vel (3,) world velocity, om (3,) body rates;
        crank: theta1, rad (wrapped here to [-pi, pi)); fdc: (8,) FDC lengths, m.
        momentum_free: correct the body speeds so the wings carry no net momentum.
        cache: (2, CACHE_SIZE) length-continuation cache; ws: workspace; R (3, 3), du (6,)
            scratch.

    Returns False if the linkage could not close.
    """
    tol = kin[KIN.newton_tol]
    max_iter = int(kin[KIN.newton_max_iter])
    wref = kin[KIN.omega_ref]
    st[:] = 0.0
    euler_to_rotation(roll, pitch, yaw, R)
    for i in range(3):
        for j in range(3):
            st[S.R_world_body + 3 * i + j] = R[i, j]
        st[S.velocity + i] = vel[i]
        st[S.omega_body + i] = om[i]
    th1 = (crank + math.pi) % (2 * math.pi) - math.pi
    st[S.crank_angle] = th1
    st[S.crank_rate] = wref
    for j in range(8):
        st[S.fdc_lengths + j] = fdc[j]
    zeros4 = ws[24][0]
    qd = ws[2][0:6]
    for w in range(2):
        lens = fdc[4 * w : 4 * w + 4]
        q = st[S.ks_angles + 6 * w : S.ks_angles + 6 * w + 6]
        same = w == 1
        for j in range(4):
            same = same and fdc[4 + j] == fdc[j]
        if same:  # symmetric lengths: the right wing's KS is the left wing's
            q[:] = st[S.ks_angles : S.ks_angles + 6]
        else:
            res = _close_ks(th1, lens, g, nominal, tol, max_iter, q, cache[w], ws)
            if not res <= 1e-9:
                return False
            ks_velocity(th1, q, lens, wref, zeros4, g, qd, ws[10], ws[11], ws[12], ws[13])
        st[S.wing_angles + 2 * w] = q[2]
        st[S.wing_angles + 2 * w + 1] = q[3]
        st[S.wing_rates + 2 * w] = qd[2]
        st[S.wing_rates + 2 * w + 1] = qd[3]
    if momentum_free:
        lens24 = ws[27]
        for j in range(8):
            lens24[j // 4, j % 4] = fdc[j]
        cancel_flapping_momentum(
            st[S.wing_angles : S.wing_angles + 4],
            st[S.wing_rates : S.wing_rates + 4],
            R,
            lens24,
            g,
            mp,
            du,
            ws,
        )
        for i in range(3):
            st[S.velocity + i] += du[i]
            st[S.omega_body + i] += du[3 + i]
    return True


@njit(cache=True)
def reset_rows(states, rows, kin, mp, g, nominal, roll, pitch, yaw, vel, om, crank, fdc,
               momentum_free, cache):  # fmt: skip
    """:func:`reset_robot` for robots ``rows`` (M,) of states (N, STATE_SIZE), the j-th
    with the j-th entries of roll, pitch, yaw, crank (M,), vel, om (M, 3), fdc (M, 8).
    Returns the position in ``rows`` of the first robot whose linkage could not close, or -1."""
    ws = it.make_workspace()
    R = np.empty((3, 3))
    du = np.empty(6)
    for j in range(rows.shape[0]):
        i = rows[j]
        ok = reset_robot(states[i], kin[i], mp[i], g, nominal, roll[j], pitch[j], yaw[j],
                         vel[j], om[j], crank[j], fdc[j], momentum_free, cache, ws, R,
                         du)  # fmt: skip
        if not ok:
            return j
    return -1
