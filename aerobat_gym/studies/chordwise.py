"""Convergence of the blade-element loads with the number of chordwise elements per strip.

With the body held in hover (level, at rest, wings on the KS at 10 Hz, cycle means), prints for
n_chordwise = 1, 2, 4, ... the hover lift (world z of the level body), the lift at the hover
trim pitch (the cycle-mean force in the plane of symmetry: a still body's body-frame loads do
not depend on its pitch), the nose-up pitch moment about the system CoM, the pitch-damping
derivative dM_y/dq about the system CoM (central difference at q = +-0.5 rad/s) and the surge
derivative dF_x/du (u = 0 and 0.5 m/s). On rigid plates a uniform flow loads every element
alike, so lift and moment do not change with the count; the pitch rate makes the normal flow
vary along the chord, and only chordwise elements see that. A feathering plate turns about its
bone, so its own rate loads the chord unevenly too. The loads are
:func:`~aerobat_gym.physics.loads.held_body_loads` of the model (its balance, feathering and
inflow). Usage::

    python -m aerobat_gym.studies.chordwise [--model NAME] [--counts 1 2 4 8 16 32] [--points 72]

``--model`` is a key of :data:`aerobat_gym.params.MODELS` (default ``as_built``, the default
parameters).
"""

from __future__ import annotations

import argparse

from aerobat_gym.params import MODELS, AerobatParams, model_params
from aerobat_gym.physics.loads import held_body_loads, wing_cycle
from aerobat_gym.studies import _io


def study(counts=(1, 2, 4, 8, 16, 32), num_points: int = 72, params: AerobatParams | None = None):
    """One row dict per element count (SI units)."""
    base = params or AerobatParams()
    rows = []
    for nc in counts:
        p = base.replace({"aero.n_chordwise": int(nc)})
        cyc = wing_cycle(p.linkage.fdc_nominal, p, num_points)
        hover = held_body_loads(cyc, params=p)
        m = [held_body_loads(cyc, omega_body=(0.0, q, 0.0), params=p).mean_moment_com_body[1]
             for q in (-0.5, 0.5)]  # fmt: skip
        fx = held_body_loads(cyc, v_world=(0.5, 0.0, 0.0), params=p).mean_force_world[0]
        rows.append({
            "n_chordwise": int(nc), "lift": hover.lift,
            "trim_lift": hover.trim_lift_to_weight * hover.weight,
            "pitch_moment_nose_up": hover.pitch_moment_nose_up,
            "pitch_damping": m[1] - m[0], "surge_damping": (fx - hover.mean_force_world[0]) / 0.5,
        })  # fmt: skip
    return rows


def markdown(rows) -> str:
    fine = rows[-1]["pitch_damping"]
    lines = [
        "| n_chordwise | hover lift, level (mN) | lift at hover trim pitch (mN) "
        "| pitch moment, nose up (mN·m) | dM_y/dq (mN·m per rad/s) | vs the finest "
        "| dF_x/du (mN per m/s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['n_chordwise']} | {r['lift'] * 1e3:.2f} | {r['trim_lift'] * 1e3:.2f} "
            f"| {r['pitch_moment_nose_up'] * 1e3:.3f} "
            f"| {r['pitch_damping'] * 1e3:.4f} | {100 * (r['pitch_damping'] / fine - 1):+.1f} % "
            f"| {r['surge_damping'] * 1e3:.3f} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", choices=tuple(MODELS), default="as_built",
                    help="the robot (default as_built, the default parameters)")  # fmt: skip
    ap.add_argument("--counts", type=int, nargs="+", default=[1, 2, 4, 8, 16, 32])
    ap.add_argument("--points", type=int, default=72, help="crank samples per cycle")
    args = ap.parse_args(argv)
    p = model_params(args.model)
    print(f"model {args.model}: {_io.model_summary(p)}, {args.points} crank samples")
    print(markdown(study(tuple(args.counts), args.points, p)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
