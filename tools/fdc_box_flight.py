"""The box's flight criterion on the v1 robot, ``AerobatParams.paper_2021()`` (docs/fdc_box.md,
"Second criterion").

    python tools/fdc_box_flight.py

Flies all 16 corners of the verified FDC box and the nominal lengths for 0.5 s open loop from
the documented start, as ``tests/test_dynamics.py::test_fdc_box_corners_fly`` does (steps of
2 ms, air and gravity on), once with the spring coupling at its default step, printing the RMS
of massed minus KS wing angle over the last 0.4 s (humerus / radius), and once with the default
rigid coupling (sampled every 5 ms, a multiple of its 2.5 ms step), printing whether any
robot diverged and its largest body rate.
"""

from __future__ import annotations

import numpy as np

from aerobat_gym.params import FDC_NAMES, AerobatParams
from aerobat_gym.physics import Simulator


def corners(sim: Simulator) -> np.ndarray:
    """(17, 4) the 16 corners (bit j of the index: FDC j at its max) and the nominal lengths."""
    c = [np.where([(i >> j) & 1 for j in range(4)], sim.fdc_max, sim.fdc_min) for i in range(16)]
    return np.vstack([*c, sim.fdc_nominal])


def fly(model: str, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lengths (17, 4), RMS (17, 2) deg, diverged (17,), max |omega| (17,) rad/s) of 0.5 s
    flights sampled every ``step`` s (a multiple of the model's dt)."""
    # the preset writes out the rigid coupling's 2.5 ms step; None takes the model's own
    p = AerobatParams.paper_2021().replace({"coupling.model": model, "sim.dt": None})
    lens = corners(Simulator(p))
    sim = Simulator(p, num_robots=len(lens), parallel=True)
    sim.reset(fdc_lengths=lens)
    err, rate = [], np.zeros(len(lens))
    n = round(0.5 / step)
    for k in range(n):
        sim.step(lens, step)
        rate = np.maximum(rate, np.linalg.norm(sim.omega_body(), axis=1))
        if k >= n // 5:
            err.append(sim.wing_angles()[:, :2] - sim.ks_wing_angles()[:, :2])
    rms = np.degrees(np.sqrt(np.mean(np.square(err), axis=0)))
    return lens, rms, sim.diverged(), rate


def label(p: AerobatParams, lengths: np.ndarray) -> str:
    if np.allclose(lengths, p.linkage.fdc_nominal):
        return "nominal"
    return "(" + ", ".join("hi" if v > n else "lo" for v, n in
                           zip(lengths, p.linkage.fdc_nominal, strict=True)) + ")"  # fmt: skip


def main() -> None:
    p = AerobatParams.paper_2021()
    lens, rms, div, rate = fly("spring", 0.002)
    worst = int(np.argmax(rms[:16, 1]))
    spring_dt = AerobatParams.paper_2021().replace({"coupling.model": "spring", "sim.dt": None}).dt
    print(f"spring coupling, dt {spring_dt:.3g} s;"
          f" corners as ({', '.join(FDC_NAMES)})")  # fmt: skip
    print("| corner | humerus RMS (deg) | radius RMS (deg) | diverged | max body rate (rad/s) |")
    print("|---|---|---|---|---|")
    for i in np.argsort(-rms[:, 1]):
        print(f"| {label(p, lens[i])} | {rms[i, 0]:.2f} | {rms[i, 1]:.2f} | {bool(div[i])} | "
              f"{rate[i]:.1f} |")  # fmt: skip
    print(f"worst corner {label(p, lens[worst])}: {rms[worst, 0]:.2f} / {rms[worst, 1]:.2f} deg")
    _, rms_r, div_r, rate_r = fly("rigid", 0.005)
    print(f"rigid coupling, dt {p.dt:.3g} s: diverged {int(div_r.sum())} of {len(div_r)}, "
          f"largest body rate {rate_r.max():.1f} rad/s, largest RMS off the KS "
          f"{rms_r.max():.2g} deg")  # fmt: skip


if __name__ == "__main__":
    main()
