"""The figures docs/coupling.md quotes for the rigid coupling, from the tests' own helpers.

    python tools/rigid_coupling_evidence.py [--model {paper_2021,as_built}] [--set KEY=VALUE ...]

On the named model (a key of ``aerobat_gym.params.MODELS``, default ``as_built``, the default
parameters; ``--set`` overrides its parameters, e.g. ``feathering.damping_ratio=1.0``), prints
(i) the largest relative drift of linear and angular momentum with gravity and air off while
the wings flap and the FDCs step (``tests/test_rigid.py::_momentum_drift``): 1 s at
dt = 2.5e-4 s, and 0.5 s at 1e-3 and 5e-4 s with their ratio; (ii) the largest pitch and
position gap between the spring and the rigid couplings over the 0.3 s flight with the FDCs
swept through the box (``_flight``) for springs 4x softer, at, and 4x stiffer than the default,
as ``test_stiffer_springs_approach_the_rigid_coupling`` flies them.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from aerobat_gym.params import MODELS, model_params
from tests.test_rigid import _flight, _momentum_drift


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", choices=tuple(MODELS), default="as_built",
                    help="the robot (default as_built, the default parameters)")  # fmt: skip
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a parameter of the model (YAML value)")  # fmt: skip
    args = ap.parse_args()
    over = {}
    for item in args.set:
        key, sep, text = item.partition("=")
        if not sep:
            raise SystemExit(f"--set takes KEY=VALUE, got {item!r}")
        over[key] = yaml.safe_load(text)
    p = model_params(args.model).replace(over)
    dP, dL = _momentum_drift(2.5e-4, base=p)
    print(f"momentum drift over 1 s at dt 2.5e-4: linear {dP:.2g}, angular {dL:.2g}")
    d1 = np.array(_momentum_drift(1e-3, duration=0.5, base=p))
    d2 = np.array(_momentum_drift(5e-4, duration=0.5, base=p))
    print(f"over 0.5 s: at 1e-3 {d1[0]:.2g} / {d1[1]:.2g}, at 5e-4 {d2[0]:.2g} / {d2[1]:.2g} "
          f"(linear / angular), ratios {d1[0] / d2[0]:.1f} / {d1[1] / d2[1]:.1f}")  # fmt: skip
    rigid = _flight(1e-4, duration=0.3, base=p)
    for scale in (0.25, 1.0, 4.0):
        extra = p.coupling.stiffened(scale)
        spring = _flight(1e-4 / math.sqrt(scale), duration=0.3, model="spring", extra=extra, base=p)
        gap_pitch = np.degrees(np.max(np.abs(spring[:, 3] - rigid[:, 3])))
        gap_pos = 1e3 * np.max(np.linalg.norm(spring[:, :3] - rigid[:, :3], axis=1))
        print(f"springs x {scale:g}: largest gap to rigid {gap_pitch:.2f} deg pitch, "
              f"{gap_pos:.1f} mm position")  # fmt: skip


if __name__ == "__main__":
    main()
