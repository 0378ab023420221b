"""Shipped values of the paper's pitch controller (eq. 8) on this project's linkage.

PROVISIONAL: first estimates, to be replaced by the values of
``python -m aerobat_gym.reproduce --budget full`` (see docs/reproduction.md).

FDC order is (L3b, L3c, L5a, L5b); the paper's (l3b, l3c, l8b, l10b) map onto them
(MODEL §3), but the paper's numbers do not transfer because its linkage differs.
"""

from __future__ import annotations

import math

import numpy as np

from aerobat_gym.control.pitch import PitchController
from aerobat_gym.params import AerobatParams

#: (4,) zero-path FDC lengths l_ref,zp, m. Provisional: the nominal lengths.
L_REF_ZP: tuple[float, float, float, float] = (6.71e-3, 6.0e-3, 11.18e-3, 10.0e-3)

#: (4,) gains K_c, m/rad. Provisional: signs from the nose-up moment slopes of
#: docs/sensitivity.md (L3b +, L5a -), magnitudes guessed.
K_C: tuple[float, float, float, float] = (0.01, 0.0, -0.01, 0.0)

#: Pitch reference theta_y,ref, rad. Provisional: the paper's 33 deg.
PITCH_REF: float = math.radians(33.0)

#: (lo, hi) achievable pitch references, rad. Provisional.
PITCH_REF_RANGE: tuple[float, float] = (math.radians(20.0), math.radians(45.0))

#: Sample time of the pitch controller, s (50 Hz, the env's control rate).
CONTROL_DT: float = 0.02


def shipped_pitch_controller(params: AerobatParams | None = None) -> PitchController:
    """The eq. (8) controller with the shipped values, saturated to ``params``' FDC box."""
    p = params or AerobatParams()
    return PitchController(
        l_ref_zp=np.array(L_REF_ZP),
        K_c=np.array(K_C),
        pitch_ref=PITCH_REF,
        fdc_min=np.array(p.fdc_min),
        fdc_max=np.array(p.fdc_max),
    )
