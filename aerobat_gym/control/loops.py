"""The crank and FDC PD loops of the paper's eq. (7), as plain functions.

    u_g = Kd1 (omega_ref - theta1')                 crank acceleration, rad/s^2
    u_p = Kp2 (l_ref - l) - Kd2 l'                  FDC accelerations, m/s^2

The simulator integrates these linear loops in closed form inside its step
(:mod:`aerobat_gym.physics.integrate`); these functions state the law itself, for analysis and
for the test that checks the closed form against it.
"""

from __future__ import annotations

import numpy as np


def crank_acceleration(crank_rate, omega_ref: float, kd: float):
    """u_g of eq. (7): crank acceleration (rad/s^2) for crank rate(s) theta1' (rad/s)."""
    return kd * (omega_ref - np.asarray(crank_rate, dtype=float))


def fdc_acceleration(l_ref, length, rate, kp: float, kd: float):
    """u_p of eq. (7): FDC accelerations (m/s^2) from references, lengths (m) and rates (m/s).

    All arrays broadcast together, e.g. (N, 4) or (N, 8)."""
    l_ref = np.asarray(l_ref, dtype=float)
    return kp * (l_ref - np.asarray(length, dtype=float)) - kd * np.asarray(rate, dtype=float)
