"""The plates as built against today's, body held (docs/wing_geometry.md's tables).

    PYTHONPATH=. python tools/as_built_plates.py     (from the repository root)

For today's plates (centred on the bone, symmetric), the plates behind their bones (the bone at
the leading edge, symmetric) and the plates as built (``AeroParams.as_built_overrides``: bone at
the leading edge, spar-led in flow from behind, profile drag), each on the v1 robot
(``AerobatParams.paper_2021()``) at its balance:

- hover, body held level, every FDC nominal: cycle-mean lift, nose-up moment about the system
  CoM, moment / lift, and the pitch damping dM_y/dq (body-y moment per body-y rate, central
  difference at q = +-0.5 rad/s; negative is damped);
- moment / lift over the 16 corners of the verified FDC box: its range, and how many corners
  give a nose-up and how many a nose-down moment with lift of at least 0.8 of the weight;
- the tail-first flow of the v1 hold (body at 33 deg pitch moving 9 m/s backward and 5 m/s
  down, world): cycle-mean lift and nose-up moment, the case the reverse-flow model changes.

360 crank samples per wingbeat (the FDC box's verification resolution); about a minute.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics.loads import held_body_loads, wing_cycle

N = 360
Q = 0.5  # rad/s, pitch-rate step of the damping derivative


def configurations() -> dict[str, AerobatParams]:
    p = AerobatParams.paper_2021()
    return {
        "today (centred, symmetric)": p,
        "bone at the leading edge (symmetric)": p.replace({"aero.plate_chord_ahead": 0.0}),
        "as built (+ spar-led, C_D0 0.037)": p.replace(p.aero.as_built_overrides()),
    }


def main() -> None:
    configs = configurations()
    base = next(iter(configs.values()))
    weight = base.mass.total_mass * base.world.gravity
    nominal = np.array(base.linkage.fdc_nominal)
    corners = [
        np.array(c) for c in itertools.product(*zip(base.fdc_min, base.fdc_max, strict=True))
    ]
    # the wings' motion depends on the linkage only: one cycle per FDC setting for all plates
    cycles = {"nominal": wing_cycle(nominal, base, N)}
    for i, c in enumerate(corners):
        cycles[i] = wing_cycle(c, base, N)
    print(f"balance {base.mass.balance * 1e3:+.1f} mm, weight {weight * 1e3:.1f} mN, chord "
          f"{base.aero.plate_chord * 1e3:.0f} mm")  # fmt: skip
    print()
    print("| plates | lift (mN) | nose-up moment (mN m) | moment / lift (mm) | "
          "box corners: moment / lift (mm) | range (mm) | nose-up / nose-down corners at "
          "lift >= 0.8 W | dM_y/dq (mN m per rad/s) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for name, p in configs.items():
        c = held_body_loads(cycles["nominal"], params=p)
        lift, m = c.lift, c.pitch_moment_nose_up
        ratios, up, down = [], 0, 0
        for i in range(len(corners)):
            ci = held_body_loads(cycles[i], params=p)
            ratios.append(ci.pitch_moment_nose_up / ci.lift)
            if ci.lift >= 0.8 * weight:
                up += ci.pitch_moment_nose_up > 0
                down += ci.pitch_moment_nose_up < 0
        my = [held_body_loads(cycles["nominal"], omega_body=(0.0, q, 0.0), params=p)
              .mean_moment_com_body[1] for q in (-Q, Q)]  # fmt: skip
        damping = (my[1] - my[0]) / (2 * Q)
        r = 1e3 * np.array(ratios)
        print(f"| {name} | {1e3 * lift:.1f} | {1e3 * m:+.3f} | {1e3 * m / lift:+.3f} | "
              f"{r.min():+.3f} to {r.max():+.3f} | {r.max() - r.min():.3f} | {up} / {down} | "
              f"{1e3 * damping:+.4f} |")  # fmt: skip
    print()
    pitch = math.radians(33.0)
    v = (-9.0, 0.0, -5.0)
    print(f"tail-first flow: pitch 33 deg, body velocity {v} m/s (world), FDCs nominal")
    print("| plates | lift (mN) | drag, world x (mN) | nose-up moment (mN m) |")
    print("|---|---|---|---|")
    for name, p in configs.items():
        c = held_body_loads(cycles["nominal"], pitch=pitch, v_world=v, params=p)
        f = c.mean_force_world
        print(f"| {name} | {1e3 * f[2]:.1f} | {1e3 * f[0]:+.1f} | "
              f"{1e3 * c.pitch_moment_nose_up:+.2f} |")  # fmt: skip


if __name__ == "__main__":
    main()
