"""Held-body hover loads of the as-built plates, rigid and feathered (docs/feathering.md).

For each radius-plate stiffness (the humerus plate's at 1/20 of it, the same Cauchy number):
the periodic feathering response at body pitch 0 and nominal FDCs, the radius plate's twist
range, the cycle-mean force (forward and vertical, over the weight) and the nose-up moment
about the system CoM, and the plates' natural frequency over the flapping frequency.

    python tools/feathering_hover.py [--pitch DEG]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from aerobat_gym.params import AerobatParams, AeroParams
from aerobat_gym.physics.aero import feather_inertia
from aerobat_gym.physics.loads import held_body_loads, wing_cycle


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pitch", type=float, default=0.0, help="body pitch, deg")
    args = ap.parse_args()
    base = AerobatParams.paper_2021().replace(AeroParams.as_built_overrides())
    ih, ir = feather_inertia(base.aero)
    f_flap = base.crank.omega_ref / (2 * math.pi)
    print(
        "| k radius (N m/rad) | f/f_n radius | radius twist (deg) | humerus twist (deg) "
        "| forward force / W | lift / W | nose-up moment (mN m) |"
    )
    print("|---|---|---|---|---|---|---|")
    t0 = time.perf_counter()
    for k in (None, 0.02, 0.04, 0.09, 0.4, 4.0):
        p = (
            base
            if k is None
            else base.replace(
                {
                    "feathering.enabled": True,
                    "feathering.stiffness_radius": k,
                    "feathering.stiffness_humerus": k / 20.0,
                }
            )
        )
        cyc = wing_cycle(p.linkage.fdc_nominal, p, 72)
        L = held_body_loads(cyc, pitch=math.radians(args.pitch), params=p)
        f = np.degrees(L.feather_angles)
        fn = "-" if k is None else f"{f_flap / (math.sqrt(k / ir) / (2 * math.pi)):.2f}"
        name = "rigid" if k is None else f"{k:g}"
        print(
            f"| {name} | {fn} | {f[:, 1].min():.1f} to {f[:, 1].max():.1f} "
            f"| {f[:, 0].min():.1f} to {f[:, 0].max():.1f} "
            f"| {L.mean_force_world[0] / L.weight:.3f} | {L.lift_to_weight:.3f} "
            f"| {1e3 * L.pitch_moment_nose_up:.2f} |"
        )
    print(
        f"\n(apparent inertia: humerus plate {ih:.3g}, radius plate {ir:.3g} kg m^2; "
        f"{time.perf_counter() - t0:.1f} s)"
    )


if __name__ == "__main__":
    main()
