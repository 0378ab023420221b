"""Which references the closed loop holds (the reference sweep) and why (the trim map of
cycle-mean loads about the system CoM against pitch and speed, body held)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics.loads import InflowConvergenceError, held_body_loads, wing_cycle

from .flight_metrics import LIMIT_CYCLE_TOL, flight_metrics
from .flights import fly


@dataclass(frozen=True)
class SweepResult:
    """Closed loop at each reference: refs_deg (R,), final wingbeat-mean pitch (R,), held (R,),
    final wingbeat-to-wingbeat change (R,), transient (R,) s (NaN if not held), within-beat
    swing (R,) deg, final velocity (R, 3) m/s.

    A reference is *achieved* when it is held (final second within HOLD_TOL) and the flight
    has reached a limit cycle (final wingbeat-to-wingbeat change below LIMIT_CYCLE_TOL), the
    two properties the paper shows at 33 deg."""

    refs_deg: np.ndarray
    final_mean_pitch_deg: np.ndarray
    held: np.ndarray
    final_change: np.ndarray
    transient_s: np.ndarray
    swing_deg: np.ndarray
    final_velocity: np.ndarray

    @property
    def achieved(self) -> np.ndarray:
        """(R,) bool: held and in a limit cycle at the end."""
        return self.held & (self.final_change < LIMIT_CYCLE_TOL)

    def achievable_range_deg(self, around_deg: float) -> tuple[float, float] | None:
        """The contiguous run of achieved references nearest ``around_deg`` (None: none)."""
        ok = self.achieved
        if not np.any(ok):
            return None
        idx = np.nonzero(ok)[0]
        j = idx[np.argmin(np.abs(self.refs_deg[idx] - around_deg))]
        a = b = j
        while a > 0 and ok[a - 1]:
            a -= 1
        while b < len(ok) - 1 and ok[b + 1]:
            b += 1
        return float(self.refs_deg[a]), float(self.refs_deg[b])

    def to_dict(self) -> dict[str, Any]:
        return {
            "refs_deg": self.refs_deg.tolist(),
            "final_mean_pitch_deg": self.final_mean_pitch_deg.tolist(),
            "held": self.held.tolist(),
            "final_beat_relative_change": self.final_change.tolist(),
            "achieved": self.achieved.tolist(),
            "transient_s": [None if math.isnan(v) else v for v in self.transient_s.tolist()],
            "swing_deg": self.swing_deg.tolist(),
            "final_velocity_world": self.final_velocity.tolist(),
        }


def reference_sweeps(
    l_ref_zp, gains, refs_deg, duration: float, *, params: AerobatParams | None = None
) -> list[SweepResult]:
    """Fly the closed loop for every (gain vector, reference) pair in one batched call and
    judge each hold; one :class:`SweepResult` per gain vector."""
    p = params or AerobatParams()
    ks = np.atleast_2d(np.asarray(gains, dtype=float))
    refs = np.radians(np.asarray(refs_deg, dtype=float))
    nr = refs.size
    n = ks.shape[0] * nr
    fl = fly(np.tile(np.asarray(l_ref_zp, float), (n, 1)), np.repeat(ks, nr, axis=0),
             np.tile(refs, ks.shape[0]), duration, params=p, record_momentum=False)  # fmt: skip
    out = []
    for g in range(ks.shape[0]):
        ms = [flight_metrics(fl, p, g * nr + j) for j in range(nr)]
        out.append(
            SweepResult(
                refs_deg=np.asarray(refs_deg, dtype=float),
                final_mean_pitch_deg=np.array([m.final_mean_pitch_deg for m in ms]),
                held=np.array([m.held for m in ms]),
                final_change=np.array([m.final_change for m in ms]),
                transient_s=np.array(
                    [math.nan if m.transient_s is None else m.transient_s for m in ms]
                ),
                swing_deg=np.array([m.swing_deg for m in ms]),
                final_velocity=np.array([m.final_velocity for m in ms]),
            )
        )
    return out


def reference_sweep(
    l_ref_zp, K_c, refs_deg, duration: float, *, params: AerobatParams | None = None
) -> SweepResult:
    """Fly the closed loop once per reference (one batched call) and judge each hold."""
    return reference_sweeps(l_ref_zp, K_c, refs_deg, duration, params=params)[0]


@dataclass(frozen=True)
class TrimMap:
    """Cycle-mean loads with the body held at a fixed attitude and velocity
    (:func:`aerobat_gym.physics.loads.held_body_loads`).

    Attributes:
        fdc_lengths: (4,) m.
        pitch_deg: (P,) pitch angles; speed: (S,) forward speeds (world x), m/s;
        climb: (C,) vertical speeds (world z), m/s.
        lift: (C, S, P) cycle-mean world-z force, N.
        forward_force: (C, S, P) cycle-mean world-x force, N.
        pitch_moment_up: (C, S, P) cycle-mean nose-up moment about the system CoM, N m.
        weight: robot weight, N.
    """

    fdc_lengths: np.ndarray
    pitch_deg: np.ndarray
    speed: np.ndarray
    climb: np.ndarray
    lift: np.ndarray
    forward_force: np.ndarray
    pitch_moment_up: np.ndarray
    weight: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "fdc_lengths_mm": (self.fdc_lengths * 1e3).tolist(),
            "pitch_deg": self.pitch_deg.tolist(),
            "speed_m_s": self.speed.tolist(),
            "climb_m_s": self.climb.tolist(),
            "lift_mN": _nan_to_none(self.lift * 1e3),
            "forward_force_mN": _nan_to_none(self.forward_force * 1e3),
            "pitch_moment_nose_up_about_com_mNm": _nan_to_none(self.pitch_moment_up * 1e3),
            "weight_mN": self.weight * 1e3,
        }


def _nan_to_none(a: np.ndarray) -> list[Any]:
    """Nested lists of ``a`` with NaN as None (JSON has no NaN)."""
    out = np.asarray(a, dtype=float).astype(object)
    out[np.isnan(a)] = None
    return out.tolist()


def trim_map(
    fdc_lengths,
    pitch_deg,
    speed,
    climb=(0.0,),
    *,
    params: AerobatParams | None = None,
    num_points: int = 36,
) -> TrimMap:
    """Cycle-mean loads over a (climb, speed, pitch) grid at constant FDC lengths, with the body
    held at R(pitch) moving at v_world = (speed, 0, climb) without rotating, and the moment about
    the instantaneous system CoM. Within-wingbeat body motion is left out: this is the
    quasi-steady trim picture. Where the held body's inflow has no fixed point
    (:class:`~aerobat_gym.physics.loads.InflowConvergenceError`) the three loads are NaN."""
    p = params or AerobatParams()
    lens = np.asarray(fdc_lengths, dtype=float)
    cycle = wing_cycle(lens, p, num_points)
    pitches = np.asarray(pitch_deg, dtype=float)
    speeds = np.asarray(speed, dtype=float)
    climbs = np.asarray(climb, dtype=float)
    shape = (climbs.size, speeds.size, pitches.size)
    lift, fwd, mom = np.empty(shape), np.empty(shape), np.empty(shape)
    for c, vz in enumerate(climbs):
        for s, vx in enumerate(speeds):
            for j, th in enumerate(pitches):
                try:
                    loads = held_body_loads(
                        cycle, pitch=math.radians(th), v_world=(vx, 0.0, vz), params=p
                    )
                except InflowConvergenceError:  # no held-body loads there: a gap in the map
                    lift[c, s, j] = fwd[c, s, j] = mom[c, s, j] = math.nan
                    continue
                f = loads.mean_force_world
                lift[c, s, j], fwd[c, s, j] = f[2], f[0]
                mom[c, s, j] = loads.pitch_moment_nose_up
    return TrimMap(
        lens.copy(), pitches, speeds, climbs, lift, fwd, mom, p.mass.total_mass * p.world.gravity
    )
