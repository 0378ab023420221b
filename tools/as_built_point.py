"""One point of the as-built calibration, the paper's procedure at the calibration budget
(docs/as_built_flight.md; its first four points are
docs/data/calibration/as-built-first-points.jsonl).

    python tools/as_built_point.py '{"mass.balance": 0.0, "feathering.stiffness_radius": 0.09,
        "feathering.stiffness_humerus": 0.0045}'

Prints one JSON line: the overrides of ``AerobatParams.as_built()``, the targets met, each
target's value, the flight summary, the zero path (mm), the gains (m/rad) and the wall time (s).
About 12 min on the loaded 2-core development VM. The grid of such points is
``python -m aerobat_gym.studies.calibration --model as_built``.
"""

from __future__ import annotations

import json
import sys
import time

from aerobat_gym.params import AerobatParams
from aerobat_gym.studies.calibration.grid import CALIBRATION_BUDGET, evaluate_point


def main() -> None:
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    overrides = json.loads(sys.argv[1])
    t0 = time.time()
    r = evaluate_point(overrides, CALIBRATION_BUDGET, seed=0, base=AerobatParams.as_built())
    print(json.dumps({
        "ov": overrides,
        "met": r.targets_met,
        "targets": [(t.name, t.value, t.met) for t in r.targets],
        "summary": r.summary,
        "zp_mm": (r.l_ref_zp * 1e3).tolist(),
        "K": r.K_c.tolist(),
        "wall": time.time() - t0,
    }, default=str))  # fmt: skip


if __name__ == "__main__":
    main()
