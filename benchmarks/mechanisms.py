"""What each as-built mechanism costs the physics step (docs/as_built_flight.md).

Usage (from the repo root)::

    .venv/bin/python benchmarks/mechanisms.py [--repeats 3]

One robot stepped for 1 s of flight in one compiled call per repeat (``Simulator.step`` at the
nominal FDCs, after 0.1 s of warm-up), CPU time, best of ``--repeats``, for the paper's model,
the as-built model, and the as-built model with each opt-in mechanism off in turn. Prints us per
physics step and the real-time factor, and each as a ratio to the paper's model.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator

MODELS = {
    "paper_2021": AerobatParams.paper_2021,
    "as_built": AerobatParams.as_built,
    "as_built, inflow off": lambda: AerobatParams.as_built(**{"inflow.enabled": False}),
    "as_built, feathering off": lambda: AerobatParams.as_built(**{"feathering.enabled": False}),
}


def step_cost(p: AerobatParams, repeats: int) -> float:
    """CPU seconds of one physics step (best of ``repeats`` seconds of flight)."""
    sim = Simulator(p)
    sim.reset()
    ref = np.array(p.linkage.fdc_nominal)
    sim.step(ref, 0.1)
    best = float("inf")
    for _ in range(repeats):
        t = time.process_time()
        sim.step(ref, 1.0)
        best = min(best, time.process_time() - t)
    return best / round(1.0 / p.dt)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print("| model | us per physics step | real-time factor | step / paper_2021's |")
    print("|---|---|---|---|")
    base = None
    for name, make in MODELS.items():
        p = make()
        cost = step_cost(p, args.repeats)
        base = base or cost
        print(f"| {name} | {1e6 * cost:.1f} | {p.dt / cost:.0f}x | {cost / base:.2f} |")


if __name__ == "__main__":
    main()
