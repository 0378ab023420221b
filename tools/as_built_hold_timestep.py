"""Step convergence of a calibrated closed-loop hold (issue criterion: the hold's wingbeat-mean
pitch and sink rate within 1 % of their values at dt/4).

    python tools/as_built_hold_timestep.py results/calibration-as-built-seed0/calibration.json
        [--duration 5] [--point chosen|INDEX]

Flies the calibration's chosen point (its model, overrides, zero path and gains; eq. 8 at 50 Hz,
the reproduction's flight) at the default physics step dt and at dt/2 and dt/4, and prints for
each: the wingbeat-mean pitch averaged over the last 2 s and its range there, the sink rate,
the body-frame forward speed, the flow angle at the wings, the share of the window with an FDC
on the box, and the relative differences of the mean pitch and the sink rate against dt/4.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from aerobat_gym.metrics import wingbeat_mean
from aerobat_gym.studies.calibration import PointResult
from aerobat_gym.studies.reproduction import flight_metrics, fly
from aerobat_gym.studies.reproduction.flight_metrics import HOLD_WINDOW_S
from aerobat_gym.studies.reproduction.flights import samples_per_beat


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("calibration", type=Path, help="a calibration.json")
    ap.add_argument("--duration", type=float, default=5.0, help="flight length, s")
    ap.add_argument("--point", default="chosen", help="'chosen' or an index into its points")
    args = ap.parse_args(argv)
    data = json.loads(args.calibration.read_text(encoding="utf-8"))
    d = data["chosen"] if args.point == "chosen" else data["points"][int(args.point)]
    r = PointResult.from_dict(d, model=data.get("model", "paper_2021"))
    base = r.params()
    ref = base.pitch_control.pitch_ref
    print(f"model {r.model}, point {r.point}, l_ref_zp {np.round(r.l_ref_zp * 1e3, 3)} mm, "
          f"K_c {np.round(r.K_c, 4)} m/rad, {args.duration:g} s flights")  # fmt: skip
    rows = []
    for div in (1, 2, 4):
        p = base.replace({"sim.dt": base.dt / div})
        t0 = time.perf_counter()
        fl = fly(r.l_ref_zp, r.K_c, ref, args.duration, params=p)
        m = flight_metrics(fl, p)
        spb = samples_per_beat(p)
        mean_pitch = wingbeat_mean(fl.pitch[:, 0], spb)
        window = fl.t >= fl.t[-1] - HOLD_WINDOW_S  # as flight_metrics
        rows.append({
            "dt_ms": p.dt * 1e3,
            "mean_pitch_deg": math.degrees(float(np.nanmean(mean_pitch[window]))),
            "range": m.hold_window_range_deg,
            "sink": m.sink_rate,
            "forward_body": m.forward_speed_body,
            "flow": m.flow_angle_deg,
            "on_box": m.fdc_on_box_fraction,
            "wall": time.perf_counter() - t0,
        })  # fmt: skip
    fine = rows[-1]
    print("| dt (ms) | mean pitch, last 2 s (deg) | its range (deg) | sink (m/s) | "
          "forward, body (m/s) | flow off chord (deg) | FDC on box | pitch vs dt/4 | "
          "sink vs dt/4 | wall (s) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        dp = (row["mean_pitch_deg"] - fine["mean_pitch_deg"]) / abs(fine["mean_pitch_deg"])
        ds = (row["sink"] - fine["sink"]) / max(abs(fine["sink"]), 1e-9)
        lo, hi = row["range"]
        print(f"| {row['dt_ms']:.4g} | {row['mean_pitch_deg']:.3f} | {lo:.2f} – {hi:.2f} | "
              f"{row['sink']:.3f} | {row['forward_body']:+.3f} | {row['flow']:.1f} | "
              f"{100 * row['on_box']:.0f} % | {100 * dp:+.2f} % | {100 * ds:+.2f} % | "
              f"{row['wall']:.0f} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
