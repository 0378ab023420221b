"""One point of the as-built calibration, the paper's procedure at the calibration budget
(docs/as_built_flight.md; its first four points are
docs/data/calibration/as-built-first-points.jsonl).

    python tools/as_built_point.py '{"mass.balance": 0.0, "feathering.stiffness_radius": 0.09,
        "feathering.stiffness_humerus": 0.0045}' [--kc-bound 0.03]

The budget is the as-built calibration's (``CALIBRATION_BUDGETS["as_built"]``: each gain
within its FDC's range over a 20 deg swing and 0.03 m/rad, the zero path 10 % of each range
from the box's ends); ``--kc-bound B`` searches every gain in [-B, B] m/rad instead (no
per-FDC bound) and ``--zp-margin M`` keeps the fraction M.
Prints one JSON line: the overrides of ``AerobatParams.as_built()``, the targets met, each
target's value, the flight summary, the zero path (mm), the gains (m/rad) and the wall time (s).
About 12 min on the loaded 2-core development VM. The grid of such points is
``python -m aerobat_gym.studies.calibration --model as_built``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

from aerobat_gym.params import AerobatParams
from aerobat_gym.studies.calibration.grid import CALIBRATION_BUDGETS, evaluate_point


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("overrides", help="JSON object of AerobatParams.as_built() overrides")
    ap.add_argument("--kc-bound", type=float, default=None, help="gain search bound, m/rad")
    ap.add_argument("--zp-margin", type=float, default=None, help="zero-path margin, fraction")
    args = ap.parse_args()
    overrides = json.loads(args.overrides)
    budget = CALIBRATION_BUDGETS["as_built"]
    if args.kc_bound is not None:
        if not 0.0 < args.kc_bound <= 0.5:
            raise SystemExit(f"--kc-bound {args.kc_bound!r}: valid (0, 0.5] m/rad")
        budget = dataclasses.replace(budget, kc_bound=args.kc_bound, kc_swing_deg=None)
    if args.zp_margin is not None:
        budget = dataclasses.replace(budget, zp_margin=args.zp_margin)
    t0 = time.time()
    r = evaluate_point(overrides, budget, seed=0, base=AerobatParams.as_built(), model="as_built")
    print(json.dumps({
        "ov": overrides,
        "K_c_bound": budget.kc_bound,
        "K_c_swing_deg": budget.kc_swing_deg,
        "zp_margin": budget.zp_margin,
        "met": r.targets_met,
        "targets": [(t.name, t.value, t.met) for t in r.targets],
        "summary": r.summary,
        "zp_mm": (r.l_ref_zp * 1e3).tolist(),
        "K": r.K_c.tolist(),
        "wall": time.time() - t0,
    }, default=str))  # fmt: skip


if __name__ == "__main__":
    main()
