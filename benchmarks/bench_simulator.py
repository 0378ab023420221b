"""Simulator speed: real-time factor of one robot on one core and of batches on all cores.

Usage::

    python benchmarks/bench_simulator.py [--seconds 2.0] [--batches 64 256]

Real-time factor = simulated seconds per wall second (aggregate over the batch). Default dt,
default strips, gravity, aerodynamics and dampers on. Numba kernels are compiled (or loaded from
the cache) before timing.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator
from aerobat_gym.physics import integrate as it


def rtf(num_robots: int, seconds: float, parallel: bool, chunk: float = 0.02) -> float:
    """Aggregate real-time factor of a batch stepped in ``chunk``-second calls."""
    sim = Simulator(AerobatParams(), num_robots=num_robots, parallel=parallel)
    sim.reset(seed=0)
    ref = np.tile(sim.fdc_nominal, (num_robots, 1))
    sim.step(ref, chunk)  # warm-up (JIT / cache load, thread pool start)
    n = max(1, round(seconds / chunk))
    t0 = time.perf_counter()
    for _ in range(n):
        sim.step(ref, chunk)
    wall = time.perf_counter() - t0
    healthy = int(np.sum(~sim.diverged()))
    if healthy < num_robots:
        print(f"  note: {num_robots - healthy} of {num_robots} robots diverged during the run")
    return num_robots * n * chunk / wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per robot")
    ap.add_argument("--batches", type=int, nargs="*", default=[64, 256])
    args = ap.parse_args(argv)
    try:
        import numba

        threads = numba.config.NUMBA_NUM_THREADS
    except Exception:  # pragma: no cover
        threads = os.cpu_count()
    p = AerobatParams()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"numba threads {threads}")  # fmt: skip
    print(f"dt = {p.sim.dt} s, strips/wing = {p.aero.n_strips_proximal + p.aero.n_strips_distal}")
    one = rtf(1, args.seconds, parallel=False)
    per_step_us = 1e6 * p.sim.dt / one
    print(f"1 robot, 1 core:       real-time factor {one:8.1f}x  ({per_step_us:.1f} us per step)")
    for n in args.batches:
        serial = rtf(n, args.seconds / 4, parallel=False)
        par = rtf(n, args.seconds / 4, parallel=True)
        print(f"{n:3d} robots, 1 core:    aggregate real-time factor {serial:8.1f}x")
        print(f"{n:3d} robots, {threads} threads: aggregate real-time factor {par:8.1f}x "
              f"(scaling {par / serial:.2f}x over 1 core)")  # fmt: skip
    state_bytes = (it.STATE_SIZE + 8 + 3 + 1) * 8  # state, references, wind, status
    scratch = it.make_workspace(p.aero.n_strips_proximal + p.aero.n_strips_distal)
    scratch_bytes = sum(a.nbytes for a in scratch) + sum(a.nbytes for a in it.make_stage_scratch())
    print(f"memory per robot: {state_bytes} B of state, {scratch_bytes} B of scratch per "
          "thread-robot while stepping")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
