"""Metrics of recorded signals that more than one report prints, computed in one place.

The body swings by tens of degrees within every wingbeat (the wings carry half the robot's
mass, docs/reproduction.md), so pitch is judged on its wingbeat mean, and a periodic flight on
its state sampled once per wingbeat at the same crank phase. Pure NumPy: no Gymnasium, no
Stable-Baselines3. Time runs along axis 0 of every series.

Used by the paper's reproduction (``studies/reproduction/``: flight metrics, costs, plots), the
agents' evaluation (:func:`episode_metrics`, ``agents/evaluation``) and the training callbacks
(``agents/callbacks.py`` logs :func:`wingbeat_rmse` of :func:`judged_error` for its evaluation
episodes), so no two reports compute one quantity twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def wingbeat_mean(x: np.ndarray, samples_per_beat: int) -> np.ndarray:
    """Trailing moving average over one wingbeat along axis 0.

    Args:
        x: (K, ...) series sampled at a constant interval, any unit.
        samples_per_beat: M, samples in one wingbeat period.

    Returns:
        (K, ...) in the unit of ``x``: entry k >= M is the mean of x[k - M + 1 : k + 1]; the
        first wingbeat (k < M) is NaN.
    """
    x = np.asarray(x, dtype=float)
    c = np.cumsum(np.concatenate([np.zeros((1, *x.shape[1:])), x]), axis=0)
    out = np.full_like(x, np.nan)
    m = samples_per_beat
    out[m:] = (c[m + 1 :] - c[1:-m]) / m
    return out


def time_from_which(ok: np.ndarray, t: np.ndarray) -> float | None:
    """Earliest time from which a condition holds to the end.

    Args:
        ok: (K,) bool, the condition at each sample.
        t: (K,) sample times, s.

    Returns:
        The earliest t[k] with ok[k:] all true, s; None if ok is empty or ok[-1] is false.
    """
    if ok.size == 0 or not ok[-1]:
        return None
    bad = np.nonzero(~ok)[0]
    return float(t[0] if bad.size == 0 else t[bad[-1] + 1])


def settling_time(t: np.ndarray, x: np.ndarray, target: float, tol: float) -> float | None:
    """Time after which a signal stays within a band around its target.

    Args:
        t: (K,) sample times, s.
        x: (K,) signal (e.g. the wingbeat-mean pitch, rad); NaN samples (the first wingbeat of
            :func:`wingbeat_mean`) are left out.
        target: the value to settle at, unit of ``x``.
        tol: half-width of the band, unit of ``x``; |x - target| <= tol counts as inside.

    Returns:
        The earliest finite-sample time from which x stays inside the band, s; None if the last
        finite sample is outside (not settled) or there is none.
    """
    valid = np.isfinite(x)
    ok = np.abs(x[valid] - target) <= tol
    return time_from_which(ok, t[valid])


def rms(x: np.ndarray) -> float:
    """Root mean square of all entries of ``x`` (of an error signal: its RMSE), unit of x."""
    return float(np.sqrt(np.mean(x**2)))


def beat_relative_change(states: np.ndarray) -> np.ndarray:
    """Wingbeat-to-wingbeat relative change of a state sampled once per wingbeat.

    Args:
        states: (B, D) state at the same phase of B consecutive wingbeats, SI units (the
            reproduction uses pitch rad, v_world m/s, omega_body rad/s).

    Returns:
        (B - 1,) |x_k - x_(k-1)| / |x_k| (Euclidean norms, |x_k| floored at 1e-12),
        dimensionless; 0 for an exactly periodic flight.
    """
    return np.linalg.norm(np.diff(states, axis=0), axis=1) / np.maximum(
        np.linalg.norm(states[1:], axis=1), 1e-12
    )


def limit_cycle_time(beat_times: np.ndarray, change: np.ndarray, tol: float) -> float | None:
    """Time from which a flight is in a limit cycle.

    Args:
        beat_times: (B,) times of the once-per-wingbeat samples, s.
        change: (B - 1,) :func:`beat_relative_change` of those samples.
        tol: threshold on the relative change, dimensionless (e.g. 0.01).

    Returns:
        The earliest beat time from which the change stays below ``tol``, s; None if the last
        change is not below it or there are fewer than two beats.
    """
    return time_from_which(change < tol, beat_times[1:])


def samples_per(period: float, dt: float, what: str = "the period") -> int:
    """Samples of interval ``dt`` in ``period``.

    Args:
        period: the span to divide, s (a wingbeat, a control period, a flight).
        dt: the sample interval, s.
        what: the span's name in the error.

    Returns:
        period / dt, a whole number >= 1.

    Raises:
        ValueError: the period is not a whole number of samples.
    """
    n = round(period / dt)
    if n < 1 or abs(n * dt - period) > 1e-9 * max(1.0, period):
        raise ValueError(f"{what} = {period} s is not a whole number of samples of {dt} s")
    return n


def samples_per_beat(beat_period: float, dt: float) -> int:
    """Samples of interval ``dt`` in one wingbeat (:func:`samples_per`).

    Args:
        beat_period: the wingbeat period, s (0.1 s at 10 Hz).
        dt: the sample interval, s (an env's control period: 0.02 s at 50 Hz; the
            reproduction's recording: 5 ms).

    Returns:
        M = beat_period / dt.

    Raises:
        ValueError: the period is not a whole number of samples (a trailing mean over a
            fraction of a beat would keep part of the within-beat swing).
    """
    return samples_per(beat_period, dt, "the wingbeat period")


def tail_mean(x: np.ndarray, samples: int, samples_per_beat: int) -> float | np.ndarray:
    """Mean over the last whole wingbeats of a series, along axis 0.

    Args:
        x: (K, ...) series, any unit.
        samples: how many trailing samples to average, rounded down to whole wingbeats (at
            least one); all of ``x`` if it is shorter.
        samples_per_beat: M.

    Returns:
        The mean of those samples, unit of ``x``: a float for (K,), an array of the trailing
        shape otherwise; over whole wingbeats it is the mean of the wingbeat means.
    """
    x = np.asarray(x, dtype=float)
    n = max(samples_per_beat, samples - samples % samples_per_beat)
    m = np.mean(x[-n:], axis=0)
    return float(m) if x.ndim == 1 else m


def wingbeat_rmse(error: np.ndarray, samples_per_beat: int) -> float:
    """RMS of the wingbeat mean of an error signal (the pitch RMSE the tasks are judged on).

    Args:
        error: (K,) error at a constant interval (theta_ref - theta, rad), finite.
        samples_per_beat: M.

    Returns:
        RMS over k >= M of :func:`wingbeat_mean` (the first wingbeat has no mean yet), unit of
        ``error``; the plain RMS when the series is shorter than a wingbeat and a beat.
    """
    mean = wingbeat_mean(error, samples_per_beat)
    finite = mean[np.isfinite(mean)]
    return rms(finite) if finite.size else rms(np.asarray(error, dtype=float))


def settled_rmse(error: np.ndarray, samples_per_beat: int, dt: float, start_s: float) -> float:
    """RMS of the wingbeat mean of an error signal over the settled window: the means at
    t >= ``start_s`` (:func:`wingbeat_rmse` without the start's transient).

    Args:
        error: (K,) error sampled every ``dt`` from t = 0 (theta_ref - theta, rad), finite.
        samples_per_beat: M.
        dt: the sample interval, s (> 0).
        start_s: start of the window, s; each mean in it covers the wingbeat ending at its
            sample, so the first one starts a wingbeat before ``start_s``.

    Returns:
        The RMS, unit of ``error``; NaN when no sample has t >= ``start_s``.
    """
    if not dt > 0:
        return math.nan
    mean = wingbeat_mean(error, samples_per_beat)
    first = max(samples_per_beat, math.ceil(start_s / dt - 1e-9))
    window = mean[first:]
    return rms(window) if window.size else math.nan


#: Settling band of the wingbeat-mean pitch about its reference, rad (the reproduction's
#: "pitch held": within 3 deg).
SETTLE_TOL = math.radians(3.0)
#: Sink rate window: the last this many seconds of an episode, s.
SINK_WINDOW_S = 2.0
#: Start of the settled window, s from the reset: the settled-window RMSE leaves out the first
#: second, the transient of the start (docs/evaluation.md).
SETTLED_FROM_S = 1.0


@dataclass(frozen=True)
class EpisodeMetrics:
    """What an evaluation reports of one episode (SI units; degrees in :meth:`to_dict`).

    Attributes:
        duration_s: time flown, s.
        survived: the episode reached its time limit (no termination).
        pitch_rmse_wingbeat: RMS of the wingbeat-mean pitch error, rad.
        pitch_rmse_settled: the same over the settled window, the wingbeat means at
            t >= SETTLED_FROM_S (1 s), rad; NaN when the full episode is not longer than that.
        pitch_rmse: RMS of the instantaneous pitch error (sampled once per control step), rad.
        settling_time_s: time from which the wingbeat-mean error stays within SETTLE_TOL to
            the end, s; the episode length when it never does or the episode terminated.
        settled: it settled (and survived).
        fdc_effort: mean |a| over steps and FDC components, a in [-1, 1] the normalized FDC
            reference (0: the box centre; 1: an end of the box).
        fdc_travel: commanded FDC travel, sum over components of |l_ref(k) - l_ref(k-1)|
            per second flown, m/s.
        sink_rate: mean descent speed -v_z over the last SINK_WINDOW_S (whole wingbeats),
            m/s, positive down.
    """

    duration_s: float
    survived: bool
    pitch_rmse_wingbeat: float
    pitch_rmse: float
    pitch_rmse_settled: float
    settling_time_s: float
    settled: bool
    fdc_effort: float
    fdc_travel: float
    sink_rate: float

    def to_dict(self) -> dict[str, float | bool]:
        """The report's names and units (deg, s, mm/s, m/s)."""
        return {
            "pitch_rmse_wingbeat_deg": float(np.degrees(self.pitch_rmse_wingbeat)),
            "pitch_rmse_settled_deg": float(np.degrees(self.pitch_rmse_settled)),
            "pitch_rmse_deg": float(np.degrees(self.pitch_rmse)),
            "settling_time_s": self.settling_time_s,
            "settled": self.settled,
            "survived": self.survived,
            "duration_s": self.duration_s,
            "fdc_effort": self.fdc_effort,
            "fdc_travel_mm_s": self.fdc_travel * 1e3,
            "sink_rate_m_s": self.sink_rate,
        }


def failed_error(pitch_error: np.ndarray, samples: int, limit: float) -> np.ndarray:
    """A pitch-error series carried to the episode's full length at the termination limit.

    An episode that ends early would otherwise be judged on the part it flew. Like the env's
    termination charge, the rest of the episode counts at the limit, with the sign of the last
    error; non-finite errors (a diverged step) count at the limit too.

    Args:
        pitch_error: (K,) error theta_ref - theta, rad.
        samples: the full episode's sample count (>= K).
        limit: the termination limit on |error|, rad.

    Returns:
        (samples,) error, rad.
    """
    err = np.asarray(pitch_error, dtype=float)
    err = np.where(np.isfinite(err), err, limit)
    last = err[-1] if err.size else limit
    return np.concatenate([err, np.full(samples - err.size, np.copysign(limit, last))])


def judged_error(
    pitch_error: np.ndarray, *, episode_samples: int, survived: bool, error_limit: float
) -> np.ndarray:
    """The pitch-error series an episode is judged on: as flown if it survived, else carried
    to its full length at the limit (:func:`failed_error`). The evaluation and the training
    callbacks both take their RMSEs of this series.

    Args:
        pitch_error: (K,) error theta_ref - theta from the reset on, rad.
        episode_samples: samples of a full-length episode (time limit + 1).
        survived: the episode reached its time limit.
        error_limit: the termination limit on |pitch error|, rad.

    Returns:
        (K,) or (episode_samples,) error, rad.
    """
    if survived:
        return np.asarray(pitch_error, dtype=float)
    return failed_error(pitch_error, episode_samples, error_limit)


def episode_metrics(
    t: np.ndarray,
    pitch_error: np.ndarray,
    v_world_z: np.ndarray,
    actions: np.ndarray,
    *,
    samples_per_beat: int,
    episode_samples: int,
    survived: bool,
    error_limit: float,
    action_half_range: np.ndarray,
    settle_tol: float = SETTLE_TOL,
    sink_window_s: float = SINK_WINDOW_S,
    settled_from_s: float = SETTLED_FROM_S,
) -> EpisodeMetrics:
    """The per-episode metrics of a recorded episode (see :class:`EpisodeMetrics`).

    Args:
        t: (K,) sample times from the reset (t[0] = 0) at a constant interval, s.
        pitch_error: (K,) theta_ref - theta at those times, rad.
        v_world_z: (K,) vertical body velocity at those times, world, m/s (positive up).
        actions: (K - 1, A) normalized actions in [-1, 1], the one held before each sample
            after the first.
        samples_per_beat: M, samples in one wingbeat.
        episode_samples: samples of a full-length episode (time limit + 1); a terminated
            episode's error is carried to it at ``error_limit`` (:func:`failed_error`).
        survived: the episode reached its time limit.
        error_limit: the termination limit on |pitch error|, rad.
        action_half_range: (A,) metres per unit of action (half the FDC box).
        settle_tol: settling band, rad.
        sink_window_s: sink-rate window, s.
        settled_from_s: start of the settled window, s.
    """
    t = np.asarray(t, dtype=float)
    actions = np.clip(np.asarray(actions, dtype=float), -1.0, 1.0)
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    err = judged_error(
        pitch_error, episode_samples=episode_samples, survived=survived, error_limit=error_limit
    )
    mean_err = wingbeat_mean(err, samples_per_beat)
    episode_s = (episode_samples - 1) * dt
    settle = None
    if survived:
        settle = settling_time(t, mean_err, 0.0, settle_tol)
    duration = float(t[-1])
    travel = np.abs(np.diff(actions, axis=0)) * np.asarray(action_half_range, dtype=float)
    vz = np.asarray(v_world_z, dtype=float)
    vz = vz[np.isfinite(vz)]
    return EpisodeMetrics(
        duration_s=duration,
        survived=bool(survived),
        pitch_rmse_wingbeat=wingbeat_rmse(err, samples_per_beat),
        pitch_rmse=rms(err),
        pitch_rmse_settled=settled_rmse(err, samples_per_beat, dt, settled_from_s),
        settling_time_s=episode_s if settle is None else settle,
        settled=settle is not None,
        fdc_effort=float(np.mean(np.abs(actions))) if actions.size else 0.0,
        fdc_travel=float(travel.sum() / duration) if duration > 0 else 0.0,
        sink_rate=-float(tail_mean(vz, round(sink_window_s / dt) if dt else 1, samples_per_beat)),
    )
