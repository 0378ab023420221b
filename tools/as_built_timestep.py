"""Open-loop step convergence of the as-built model and the paper's (docs/as_built_flight.md).

    python tools/as_built_timestep.py

Flies each model 1 s open loop at the nominal FDCs (it tumbles: a demanding trajectory) at
dt = 2.5, 1.25 and 0.625 ms, each against dt = 2.5 / 16 ms, sampled every 20 ms, and prints
the largest pitch, position and feathering differences.
"""

from __future__ import annotations

import numpy as np

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator

MODELS = {"as_built": AerobatParams.as_built, "paper_2021": AerobatParams.paper_2021}


def fly(model: str, dt: float, duration: float = 1.0) -> np.ndarray:
    """(K, 8) pitch (rad, unwrapped), position (m) and feathering angles (rad) every 20 ms."""
    p = MODELS[model]().replace({"sim.dt": dt})
    sim = Simulator(p)
    sim.reset()
    ref = np.array(p.linkage.fdc_nominal)
    out = []
    for _ in range(round(duration / 0.02)):
        sim.step(ref, 0.02)
        out.append((sim.pitch()[0], *sim.position()[0], *sim.named.state.feather_angles[0]))
    a = np.array(out)
    a[:, 0] = np.unwrap(a[:, 0])
    return a


def main() -> None:
    print("| model | dt (ms) | pitch error (deg) | position error (mm) | feathering error (deg) |")
    print("|---|---|---|---|---|")
    for model in MODELS:
        ref = fly(model, 0.0025 / 16)
        for d in (1, 2, 4):
            r = fly(model, 0.0025 / d)
            pitch = np.degrees(np.abs(r[:, 0] - ref[:, 0]).max())
            pos = 1e3 * np.abs(r[:, 1:4] - ref[:, 1:4]).max()
            feather = np.degrees(np.abs(r[:, 4:] - ref[:, 4:]).max())
            print(f"| {model} | {2.5 / d:.3f} | {pitch:.4f} | {pos:.3f} | {feather:.4f} |")
        span = np.degrees(np.ptp(ref[:, 0]))
        print(f"| {model} | (pitch range of the flight) | {span:.0f} | | |")


if __name__ == "__main__":
    main()
