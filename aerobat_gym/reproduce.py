"""Reproduce the paper's pitch stabilization (§3.2, eqs. 8-9) on this project's model.

The paper first finds constant "zero-path" FDC lengths ``l_ref,zp`` for which open-loop flight
is nearly stable, then the gains ``K_c`` of eq. (8),

    l_ref = l_ref,zp + K_c (theta_y,ref - theta_y),   saturated to the FDC box,

by minimizing eq. (9) over a simulated flight, and shows pitch held near 33 deg with a limit
cycle after about 2 s. This module repeats that procedure:

1. **Zero path** (``--budget full``): differential evolution over the FDC box. Each candidate
   flies open loop for :attr:`Budget.zp_duration` from the simulator's documented initial state;
   the cost is :func:`zero_path_cost` (angular momentum, body velocity, wingbeat-to-wingbeat
   pitch drift and a tumbling penalty). A whole population is one batched, parallel
   :class:`~aerobat_gym.physics.Simulator` call.
2. **Gains** (``--budget full``): differential evolution over ``K_c`` in
   [:data:`K_C_MIN`, :data:`K_C_MAX`] minimizing eq. (9), :func:`eq9_cost`, with the controller
   sampled every ``CONTROL_DT`` (50 Hz) and saturated to the box.
3. **Reference**: a sweep of ``theta_y,ref`` with the closed loop says which references the
   model holds (:func:`reference_sweep`); a trim map of cycle-mean loads against pitch and
   speed (:func:`trim_map`) shows why. If 33 deg is not held, the nearest held reference is
   used and the gains are optimized again for it.
4. **Report**: 5 s open-loop (at ``l_ref,zp``) and closed-loop flights, the limit-cycle check
   (state once per wingbeat, same crank phase), the transient time, the side-by-side table
   with the paper's numbers (Markdown and JSON) and the figures.

"Pitch held" is judged on the wingbeat-mean pitch (a moving average over one wingbeat): the
wings carry half the robot's mass, so the body pitches by roughly +-13 deg within every
wingbeat even in vacuum (docs/reproduction.md), and no FDC setting removes that. "Pitch" is
the simulator's asin(R[2, 0]), which folds at 90 deg; flights also record the unfolded
atan2(R[2, 0], R[0, 0]) (:attr:`Flight.pitch_continuous`). In this model, the limit cycles
that eq. (8) holds lean past vertical.

Command line::

    python -m aerobat_gym.reproduce [--out DIR] [--budget {tiny,fast,full}] [--seed S] [--force]

``fast`` (the default) simulates the shipped values of :mod:`aerobat_gym.control.defaults`
without optimizing; ``full`` runs both optimizations; ``tiny`` is a smoke test of every step
(shipped values on short flights plus a one-generation run of each optimizer). Outputs go to
``results/reproduce-YYYYmmdd-HHMMSS`` unless ``--out`` is given; a folder that already holds a
reproduction is refused (exit code 2) unless ``--force``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aerobat_gym.control import PitchController
from aerobat_gym.control import defaults as shipped
from aerobat_gym.params import FDC_NAMES, AerobatParams
from aerobat_gym.physics import Simulator
from aerobat_gym.physics.aero import evaluate_aero
from aerobat_gym.physics.linkage import solve_cycle, solve_linkage
from aerobat_gym.physics.so3 import rotation_from_euler
from aerobat_gym.studies import _io

# the paper's numbers (§3.2), for side-by-side reporting only: its 12-link KS differs from ours
PAPER_L_REF_ZP_MM = (7.8, 10.5, 6.2, 7.2)
PAPER_K_C = (0.42, -0.26, -0.38, -0.097)  # units not stated in the paper
PAPER_PITCH_REF_DEG = 33.0
PAPER_TRANSIENT_S = 2.0
PAPER_FLIGHT_S = 5.0
PAPER_FDC_NAMES = ("l3b", "l3c", "l8b", "l10b")  # map onto FDC_NAMES (MODEL §3)

#: Bounds of the gain search K_c,min <= K_c <= K_c,max of eq. (9), m/rad per FDC [ours]. At
#: 0.1 m/rad a 1 deg error moves an FDC by 1.75 mm, 60 % of the narrowest range (L5b, 2.9 mm):
#: larger gains only saturate.
K_C_MAX = (0.1, 0.1, 0.1, 0.1)
K_C_MIN = (-0.1, -0.1, -0.1, -0.1)

#: When 33 deg is out of reach, the gains are optimized for references this far below the
#: open-loop attractor's pitch (rounded down to 2.5 deg) together, deg [ours].
BAND_OFFSETS_DEG = (15.0, 10.0, 5.0)

#: Tolerance of "pitch held": the wingbeat-mean pitch within this of the reference, rad.
HOLD_TOL = math.radians(2.0)
#: Limit-cycle threshold on the wingbeat-to-wingbeat relative change of the body state.
LIMIT_CYCLE_TOL = 0.01
#: Instantaneous pitch beyond this counts as tumbling in the zero-path cost, rad.
TUMBLE_PITCH = math.radians(80.0)

#: Weight of the fraction of time spent tumbling in the zero-path cost [ours]: tumbling for
#: the whole flight costs as much as the nominal-length reference flight (cost 1) itself.
TUMBLE_WEIGHT = 1.0
#: Cost added for a robot whose simulation diverged.
DIVERGED_COST = 1e6

#: Sample interval of recorded flights, s (20 samples per 10 Hz wingbeat).
SAMPLE_DT = 0.005

EXIT_REFUSED = 2

#: Files one reproduction writes into its output folder.
TABLE_MD = "reproduction.md"
DATA_JSON = "reproduction.json"
OPEN_LOOP_PNG = "open_loop.png"
CLOSED_LOOP_PNG = "closed_loop.png"
LIMIT_CYCLE_PNG = "limit_cycle.png"
TRIM_MAP_PNG = "trim_map.png"
SWEEP_PNG = "reference_sweep.png"
OUTPUT_FILES = (
    TABLE_MD,
    DATA_JSON,
    OPEN_LOOP_PNG,
    CLOSED_LOOP_PNG,
    LIMIT_CYCLE_PNG,
    TRIM_MAP_PNG,
    SWEEP_PNG,
)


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


def _grid(lo: float, hi: float, step: float) -> tuple[float, ...]:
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
        sweep_refs_deg=(20.0, 40.0, 60.0),
        sweep_duration=1.0,
        trim_pitch_deg=_grid(0.0, 90.0, 30.0),
        trim_speed=_grid(-2.0, 2.0, 2.0),
        trim_points=12,
    ),
    "fast": Budget(
        "fast",
        optimize=False,
        smoke_optimize=False,
        zp_duration=1.0,
        kc_duration=2.0,
        zp_popsize=8,
        kc_popsize=8,
        zp_maxiter=0,
        kc_maxiter=0,
        flight_duration=5.0,
        sweep_refs_deg=_grid(0.0, 85.0, 2.5),
        sweep_duration=5.0,
        trim_pitch_deg=_grid(0.0, 90.0, 5.0),
        trim_speed=_grid(-3.0, 3.0, 0.5),
        trim_points=36,
    ),
    "full": Budget(
        "full",
        optimize=True,
        smoke_optimize=False,
        zp_duration=1.0,
        kc_duration=2.0,
        zp_popsize=8,
        kc_popsize=8,
        zp_maxiter=20,
        kc_maxiter=12,
        flight_duration=5.0,
        sweep_refs_deg=_grid(0.0, 85.0, 2.5),
        sweep_duration=5.0,
        trim_pitch_deg=_grid(0.0, 90.0, 5.0),
        trim_speed=_grid(-3.0, 3.0, 0.5),
        trim_points=36,
    ),
}


# flights
@dataclass
class Flight:
    """Recorded flight of N robots, sampled every ``SAMPLE_DT``.

    Attributes:
        t: (K,) time, s.
        pitch: (K, N) pitch, rad.
        v_world: (K, N, 3) body velocity, world, m/s.
        omega_body: (K, N, 3) body rates, rad/s.
        angular_momentum: (K, N, 3) total angular momentum about the robot CoM, world,
            kg m^2/s.
        fdc: (K, N, 4) left-wing FDC lengths, m.
        crank: (K, N) crank angle, rad.
        body_z_up: (K, N) world-z component of the body z axis, R_world_body[2, 2]; it turns
            negative when the robot tumbles over (pitch past +-90 deg, belly up).
        pitch_continuous: (K, N) unwrapped atan2(R[2, 0], R[0, 0]), rad: the pitch rotation
            from level without the fold of ``pitch`` = asin(R[2, 0]) at +-90 deg (valid while
            roll and yaw stay 0, as they do with mirror-symmetric wings). 110 deg is the nose
            tilted 20 deg past vertical, which ``pitch`` reports as 70 deg.
        diverged: (N,) bool.
        pitch_ref: (N,) reference, rad (NaN in open loop).
    """

    t: np.ndarray
    pitch: np.ndarray
    v_world: np.ndarray
    omega_body: np.ndarray
    angular_momentum: np.ndarray
    fdc: np.ndarray
    crank: np.ndarray
    body_z_up: np.ndarray
    pitch_continuous: np.ndarray
    diverged: np.ndarray
    pitch_ref: np.ndarray

    def robot(self, i: int) -> Flight:
        """The flight of robot i alone (N = 1)."""
        return Flight(
            self.t,
            self.pitch[:, i : i + 1],
            self.v_world[:, i : i + 1],
            self.omega_body[:, i : i + 1],
            self.angular_momentum[:, i : i + 1],
            self.fdc[:, i : i + 1],
            self.crank[:, i : i + 1],
            self.body_z_up[:, i : i + 1],
            self.pitch_continuous[:, i : i + 1],
            self.diverged[i : i + 1],
            self.pitch_ref[i : i + 1],
        )


def wingbeat_period(params: AerobatParams) -> float:
    """One flapping cycle, s (0.1 s at 10 Hz)."""
    return 2.0 * math.pi / params.crank.omega_ref


def _samples_per(period: float, sample_dt: float, what: str) -> int:
    n = round(period / sample_dt)
    if n < 1 or abs(n * sample_dt - period) > 1e-9:
        raise ValueError(f"{what} = {period} s must be a multiple of the sample {sample_dt} s")
    return n


def fly(
    l_ref_zp,
    K_c=None,
    pitch_ref=None,
    duration: float = 5.0,
    *,
    params: AerobatParams | None = None,
    control_dt: float = shipped.CONTROL_DT,
    sample_dt: float = SAMPLE_DT,
    record_momentum: bool = True,
    sim: Simulator | None = None,
) -> Flight:
    """Fly N robots from the simulator's documented initial state (level, at rest, crank at
    -90 deg turning at 10 Hz, FDCs at ``l_ref_zp``) under eq. (8), or open loop.

    Args:
        l_ref_zp: (N, 4) or (4,) zero-path lengths, m.
        K_c: (N, 4) or (4,) gains, m/rad; None = open loop (constant ``l_ref_zp``).
        pitch_ref: (N,) or scalar reference, rad (ignored in open loop).
        duration: flight length, s (a multiple of ``control_dt``).
        params: model parameters.
        control_dt: controller sample time, s (references held in between).
        sample_dt: recording interval, s (divides ``control_dt``).
        record_momentum: also record the angular momentum (costs a little Python per sample).
        sim: a simulator with the right batch size to reuse.
    """
    p = params or AerobatParams()
    zp = np.atleast_2d(np.asarray(l_ref_zp, dtype=float))
    n = zp.shape[0]
    open_loop = K_c is None
    kc = np.zeros((n, 4)) if open_loop else np.broadcast_to(np.asarray(K_c, float), (n, 4))
    ref = np.full(n, math.nan) if open_loop else np.broadcast_to(np.asarray(pitch_ref, float), (n,))
    if sim is None or sim.num_robots != n:
        sim = Simulator(p, num_robots=n, parallel=n > 1)
    controllers = (
        None
        if open_loop
        else [
            PitchController(zp[i], kc[i], float(ref[i]), sim.fdc_min, sim.fdc_max) for i in range(n)
        ]
    )
    per_tick = _samples_per(control_dt, sample_dt, "control_dt")
    n_ticks = _samples_per(duration, control_dt, "duration")
    k_total = n_ticks * per_tick + 1
    rec = {
        "pitch": np.empty((k_total, n)),
        "v_world": np.empty((k_total, n, 3)),
        "omega_body": np.empty((k_total, n, 3)),
        "angular_momentum": np.full((k_total, n, 3), np.nan),
        "fdc": np.empty((k_total, n, 4)),
        "crank": np.empty((k_total, n)),
        "body_z_up": np.empty((k_total, n)),
        "pitch_continuous": np.empty((k_total, n)),
    }

    def record(k: int) -> None:
        rec["pitch"][k] = sim.pitch()
        rec["v_world"][k] = sim.body_velocity()
        rec["omega_body"][k] = sim.omega_body()
        rec["fdc"][k] = sim.fdc_lengths()[:, :4]
        rec["crank"][k] = sim.crank_angle()
        R = sim.rotation()
        rec["body_z_up"][k] = R[:, 2, 2]
        rec["pitch_continuous"][k] = np.arctan2(R[:, 2, 0], R[:, 0, 0])
        if record_momentum:
            rec["angular_momentum"][k] = sim.angular_momentum()

    sim.reset(fdc_lengths=zp)
    record(0)
    k = 0
    refs = zp
    for _ in range(n_ticks):
        if controllers is not None:
            th = sim.pitch()
            refs = np.vstack([c(th[i])[0] for i, c in enumerate(controllers)])
        for _ in range(per_tick):
            sim.step(refs, sample_dt)
            k += 1
            record(k)
    rec["pitch_continuous"] = np.unwrap(rec["pitch_continuous"], axis=0)
    t = np.arange(k_total) * sample_dt
    return Flight(t=t, diverged=sim.diverged(), pitch_ref=np.array(ref), **rec)


# metrics
def wingbeat_mean(x: np.ndarray, samples_per_beat: int) -> np.ndarray:
    """Trailing moving average over one wingbeat along axis 0; NaN for the first beat."""
    x = np.asarray(x, dtype=float)
    c = np.cumsum(np.concatenate([np.zeros((1, *x.shape[1:])), x]), axis=0)
    out = np.full_like(x, np.nan)
    m = samples_per_beat
    out[m:] = (c[m + 1 :] - c[1:-m]) / m
    return out


def _first_time_from_then_on(ok: np.ndarray, t: np.ndarray) -> float | None:
    """Earliest t[k] with ok[k:] all true (None if ok[-1] is false)."""
    if not ok[-1]:
        return None
    bad = np.nonzero(~ok)[0]
    return float(t[0] if bad.size == 0 else t[bad[-1] + 1])


@dataclass(frozen=True)
class FlightMetrics:
    """Summary of one robot's flight (angles in degrees at this edge).

    Attributes:
        transient_s: time after which the wingbeat-mean pitch stays within HOLD_TOL of the
            reference to the end (None: not held at the end, or open loop).
        held: the reference is held over the final second and the robot did not diverge.
        final_mean_pitch_deg: wingbeat-mean pitch at the end.
        final_error_deg: reference minus that.
        within_beat_pitch_range_deg: max - min of the instantaneous pitch over the last wingbeat.
        max_abs_pitch_deg: over the whole flight.
        beat_times: (B,) times of the once-per-wingbeat samples, s.
        beat_change: (B - 1,) relative change of the body state between consecutive beats.
        limit_cycle_s: time from which beat_change stays below LIMIT_CYCLE_TOL (None: never).
        crank_phase_spread_deg: spread of the crank angle over the beat samples (0 = same phase).
        final_velocity: (3,) wingbeat-mean body velocity at the end, world, m/s.
        diverged: the simulation diverged.
        final_mean_continuous_pitch_deg: wingbeat-mean of the unfolded pitch at the end.
        max_continuous_pitch_deg: largest unfolded pitch of the flight (> 90: past vertical).
    """

    transient_s: float | None
    held: bool
    final_mean_pitch_deg: float
    final_error_deg: float
    within_beat_pitch_range_deg: float
    max_abs_pitch_deg: float
    beat_times: np.ndarray
    beat_change: np.ndarray
    limit_cycle_s: float | None
    crank_phase_spread_deg: float
    final_velocity: np.ndarray
    diverged: bool
    final_mean_continuous_pitch_deg: float = math.nan
    max_continuous_pitch_deg: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        return {
            "transient_s": self.transient_s,
            "held": self.held,
            "final_mean_pitch_deg": self.final_mean_pitch_deg,
            "final_error_deg": self.final_error_deg,
            "within_beat_pitch_range_deg": self.within_beat_pitch_range_deg,
            "max_abs_pitch_deg": self.max_abs_pitch_deg,
            "beat_times_s": self.beat_times.tolist(),
            "beat_relative_change": self.beat_change.tolist(),
            "final_beat_relative_change": (
                float(self.beat_change[-1]) if self.beat_change.size else None
            ),
            "limit_cycle_s": self.limit_cycle_s,
            "crank_phase_spread_deg": self.crank_phase_spread_deg,
            "final_velocity_world": self.final_velocity.tolist(),
            "diverged": self.diverged,
            "final_mean_continuous_pitch_deg": self.final_mean_continuous_pitch_deg,
            "max_continuous_pitch_deg": self.max_continuous_pitch_deg,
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
    """Transient time, hold, limit-cycle check and pitch statistics of robot i.

    The limit-cycle state is x = (pitch, v_world, omega_body) in SI units sampled once per
    wingbeat at the same crank phase; the relative change is |x_k - x_(k-1)| / |x_k|.
    """
    p = params or AerobatParams()
    spb = _samples_per(wingbeat_period(p), SAMPLE_DT, "wingbeat period")
    t = flight.t
    pitch = flight.pitch[:, i]
    mean_pitch = wingbeat_mean(pitch, spb)
    ref = float(flight.pitch_ref[i])
    diverged = bool(flight.diverged[i])
    transient = None
    held = False
    if math.isfinite(ref) and not diverged:
        valid = np.isfinite(mean_pitch)
        ok = valid & (np.abs(mean_pitch - ref) <= HOLD_TOL)
        transient = _first_time_from_then_on(ok[valid], t[valid])
        last_s = t >= t[-1] - 1.0
        held = bool(np.all(ok[last_s]))
    xs = beat_states(flight, spb, i)
    idx = np.arange(0, t.size, spb)
    change = np.linalg.norm(np.diff(xs, axis=0), axis=1) / np.maximum(
        np.linalg.norm(xs[1:], axis=1), 1e-12
    )
    lc = _first_time_from_then_on(change < LIMIT_CYCLE_TOL, t[idx[1:]]) if change.size else None
    crank = np.unwrap(flight.crank[idx, i])
    spread = float(np.ptp((crank - crank[0] + math.pi) % (2 * math.pi) - math.pi))
    v_mean = wingbeat_mean(flight.v_world[:, i], spb)[-1]
    return FlightMetrics(
        transient_s=transient,
        held=held,
        final_mean_pitch_deg=math.degrees(float(mean_pitch[-1])),
        final_error_deg=math.degrees(ref - float(mean_pitch[-1]))
        if math.isfinite(ref)
        else math.nan,
        within_beat_pitch_range_deg=math.degrees(float(np.ptp(pitch[-spb - 1 :]))),
        max_abs_pitch_deg=math.degrees(float(np.max(np.abs(pitch)))),
        beat_times=t[idx],
        beat_change=change,
        limit_cycle_s=lc,
        crank_phase_spread_deg=math.degrees(spread),
        final_velocity=np.asarray(v_mean),
        diverged=diverged,
        final_mean_continuous_pitch_deg=math.degrees(
            float(wingbeat_mean(flight.pitch_continuous[:, i], spb)[-1])
        ),
        max_continuous_pitch_deg=math.degrees(float(np.max(flight.pitch_continuous[:, i]))),
    )


# costs
def pitch_inertia(params: AerobatParams | None = None) -> float:
    """The robot's pitch inertia about its CoM at the documented initial state, kg m^2:
    d(angular momentum, world y) / d(body pitch rate), wings moving with the body."""
    sim = Simulator(params, num_robots=2, parallel=False)
    sim.reset(omega_body=np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    pi = sim.angular_momentum()
    return float(pi[1, 1] - pi[0, 1])


@dataclass(frozen=True)
class CostScales:
    """RMS values of a reference flight that normalize the cost terms.

    Each term of a cost is (quantity / scale)^2 averaged over the flight and divided by the
    number of terms, so the reference flight itself costs exactly 1 and each of its terms 1/3
    (eq. 9) or 1/3 (zero path: momentum, velocity, drift): every term matters.

    Attributes:
        momentum: RMS |Pi|, kg m^2/s.
        velocity: RMS |v_B|, m/s.
        pitch: RMS pitch error theta_ref - theta, rad (eq. 9; NaN for the zero path).
        drift: RMS wingbeat-to-wingbeat change of the wingbeat-mean pitch, rad per wingbeat
            (zero path; NaN for eq. 9).
        duration: flight length the scales were taken over, s.
    """

    momentum: float
    velocity: float
    pitch: float
    drift: float
    duration: float

    def eq9_weights(self) -> tuple[float, float, float]:
        """(w1, w2, w3) of eq. (9), SI units, with J = sum (...) dt over the flight."""
        d = 3.0 * self.duration
        return (1 / (d * self.momentum**2), 1 / (d * self.velocity**2), 1 / (d * self.pitch**2))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "momentum_rms_kg_m2_s": self.momentum,
            "velocity_rms_m_s": self.velocity,
            "duration_s": self.duration,
        }
        if math.isfinite(self.pitch):
            w1, w2, w3 = self.eq9_weights()
            out |= {"pitch_error_rms_deg": math.degrees(self.pitch), "w1": w1, "w2": w2, "w3": w3}
        if math.isfinite(self.drift):
            out["drift_rms_deg_per_wingbeat"] = math.degrees(self.drift)
        return out


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def _pitch_drift(flight: Flight, params: AerobatParams) -> np.ndarray:
    """(B, N) change of the wingbeat-mean pitch from one wingbeat to the next, rad (the first
    beat against the initial pitch)."""
    spb = _samples_per(wingbeat_period(params), SAMPLE_DT, "wingbeat period")
    mean_pitch = wingbeat_mean(flight.pitch, spb)[spb::spb]
    return np.diff(np.vstack([flight.pitch[:1], mean_pitch]), axis=0)


def eq9_scales(reference: Flight) -> CostScales:
    """Scales from a closed- or open-loop reference flight of one robot with a pitch_ref."""
    s = slice(1, None)  # the samples after each step (the initial state is fixed)
    return CostScales(
        momentum=_rms(np.linalg.norm(reference.angular_momentum[s, 0], axis=1)),
        velocity=_rms(np.linalg.norm(reference.v_world[s, 0], axis=1)),
        pitch=_rms(reference.pitch_ref[0] - reference.pitch[s, 0]),
        drift=math.nan,
        duration=float(reference.t[-1]),
    )


def zero_path_scales(reference: Flight, params: AerobatParams) -> CostScales:
    """Scales from an open-loop reference flight of one robot (the nominal FDC lengths)."""
    s = slice(1, None)
    return CostScales(
        momentum=_rms(np.linalg.norm(reference.angular_momentum[s, 0], axis=1)),
        velocity=_rms(np.linalg.norm(reference.v_world[s, 0], axis=1)),
        pitch=math.nan,
        drift=_rms(_pitch_drift(reference, params)[:, 0]),
        duration=float(reference.t[-1]),
    )


def eq9_terms(flight: Flight, scales: CostScales) -> np.ndarray:
    """(N, 3) the three terms of eq. (9), sum_j (w1 Pi.Pi, w2 v.v, w3 (theta_ref - theta)^2) dt
    over the samples after each step, with the weights of ``scales``."""
    w1, w2, w3 = scales.eq9_weights()
    dt = flight.t[1] - flight.t[0]
    s = slice(1, None)
    pi2 = np.sum(flight.angular_momentum[s] ** 2, axis=2)
    v2 = np.sum(flight.v_world[s] ** 2, axis=2)
    e2 = (flight.pitch_ref[None, :] - flight.pitch[s]) ** 2
    return np.column_stack([w1 * pi2.sum(0), w2 * v2.sum(0), w3 * e2.sum(0)]) * dt


def eq9_cost(flight: Flight, scales: CostScales) -> np.ndarray:
    """(N,) J of eq. (9) (see :func:`eq9_terms`), plus DIVERGED_COST for diverged robots."""
    return eq9_terms(flight, scales).sum(axis=1) + DIVERGED_COST * flight.diverged


def zero_path_terms(flight: Flight, scales: CostScales, params: AerobatParams) -> np.ndarray:
    """(N, 4) zero-path cost terms of open-loop flights: the time means of |Pi|^2 and |v|^2,
    the mean over wingbeats of the squared drift of the wingbeat-mean pitch (each over its
    scale squared, divided by 3), and TUMBLE_WEIGHT x the fraction of samples with
    |pitch| > TUMBLE_PITCH."""
    s = slice(1, None)
    pi2 = np.mean(np.sum(flight.angular_momentum[s] ** 2, axis=2), axis=0) / scales.momentum**2
    v2 = np.mean(np.sum(flight.v_world[s] ** 2, axis=2), axis=0) / scales.velocity**2
    drift2 = np.mean(_pitch_drift(flight, params) ** 2, axis=0) / scales.drift**2
    tumble = TUMBLE_WEIGHT * np.mean(np.abs(flight.pitch[s]) > TUMBLE_PITCH, axis=0)
    return np.column_stack([pi2 / 3, v2 / 3, drift2 / 3, tumble])


def zero_path_cost(flight: Flight, scales: CostScales, params: AerobatParams) -> np.ndarray:
    """(N,) the zero-path cost (sum of :func:`zero_path_terms`) plus DIVERGED_COST."""
    return zero_path_terms(flight, scales, params).sum(axis=1) + DIVERGED_COST * flight.diverged


# optimizations
@dataclass
class OptimizationResult:
    """Best point, its cost, evaluations, generations and wall time of one search."""

    x: np.ndarray
    cost: float
    evaluations: int
    generations: int
    wall_time_s: float
    history: list[float] = field(default_factory=list)
    history_x: list[np.ndarray] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "x": self.x.tolist(),
            "cost": self.cost,
            "evaluations": self.evaluations,
            "generations": self.generations,
            "wall_time_s": self.wall_time_s,
            "best_cost_per_generation": self.history,
            "best_x_per_generation": [np.asarray(v).tolist() for v in self.history_x],
        }


class _BatchObjective:
    """Vectorized objective for scipy's differential evolution: one batched flight per call,
    with a cache of already-flown candidates (DE re-evaluates survivors' neighbours rarely,
    but the polish-free deferred updating re-sends identical trial vectors on convergence)."""

    def __init__(self, evaluate: Callable[[np.ndarray], np.ndarray], tick: Callable[[], None]):
        self._evaluate = evaluate
        self._tick = tick
        self._cache: dict[bytes, float] = {}
        self.evaluations = 0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(x, dtype=float).T)  # (S, dims)
        keys = [np.round(pt, 12).tobytes() for pt in pts]
        todo = [j for j, k in enumerate(keys) if k not in self._cache]
        if todo:
            costs = self._evaluate(pts[todo])
            self.evaluations += len(todo)
            for j, c in zip(todo, costs, strict=True):
                self._cache[keys[j]] = float(c)
        self._tick()
        return np.array([self._cache[k] for k in keys])


def _differential_evolution(objective, bounds, popsize, maxiter, seed, x0, on_generation):
    from scipy.optimize import differential_evolution

    history: list[float] = []
    history_x: list[np.ndarray] = []

    def callback(intermediate_result) -> None:
        history.append(float(intermediate_result.fun))
        history_x.append(np.array(intermediate_result.x))
        on_generation()

    t0 = time.perf_counter()
    res = differential_evolution(
        objective,
        bounds,
        popsize=popsize,
        maxiter=maxiter,
        seed=seed,
        x0=x0,
        tol=0.0,
        polish=False,
        vectorized=True,
        updating="deferred",
        init="sobol",
        callback=callback,
    )
    return res, (history, history_x), time.perf_counter() - t0


def optimize_zero_path(
    budget: Budget,
    scales: CostScales | None = None,
    *,
    params: AerobatParams | None = None,
    seed: int = 0,
    maxiter: int | None = None,
    progress: Callable[[], None] = lambda: None,
) -> OptimizationResult:
    """Constant FDC lengths in the box minimizing :func:`zero_path_cost` (differential
    evolution on box-normalized coordinates, started from the shipped L_REF_ZP). ``scales``
    default to those of the open-loop flight at the nominal lengths (which then costs 1)."""
    p = params or AerobatParams()
    lo, hi = np.array(p.fdc_min), np.array(p.fdc_max)
    if scales is None:
        scales = zero_path_scales(
            fly(p.linkage.fdc_nominal, None, None, budget.zp_duration, params=p), p
        )
    sim_cache: dict[int, Simulator] = {}

    def evaluate(u: np.ndarray) -> np.ndarray:
        lens = lo + u * (hi - lo)
        n = lens.shape[0]
        sim_cache.setdefault(n, Simulator(p, num_robots=n, parallel=n > 1))
        fl = fly(lens, None, None, budget.zp_duration, params=p, sim=sim_cache[n])
        return zero_path_cost(fl, scales, p)

    obj = _BatchObjective(evaluate, progress)
    x0 = np.clip((np.array(shipped.L_REF_ZP) - lo) / (hi - lo), 0.0, 1.0)
    iters = budget.zp_maxiter if maxiter is None else maxiter
    res, hist, wall = _differential_evolution(
        obj, [(0.0, 1.0)] * 4, budget.zp_popsize, iters, seed, x0, lambda: None
    )
    return OptimizationResult(
        lo + res.x * (hi - lo),
        float(res.fun),
        obj.evaluations,
        res.nit,
        wall,
        hist[0],
        [lo + x * (hi - lo) for x in hist[1]],
    )


def optimize_gains(
    budget: Budget,
    l_ref_zp,
    pitch_ref,
    *,
    params: AerobatParams | None = None,
    seed: int = 0,
    maxiter: int | None = None,
    x0=None,
    progress: Callable[[], None] = lambda: None,
) -> OptimizationResult:
    """K_c in [K_C_MIN, K_C_MAX] minimizing eq. (9) over a ``budget.kc_duration`` flight with
    the controller at CONTROL_DT, saturated to the box (differential evolution).

    Args:
        pitch_ref: one reference (rad) or several: J is then the mean of eq. (9) over flights
            to each reference, so the gains must track the whole set.
        x0: starting point of the search (default the shipped K_C).

    Each reference's J is normalized by its own open-loop flight at ``l_ref_zp`` (K_c = 0, of
    cost 1, :func:`eq9_scales`).
    """
    p = params or AerobatParams()
    zp = np.asarray(l_ref_zp, dtype=float)
    refs = np.atleast_1d(np.asarray(pitch_ref, dtype=float))
    nr = refs.size
    ref_fl = fly(np.tile(zp, (nr, 1)), np.zeros(4), refs, budget.kc_duration, params=p)
    scales = [eq9_scales(ref_fl.robot(j)) for j in range(nr)]
    sim_cache: dict[int, Simulator] = {}

    def evaluate(k: np.ndarray) -> np.ndarray:
        n = k.shape[0] * nr  # candidate-major: robot i * nr + j flies K_i to reference j
        sim_cache.setdefault(n, Simulator(p, num_robots=n, parallel=n > 1))
        fl = fly(
            np.tile(zp, (n, 1)),
            np.repeat(k, nr, axis=0),
            np.tile(refs, k.shape[0]),
            budget.kc_duration,
            params=p,
            sim=sim_cache[n],
        )
        cost = np.empty(n)
        for j in range(nr):
            sel = np.arange(j, n, nr)
            sub = Flight(
                fl.t,
                fl.pitch[:, sel],
                fl.v_world[:, sel],
                fl.omega_body[:, sel],
                fl.angular_momentum[:, sel],
                fl.fdc[:, sel],
                fl.crank[:, sel],
                fl.body_z_up[:, sel],
                fl.pitch_continuous[:, sel],
                fl.diverged[sel],
                fl.pitch_ref[sel],
            )
            cost[sel] = eq9_cost(sub, scales[j])
        return cost.reshape(k.shape[0], nr).mean(axis=1)

    obj = _BatchObjective(evaluate, progress)
    bounds = list(zip(K_C_MIN, K_C_MAX, strict=True))
    start = np.clip(np.array(shipped.K_C if x0 is None else x0), K_C_MIN, K_C_MAX)
    iters = budget.kc_maxiter if maxiter is None else maxiter
    res, hist, wall = _differential_evolution(
        obj, bounds, budget.kc_popsize, iters, seed, start, lambda: None
    )
    return OptimizationResult(
        np.asarray(res.x), float(res.fun), obj.evaluations, res.nit, wall, hist[0], hist[1]
    )


# reference sweep and trim map
@dataclass(frozen=True)
class SweepResult:
    """Closed loop at each reference: refs_deg (R,), final wingbeat-mean pitch (R,), held (R,),
    final wingbeat-to-wingbeat change (R,), transient (R,) s (NaN if not held), within-beat
    range (R,), final velocity (R, 3).

    A reference is *achieved* when it is held (final second within HOLD_TOL) and the flight
    has reached a limit cycle (final wingbeat-to-wingbeat change below LIMIT_CYCLE_TOL), the
    two properties the paper shows at 33 deg."""

    refs_deg: np.ndarray
    final_mean_pitch_deg: np.ndarray
    held: np.ndarray
    final_change: np.ndarray
    transient_s: np.ndarray
    within_beat_range_deg: np.ndarray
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
            "within_beat_range_deg": self.within_beat_range_deg.tolist(),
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
                final_change=np.array(
                    [m.beat_change[-1] if m.beat_change.size else math.inf for m in ms]
                ),
                transient_s=np.array(
                    [math.nan if m.transient_s is None else m.transient_s for m in ms]
                ),
                within_beat_range_deg=np.array([m.within_beat_pitch_range_deg for m in ms]),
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
    """Cycle-mean aerodynamic load with the body held at a fixed attitude and velocity.

    Attributes:
        fdc_lengths: (4,) m.
        pitch_deg: (P,) pitch angles; speed: (S,) forward speeds (world x), m/s;
        climb: (C,) vertical speeds (world z), m/s.
        lift: (C, S, P) cycle-mean world-z force, N.
        forward_force: (C, S, P) cycle-mean world-x force, N.
        pitch_moment_up: (C, S, P) cycle-mean nose-up moment -M_y about the body CoM, N m.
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
            "forward_speed_m_s": self.speed.tolist(),
            "climb_m_s": self.climb.tolist(),
            "lift_mN": (self.lift * 1e3).tolist(),
            "forward_force_mN": (self.forward_force * 1e3).tolist(),
            "pitch_moment_nose_up_mNm": (self.pitch_moment_up * 1e3).tolist(),
            "weight_mN": self.weight * 1e3,
        }


def trim_map(
    fdc_lengths,
    pitch_deg,
    speed,
    climb=(0.0,),
    *,
    params: AerobatParams | None = None,
    num_points: int = 36,
) -> TrimMap:
    """Cycle-mean loads over a (climb, speed, pitch) grid at constant FDC lengths.

    The KS is solved over one crank cycle at 10 Hz; at every crank sample both massed wings sit
    on the KS (angles and rates, as in :mod:`aerobat_gym.studies.sensitivity`), and
    :func:`~aerobat_gym.physics.aero.evaluate_aero` gives the load with the body at
    R_world_body = R(pitch) moving at v_world = (speed, 0, climb) without rotating. The load
    is averaged over the (uniform-in-time) crank samples. Within-wingbeat body motion and
    wing inertia are left out: this is the quasi-steady trim picture only.
    """
    p = params or AerobatParams()
    lens = np.asarray(fdc_lengths, dtype=float)
    cyc = solve_cycle(lens, p, num_points)
    om = p.crank.omega_ref
    kin = []
    for k in range(num_points):
        sol = solve_linkage(cyc.crank[k], lens, p, crank_rate=om, guess=cyc.angles[k])
        kin.append((sol.humerus, sol.radius, sol.rates[2], sol.rates[3]))
    pitches = np.asarray(pitch_deg, dtype=float)
    speeds = np.asarray(speed, dtype=float)
    climbs = np.asarray(climb, dtype=float)
    shape = (climbs.size, speeds.size, pitches.size)
    lift, fwd, mom = np.empty(shape), np.empty(shape), np.empty(shape)
    l3c = np.full(2, lens[FDC_NAMES.index("L3c")])
    for c, vz in enumerate(climbs):
        for s, vx in enumerate(speeds):
            for j, th in enumerate(pitches):
                R = rotation_from_euler(0.0, math.radians(th), 0.0)
                f = np.zeros(3)
                m = 0.0
                for th_h, th_r, w_h, w_r in kin:
                    a = evaluate_aero(
                        (th_h, th_r, th_h, th_r),
                        (w_h, w_r, w_h, w_r),
                        fdc_l3c=l3c,
                        v_world=np.array([vx, 0.0, vz]),
                        R_world_body=R,
                        wind_world=np.zeros(3),
                        params=p,
                    )
                    f += a.force_world(R)
                    m -= a.moment_body[1]
                lift[c, s, j] = f[2] / num_points
                fwd[c, s, j] = f[0] / num_points
                mom[c, s, j] = m / num_points
    return TrimMap(
        lens.copy(), pitches, speeds, climbs, lift, fwd, mom, p.mass.total_mass * p.world.gravity
    )


# the whole reproduction
@dataclass
class Reproduction:
    """Everything one run computed (see :func:`run_reproduction`)."""

    budget: Budget
    seed: int
    l_ref_zp: np.ndarray
    K_c: np.ndarray
    pitch_ref: float
    pitch_ref_range: tuple[float, float] | None
    open_loop: Flight
    closed_loop: Flight
    open_metrics: FlightMetrics
    closed_metrics: FlightMetrics
    eq9_scales: CostScales
    eq9_terms: np.ndarray
    sweep: SweepResult
    trim: TrimMap
    paper_ref_held: bool
    optimizations: dict[str, OptimizationResult] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    timings_s: dict[str, float] = field(default_factory=dict)
    smoke: dict[str, Any] = field(default_factory=dict)
    gain_candidates: list[dict[str, Any]] = field(default_factory=list)


def progress_total(b: Budget) -> int:
    """Progress steps of :func:`run_reproduction` (plus one for writing the outputs)."""
    steps = 5  # open loop, closed loop, sweep, trim map, writing the outputs
    if b.optimize:
        steps += (b.zp_maxiter + 1) + 2 * (b.kc_maxiter + 1) + 3  # + 33 deg check, sweeps
    if b.smoke_optimize:
        steps += (b.zp_maxiter + 1) + (b.kc_maxiter + 1)
    return steps


def run_reproduction(
    budget: str | Budget = "fast",
    *,
    seed: int = 0,
    params: AerobatParams | None = None,
    bar: Any = None,
) -> Reproduction:
    """Run the reproduction at the given budget (see the module docstring).

    Args:
        budget: a :data:`BUDGETS` name or a :class:`Budget`.
        seed: seed of both differential evolutions.
        params: model parameters.
        bar: a tqdm-like progress bar (``update``, ``set_postfix_str``), advanced once per
            optimizer generation and per flight batch; total :func:`progress_total`.
    """
    b = BUDGETS[budget] if isinstance(budget, str) else budget
    p = params or AerobatParams()

    def tick(label: str | None = None) -> None:
        if bar is not None:
            if label:
                bar.set_postfix_str(label)
            bar.update()

    timings: dict[str, float] = {}
    notes: list[str] = []
    opts: dict[str, OptimizationResult] = {}
    smoke: dict[str, Any] = {}
    candidate_log: list[dict[str, Any]] = []
    zp = np.array(shipped.L_REF_ZP)
    kc = np.array(shipped.K_C)
    ref = float(shipped.PITCH_REF)
    paper_ref = math.radians(PAPER_PITCH_REF_DEG)
    paper_ref_held = False

    def timed(name: str, fn, *a, **kw):
        t0 = time.perf_counter()
        out = fn(*a, **kw)
        timings[name] = time.perf_counter() - t0
        return out

    if b.smoke_optimize:
        z = timed(
            "smoke_zero_path",
            optimize_zero_path,
            b,
            params=p,
            seed=seed,
            progress=lambda: tick("zero path (smoke)"),
        )
        k = timed(
            "smoke_gains",
            optimize_gains,
            b,
            zp,
            ref,
            params=p,
            seed=seed,
            progress=lambda: tick("gains (smoke)"),
        )
        smoke = {"zero_path": z.to_dict(), "gains": k.to_dict()}
    if b.optimize:
        # 1. zero path, 2. gains for the paper's 33 deg, 3. is 33 deg held?
        z = timed(
            "zero_path",
            optimize_zero_path,
            b,
            params=p,
            seed=seed,
            progress=lambda: tick("zero path"),
        )
        opts["zero_path"] = z
        zp = z.x
        k33 = timed(
            "gains_paper_ref",
            optimize_gains,
            b,
            zp,
            paper_ref,
            params=p,
            seed=seed,
            x0=np.zeros(4),
            progress=lambda: tick("gains at 33 deg"),
        )
        opts["gains_paper_ref"] = k33
        check = flight_metrics(
            fly(zp, k33.x, paper_ref, b.flight_duration, params=p, record_momentum=False), p
        )
        paper_ref_held = check.held and check.beat_change[-1] < LIMIT_CYCLE_TOL
        tick("33 deg check")
        kc, ref = k33.x, paper_ref
        if paper_ref_held:
            for _ in range(b.kc_maxiter + 3):
                tick()
        else:
            # 4. 33 deg is out of reach: optimize the gains to track a band of references
            # below the open-loop attractor (towards 33 deg), sweep, take the held reference
            # nearest 33 deg
            attractor = flight_metrics(
                fly(zp, None, None, b.flight_duration, params=p, record_momentum=False), p
            ).final_mean_pitch_deg
            top = 2.5 * math.floor(attractor / 2.5)
            band = [top - d for d in BAND_OFFSETS_DEG]
            notes.append(
                f"33 deg is not held with the gains optimized for it (final wingbeat-mean pitch "
                f"{check.final_mean_pitch_deg:.1f} deg); the open loop at l_ref,zp settles at "
                f"{attractor:.1f} deg, so the gains were optimized for the references "
                f"{', '.join(f'{v:g}' for v in band)} deg together"
            )
            kb = timed(
                "gains_band",
                optimize_gains,
                b,
                zp,
                np.radians(band),
                params=p,
                seed=seed,
                x0=np.zeros(4),
                progress=lambda: tick("gains for a band"),
            )
            opts["gains_band"] = kb
            # the candidates: every generation's best of the band search, the 33 deg gains and
            # K_c = 0; keep the one whose contiguous run of held references nearest 33 deg is
            # widest (ties: nearest to 33 deg, then lowest J)
            cands = [np.asarray(x) for x in kb.history_x[::-1]] + [k33.x, np.zeros(4)]
            uniq: list[np.ndarray] = []
            for c in cands:
                if not any(np.array_equal(c, u) for u in uniq):
                    uniq.append(c)
            sweeps = timed("candidate_sweeps", reference_sweeps, zp, np.array(uniq),
                           _grid(0.0, 85.0, 5.0), b.sweep_duration, params=p)  # fmt: skip
            tick("candidate sweeps")
            scored = []
            for c, s0 in zip(uniq, sweeps, strict=True):
                r = s0.achievable_range_deg(PAPER_PITCH_REF_DEG)
                if r is not None:
                    width = r[1] - r[0]
                    dist = min(abs(v - PAPER_PITCH_REF_DEG) for v in s0.refs_deg[s0.achieved])
                    scored.append((-width, dist, len(scored), c, r))
            candidate_log = [
                {"K_c": c.tolist(), "achieved_refs_deg": s0.refs_deg[s0.achieved].tolist()}
                for c, s0 in zip(uniq, sweeps, strict=True)
            ]
            if not scored:
                raise RuntimeError("no pitch reference in the sweep is held by the closed loop")
            best = min(scored, key=lambda s: s[:3])
            cand = best[3]
            fine = reference_sweep(zp, cand, b.sweep_refs_deg, b.sweep_duration, params=p)
            held = fine.refs_deg[fine.achieved]
            if held.size == 0:
                held = np.array([best[4][0]])
            chosen = (cand, float(held[np.argmin(np.abs(held - PAPER_PITCH_REF_DEG))]))
            tick("sweep")
            kc, ref_deg = chosen
            ref = math.radians(ref_deg)
            notes.append(f"the held reference nearest 33 deg is {ref_deg:g} deg")
    # the report: flights with the chosen (or shipped) values
    ol = timed("open_loop_flight", fly, zp, None, None, b.flight_duration, params=p)
    tick("open loop")
    cl = timed("closed_loop_flight", fly, zp, kc, ref, b.flight_duration, params=p)
    tick("closed loop")
    om, cm = flight_metrics(ol, p), flight_metrics(cl, p)
    if not b.optimize:
        paper_ref_held = bool(
            abs(ref - paper_ref) < 1e-12 and cm.held and cm.beat_change[-1] < LIMIT_CYCLE_TOL
        )
    sc = eq9_scales(fly(zp, np.zeros(4), ref, b.flight_duration, params=p))
    terms = eq9_terms(cl, sc)[0]
    sw = timed("sweep", reference_sweep, zp, kc, b.sweep_refs_deg, b.sweep_duration, params=p)
    tick("sweep")
    rng_deg = sw.achievable_range_deg(math.degrees(ref))
    spb = _samples_per(wingbeat_period(p), SAMPLE_DT, "wingbeat period")
    fdc_op = cl.fdc[-spb:, 0].mean(axis=0)  # the closed loop's mean FDC lengths, last beat
    v_op = cm.final_velocity
    climbs = (0.0, float(np.round(v_op[2], 1)))
    tm = timed(
        "trim_map",
        trim_map,
        fdc_op,
        b.trim_pitch_deg,
        b.trim_speed,
        climbs,
        params=p,
        num_points=b.trim_points,
    )
    tick("trim map")
    return Reproduction(
        budget=b,
        seed=seed,
        l_ref_zp=np.asarray(zp),
        K_c=np.asarray(kc),
        pitch_ref=ref,
        pitch_ref_range=None
        if rng_deg is None
        else (math.radians(rng_deg[0]), math.radians(rng_deg[1])),
        open_loop=ol,
        closed_loop=cl,
        open_metrics=om,
        closed_metrics=cm,
        eq9_scales=sc,
        eq9_terms=terms,
        sweep=sw,
        trim=tm,
        paper_ref_held=paper_ref_held,
        optimizations=opts,
        notes=notes,
        timings_s=timings,
        smoke=smoke,
        gain_candidates=candidate_log,
    )


# figures
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_flight(flight: Flight, title: str, path: Path, params: AerobatParams) -> Path:
    """Pitch (instantaneous and wingbeat mean), body velocity, angular momentum and FDC
    lengths against time, one robot (PNG)."""
    plt = _pyplot()
    spb = _samples_per(wingbeat_period(params), SAMPLE_DT, "wingbeat period")
    t = flight.t
    fig, ax = plt.subplots(4, 1, figsize=(10, 11), sharex=True, constrained_layout=True)
    ax[0].plot(t, np.degrees(flight.pitch[:, 0]), color="0.6", lw=0.7, label="pitch asin(R20)")
    ax[0].plot(
        t, np.degrees(wingbeat_mean(flight.pitch[:, 0], spb)), "k", lw=1.6, label="wingbeat mean"
    )
    ax[0].plot(t, np.degrees(flight.pitch_continuous[:, 0]), color="tab:purple", lw=0.8,
               label="unfolded pitch atan2(R20, R00)")  # fmt: skip
    ax[0].axhline(90.0, color="tab:purple", lw=0.8, ls=":")
    ref = float(flight.pitch_ref[0])
    if math.isfinite(ref):
        r = math.degrees(ref)
        ax[0].axhline(r, color="tab:red", lw=1.0, ls="--", label=f"reference {r:.1f}°")
        ax[0].axhspan(r - 2, r + 2, color="tab:red", alpha=0.12, lw=0, label="±2°")
    ax[0].set_ylabel("pitch (deg, nose up +)")
    ax[0].legend(loc="lower right", fontsize=8, ncol=2)
    for j, lab in enumerate("xyz"):
        ax[1].plot(t, flight.v_world[:, 0, j], lw=0.8, label=f"v_{lab}")
    ax[1].set_ylabel("body velocity, world (m/s)")
    ax[1].legend(loc="best", fontsize=8, ncol=3)
    for j, lab in enumerate("xyz"):
        ax[2].plot(t, 1e3 * flight.angular_momentum[:, 0, j], lw=0.8, label=f"Π_{lab}")
    ax[2].set_ylabel("angular momentum\nabout CoM (g·m²/s)")
    ax[2].legend(loc="best", fontsize=8, ncol=3)
    for j, nm in enumerate(FDC_NAMES):
        ax[3].plot(t, 1e3 * flight.fdc[:, 0, j], lw=0.9, label=nm)
    ax[3].set_ylabel("FDC length (mm)")
    ax[3].set_xlabel("time (s)")
    ax[3].legend(loc="best", fontsize=8, ncol=4)
    for a in ax:
        a.grid(True, lw=0.4, alpha=0.5)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_limit_cycle(rep: Reproduction, path: Path) -> Path:
    """Wingbeat-to-wingbeat relative change of the body state, open and closed loop (PNG)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for m, lab, c in (
        (rep.open_metrics, "open loop (l_ref,zp)", "tab:blue"),
        (rep.closed_metrics, "closed loop (K_c)", "tab:red"),
    ):
        if m.beat_change.size:
            ax.semilogy(
                m.beat_times[1:], np.maximum(m.beat_change, 1e-12), "o-", ms=3, color=c, label=lab
            )
    ax.axhline(LIMIT_CYCLE_TOL, color="k", ls="--", lw=1, label="1 %")
    ax.set_xlabel("time (s), one sample per wingbeat at the same crank phase")
    ax.set_ylabel("|x_k − x_(k−1)| / |x_k|,  x = (pitch, v_world, ω_body)")
    ax.grid(True, which="both", lw=0.4, alpha=0.5)
    ax.legend(fontsize=9)
    ax.set_title("Limit-cycle check")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_trim_map(rep: Reproduction, path: Path) -> Path:
    """Contours of cycle-mean lift, forward force and nose-up moment over pitch and forward
    speed, one row per climb rate, with the equilibrium lines and the operating point (PNG)."""
    plt = _pyplot()
    tm = rep.trim
    nc = tm.climb.size
    fig, axes = plt.subplots(nc, 3, figsize=(15, 4.6 * nc), constrained_layout=True, squeeze=False)
    X, Y = np.meshgrid(tm.pitch_deg, tm.speed)
    fields = (
        ("cycle-mean lift (world z), mN", tm.lift * 1e3, tm.weight * 1e3, "lift = weight"),
        ("cycle-mean forward force (world x), mN", tm.forward_force * 1e3, 0.0, "F_x = 0"),
        ("cycle-mean pitch moment (nose up +), mN·m", tm.pitch_moment_up * 1e3, 0.0, "M = 0"),
    )
    m = rep.closed_metrics
    for c in range(nc):
        for j, (name, z, level, lab) in enumerate(fields):
            ax = axes[c, j]
            zc = z[c]
            lim = float(np.nanmax(np.abs(zc - level))) or 1.0
            cs = ax.contourf(X, Y, zc, levels=21, cmap="RdBu_r", vmin=level - lim, vmax=level + lim)
            fig.colorbar(cs, ax=ax, shrink=0.9)
            for k, (_, zz, lv, _) in enumerate(fields):
                style = ("k", "-") if k == j else ("0.35", ":")
                if np.nanmin(zz[c]) < lv < np.nanmax(zz[c]):
                    ax.contour(
                        X,
                        Y,
                        zz[c],
                        levels=[lv],
                        colors=style[0],
                        linestyles=style[1],
                        linewidths=1.6 if k == j else 1.0,
                    )
            ax.axvline(PAPER_PITCH_REF_DEG, color="tab:green", lw=1.2, ls="--")
            ax.axvline(math.degrees(rep.pitch_ref), color="tab:red", lw=1.2, ls="--")
            ax.plot(m.final_mean_pitch_deg, m.final_velocity[0], "*", ms=14, mfc="gold", mec="k")
            ax.set_title(f"{name}\nclimb {tm.climb[c]:+.1f} m/s; solid: {lab}", fontsize=10)
            ax.set_xlabel("pitch (deg)")
            ax.set_ylabel("forward speed, world x (m/s)")
    lens = " / ".join(f"{v * 1e3:.2f}" for v in tm.fdc_lengths)
    fig.suptitle(
        f"Trim map at the closed loop's mean FDC lengths ({lens} mm): body held at fixed pitch "
        "and velocity, wings on the KS at 10 Hz.\nDotted: the other two equilibrium lines; "
        "green: 33° (paper); red: our reference; star: closed-loop operating point (its climb "
        "rate is the second row).",
        fontsize=10,
    )
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_sweep(rep: Reproduction, path: Path) -> Path:
    """Achieved wingbeat-mean pitch against the reference (PNG)."""
    plt = _pyplot()
    s = rep.sweep
    fig, ax = plt.subplots(figsize=(7, 5.5), constrained_layout=True)
    lo, hi = float(s.refs_deg.min()), float(s.refs_deg.max())
    ax.plot([lo, hi], [lo, hi], color="0.6", lw=1, label="achieved = reference")
    ax.fill_between([lo, hi], [lo - 2, hi - 2], [lo + 2, hi + 2], color="0.85", lw=0)
    groups = (
        (~s.held, "x", "tab:red", "not held"),
        (s.held & ~s.achieved, "s", "tab:orange", "held, no limit cycle yet"),
        (s.achieved, "o", "tab:green", "held (final 1 s within ±2°) and limit cycle"),
    )
    for sel, marker, colour, label in groups:
        ax.plot(
            s.refs_deg[sel], s.final_mean_pitch_deg[sel], marker, color=colour, ms=7, label=label
        )
    ax.axvline(PAPER_PITCH_REF_DEG, color="tab:green", ls="--", lw=1, label="paper: 33°")
    ax.set_xlabel("pitch reference θ_ref (deg)")
    ax.set_ylabel("final wingbeat-mean pitch (deg)")
    ax.set_title(
        f"Closed loop with K_c = {np.array2string(rep.K_c, precision=4)} m/rad, "
        f"{rep.budget.sweep_duration:g} s flights",
        fontsize=9,
    )
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# tables and files
def _fmt(v: float | None, spec: str = ".2f", unit: str = "") -> str:
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:{spec}}{unit}"


def side_by_side(rep: Reproduction) -> list[dict[str, str]]:
    """Rows of the paper-vs-ours table (quantity, paper, ours)."""
    cm = rep.closed_metrics
    mapping = ", ".join(f"{a}→{b}" for a, b in zip(PAPER_FDC_NAMES, FDC_NAMES, strict=True))
    zp = ", ".join(f"{n} {v * 1e3:.2f}" for n, v in zip(FDC_NAMES, rep.l_ref_zp, strict=True))
    pzp = ", ".join(f"{n} {v}" for n, v in zip(PAPER_FDC_NAMES, PAPER_L_REF_ZP_MM, strict=True))
    kc = ", ".join(f"{v:+.4f}" for v in rep.K_c)
    rng = rep.pitch_ref_range
    rng_s = "none held" if rng is None else f"{math.degrees(rng[0]):g}° – {math.degrees(rng[1]):g}°"
    last_change = cm.beat_change[-1] if cm.beat_change.size else None
    w1, w2, w3 = rep.eq9_scales.eq9_weights()
    return [
        {
            "quantity": "FDC mapping",
            "paper": "l3b, l3c, l8b, l10b (12-link KS)",
            "ours": f"{mapping} (7-link KS; numbers do not transfer)",
        },
        {"quantity": "l_ref,zp (mm)", "paper": pzp, "ours": zp},
        {
            "quantity": "K_c",
            "paper": "[0.42, -0.26, -0.38, -0.097] (units not stated)",
            "ours": f"[{kc}] m/rad (bounds ±{K_C_MAX[0]:g})",
        },
        {
            "quantity": "target pitch",
            "paper": "33°",
            "ours": f"{math.degrees(rep.pitch_ref):.1f}° (33° held: "
            f"{'yes' if rep.paper_ref_held else 'no'})",
        },
        {
            "quantity": "achievable references (held ±2° and in a limit cycle, these K_c)",
            "paper": "not reported",
            "ours": rng_s,
        },
        {
            "quantity": "transient (wingbeat-mean pitch within 2° from then on)",
            "paper": "≈ 2 s",
            "ours": _fmt(cm.transient_s, ".2f", " s"),
        },
        {
            "quantity": "limit cycle (wingbeat-to-wingbeat change < 1 % from then on)",
            "paper": "after ≈ 2 s",
            "ours": _fmt(cm.limit_cycle_s, ".1f", " s"),
        },
        {
            "quantity": "final wingbeat-to-wingbeat change",
            "paper": "not reported",
            "ours": _fmt(None if last_change is None else 100 * last_change, ".3g", " %"),
        },
        {
            "quantity": "final wingbeat-mean pitch",
            "paper": "≈ 33°",
            "ours": _fmt(cm.final_mean_pitch_deg, ".2f", "°"),
        },
        {
            "quantity": "final wingbeat-mean unfolded pitch atan2(R20, R00) (> 90°: past vertical)",
            "paper": "≈ 33°",
            "ours": _fmt(cm.final_mean_continuous_pitch_deg, ".1f", "°"),
        },
        {
            "quantity": "largest unfolded pitch, closed loop / open loop",
            "paper": "not reported",
            "ours": f"{cm.max_continuous_pitch_deg:.0f}° / "
            f"{rep.open_metrics.max_continuous_pitch_deg:.0f}°",
        },
        {
            "quantity": "pitch range within one wingbeat (limit cycle)",
            "paper": "not reported",
            "ours": _fmt(cm.within_beat_pitch_range_deg, ".1f", "°"),
        },
        {
            "quantity": "final mean body velocity (x, z), world",
            "paper": "not reported",
            "ours": f"({cm.final_velocity[0]:+.2f}, {cm.final_velocity[2]:+.2f}) m/s",
        },
        {
            "quantity": "eq. 9 weights w1, w2, w3",
            "paper": "not stated",
            "ours": f"{w1:.3g} (kg m²/s)⁻² s⁻¹, {w2:.3g} (m/s)⁻² s⁻¹, {w3:.3g} rad⁻² s⁻¹",
        },
        {
            "quantity": "flight length, flapping",
            "paper": "5 s, 10 Hz",
            "ours": f"{rep.closed_loop.t[-1]:g} s, 10 Hz, controller at "
            f"{1 / shipped.CONTROL_DT:g} Hz",
        },
    ]


def table_markdown(rows: list[dict[str, str]]) -> str:
    lines = ["| quantity | paper | ours |", "| --- | --- | --- |"]
    lines += [f"| {r['quantity']} | {r['paper']} | {r['ours']} |" for r in rows]
    return "\n".join(lines)


def existing_outputs(out_dir: str | Path) -> list[str]:
    """Names of the output files already present in ``out_dir``."""
    return _io.existing_outputs(out_dir, OUTPUT_FILES)


def default_out_dir() -> Path:
    """``results/reproduce-YYYYmmdd-HHMMSS`` (relative to the working directory)."""
    return _io.default_out_dir("reproduce")


def to_dict(rep: Reproduction) -> dict[str, Any]:
    """JSON-friendly summary of a reproduction."""
    cm = rep.closed_metrics
    return {
        "budget": rep.budget.name,
        "seed": rep.seed,
        "fdc_names": list(FDC_NAMES),
        "paper": {
            "fdc_names": list(PAPER_FDC_NAMES),
            "l_ref_zp_mm": list(PAPER_L_REF_ZP_MM),
            "K_c": list(PAPER_K_C),
            "K_c_units": "not stated",
            "pitch_ref_deg": PAPER_PITCH_REF_DEG,
            "transient_s": PAPER_TRANSIENT_S,
            "flight_s": PAPER_FLIGHT_S,
        },
        "ours": {
            "l_ref_zp_mm": (rep.l_ref_zp * 1e3).tolist(),
            "K_c_m_per_rad": rep.K_c.tolist(),
            "K_c_bounds_m_per_rad": [list(K_C_MIN), list(K_C_MAX)],
            "pitch_ref_deg": math.degrees(rep.pitch_ref),
            "pitch_ref_range_deg": None
            if rep.pitch_ref_range is None
            else [math.degrees(v) for v in rep.pitch_ref_range],
            "paper_pitch_ref_held": rep.paper_ref_held,
            "control_dt_s": shipped.CONTROL_DT,
            "transient_s": cm.transient_s,
            "limit_cycle_s": cm.limit_cycle_s,
        },
        "side_by_side": side_by_side(rep),
        "eq9": {
            "scales": rep.eq9_scales.to_dict(),
            "terms_closed_loop": rep.eq9_terms.tolist(),
            "J_closed_loop": float(rep.eq9_terms.sum()),
            "J_open_loop": 1.0,
        },
        "closed_loop": cm.to_dict(),
        "open_loop": rep.open_metrics.to_dict(),
        "sweep": rep.sweep.to_dict(),
        "trim_map": rep.trim.to_dict(),
        "optimizations": {k: v.to_dict() for k, v in rep.optimizations.items()},
        "smoke_optimizations": rep.smoke,
        "gain_candidates": rep.gain_candidates,
        "notes": rep.notes,
        "timings_s": rep.timings_s,
        "constants": {
            "hold_tolerance_deg": math.degrees(HOLD_TOL),
            "limit_cycle_tolerance": LIMIT_CYCLE_TOL,
            "tumble_pitch_deg": math.degrees(TUMBLE_PITCH),
            "tumble_weight": TUMBLE_WEIGHT,
            "sample_dt_s": SAMPLE_DT,
        },
    }


def write_outputs(
    rep: Reproduction,
    out_dir: str | Path,
    *,
    command: str = "",
    wall_time_s: float = 0.0,
    params: AerobatParams | None = None,
) -> dict[str, Path]:
    """Write the figures, the Markdown table and the JSON summary; return their paths."""
    p = params or AerobatParams()
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    ref_deg = math.degrees(rep.pitch_ref)
    paths = {
        "open_loop_png": plot_flight(
            rep.open_loop,
            "Open loop at l_ref,zp = " + " / ".join(f"{v * 1e3:.2f}" for v in rep.l_ref_zp) + " mm",
            d / OPEN_LOOP_PNG,
            p,
        ),
        "closed_loop_png": plot_flight(
            rep.closed_loop,
            f"Closed loop, eq. (8) at "
            f"{1 / shipped.CONTROL_DT:g} Hz, θ_ref = {ref_deg:.1f}°, "
            f"K_c = {np.array2string(rep.K_c, precision=4)} m/rad",
            d / CLOSED_LOOP_PNG,
            p,
        ),
        "limit_cycle_png": plot_limit_cycle(rep, d / LIMIT_CYCLE_PNG),
        "trim_map_png": plot_trim_map(rep, d / TRIM_MAP_PNG),
        "sweep_png": plot_sweep(rep, d / SWEEP_PNG),
    }
    rows = side_by_side(rep)
    md = [
        f"# Reproduction of the paper's pitch stabilization ({rep.budget.name} budget)",
        "",
        table_markdown(rows),
        "",
        *(f"- {n}" for n in rep.notes),
        "",
        f"Command: `{command}`; wall time {wall_time_s:.1f} s.",
        "",
    ]
    (d / TABLE_MD).write_text("\n".join(md), encoding="utf-8")
    paths["table_md"] = d / TABLE_MD
    data = to_dict(rep)
    data["meta"] = _io.provenance(command, wall_time_s)
    (d / DATA_JSON).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    paths["data_json"] = d / DATA_JSON
    return paths


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog or "python -m aerobat_gym.reproduce",
        description="Reproduce the paper's pitch stabilization (zero path, eq. 8 gains by "
        "eq. 9, target pitch, limit cycle) and compare with the paper.",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default results/reproduce-YYYYmmdd-HHMMSS)",
    )
    parser.add_argument(
        "--budget",
        choices=tuple(BUDGETS),
        default="fast",
        help="tiny: smoke test; fast: shipped values, no optimization "
        "(default); full: both optimizations",
    )
    parser.add_argument("--seed", type=int, default=0, help="optimizer seed (default 0)")
    parser.add_argument(
        "--force",
        action="store_true",
        help="overwrite an earlier reproduction in the output folder",
    )
    return parser


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    """Command line: run, write the outputs, print the table and the paths."""
    args = build_parser(prog).parse_args(argv)
    out_dir = args.out if args.out is not None else default_out_dir()
    clash = existing_outputs(out_dir)
    if clash and not args.force:
        print(
            f"error: output folder {out_dir} already holds a reproduction "
            f"({', '.join(clash)}); pass a new --out, or --force to overwrite it",
            file=sys.stderr,
        )
        return EXIT_REFUSED
    from tqdm import tqdm

    t0 = time.perf_counter()
    b = BUDGETS[args.budget]
    bar = tqdm(total=progress_total(b), desc=f"reproduce ({b.name})", unit="step")
    rep = run_reproduction(b, seed=args.seed, bar=bar)
    command = " ".join(
        ["python -m aerobat_gym.reproduce", *(sys.argv[1:] if argv is None else argv)]
    )
    paths = write_outputs(rep, out_dir, command=command, wall_time_s=time.perf_counter() - t0)
    bar.update()
    bar.close()
    wall = time.perf_counter() - t0
    print(table_markdown(side_by_side(rep)))
    for n in rep.notes:
        print(f"note: {n}")
    print(f"\nreproduction ({args.budget}) took {wall:.1f} s; wrote:")
    for path in paths.values():
        print(f"  {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
