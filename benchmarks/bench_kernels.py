"""Cost of the two hot kernels of one physics step: the KS solve and the aerodynamics.

Usage:
    PYTHONPATH=. python benchmarks/bench_kernels.py [--iters N] [--repeats R]

* linkage: per iteration, for both wings (each with its own warm start and scratch arrays),
  ``ks_newton`` then ``ks_velocity``, the crank advanced by 2 pi 10 Hz x 5e-4 s (one default
  time step at 10 Hz flapping), as :func:`aerobat_gym.physics.integrate.solve_ks` does.
* aero: per iteration, ``aero_wing`` for both wings (all 2 x 8 = 16 strips), outputs
  preallocated, wing angles and rates taken from a solved crank cycle.

Each is timed inside a compiled numba loop (no Python call overhead) and, separately, as
one Python-level call of the kernel(s) per iteration (what a pure-Python driver would pay).
Figures are the best of ``--repeats`` runs, in microseconds per iteration (both wings).
Speed is reported, not asserted (STYLE.md, Tests).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time

import numba
import numpy as np
from numba import njit

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics.aero import aero_wing, strip_table
from aerobat_gym.physics.linkage import ks_newton, ks_velocity, pack_geometry, solve_cycle

DT = 5e-4  # default physics step, s [SimParams.dt]
DTHETA = 2.0 * math.pi * 10.0 * DT  # crank advance per step at 10 Hz, rad


def make_ks_scratch():
    """Per-wing scratch arrays, laid out like integrate.make_workspace's KS entries."""
    return (
        np.empty(6),  # residual
        np.empty((6, 6)),  # Jq
        np.empty(6),  # Jth1
        np.empty((6, 4)),  # Jl
        np.empty(6),  # dq / rhs
        np.empty(6),  # qd
    )


@njit(cache=False)
def ks_loop(n, th1, lens, lensd, th1d, g, q, tol, maxit, s0, s1):
    """n iterations of both wings' warm-started solve; returns a checksum and total Newton its."""
    acc = 0.0
    total_it = 0
    for _ in range(n):
        th1 += DTHETA
        if th1 >= math.pi:
            th1 -= 2.0 * math.pi
        for w in range(2):
            s = s0 if w == 0 else s1
            qw = q[w]
            res, it = ks_newton(th1, lens[w], g, qw, tol, maxit, s[0], s[1], s[2], s[3], s[4])
            if not res <= 1e3 * tol:
                return math.nan, total_it
            ks_velocity(th1, qw, lens[w], th1d, lensd[w], g, s[5], s[1], s[2], s[3], s[4])
            acc += s[5][2] + s[5][3]
            total_it += it
    return acc, total_it


def ks_python_call(th1, lens, lensd, th1d, g, q, tol, maxit, s0, s1):
    """One iteration as Python calls of the kernels (4 dispatches)."""
    for w, s in ((0, s0), (1, s1)):
        qw = q[w]
        ks_newton(th1, lens[w], g, qw, tol, maxit, s[0], s[1], s[2], s[3], s[4])
        ks_velocity(th1, qw, lens[w], th1d, lensd[w], g, s[5], s[1], s[2], s[3], s[4])


@njit(cache=False)
def aero_loop(n, ang, rates, l3c, v_body, omega, wind, g, strips, rho, F, r, al, Q):
    """n iterations of both wings' blade-element forces; returns a checksum."""
    m = ang.shape[0]
    acc = 0.0
    for i in range(n):
        k = i % m
        Q[:] = 0.0
        for w in range(2):
            side = 1.0 if w == 0 else -1.0
            aero_wing(side, ang[k, 0], ang[k, 1], rates[k, 0], rates[k, 1], l3c, 0.0, v_body,
                      omega, wind, g, strips, rho, 1.0, 3 + 2 * w, F[w], r[w], al[w],
                      Q)  # fmt: skip
        acc += Q[2] + Q[8]
    return acc


def aero_python_call(k, ang, rates, l3c, v_body, omega, wind, g, strips, rho, F, r, al, Q):
    """One iteration as Python calls of the kernel (2 dispatches)."""
    Q[:] = 0.0
    for w in range(2):
        aero_wing(1.0 - 2.0 * w, ang[k, 0], ang[k, 1], rates[k, 0], rates[k, 1], l3c, 0.0,
                  v_body, omega, wind, g, strips, rho, 1.0, 3 + 2 * w, F[w], r[w], al[w],
                  Q)  # fmt: skip


def best_of(repeats, fn):
    """Smallest wall time of ``repeats`` calls of fn(), s."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iters", type=int, default=200_000, help="iterations per compiled run")
    ap.add_argument("--py-iters", type=int, default=20_000, help="iterations of Python calls")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)

    p = AerobatParams()
    lp = p.linkage
    g = pack_geometry(lp)
    tol, maxit = lp.newton_tol, lp.newton_max_iter
    nominal = np.array(lp.fdc_nominal)
    # the two wings at different (in-box) lengths, so neither solve can reuse the other
    lens = np.vstack([nominal, nominal * np.array([1.2, 1.1, 1.05, 0.95])])
    lensd = np.zeros((2, 4))
    th1d = p.crank.omega_ref
    cyc = [solve_cycle(lens[w], p, num_points=720) for w in range(2)]
    th1_0 = float(cyc[0].crank[0])
    q = np.vstack([cyc[0].angles[0], cyc[1].angles[0]])
    s0, s1 = make_ks_scratch(), make_ks_scratch()

    strips = strip_table(p.aero)
    n_strips = strips.shape[0]
    ang = np.column_stack([cyc[0].humerus, cyc[0].radius])  # (720, 2)
    rates = np.gradient(ang, axis=0) / (2 * math.pi / 720) * th1d
    v_body = np.array([1.0, 0.0, 0.2])
    omega = np.array([0.1, 0.5, -0.2])
    wind = np.array([0.5, 0.0, 0.0])
    F = np.empty((2, n_strips, 3))
    r = np.empty((2, n_strips, 3))
    al = np.empty((2, n_strips))
    Q = np.zeros(10)

    # warm-up (JIT compilation of the loops and the kernels' Python dispatch)
    t0 = time.perf_counter()
    ks_loop(10, th1_0, lens, lensd, th1d, g, q.copy(), tol, maxit, s0, s1)
    aero_loop(10, ang, rates, lp.L3c, v_body, omega, wind, g, strips, p.aero.rho, F, r, al, Q)
    ks_python_call(th1_0, lens, lensd, th1d, g, q.copy(), tol, maxit, s0, s1)
    aero_python_call(0, ang, rates, lp.L3c, v_body, omega, wind, g, strips, p.aero.rho, F, r,
                     al, Q)  # fmt: skip
    t_jit = time.perf_counter() - t0

    n = args.iters
    state = {}

    def run_ks():
        state["ks"] = ks_loop(n, th1_0, lens, lensd, th1d, g, q.copy(), tol, maxit, s0, s1)

    def run_aero():
        state["aero"] = aero_loop(n, ang, rates, lp.L3c, v_body, omega, wind, g, strips,
                                  p.aero.rho, F, r, al, Q)  # fmt: skip

    t_ks = best_of(args.repeats, run_ks) / n
    t_aero = best_of(args.repeats, run_aero) / n
    checksum, total_it = state["ks"]
    if not math.isfinite(checksum):
        sys.exit("linkage failed to close during the benchmark")
    newton_per_solve = total_it / (2 * n)

    npy = args.py_iters
    qpy = q.copy()

    def run_ks_py():
        th1 = th1_0
        for _ in range(npy):
            th1 += DTHETA
            if th1 >= math.pi:
                th1 -= 2.0 * math.pi
            ks_python_call(th1, lens, lensd, th1d, g, qpy, tol, maxit, s0, s1)

    def run_aero_py():
        for i in range(npy):
            aero_python_call(i % 720, ang, rates, lp.L3c, v_body, omega, wind, g, strips,
                             p.aero.rho, F, r, al, Q)  # fmt: skip

    t_ks_py = best_of(args.repeats, run_ks_py) / npy
    t_aero_py = best_of(args.repeats, run_aero_py) / npy

    cmd = "PYTHONPATH=. " + " ".join([sys.executable, *sys.argv])
    print(f"command:  {cmd}")
    print(f"python {platform.python_version()}, numba {numba.__version__}, numpy "
          f"{np.__version__}, {platform.machine()}; JIT warm-up {t_jit:.1f} s")  # fmt: skip
    print(
        f"{n} compiled iterations, {npy} Python-call iterations, best of {args.repeats}; "
        f"{n_strips} strips per wing; {newton_per_solve:.2f} Newton iterations per solve"
    )
    print()
    rows = [
        ("linkage: ks_newton + ks_velocity x 2 wings", t_ks, t_ks_py, 4),
        ("aero: aero_wing x 2 wings (16 strips)", t_aero, t_aero_py, 2),
    ]
    print(f"| {'kernel (both wings, per step)':<43} | compiled loop | Python calls | "
          "overhead per call |")  # fmt: skip
    print(f"|{'-' * 45}|{'-' * 15}|{'-' * 14}|{'-' * 19}|")
    for name, t_c, t_py, calls in rows:
        print(f"| {name:<43} | {t_c * 1e6:>10.2f} us | {t_py * 1e6:>9.2f} us | "
              f"{(t_py - t_c) / calls * 1e6:>8.2f} us x {calls} |")  # fmt: skip
    print()
    print("target (issue): < 5 us each in the compiled loop. 'Python calls' = the same work")
    print("as Python-level kernel calls; overhead = (Python - compiled) / calls per step.")


if __name__ == "__main__":
    main()
