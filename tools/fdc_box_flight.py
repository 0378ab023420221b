"""The box's flight criterion on a named model (docs/fdc_box.md, "Second criterion").

    python tools/fdc_box_flight.py [--model {paper_2021,as_built}]

``--model`` is a key of ``aerobat_gym.params.MODELS`` (default ``as_built``, the default
parameters; ``paper_2021`` is the v1 robot). Prints the model's zero path
(``pitch_control.l_ref_zp``) with its place in the box and its margins to the box's ends. Then
flies all 16 corners of the verified FDC box and the nominal lengths for 0.5 s open loop from
the documented start, as ``tests/test_dynamics.py::test_fdc_box_corners_fly`` does (steps of
2 ms, air and gravity on), once with the spring coupling at its default step, printing the RMS
of massed minus KS wing angle over the last 0.4 s (humerus / radius), and once with the default
rigid coupling (sampled every 5 ms, a multiple of its 2.5 ms step), printing whether any
robot diverged and its largest body rate.
"""

from __future__ import annotations

import argparse

import numpy as np

from aerobat_gym.params import FDC_NAMES, MODELS, AerobatParams, model_params
from aerobat_gym.physics import Simulator
from aerobat_gym.studies._io import model_summary


def corners(sim: Simulator) -> np.ndarray:
    """(17, 4) the 16 corners (bit j of the index: FDC j at its max) and the nominal lengths."""
    c = [np.where([(i >> j) & 1 for j in range(4)], sim.fdc_max, sim.fdc_min) for i in range(16)]
    return np.vstack([*c, sim.fdc_nominal])


def fly(
    base: AerobatParams, model: str, step: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lengths (17, 4), RMS (17, 2) deg, diverged (17,), max |omega| (17,) rad/s) of 0.5 s
    flights of ``base`` with the coupling ``model``, sampled every ``step`` s (a multiple of
    the coupling's dt)."""
    # the v1 preset writes out the rigid coupling's 2.5 ms step; None takes the coupling's own
    p = base.replace({"coupling.model": model, "sim.dt": None})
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


def zero_path_margins(p: AerobatParams) -> None:
    """Print the zero path, its place in the box (0 at fdc_min, 1 at fdc_max) and its distance
    to the nearer end, in mm and as a fraction of the range."""
    zp = np.array(p.pitch_control.l_ref_zp)
    lo, hi = np.array(p.fdc_min), np.array(p.fdc_max)
    pos = (zp - lo) / (hi - lo)
    print("| FDC | box (mm) | zero path (mm) | place in the box | margin to the nearer end |")
    print("|---|---|---|---|---|")
    for i, name in enumerate(FDC_NAMES):
        near = min(zp[i] - lo[i], hi[i] - zp[i])
        print(f"| {name} | {lo[i] * 1e3:.3f} – {hi[i] * 1e3:.3f} | {zp[i] * 1e3:.3f} | "
              f"{pos[i]:.3f} | {near * 1e3:.3f} mm ({min(pos[i], 1 - pos[i]):.1%}) |")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", choices=tuple(MODELS), default="as_built",
                    help="the robot (default as_built, the default parameters)")  # fmt: skip
    args = ap.parse_args()
    p = model_params(args.model)
    print(f"model {args.model}: {model_summary(p)}")
    zero_path_margins(p)
    lens, rms, div, rate = fly(p, "spring", 0.002)
    worst = int(np.argmax(rms[:16, 1]))
    spring_dt = p.replace({"coupling.model": "spring", "sim.dt": None}).dt
    print(f"spring coupling, dt {spring_dt:.3g} s;"
          f" corners as ({', '.join(FDC_NAMES)})")  # fmt: skip
    print("| corner | humerus RMS (deg) | radius RMS (deg) | diverged | max body rate (rad/s) |")
    print("|---|---|---|---|---|")
    for i in np.argsort(-rms[:, 1]):
        print(f"| {label(p, lens[i])} | {rms[i, 0]:.2f} | {rms[i, 1]:.2f} | {bool(div[i])} | "
              f"{rate[i]:.1f} |")  # fmt: skip
    print(f"worst corner {label(p, lens[worst])}: {rms[worst, 0]:.2f} / {rms[worst, 1]:.2f} deg")
    _, rms_r, div_r, rate_r = fly(p, "rigid", 0.005)
    print(f"rigid coupling, dt {p.dt:.3g} s: diverged {int(div_r.sum())} of {len(div_r)}, "
          f"largest body rate {rate_r.max():.1f} rad/s, largest RMS off the KS "
          f"{rms_r.max():.2g} deg")  # fmt: skip


if __name__ == "__main__":
    main()
