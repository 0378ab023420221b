"""How much one reproduction computes: the tiny, fast and full budgets of the command line."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Budget:
    """How much one reproduction computes.

    Attributes:
        name: tiny, fast or full.
        optimize: run the zero-path and gain optimizations (else use the shipped values).
        smoke_optimize: run each optimizer for one generation only, to exercise it (tiny).
        zp_duration, kc_duration: flight length of one cost evaluation, s.
        zp_popsize, kc_popsize: population multiplier of differential evolution (x 4 dims).
        zp_maxiter, kc_maxiter: generations.
        flight_duration: open- and closed-loop flights of the report, s.
        sweep_refs_deg: references of the achievability sweep, deg.
        sweep_duration: flight length of one sweep point, s.
        trim_pitch_deg, trim_speed: trim-map grid (pitch, deg; forward speed, m/s).
        trim_points: crank samples per cycle in the trim map.
        floquet: linearize the closed loop's period map (Floquet multipliers).
        kc_bound: the gain search keeps each ``|K_c|`` at or below this, m/rad
            (``K_C_MAX``: 0.5, the paper model's).
        kc_swing_deg: if set, each FDC's gain is also kept at or below its range over this
            pitch swing, m/rad (deg; the within-wingbeat swing, which alone must not sweep the
            command across the box).
        zp_margin: the zero-path search keeps each FDC this fraction of its range away from
            both ends of the box (0: the whole box, the paper model's), so that the loop has
            room both ways around it.
    """

    name: str
    optimize: bool
    smoke_optimize: bool
    zp_duration: float
    kc_duration: float
    zp_popsize: int
    kc_popsize: int
    zp_maxiter: int
    kc_maxiter: int
    flight_duration: float
    sweep_refs_deg: tuple[float, ...]
    sweep_duration: float
    trim_pitch_deg: tuple[float, ...]
    trim_speed: tuple[float, ...]
    trim_points: int
    floquet: bool
    kc_bound: float = 0.5
    kc_swing_deg: float | None = None
    zp_margin: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.kc_bound) and self.kc_bound > 0.0):
            raise ValueError(f"Budget.kc_bound {self.kc_bound!r} m/rad; valid: finite and > 0")
        sw = self.kc_swing_deg
        if sw is not None and not (math.isfinite(sw) and 0.0 < sw <= 180.0):
            raise ValueError(f"Budget.kc_swing_deg {sw!r} deg; valid: (0, 180] or None")
        if not (math.isfinite(self.zp_margin) and 0.0 <= self.zp_margin < 0.5):
            raise ValueError(f"Budget.zp_margin {self.zp_margin!r}; valid: [0, 0.5)")


def grid(lo: float, hi: float, step: float) -> tuple[float, ...]:
    """lo, lo + step, ..., hi (inclusive), rounded to 6 decimals."""
    return tuple(float(v) for v in np.round(np.arange(lo, hi + 0.5 * step, step), 6))


BUDGETS: dict[str, Budget] = {
    "tiny": Budget(
        "tiny",
        optimize=False,
        smoke_optimize=True,
        zp_duration=0.2,
        kc_duration=0.2,
        zp_popsize=2,
        kc_popsize=2,
        zp_maxiter=1,
        kc_maxiter=1,
        flight_duration=1.0,
        sweep_refs_deg=(20.0, 33.0, 45.0),
        sweep_duration=1.0,
        trim_pitch_deg=grid(0.0, 60.0, 30.0),
        trim_speed=grid(-8.0, 0.0, 4.0),
        trim_points=12,
        floquet=False,
    ),
    "fast": Budget(
        "fast",
        optimize=False,
        smoke_optimize=False,
        zp_duration=2.0,
        kc_duration=5.0,
        zp_popsize=8,
        kc_popsize=8,
        zp_maxiter=0,
        kc_maxiter=0,
        flight_duration=5.0,
        sweep_refs_deg=grid(0.0, 60.0, 3.0),
        sweep_duration=5.0,
        trim_pitch_deg=grid(-30.0, 90.0, 7.5),
        trim_speed=grid(-14.0, 4.0, 1.0),
        trim_points=36,
        floquet=True,
    ),
    "full": Budget(
        "full",
        optimize=True,
        smoke_optimize=False,
        zp_duration=2.0,
        kc_duration=5.0,
        zp_popsize=8,
        kc_popsize=8,
        zp_maxiter=15,
        kc_maxiter=25,
        flight_duration=5.0,
        sweep_refs_deg=grid(0.0, 60.0, 3.0),
        sweep_duration=5.0,
        trim_pitch_deg=grid(-30.0, 90.0, 7.5),
        trim_speed=grid(-14.0, 4.0, 1.0),
        trim_points=36,
        floquet=True,
    ),
}

#: The as-built model's gain bounds [ours]: each FDC's gain at most its range over a 20 deg
#: pitch swing (L3b, L3c, L5a, L5b: 0.039, 0.009, 0.022, 0.0055 m/rad), and none above 0.03
#: m/rad. eq. (8) feeds back the instantaneous pitch, and with the feathered plates the pitch
#: swings 10-20 deg within a wingbeat. At the paper model's 0.5 m/rad the swing alone sweeps
#: an FDC's command by 87-175 mm peak to peak, against ranges of 1.9-13.8 mm (L5b, L3c, L5a,
#: L3b: 1.91, 3.15, 7.52, 13.76 mm): every loop the search found was bang-bang, on the box
#: 90-100 % of the time and bistable in the time step; a uniform 0.03 m/rad still left L5b,
#: the shortest, on the box all the time (docs/as_built_flight.md).
AS_BUILT_KC_BOUND = 0.03
AS_BUILT_KC_SWING_DEG = 20.0
#: The as-built model's zero-path margin: each FDC at least 10 % of its range from either end
#: of the box, so that the loop about the zero path has room both ways (an unbounded search
#: put L5a at its lower end, 10.90 mm, and the loop then rode that end).
AS_BUILT_ZP_MARGIN = 0.10

#: The search bounds of each model's procedure (:func:`for_model`): the paper's robot keeps
#: the budgets' own, the robot as built the bounds above.
MODEL_SEARCH_BOUNDS: dict[str, dict[str, Any]] = {
    "paper_2021": {},
    "as_built": {
        "kc_bound": AS_BUILT_KC_BOUND,
        "kc_swing_deg": AS_BUILT_KC_SWING_DEG,
        "zp_margin": AS_BUILT_ZP_MARGIN,
    },
}


def for_model(budget: Budget, model: str) -> Budget:
    """``budget`` with the search bounds of ``model`` (:data:`MODEL_SEARCH_BOUNDS`).

    Raises:
        ValueError: an unknown model, naming the valid ones.
    """
    if model not in MODEL_SEARCH_BOUNDS:
        raise ValueError(f"model {model!r}; valid: one of {list(MODEL_SEARCH_BOUNDS)}")
    return dataclasses.replace(budget, **MODEL_SEARCH_BOUNDS[model])
