"""Shipped values of the paper's pitch controller (eq. 8) on this project's linkage.

Every value comes from ``python -m aerobat_gym.reproduce --budget full --seed 0`` (about
3 min on 2 cores; its ``reproduction.json`` holds the full-precision numbers and the search
history). docs/reproduction.md explains the procedure and why the reference is not the
paper's 33 deg.

FDC order is (L3b, L3c, L5a, L5b); the paper's (l3b, l3c, l8b, l10b) map onto them
(MODEL §3), but the paper's numbers do not transfer because its linkage differs.
"""

from __future__ import annotations

import math

import numpy as np

from aerobat_gym.control.pitch import PitchController
from aerobat_gym.params import AerobatParams

#: (4,) zero-path FDC lengths l_ref,zp, m: differential evolution over the verified box on the
#: open-loop cost (reproduce --budget full, "optimizations.zero_path"). Open loop at these
#: lengths the robot pitches up and settles into a limit cycle at 72.7 deg wingbeat-mean pitch.
L_REF_ZP: tuple[float, float, float, float] = (
    6.3993335111823635e-3,
    5.872367223069545e-3,
    14.880970160005006e-3,
    11.447863817422371e-3,
)

#: (4,) gains K_c, m/rad: eq. (9) minimized over references 57.5, 62.5 and 67.5 deg together,
#: then the generation-best that holds references nearest 33 deg (reproduce --budget full,
#: "optimizations.gains_band" and "gain_candidates"). Bounds +-0.1 m/rad (reproduce.K_C_MAX).
K_C: tuple[float, float, float, float] = (
    0.01642027677229747,
    0.033923294554487775,
    0.07620907202751455,
    -0.006578196613700305,
)

#: Pitch reference theta_y,ref, rad: the reference nearest the paper's 33 deg that the closed
#: loop holds (wingbeat-mean pitch within 2 deg) in a limit cycle within 5 s (reproduce
#: --budget full, "ours.pitch_ref_deg"). 33 deg itself is out of reach of this model. Caution:
#: this is the simulator's pitch asin(R[2, 0]), which folds at 90 deg; in this limit cycle the
#: body actually leans past vertical (unfolded pitch about 111 deg, docs/reproduction.md).
PITCH_REF: float = math.radians(70.0)

#: (lo, hi) references held with K_C in a limit cycle within 5 s, rad (reproduce --budget full,
#: 2.5 deg sweep, "ours.pitch_ref_range_deg").
PITCH_REF_RANGE: tuple[float, float] = (math.radians(70.0), math.radians(72.5))

#: Sample time of the pitch controller, s: 50 Hz, the env's control rate; K_C was tuned with
#: the controller sampled at this rate (reproduce.fly, control_dt). Five samples per wingbeat,
#: phase-locked to the 10 Hz crank.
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
