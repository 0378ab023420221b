"""Parameter overrides that the physics property tests share (tests/test_dynamics.py,
tests/test_rigid.py)."""

from __future__ import annotations

import math

#: No air: the wings' aerodynamics and the body's drag (which acts whatever aero.enabled says;
#: the default robot has the streamlined body's). The rest is the default robot (as built: its
#: feathering plates see no load without air).
AIR_OFF = {
    "aero.enabled": False,
    "body_drag.cda_axial": 0.0,
    "body_drag.cda_y": 0.0,
    "body_drag.cda_z": 0.0,
}
#: No gravity and no air: the free robot, whose momentum is conserved.
FREE = {"world.gravity": 0.0, **AIR_OFF}
#: Smooth FDC motion: the default micro servo's rate limit makes the FDC acceleration jump where
#: it engages and leaves, and RK4 loses its order at those kinks (with it the momentum drifts by
#: 2.6e-4 at 0.25 ms, and by 1.2e-2 and 8.4e-4 at 1 and 0.5 ms: a ratio of 14, not 16). Without
#: it the default robot conserves momentum to 3e-9.
NO_RATE_LIMIT = {"fdc.v_max": math.inf}
