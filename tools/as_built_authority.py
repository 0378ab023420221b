"""Hover authority of the as-built model over the FDC box, body held (docs/as_built_flight.md).

    python tools/as_built_authority.py [--stiffness K] [--balance-mm B] [--points 36]

``--stiffness`` (radius plate, N m/rad) and ``--balance-mm`` default to the calibrated model's
values, read from ``AerobatParams()``; ``--stiffness`` keeps the model's humerus-to-radius
stiffness ratio (1/20).

Every setting of the 3^4 grid of the FDC box (each FDC at its minimum, nominal and maximum):
cycle-mean loads about the system CoM with the body held still, the plates' periodic
feathering response and the inflow iterated (``held_body_loads``). The body-frame loads do not
depend on the pitch of a still body; "lift" is the world-vertical force at the hover trim pitch
(where the nominal setting's force is vertical). Prints the ranges of lift, moment and
moment / lift over the box, the moments of the settings that lift at least 0.8 of the weight,
and one FDC at a time at the ends of its range.
"""

from __future__ import annotations

import argparse
import itertools
import math
import time

import numpy as np

from aerobat_gym.params import FDC_NAMES, AerobatParams
from aerobat_gym.physics.loads import InflowConvergenceError, held_body_loads, wing_cycle


def box_loads(p: AerobatParams, points: int) -> dict[tuple[int, ...], tuple[float, float, float]]:
    """{level index per FDC (0 min, 1 nominal, 2 max): (F_x body, F_z body (N), nose-up moment
    about the system CoM (N m))} over the 3^4 grid; a setting whose inflow iteration finds no
    fixed point (near the feathering resonance) is reported and left out."""
    levels = (np.array(p.fdc_min), np.array(p.linkage.fdc_nominal), np.array(p.fdc_max))
    out = {}
    for idx in itertools.product(range(3), repeat=4):
        lengths = np.array([levels[j][i] for i, j in enumerate(idx)])
        try:
            c = held_body_loads(wing_cycle(lengths, p, points), params=p)
        except InflowConvergenceError as exc:  # the held body's inflow found no fixed point
            print(f"setting {idx}: {exc}")
            continue
        out[idx] = (c.mean_force_world[0], c.mean_force_world[2], c.pitch_moment_nose_up)
    return out


def parser() -> argparse.ArgumentParser:
    """The command line; its defaults are the calibrated model's (``AerobatParams()``)."""
    model = AerobatParams()
    k_model, b_model = model.feathering.stiffness_radius, 1e3 * model.mass.balance
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stiffness", type=float, default=k_model,
                    help=f"radius plate, N m/rad (default the model's, {k_model:g})")  # fmt: skip
    ap.add_argument("--balance-mm", type=float, default=b_model,
                    help=f"mass.balance, mm (default the model's, {b_model:g})")  # fmt: skip
    ap.add_argument("--points", type=int, default=36, help="crank samples per wingbeat")
    return ap


def authority_params(stiffness: float, balance_mm: float) -> AerobatParams:
    """``AerobatParams.as_built()`` with the radius plate's stiffness (N m/rad), the humerus
    plate's at the model's ratio to it, and the balance (mm)."""
    if not (math.isfinite(stiffness) and stiffness > 0.0):
        raise ValueError(f"--stiffness must be a positive number of N m/rad, got {stiffness}")
    model = AerobatParams()
    ratio = model.feathering.stiffness_humerus / model.feathering.stiffness_radius
    return AerobatParams.as_built(**{
        "feathering.stiffness_radius": stiffness,
        "feathering.stiffness_humerus": ratio * stiffness,
        "mass.balance": balance_mm * 1e-3,
    })  # fmt: skip


def main() -> None:
    args = parser().parse_args()
    try:
        p = authority_params(args.stiffness, args.balance_mm)
    except ValueError as exc:
        raise SystemExit(str(exc)) from None
    k = args.stiffness
    t0 = time.perf_counter()
    loads = box_loads(p, args.points)
    weight = p.mass.total_mass * p.world.gravity
    fx, fz, m = (np.array([v[i] for v in loads.values()]) for i in range(3))
    if (1, 1, 1, 1) not in loads:
        raise SystemExit("the nominal setting has no converged inflow: no hover trim pitch")
    nominal = loads[(1, 1, 1, 1)]
    trim = math.atan2(nominal[0], nominal[1])

    def lift(v):
        return v[0] * math.sin(trim) + v[1] * math.cos(trim)

    lifts = fx * math.sin(trim) + fz * math.cos(trim)
    ok = lifts >= 0.8 * weight
    print(f"stiffness {k:g} N m/rad, balance {p.mass.balance * 1e3:+.0f} mm: hover trim pitch "
          f"{math.degrees(trim):.1f} deg")  # fmt: skip
    print(f"lift / W {lifts.min() / weight:.2f} - {lifts.max() / weight:.2f}; nose-up moment "
          f"{1e3 * m.min():+.1f} to {1e3 * m.max():+.1f} mN m; moment / lift "
          f"{1e3 * (m / lifts).min():.1f} - {1e3 * (m / lifts).max():.1f} mm")  # fmt: skip
    if ok.any():
        print(f"{ok.sum()} of {ok.size} settings lift >= 0.8 W, their moments "
              f"{1e3 * m[ok].min():+.1f} to {1e3 * m[ok].max():+.1f} mN m")  # fmt: skip
    else:
        print(f"no setting of the {ok.size} lifts 0.8 W")
    print("| FDC | at its minimum: lift / W, nose-up moment (mN m) | at its maximum |")
    print("|---|---|---|")
    for i, name in enumerate(FDC_NAMES):
        cells = []
        for j in (0, 2):
            idx = [1, 1, 1, 1]
            idx[i] = j
            v = loads.get(tuple(idx))
            cells.append("no fixed point" if v is None else
                         f"{lift(v) / weight:.2f}, {1e3 * v[2]:+.2f}")  # fmt: skip
        print(f"| {name} | {cells[0]} | {cells[1]} |")
    print(f"nominal: {lift(nominal) / weight:.2f}, {1e3 * nominal[2]:+.2f} "
          f"({time.perf_counter() - t0:.0f} s)")  # fmt: skip


if __name__ == "__main__":
    main()
