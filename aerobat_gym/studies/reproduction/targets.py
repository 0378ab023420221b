"""The reproduction's targets (the paper's published behaviour, made checkable), each judged on
the unfolded, wingbeat-mean pitch of the report's 5 s flights:

* open loop at l_ref,zp: the pitch drifts one way and slowly ("steadily increases"): no flip
  past vertical within 2 s;
* closed loop, eq. (8) with the found K_c at theta_ref = 33 deg: within 33 +- 3 deg over the
  last 2 s, transient at most 2.5 s, wingbeat-to-wingbeat change under 1 % by the end;
* within-wingbeat swing at most 25 deg;
* hover lift at the zero path within +-15 % of the weight (body held, cycle mean).

On the as-built model (``extended``) two more judge the closed loop's flight over the last 2 s:

* not a dive: the body-frame forward speed at least -0.5 m/s (not tail first) and the mean air
  at the wings at least 10 deg off the chord line (not a flight along the body axis);
* FDCs off the box: a reference at an end of the box under 50 % of the time (a loop on the box
  is bang-bang, and its attractor need not converge in the step: docs/as_built_flight.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .flight_metrics import FLIP_WINDOW_S, HOLD_TOL, HOLD_WINDOW_S, LIMIT_CYCLE_TOL, FlightMetrics

#: Longest acceptable closed-loop transient, s (the paper: about 2 s).
MAX_TRANSIENT_S = 2.5
#: Largest acceptable within-wingbeat swing of the instantaneous pitch, deg.
MAX_SWING_DEG = 25.0
#: Hover lift at the zero path within this fraction of the weight.
LIFT_TOLERANCE = 0.15
#: Slowest body-frame forward speed that is not tail-first flight, m/s.
MIN_FORWARD_SPEED_BODY = -0.5
#: Smallest angle of the wings' mean flow off the chord line that is not a dive, deg.
MIN_FLOW_ANGLE_DEG = 10.0
#: Largest share of the time an FDC reference may sit on the box.
MAX_FDC_ON_BOX = 0.5


@dataclass(frozen=True)
class TargetResult:
    """One target: what it asks, the value reached, and whether it is met."""

    name: str
    requirement: str
    value: float
    unit: str
    met: bool

    def to_dict(self) -> dict[str, Any]:
        v = self.value
        return {
            "name": self.name,
            "requirement": self.requirement,
            "value": None if not math.isfinite(v) else v,
            "unit": self.unit,
            "met": self.met,
        }


def evaluate_targets(
    open_loop: FlightMetrics,
    closed_loop: FlightMetrics,
    lift_to_weight: float,
    ref_deg: float,
    extended: bool = False,
) -> list[TargetResult]:
    """The six checks of the module docstring, in order, then with ``extended`` the two of the
    as-built model."""
    lo, hi = closed_loop.hold_window_range_deg
    worst = max(abs(lo - ref_deg), abs(hi - ref_deg)) if math.isfinite(lo) else math.inf
    tr = closed_loop.transient_s
    tol = math.degrees(HOLD_TOL)
    targets = [
        TargetResult(
            "open_loop_no_flip",
            f"open loop at l_ref,zp: absolute pitch under 90 deg for the first {FLIP_WINDOW_S:g} s",
            open_loop.max_abs_pitch_early_deg,
            "deg",
            not open_loop.flipped_early and not open_loop.diverged,
        ),
        TargetResult(
            "closed_loop_hold",
            f"closed loop: wingbeat-mean pitch within {ref_deg:g} +- {tol:g} deg over the last "
            f"{HOLD_WINDOW_S:g} s",
            worst,
            "deg from the reference (worst)",
            closed_loop.held,
        ),
        TargetResult(
            "closed_loop_transient",
            f"closed loop: settles within +-{tol:g} deg in at most {MAX_TRANSIENT_S:g} s",
            math.inf if tr is None else tr,
            "s",
            tr is not None and tr <= MAX_TRANSIENT_S,
        ),
        TargetResult(
            "closed_loop_limit_cycle",
            f"closed loop: wingbeat-to-wingbeat change under {LIMIT_CYCLE_TOL:.0%} by the end",
            closed_loop.final_change,
            "relative",
            closed_loop.final_change < LIMIT_CYCLE_TOL,
        ),
        TargetResult(
            "swing",
            f"closed loop: within-wingbeat swing at most {MAX_SWING_DEG:g} deg",
            closed_loop.swing_deg,
            "deg",
            closed_loop.swing_deg <= MAX_SWING_DEG,
        ),
        TargetResult(
            "hover_lift",
            f"hover lift at l_ref,zp within +-{LIFT_TOLERANCE:.0%} of the weight (body held"
            + (", at the hover trim pitch)" if extended else ")"),
            lift_to_weight,
            "of the weight",
            abs(lift_to_weight - 1.0) <= LIFT_TOLERANCE,
        ),
    ]
    if not extended:
        return targets
    u = closed_loop.forward_speed_body
    flow = closed_loop.flow_angle_deg
    on_box = closed_loop.fdc_on_box_fraction
    return [
        *targets,
        TargetResult(
            "not_a_dive",
            f"closed loop, last {HOLD_WINDOW_S:g} s: body-frame forward speed >= "
            f"{MIN_FORWARD_SPEED_BODY:g} m/s and the wings' mean flow >= {MIN_FLOW_ANGLE_DEG:g} "
            "deg off the chord line",
            flow if math.isfinite(flow) else math.inf,
            "deg off the chord line",
            math.isfinite(u)
            and u >= MIN_FORWARD_SPEED_BODY
            and flow >= MIN_FLOW_ANGLE_DEG
            and not closed_loop.diverged,
        ),
        TargetResult(
            "fdc_off_box",
            f"closed loop, last {HOLD_WINDOW_S:g} s: an FDC reference on the box under "
            f"{MAX_FDC_ON_BOX:.0%} of the time",
            on_box if math.isfinite(on_box) else math.inf,
            "of the time",
            math.isfinite(on_box) and on_box < MAX_FDC_ON_BOX and not closed_loop.diverged,
        ),
    ]
