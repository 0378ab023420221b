"""What a call of a compiled kernel costs before its machine code runs: numba's dispatch.

Usage (from the repo root)::

    .venv/bin/python benchmarks/dispatch.py [--calls 20000] [--repeats 7]

Times (best of ``--repeats``, wall time per call, microseconds), each through the numba
dispatcher and through the entry point :func:`aerobat_gym._dispatch.bind` returns:

an empty kernel taking the simulator's ``KernelArrays`` (a named tuple of 10 arrays), and one
taking 16 plain arrays: the type lookup against the argument conversion. The env's compiled
control step takes both kinds (``KernelArrays`` and 15 arrays); its whole-step effect is in
``bench.py --only single``.
"""

from __future__ import annotations

import argparse
import timeit
import warnings

import numpy as np
from numba import njit

import aerobat_gym  # noqa: F401  (first: OpenMP's wait policy)
from aerobat_gym._dispatch import bind
from aerobat_gym.envs.core import AerobatBatch
from aerobat_gym.envs.tasks import preset_of


@njit(cache=False)
def _take_tuple(arrays):
    return 0


@njit(cache=False)
def _take_16(a, b, c, d, e, f, g, h, i, j, k, l, m, n, o, p):  # noqa: E741
    return 0


def per_call_us(fn, calls: int, repeats: int) -> float:
    return min(timeit.repeat(fn, number=calls, repeat=repeats)) / calls * 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")
    batch = AerobatBatch(preset_of("PitchHold", "v1"))
    batch.reset_rows(np.arange(1), [np.random.default_rng(0)])
    sa = batch.sim.arrays
    x = np.zeros(3)
    plain = (x,) * 16
    rows = []
    tup = bind(_take_tuple, (sa,))
    many = bind(_take_16, plain)
    n, r = args.calls, args.repeats
    rows.append(
        ("empty kernel, KernelArrays (10 arrays)",
         per_call_us(lambda: _take_tuple(sa), n, r), per_call_us(lambda: tup(sa), n, r))
    )  # fmt: skip
    rows.append(
        ("empty kernel, 16 arrays",
         per_call_us(lambda: _take_16(*plain), n, r), per_call_us(lambda: many(*plain), n, r))
    )  # fmt: skip
    print(f"best of {r}, wall time per call (us)")
    print("| call | dispatcher | bound entry point | saved |")
    print("|---|---|---|---|")
    for name, a, b in rows:
        print(f"| {name} | {a:.2f} | {b:.2f} | {a - b:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
