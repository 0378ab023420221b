"""Time-step convergence study: a 2 s open-loop flight at dt, dt/2 and dt/4.

The error of each run is measured against the dt/4 run: the pitch trajectory error relative to
the reference run's pitch excursion, max_t |pitch - pitch_ref| / max_t |pitch_ref - pitch_ref(0)|,
and the body position error. Usage::

    python -m aerobat_gym.studies.timestep [--dt 5e-4] [--duration 2.0]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator


def fly(params: AerobatParams, duration: float, sample: float = 0.01):
    """Open-loop flight at nominal FDCs from the documented initial state.

    Returns (t (K,), pitch (K,) rad, position (K, 3) m, status, wall seconds)."""
    sim = Simulator(params)
    fdc = sim.fdc_nominal
    n = round(duration / sample)
    t = np.empty(n + 1)
    pitch = np.empty(n + 1)
    pos = np.empty((n + 1, 3))
    t[0], pitch[0], pos[0] = 0.0, sim.pitch()[0], sim.position()[0]
    start = time.perf_counter()
    for k in range(1, n + 1):
        sim.step(fdc, sample)
        t[k], pitch[k], pos[k] = sim.time, sim.pitch()[0], sim.position()[0]
    return t, pitch, pos, int(sim.status()[0]), time.perf_counter() - start


def study(dt: float = 5e-4, duration: float = 2.0, params: AerobatParams | None = None):
    """Run the study; returns a list of row dicts (one per time step, the finest last)."""
    base = params or AerobatParams()
    runs = {}
    for k in (1, 2, 4):
        h = dt / k
        runs[k] = fly(base.replace({"sim.dt": h}), duration)
    _, p_ref, x_ref, _, _ = runs[4]
    excursion = float(np.max(np.abs(p_ref - p_ref[0])))
    rows = []
    for k in (1, 2, 4):
        _, p, x, status, wall = runs[k]
        dp = np.abs(p - p_ref)
        rows.append(
            dict(
                dt=dt / k,
                status=status,
                pitch_final_deg=math.degrees(p[-1]),
                pitch_err_max_deg=math.degrees(float(dp.max())),
                pitch_err_rel=float(dp.max()) / excursion if excursion > 0 else float("nan"),
                pos_err_max_mm=1e3 * float(np.max(np.linalg.norm(x - x_ref, axis=1))),
                wall_s=wall,
                rtf=duration / wall,
            )
        )
    return rows


def markdown(rows) -> str:
    lines = [
        "| dt (s) | status | final pitch (deg) | max pitch error vs dt/4 (deg) | relative pitch "
        "error | max position error (mm) | real-time factor |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['dt']:.3g} | {r['status']} | {r['pitch_final_deg']:.3f} | "
            f"{r['pitch_err_max_deg']:.4f} | {100 * r['pitch_err_rel']:.3f} % | "
            f"{r['pos_err_max_mm']:.3f} | {r['rtf']:.1f} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dt", type=float, default=AerobatParams().sim.dt, help="coarsest step, s")
    ap.add_argument("--duration", type=float, default=2.0, help="flight length, s")
    args = ap.parse_args(argv)
    rows = study(args.dt, args.duration)
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
