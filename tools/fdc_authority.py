"""The hover authority of each FDC both ways, body held (docs/flight_physics.md's table).

    python tools/fdc_authority.py

Prints, for the v1 robot (``AerobatParams.paper_2021()``), the cycle-mean lift and the nose-up
pitch moment about the system CoM with every FDC nominal, then with one FDC at a time at the
ends of its verified box (the others nominal). 360 crank samples per wingbeat (the box's
verification resolution).
"""

from __future__ import annotations

import numpy as np

from aerobat_gym.params import FDC_NAMES, AerobatParams
from aerobat_gym.physics.loads import held_body_loads, wing_cycle


def loads(p: AerobatParams, lengths) -> tuple[float, float]:
    """(lift mN, nose-up moment about the CoM mN m), cycle means, body held level in hover."""
    c = held_body_loads(wing_cycle(np.asarray(lengths, float), p, 360), params=p)
    lift = float(c.force_world[:, 2].mean())
    nose_up = -float(c.moment_com_body[:, 1].mean())  # body y points to the right wing
    return 1e3 * lift, 1e3 * nose_up


def main() -> None:
    p = AerobatParams.paper_2021()
    nominal = np.array(p.linkage.fdc_nominal)
    print(f"balance {p.mass.balance * 1e3:+.1f} mm, weight "
          f"{p.mass.total_mass * p.world.gravity * 1e3:.1f} mN")  # fmt: skip
    print("| FDC at | lift (mN) | nose-up moment about the CoM (mN m) |")
    print("|---|---|---|")
    lift, m = loads(p, nominal)
    print(f"| all nominal | {lift:.1f} | {m:+.2f} |")
    for i, name in enumerate(FDC_NAMES):
        row = []
        for end in (p.fdc_min[i], p.fdc_max[i]):
            lengths = nominal.copy()
            lengths[i] = end
            row.append(loads(p, lengths))
        (lift_lo, m_lo), (lift_hi, m_hi) = row
        print(f"| {name} min {p.fdc_min[i] * 1e3:.2f} / max {p.fdc_max[i] * 1e3:.2f} mm | "
              f"{lift_lo:.1f} / {lift_hi:.1f} | {m_lo:+.2f} / {m_hi:+.2f} |")  # fmt: skip


if __name__ == "__main__":
    main()
