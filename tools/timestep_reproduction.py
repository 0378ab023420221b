"""The reproduction's report flights at several physics steps (docs/timestep.md's second table).

    python tools/timestep_reproduction.py [--duration 5]

Flies the shipped zero path and gains (``AerobatParams.paper_2021().pitch_control``) exactly as the
reproduction does (``studies.reproduction.fly``: eq. 8 at 50 Hz, recorded every 5 ms) with the
rigid coupling at 2.5, 1.25, 0.625 and 0.15625 ms, and with the spring coupling at its default
1/3000 s, and prints the reproduction's metrics of each closed-loop flight (hold over the last
2 s, transient, final wingbeat-to-wingbeat change, swing, sink and forward speed) and the open
loop's largest pitch in its first 2 s. Wall time of each pair of flights in the last column.

Then it separates the step's error from the feedback: a rigid open-loop flight of 1 s whose FDC
references jump between the box's two ends every 20 ms (what the saturated eq. 8 does), at the
same steps, against 0.15625 ms.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator
from aerobat_gym.studies.reproduction import flight_metrics, fly

CASES = (
    ("rigid", 2.5e-3),
    ("rigid", 1.25e-3),
    ("rigid", 6.25e-4),
    ("rigid", 1.5625e-4),
    ("spring", 1.0 / 3000.0),
)


def square_wave_flight(dt: float, period: float = 0.02, duration: float = 1.0) -> np.ndarray:
    """(K, 4) position (m) and unwrapped pitch (rad) every ``period`` of an open-loop flight whose
    FDC references alternate between fdc_min and fdc_max every ``period``."""
    sim = Simulator(AerobatParams.paper_2021().replace({"sim.dt": dt}))
    sim.reset()
    out = []
    for k in range(round(duration / period)):
        sim.step(sim.fdc_max if k % 2 else sim.fdc_min, period)
        out.append(np.concatenate([sim.position()[0], sim.pitch()]))
    rec = np.array(out)
    rec[:, 3] = np.unwrap(rec[:, 3])
    return rec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="flight length, s")
    args = ap.parse_args(argv)
    shipped = AerobatParams.paper_2021().pitch_control
    ref = shipped.pitch_ref
    print(
        "| coupling | dt (s) | hold range, last 2 s (deg) | transient (s) | final change | "
        "swing (deg) | sink, forward (m/s) | open loop max pitch 2 s (deg) | wall (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for model, dt in CASES:
        p = AerobatParams.paper_2021().replace({"coupling.model": model, "sim.dt": dt})
        t0 = time.perf_counter()
        cl = flight_metrics(fly(shipped.l_ref_zp, shipped.K_c, ref, args.duration, params=p), p)
        ol = flight_metrics(fly(shipped.l_ref_zp, None, None, args.duration, params=p), p)
        wall = time.perf_counter() - t0
        lo, hi = cl.hold_window_range_deg
        tr = "—" if cl.transient_s is None else f"{cl.transient_s:.2f}"
        print(
            f"| {model} | {dt:.4g} | {lo:.1f} – {hi:.1f} | {tr} | {100 * cl.final_change:.2g} % | "
            f"{cl.swing_deg:.1f} | {cl.sink_rate:.2f}, {cl.forward_speed:.2f} | "
            f"{ol.max_abs_pitch_early_deg:.0f} | {wall:.1f} |"
        )
    print(f"\nreference {math.degrees(ref):g} deg, {args.duration:g} s flights")
    print("\nrigid open loop, FDC references alternating between the box's ends every 20 ms, 1 s:")
    print("| dt (s) | max pitch error vs 1.5625e-4 s (deg) | max position error (mm) |")
    print("|---|---|---|")
    fine = square_wave_flight(1.5625e-4)
    for dt in (2.5e-3, 1.25e-3, 6.25e-4):
        d = square_wave_flight(dt) - fine
        pitch_err = math.degrees(float(np.max(np.abs(d[:, 3]))))
        pos_err = 1e3 * float(np.max(np.linalg.norm(d[:, :3], axis=1)))
        print(f"| {dt:.4g} | {pitch_err:.3f} | {pos_err:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
