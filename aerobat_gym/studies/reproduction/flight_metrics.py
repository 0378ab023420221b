"""Summary of one recorded flight: the hold of the reference, the transient, the limit-cycle
check, the within-wingbeat swing and the flight's speeds, judged on the wingbeat mean of the
unfolded pitch (see the package docstring).

The flight's means over the last :data:`HOLD_WINDOW_S` (:func:`window_means`) are taken over
whole wingbeats of the recorded samples, each crank phase once. They need the recording's fine
sampling: a mean of samples taken once per 20 ms control tick (5 per 100 ms wingbeat, always
at the same crank phases) folds the 5th wingbeat harmonic of the vertical velocity into the
mean (docs/as_built_flight.md, "Which figures are which")."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aerobat_gym import metrics
from aerobat_gym.metrics import (
    SETTLE_TOL,
    beat_relative_change,
    limit_cycle_time,
    settling_time,
    wingbeat_mean,
)
from aerobat_gym.params import AerobatParams

from .flights import Flight, samples_per_beat, wingbeat_period

#: Tolerance of "pitch held": the wingbeat-mean pitch within this of the reference, rad
#: (33 +- 3 deg for the paper's reference): the evaluation's settling band, one definition.
HOLD_TOL = SETTLE_TOL
#: The hold is judged over the last this many seconds of a flight.
HOLD_WINDOW_S = 2.0
#: Limit-cycle threshold on the wingbeat-to-wingbeat relative change of the body state.
LIMIT_CYCLE_TOL = 0.01
#: The open loop must not flip past the vertical within this time, s.
FLIP_WINDOW_S = 2.0


@dataclass(frozen=True)
class FlightMetrics:
    """Summary of one robot's flight (angles in degrees at this edge).

    Attributes:
        transient_s: time after which the wingbeat-mean pitch stays within HOLD_TOL of the
            reference to the end (None: not settled, or open loop).
        held: wingbeat-mean pitch within HOLD_TOL of the reference over the last
            HOLD_WINDOW_S, no divergence.
        final_mean_pitch_deg: wingbeat-mean pitch at the end.
        hold_window_range_deg: (min, max) of the wingbeat-mean pitch over the last
            HOLD_WINDOW_S.
        final_error_deg: reference minus the final wingbeat-mean pitch.
        swing_deg: max - min of the instantaneous pitch over the last wingbeat.
        max_abs_pitch_early_deg: largest |instantaneous pitch| within FLIP_WINDOW_S (> 90: the
            robot flipped past vertical).
        beat_times: (B,) times of the once-per-wingbeat samples, s.
        beat_change: (B - 1,) relative change of the body state between consecutive beats.
        limit_cycle_s: time from which beat_change stays below LIMIT_CYCLE_TOL (None: never).
        crank_phase_spread_deg: spread of the crank angle over the beat samples (0 = same phase).
        final_velocity: (3,) wingbeat-mean body velocity at the end, world, m/s.
        diverged: the simulation diverged.
        fdc_on_box_fraction: share of the samples of the last HOLD_WINDOW_S with an FDC
            reference at an end of the box (NaN: references not recorded).
        forward_speed_body: mean body-frame velocity along body x over the last
            HOLD_WINDOW_S, m/s (< 0: tail first; NaN: not recorded).
        flow_angle_deg: :func:`flow_angle_deg` of ``window_air_wings_body``, deg: near 0 for
            flight along the body axis (NaN: not recorded).
        window_pitch_deg: mean unfolded pitch over the last HOLD_WINDOW_S (whole wingbeats,
            :func:`window_means`), deg.
        window_velocity: (3,) mean body velocity over the last HOLD_WINDOW_S, world, m/s.
        window_velocity_body: (3,) the same in body coordinates (x forward, z up when level),
            m/s (NaN: not recorded).
        window_air_wings_body: (3,) mean air the wings meet over the last HOLD_WINDOW_S (wind
            minus velocity plus the induced velocity), body coordinates, m/s (NaN: not
            recorded).
    """

    transient_s: float | None
    held: bool
    final_mean_pitch_deg: float
    hold_window_range_deg: tuple[float, float]
    final_error_deg: float
    swing_deg: float
    max_abs_pitch_early_deg: float
    beat_times: np.ndarray
    beat_change: np.ndarray
    limit_cycle_s: float | None
    crank_phase_spread_deg: float
    final_velocity: np.ndarray
    diverged: bool
    fdc_on_box_fraction: float = math.nan
    forward_speed_body: float = math.nan
    flow_angle_deg: float = math.nan
    window_pitch_deg: float = math.nan
    window_velocity: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    window_velocity_body: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    window_air_wings_body: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))

    @property
    def flipped_early(self) -> bool:
        """The instantaneous pitch passed the vertical within FLIP_WINDOW_S."""
        return self.max_abs_pitch_early_deg > 90.0

    @property
    def final_change(self) -> float:
        """The last wingbeat-to-wingbeat relative change (inf if fewer than two beats)."""
        return float(self.beat_change[-1]) if self.beat_change.size else math.inf

    @property
    def sink_rate(self) -> float:
        """Descent speed over the last wingbeat, m/s (positive down); over the last
        HOLD_WINDOW_S: :attr:`window_sink_rate`."""
        return -float(self.final_velocity[2])

    @property
    def window_sink_rate(self) -> float:
        """Mean descent speed over the last HOLD_WINDOW_S, m/s (positive down)."""
        return -float(self.window_velocity[2])

    @property
    def forward_speed(self) -> float:
        """Wingbeat-mean world-x speed at the end, m/s (the nose points to +x at the start;
        negative: flying backwards)."""
        return float(self.final_velocity[0])

    def to_dict(self) -> dict[str, Any]:
        return {
            "transient_s": self.transient_s,
            "held": self.held,
            "final_mean_pitch_deg": self.final_mean_pitch_deg,
            "hold_window_range_deg": list(self.hold_window_range_deg),
            "final_error_deg": self.final_error_deg,
            "swing_deg": self.swing_deg,
            "max_abs_pitch_early_deg": self.max_abs_pitch_early_deg,
            "flipped_early": self.flipped_early,
            "beat_times_s": self.beat_times.tolist(),
            "beat_relative_change": self.beat_change.tolist(),
            "final_beat_relative_change": self.final_change,
            "limit_cycle_s": self.limit_cycle_s,
            "crank_phase_spread_deg": self.crank_phase_spread_deg,
            "final_velocity_world": self.final_velocity.tolist(),
            "sink_rate_m_s": self.sink_rate,
            "forward_speed_m_s": self.forward_speed,
            "diverged": self.diverged,
            "fdc_on_box_fraction": _finite_or_none(self.fdc_on_box_fraction),
            "forward_speed_body_m_s": _finite_or_none(self.forward_speed_body),
            "flow_angle_deg": _finite_or_none(self.flow_angle_deg),
            "window_pitch_deg": _finite_or_none(self.window_pitch_deg),
            "window_velocity_world_m_s": _vector_or_none(self.window_velocity),
            "window_sink_rate_m_s": _finite_or_none(self.window_sink_rate),
            "window_velocity_body_m_s": _vector_or_none(self.window_velocity_body),
            "window_air_wings_body_m_s": _vector_or_none(self.window_air_wings_body),
        }


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _vector_or_none(v: np.ndarray) -> list[float] | None:
    return [float(x) for x in v] if np.all(np.isfinite(v)) else None


def flow_angle_deg(air_body) -> float:
    """Angle between an air velocity and the chord line (body x), deg in [0, 90], whichever way
    along the chord the air comes: atan2(|(a_y, a_z)|, |a_x|).

    Args:
        air_body: (3,) air velocity the wings meet, body coordinates, m/s.
    """
    a = np.asarray(air_body, dtype=float)
    return math.degrees(math.atan2(math.hypot(a[1], a[2]), abs(a[0])))


def window_samples(flight: Flight, params: AerobatParams) -> int:
    """How many of the flight's last samples the window means take: the whole wingbeats
    nearest HOLD_WINDOW_S (20 beats, 400 samples at 10 Hz and 5 ms), at most the flight's
    whole beats (one beat if it is shorter), at the flight's own sample interval.

    Raises:
        ValueError: the wingbeat is not a whole number of the flight's samples.
    """
    period = wingbeat_period(params)
    spb = metrics.samples_per_beat(period, float(flight.t[1] - flight.t[0]))
    beats = min(round(HOLD_WINDOW_S / period), (flight.t.size - 1) // spb)
    return max(1, beats) * spb


def window_means(flight: Flight, params: AerobatParams | None = None, i: int = 0) -> dict:
    """Means of robot i's flight over the last HOLD_WINDOW_S, whole wingbeats, each crank phase
    once (:func:`window_samples`). At the recording's SAMPLE_DT (20 samples per beat) the
    sample mean is the time mean: on the as-built hold it agrees with the mean of every 2.5 ms
    physics step to 0.001 deg of flow angle and 0.0001 m/s of sink. 5 samples per beat do not
    (the module docstring).

    Returns:
        ``pitch_deg`` (unfolded pitch, deg), ``velocity`` (3,) world m/s, ``velocity_body``
        (3,) m/s and ``air_wings_body`` (3,) m/s (NaN where not recorded).
    """
    p = params or AerobatParams()
    n = window_samples(flight, p)
    nan3 = np.full(3, math.nan)
    vb, air = flight.v_body, flight.air_wings_body
    return {
        "pitch_deg": math.degrees(float(np.mean(flight.pitch[-n:, i]))),
        "velocity": np.mean(flight.v_world[-n:, i], axis=0),
        "velocity_body": nan3 if vb is None else np.mean(vb[-n:, i], axis=0),
        "air_wings_body": nan3 if air is None else np.mean(air[-n:, i], axis=0),
    }


def beat_states(flight: Flight, samples_per_beat: int, i: int = 0) -> np.ndarray:
    """(B, 7) body state once per wingbeat (same crank phase): pitch (rad), v_world (m/s),
    omega_body (rad/s) of robot i, at t = 0, T, 2T, ..."""
    idx = np.arange(0, flight.t.size, samples_per_beat)
    return np.column_stack(
        [flight.pitch[idx, i], flight.v_world[idx, i], flight.omega_body[idx, i]]
    )


def flight_metrics(
    flight: Flight, params: AerobatParams | None = None, i: int = 0
) -> FlightMetrics:
    """Transient, hold, limit-cycle check, swing and speeds of robot i.

    The limit-cycle state is x = (pitch, v_world, omega_body) in SI units sampled once per
    wingbeat at the same crank phase; the relative change is |x_k - x_(k-1)| / |x_k|
    (:func:`aerobat_gym.metrics.beat_relative_change`).
    """
    p = params or AerobatParams()
    spb = samples_per_beat(p)
    t = flight.t
    pitch = flight.pitch[:, i]
    mean_pitch = wingbeat_mean(pitch, spb)
    ref = float(flight.pitch_ref[i])
    diverged = bool(flight.diverged[i])
    window = t >= t[-1] - HOLD_WINDOW_S
    hold_vals = mean_pitch[window]
    hold_vals = hold_vals[np.isfinite(hold_vals)]
    transient = None
    held = False
    if math.isfinite(ref) and not diverged:
        transient = settling_time(t, mean_pitch, ref, HOLD_TOL)
        held = bool(hold_vals.size and np.all(np.abs(hold_vals - ref) <= HOLD_TOL))
    xs = beat_states(flight, spb, i)
    idx = np.arange(0, t.size, spb)
    change = beat_relative_change(xs)
    crank = np.unwrap(flight.crank[idx, i])
    spread = float(np.ptp((crank - crank[0] + math.pi) % (2 * math.pi) - math.pi))
    early = t <= FLIP_WINDOW_S
    final_mean = float(mean_pitch[-1])
    means = window_means(flight, p, i)
    on_box = math.nan
    if flight.fdc_ref is not None:
        # the references held over the means' window, each control tick as long as it holds
        refs = flight.fdc_ref[-window_samples(flight, p) :, i]
        lo, hi = np.asarray(p.fdc_min), np.asarray(p.fdc_max)
        at_end = np.isclose(refs, lo, rtol=0.0, atol=1e-9) | np.isclose(refs, hi, rtol=0.0,
                                                                        atol=1e-9)  # fmt: skip
        on_box = float(np.mean(np.any(at_end, axis=1)))
    forward = float(means["velocity_body"][0])
    flow = flow_angle_deg(means["air_wings_body"])
    return FlightMetrics(
        transient_s=transient,
        held=held,
        final_mean_pitch_deg=math.degrees(final_mean),
        hold_window_range_deg=(
            (math.degrees(float(hold_vals.min())), math.degrees(float(hold_vals.max())))
            if hold_vals.size
            else (math.nan, math.nan)
        ),
        final_error_deg=math.degrees(ref - final_mean) if math.isfinite(ref) else math.nan,
        swing_deg=math.degrees(float(np.ptp(pitch[-spb - 1 :]))),
        max_abs_pitch_early_deg=math.degrees(float(np.max(np.abs(pitch[early])))),
        beat_times=t[idx],
        beat_change=change,
        limit_cycle_s=limit_cycle_time(t[idx], change, LIMIT_CYCLE_TOL),
        crank_phase_spread_deg=math.degrees(spread),
        final_velocity=np.asarray(wingbeat_mean(flight.v_world[:, i], spb)[-1]),
        diverged=diverged,
        fdc_on_box_fraction=on_box,
        forward_speed_body=forward,
        flow_angle_deg=flow,
        window_pitch_deg=means["pitch_deg"],
        window_velocity=means["velocity"],
        window_velocity_body=means["velocity_body"],
        window_air_wings_body=means["air_wings_body"],
    )
