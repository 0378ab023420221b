"""Compiled readers of the packed robot state: the named quantities, for compiled callers.

The simulator's named quantities (:meth:`~aerobat_gym.physics.Simulator.angular_momentum`, ...)
and the env's compiled task step read the state through these, so that no caller indexes it
and both get the same numbers. :func:`read_state` fills one robot's quantities into a vector
of layout :data:`QUANTITIES` (the fields' docs give units and frames). The momenta and energies
are filled only when asked (``with_energetics``).
"""

from __future__ import annotations

from numba import njit

from aerobat_gym.layout import XYZ, Layout
from aerobat_gym.physics import integrate as it
from aerobat_gym.physics.dynamics import energetics
from aerobat_gym.physics.integrate import S
from aerobat_gym.physics.so3 import bank_angle, pitch_angle

#: Named quantities of one robot, as :func:`read_state` fills them.
QUANTITIES = Layout(
    "quantities",
    [
        ("R_world_body", 9, "1", "R_world_body, row-major"),
        ("omega_body", 3, "rad/s", "body angular velocity, body coordinates", XYZ),
        ("velocity", 3, "m/s", "body CoM velocity, world", XYZ),
        ("position", 3, "m", "body CoM position, world", XYZ),
        ("crank_angle", 1, "rad", "theta1, in [-pi, pi)"),
        ("fdc_lengths", 8, "m", "FDC lengths, left wing then right"),
        ("pitch", 1, "rad", "unfolded pitch (so3.pitch_angle)"),
        ("bank", 1, "rad", "bank, asin(R[2, 1]) (so3.bank_angle)"),
        ("linear_momentum", 3, "kg m/s", "total linear momentum, world", XYZ),
        ("angular_momentum", 3, "kg m^2/s", "total angular momentum about the system CoM, world",
         XYZ),
        ("kinetic_energy", 1, "J", "kinetic energy"),
        ("potential_energy", 1, "J", "potential energy of gravity and the coupling springs"),
    ],
)  # fmt: skip
Q = QUANTITIES.at
Q_SIZE = QUANTITIES.size


@njit(cache=True)
def state_energetics(st, g, mp, out, ws):
    """:func:`~aerobat_gym.physics.dynamics.energetics` of one packed state st (STATE_SIZE,):
    out (8,) = linear momentum (3), angular momentum about the system CoM (3), kinetic and
    potential energy; ws: :func:`~aerobat_gym.physics.integrate.make_workspace` scratch.

    The spring energy takes the KS angles stored with the state (the solution at the state's
    crank angle and lengths); it does not depend on the rates."""
    ks = ws[25]
    for w in range(2):
        ks[w, 0] = st[S.ks_angles + 6 * w + 2]
        ks[w, 1] = st[S.ks_angles + 6 * w + 3]
        ks[w, 2] = 0.0
        ks[w, 3] = 0.0
    R = st[S.R_world_body : S.R_world_body + 9].reshape(3, 3)
    lens = st[S.fdc_lengths : S.fdc_lengths + 8].reshape(2, 4)
    lensd = st[S.fdc_rates : S.fdc_rates + 8].reshape(2, 4)
    energetics(st[S.position : S.position + 3], st[S.velocity : S.velocity + 3],
               st[S.wing_angles : S.wing_angles + 4], st[S.wing_rates : S.wing_rates + 4], R,
               st[S.omega_body : S.omega_body + 3], ks, lens, lensd, g, mp, out, ws[3],
               ws[5])  # fmt: skip


@njit(cache=True)
def read_state(st, g, mp, q, with_energetics, ws):
    """Named quantities (Q_SIZE,) of one packed state into q (see the module docstring).

    Compiled callers pass ``with_energetics`` as ``np.bool_(...)``: a literal True or False
    would compile one copy each."""
    for k in range(9):
        q[Q.R_world_body + k] = st[S.R_world_body + k]
    for k in range(3):
        q[Q.omega_body + k] = st[S.omega_body + k]
        q[Q.velocity + k] = st[S.velocity + k]
        q[Q.position + k] = st[S.position + k]
    q[Q.crank_angle] = st[S.crank_angle]
    for k in range(8):
        q[Q.fdc_lengths + k] = st[S.fdc_lengths + k]
    R = st[S.R_world_body : S.R_world_body + 9].reshape(3, 3)
    q[Q.pitch] = pitch_angle(R)
    q[Q.bank] = bank_angle(R)
    if with_energetics:
        state_energetics(st, g, mp, q[Q.linear_momentum : Q.potential_energy + 1], ws)


@njit(cache=True)
def batch_energetics(states, g, mp, out):
    """:func:`state_energetics` of every robot: out (N, 8)."""
    ws = it.make_workspace()
    for i in range(states.shape[0]):
        state_energetics(states[i], g, mp[i], out[i], ws)
