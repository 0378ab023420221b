"""One point of the as-built calibration, the paper's procedure at the calibration budget
(docs/as_built_flight.md; its first four points are
docs/data/calibration/as-built-first-points.jsonl).

    python tools/as_built_point.py '{"mass.balance": 0.0, "feathering.stiffness_radius": 0.09,
        "feathering.stiffness_humerus": 0.0045}' [--kc-bound 0.03]

``--kc-bound B`` searches the gains in [-B, B] m/rad instead of the reproduction's
``K_C_MIN``-``K_C_MAX`` (+-0.5): the within-wingbeat swing alone saturates larger gains.
Prints one JSON line: the overrides of ``AerobatParams.as_built()``, the targets met, each
target's value, the flight summary, the zero path (mm), the gains (m/rad) and the wall time (s).
About 12 min on the loaded 2-core development VM. The grid of such points is
``python -m aerobat_gym.studies.calibration --model as_built``.
"""

from __future__ import annotations

import argparse
import json
import time

from aerobat_gym.params import AerobatParams
from aerobat_gym.studies.calibration.grid import CALIBRATION_BUDGET, evaluate_point


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("overrides", help="JSON object of AerobatParams.as_built() overrides")
    ap.add_argument("--kc-bound", type=float, default=None, help="gain search bound, m/rad")
    args = ap.parse_args()
    overrides = json.loads(args.overrides)
    if args.kc_bound is not None:
        from aerobat_gym.studies.reproduction import optimize

        if not 0.0 < args.kc_bound <= 0.5:
            raise SystemExit(f"--kc-bound {args.kc_bound!r}: valid (0, 0.5] m/rad")
        # the gain search reads its bounds from these module constants when it runs
        optimize.K_C_MAX = (args.kc_bound,) * 4
        optimize.K_C_MIN = (-args.kc_bound,) * 4
    t0 = time.time()
    r = evaluate_point(overrides, CALIBRATION_BUDGET, seed=0, base=AerobatParams.as_built())
    print(json.dumps({
        "ov": overrides,
        **({} if args.kc_bound is None else {"K_c_bound": args.kc_bound}),
        "met": r.targets_met,
        "targets": [(t.name, t.value, t.met) for t in r.targets],
        "summary": r.summary,
        "zp_mm": (r.l_ref_zp * 1e3).tolist(),
        "K": r.K_c.tolist(),
        "wall": time.time() - t0,
    }, default=str))  # fmt: skip


if __name__ == "__main__":
    main()
