"""The plane of symmetry: the compiled projection of robot states onto longitudinal flight.

The mirror about the world x-z plane maps y to -y and swaps the left and right wings. With
symmetric FDC references, no crosswind and a symmetric start, the exact flight is its own
mirror image and stays on that plane; :func:`project_longitudinal` puts a floating-point state
back on it (``Simulator.project_longitudinal`` calls it after each control step of a
longitudinal task, docs/envs.md, "The plane of symmetry").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from aerobat_gym.physics.integrate import STATE, S
from aerobat_gym.physics.so3 import pitch_angle

#: State slots the projection sets to zero: the y components of the position, the velocity
#: and the inflow (induced velocity, mean force and its running integral), and the body roll
#: and yaw rates (omega x and z).
ZEROED = (
    S.position + 1,
    S.velocity + 1,
    S.inflow_velocity + 1,
    S.inflow_mean_force + 1,
    S.inflow_sum + 1,
    S.omega_body + 0,
    S.omega_body + 2,
)
#: (first offset, half size) of each per-wing field, left wing's half first, then the
#: right's: the projection sets both halves to their mean.
MIRRORED = tuple(
    (getattr(S, name), STATE.field(name).size // 2)
    for name in (
        "wing_angles", "wing_rates", "fdc_lengths", "fdc_rates", "ks_angles",
        "feather_angles", "feather_rates",
    )
)  # fmt: skip


@njit(cache=True, inline="always")
def _put(st, j, value, change):
    """st[j] = value; returns the larger of ``change`` and |value - old st[j]| (NaN once
    either is NaN, as ``np.max`` reads)."""
    d = abs(value - st[j])
    st[j] = value
    return d if (d > change or d != d) else change


@njit(cache=True)
def project_longitudinal(states, rows):
    """Project robots ``rows`` of ``states`` in place onto the plane of symmetry.

    Each row becomes the symmetric part of its state under the mirror: the slots of
    :data:`ZEROED` zero, R_world_body the pure pitch rotation Ry(-theta) of its unfolded
    pitch theta (:func:`~aerobat_gym.physics.so3.pitch_angle`), each per-wing field of
    :data:`MIRRORED` the mean of the left and right wings' values. The other slots (x-z motion,
    pitch rate, crank, inflow timing) are kept.

    Args:
        states: (N, STATE_SIZE) packed robot states (``integrate.STATE``), SI units.
        rows: (M,) int64 robot indices in [0, N) (checked by the caller).

    Returns:
        the largest absolute change made to any entry, in the entry's own unit (0.0 for no
        rows).
    """
    R = np.empty((3, 3))
    change = 0.0
    for k in range(rows.shape[0]):
        st = states[rows[k]]
        for i in range(3):
            for j in range(3):
                R[i, j] = st[S.R_world_body + 3 * i + j]
        theta = pitch_angle(R)
        c, sn = math.cos(theta), math.sin(theta)
        # Ry(-theta) = rotation_from_euler(pitch=theta): the body x axis at theta nose up
        change = _put(st, S.R_world_body + 0, c, change)
        change = _put(st, S.R_world_body + 1, 0.0, change)
        change = _put(st, S.R_world_body + 2, -sn, change)
        change = _put(st, S.R_world_body + 3, 0.0, change)
        change = _put(st, S.R_world_body + 4, 1.0, change)
        change = _put(st, S.R_world_body + 5, 0.0, change)
        change = _put(st, S.R_world_body + 6, sn, change)
        change = _put(st, S.R_world_body + 7, 0.0, change)
        change = _put(st, S.R_world_body + 8, c, change)
        for j in ZEROED:
            change = _put(st, j, 0.0, change)
        for field in MIRRORED:
            lo, half = field
            for j in range(half):
                mean = 0.5 * (st[lo + j] + st[lo + half + j])
                change = _put(st, lo + j, mean, change)
                change = _put(st, lo + half + j, mean, change)
    return change
