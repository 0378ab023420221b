"""Flights of the reproduction: N robots from the simulator's documented initial state, open
loop at constant FDC lengths or closed loop under eq. (8), recorded every :data:`SAMPLE_DT`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aerobat_gym import metrics
from aerobat_gym.control import pitch_law
from aerobat_gym.params import AerobatParams, PitchControlParams
from aerobat_gym.physics import Simulator

#: Sample interval of recorded flights, s (20 samples per 10 Hz wingbeat).
SAMPLE_DT = 0.005


@dataclass
class Flight:
    """Recorded flight of N robots, sampled every ``SAMPLE_DT``.

    Attributes:
        t: (K,) time, s.
        pitch: (K, N) unfolded pitch (:func:`aerobat_gym.physics.so3.pitch_of`), unwrapped
            along time, rad: 100 deg is a nose 10 deg past vertical, 370 deg a loop and 10 deg.
        v_world: (K, N, 3) body velocity, world, m/s.
        omega_body: (K, N, 3) body rates, rad/s.
        angular_momentum: (K, N, 3) total angular momentum about the robot CoM, world,
            kg m^2/s (NaN where not recorded).
        fdc: (K, N, 4) left-wing FDC lengths, m.
        crank: (K, N) crank angle, rad.
        diverged: (N,) bool.
        pitch_ref: (N,) reference, rad (NaN in open loop).
        fdc_ref: (K, N, 4) left-wing FDC references held at each sample, m (None: not
            recorded).
        v_body: (K, N, 3) body velocity in body coordinates (x forward, z up when level),
            m/s (None: not recorded).
        air_wings_body: (K, N, 3) the air the wings meet, body coordinates: wind minus body
            velocity plus the induced velocity, m/s (None: not recorded).
    """

    t: np.ndarray
    pitch: np.ndarray
    v_world: np.ndarray
    omega_body: np.ndarray
    angular_momentum: np.ndarray
    fdc: np.ndarray
    crank: np.ndarray
    diverged: np.ndarray
    pitch_ref: np.ndarray
    fdc_ref: np.ndarray | None = None
    v_body: np.ndarray | None = None
    air_wings_body: np.ndarray | None = None

    def robots(self, sel: slice | np.ndarray) -> Flight:
        """The flight of the robots ``sel`` (a slice or index array over N) alone."""
        return Flight(
            self.t,
            self.pitch[:, sel],
            self.v_world[:, sel],
            self.omega_body[:, sel],
            self.angular_momentum[:, sel],
            self.fdc[:, sel],
            self.crank[:, sel],
            self.diverged[sel],
            self.pitch_ref[sel],
            None if self.fdc_ref is None else self.fdc_ref[:, sel],
            None if self.v_body is None else self.v_body[:, sel],
            None if self.air_wings_body is None else self.air_wings_body[:, sel],
        )

    def robot(self, i: int) -> Flight:
        """The flight of robot i alone (N = 1)."""
        return self.robots(slice(i, i + 1))


def wingbeat_period(params: AerobatParams) -> float:
    """One flapping cycle, s (0.1 s at 10 Hz)."""
    return 2.0 * math.pi / params.crank.omega_ref


def samples_per_beat(params: AerobatParams) -> int:
    """Samples of a recorded flight in one wingbeat (20 at 10 Hz and SAMPLE_DT = 5 ms)."""
    return metrics.samples_per_beat(wingbeat_period(params), SAMPLE_DT)


def fly(
    l_ref_zp,
    K_c=None,
    pitch_ref=None,
    duration: float = 5.0,
    *,
    params: AerobatParams | None = None,
    control_dt: float = PitchControlParams().control_dt,
    sample_dt: float = SAMPLE_DT,
    record_momentum: bool = True,
    sim: Simulator | None = None,
) -> Flight:
    """Fly N robots from the simulator's documented initial state (level, at rest, crank at
    -90 deg turning at 10 Hz, FDCs at ``l_ref_zp``, no net momentum) under eq. (8), or open
    loop.

    Args:
        l_ref_zp: (N, 4) or (4,) zero-path lengths, m.
        K_c: (N, 4) or (4,) gains, m/rad; None = open loop (constant ``l_ref_zp``).
        pitch_ref: (N,) or scalar reference, rad (ignored in open loop).
        duration: flight length, s (a multiple of ``control_dt``).
        params: model parameters.
        control_dt: controller sample time, s (references held in between).
        sample_dt: recording interval, s (divides ``control_dt``).
        record_momentum: also record the angular momentum.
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
    per_tick = metrics.samples_per(control_dt, sample_dt, "control_dt")
    n_ticks = metrics.samples_per(duration, control_dt, "duration")
    k_total = n_ticks * per_tick + 1
    rec = {
        "pitch": np.empty((k_total, n)),
        "v_world": np.empty((k_total, n, 3)),
        "omega_body": np.empty((k_total, n, 3)),
        "angular_momentum": np.full((k_total, n, 3), np.nan),
        "fdc": np.empty((k_total, n, 4)),
        "crank": np.empty((k_total, n)),
        "fdc_ref": np.empty((k_total, n, 4)),
        "v_body": np.empty((k_total, n, 3)),
        "air_wings_body": np.empty((k_total, n, 3)),
    }
    wind = np.asarray(p.world.wind_world, dtype=float)

    def record(k: int, refs) -> None:
        rec["pitch"][k] = sim.pitch()
        rec["v_world"][k] = sim.body_velocity()
        rec["omega_body"][k] = sim.omega_body()
        rec["fdc"][k] = sim.fdc_lengths()[:, :4]
        rec["crank"][k] = sim.crank_angle()
        rec["fdc_ref"][k] = np.broadcast_to(refs, (n, 4))
        R = sim.rotation()
        v = rec["v_world"][k]
        rec["v_body"][k] = np.einsum("nji,nj->ni", R, v)
        rec["air_wings_body"][k] = (
            np.einsum("nji,nj->ni", R, wind - v) + sim.named.state.inflow_velocity
        )
        if record_momentum:
            rec["angular_momentum"][k] = sim.angular_momentum()

    sim.reset(fdc_lengths=zp)
    refs = zp
    record(0, refs)
    k = 0
    for _ in range(n_ticks):
        if not open_loop:
            refs = pitch_law(sim.pitch(), ref, zp, kc, sim.fdc_min, sim.fdc_max)
        for _ in range(per_tick):
            sim.step(refs, sample_dt)
            k += 1
            record(k, refs)
    rec["pitch"] = np.unwrap(rec["pitch"], axis=0)
    t = np.arange(k_total) * sample_dt
    return Flight(t=t, diverged=sim.diverged(), pitch_ref=np.array(ref), **rec)
