"""Robustness with re-tuned controllers: the paper's procedure run again on each perturbed robot.

    python tools/as_built_retuned_robustness.py results/calibration-as-built-seed0/calibration.json
        --out docs/data/calibration/as-built/retuned.jsonl [--only "plate chord -10 %" ...]
        [--seed 1] [--kc-bound 0.039]

The calibration's sensitivity table keeps the chosen point's zero path and gains fixed under
each one-at-a-time perturbation (``PERTURBATIONS["as_built"]``). Here each perturbed robot gets
its own: the zero-path and gain searches of the as-built calibration budget
(``CALIBRATION_BUDGETS["as_built"]``, seed 0 unless ``--seed``) run on it, and the targets are
judged on the result. One JSON line per perturbation and seed is appended to ``--out`` as it
finishes (a line already there for the same label and seed is skipped, so an interrupted run
continues; a line without a seed is seed 0's). ``--kc-bound`` replaces the budget's uniform gain
bound (``AS_BUILT_KC_BOUND``, m/rad; each FDC's swing bound still applies), and its lines say so.
About 5 min per perturbation on an idle 2-core machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

from aerobat_gym.studies.calibration import PointResult
from aerobat_gym.studies.calibration.grid import CALIBRATION_BUDGETS
from aerobat_gym.studies.calibration.sensitivity import PERTURBATIONS
from aerobat_gym.studies.reproduction import run_reproduction


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("calibration", type=Path, help="a calibration.json of the as-built model")
    ap.add_argument("--out", type=Path, required=True, help="JSON-lines file to append to")
    ap.add_argument("--only", nargs="*", default=None, help="perturbation labels to run")
    ap.add_argument("--seed", type=int, default=0, help="the searches' seed (default 0)")
    ap.add_argument("--kc-bound", type=float, default=None,
                    help="uniform gain bound, m/rad (default the budget's)")  # fmt: skip
    args = ap.parse_args(argv)
    data = json.loads(args.calibration.read_text(encoding="utf-8"))
    if data.get("model") != "as_built":
        raise SystemExit(f"{args.calibration}: model {data.get('model')!r}; valid: 'as_built'")
    chosen = PointResult.from_dict(data["chosen"], model="as_built")
    base = chosen.params()
    perts = PERTURBATIONS["as_built"]
    labels = [p.label for p in perts]
    if args.only is not None:
        bad = sorted(set(args.only) - set(labels))
        if bad:
            raise SystemExit(f"--only {bad}: valid labels {labels}")
        perts = tuple(p for p in perts if p.label in args.only)
    if args.seed < 0:
        raise SystemExit(f"--seed {args.seed}: valid seeds are integers >= 0")
    budget = CALIBRATION_BUDGETS["as_built"]
    if args.kc_bound is not None:
        if not (math.isfinite(args.kc_bound) and 0.0 < args.kc_bound <= 0.5):
            raise SystemExit(f"--kc-bound {args.kc_bound}: valid: finite, in (0, 0.5] m/rad")
        budget = dataclasses.replace(budget, kc_bound=args.kc_bound)
    done = set()
    if args.out.exists():
        lines = [json.loads(line) for line in args.out.read_text().splitlines() if line]
        done = {(d["label"], d.get("seed", 0), d.get("kc_bound")) for d in lines}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    for pert in perts:
        if (pert.label, args.seed, args.kc_bound) in done:
            print(f"{pert.label}, seed {args.seed}: done already")
            continue
        ov = pert.overrides(base)
        t0 = time.perf_counter()
        rep = run_reproduction(budget, seed=args.seed, params=base.replace(ov))
        cm = rep.closed_metrics
        line = {
            "label": pert.label,
            "seed": args.seed,
            **({"kc_bound": args.kc_bound} if args.kc_bound is not None else {}),
            "overrides": {k: v for k, v in ov.items() if isinstance(v, (int, float, str))},
            "targets_met": rep.targets_met,
            "targets": [t.to_dict() for t in rep.targets],
            "held": bool(cm.held),
            "hold_window_range_deg": list(cm.hold_window_range_deg),
            "transient_s": cm.transient_s,
            "sink_rate_m_s": cm.sink_rate,
            "forward_speed_body_m_s": cm.forward_speed_body,
            "l_ref_zp_mm": (rep.l_ref_zp * 1e3).tolist(),
            "K_c_m_per_rad": rep.K_c.tolist(),
            "wall_s": time.perf_counter() - t0,
        }
        with args.out.open("a", encoding="utf-8") as f:
            f.write(json.dumps(line) + "\n")
        lo, hi = cm.hold_window_range_deg
        print(f"{pert.label}, seed {args.seed}: {rep.targets_met}/{len(rep.targets)} targets, "
              f"hold {lo:.1f}-{hi:.1f} deg, {'held' if cm.held else 'not held'} "
              f"({line['wall_s']:.0f} s)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
