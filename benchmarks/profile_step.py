"""Where one physics step and one env step spend their time: a per-component breakdown.

Usage (from the repo root)::

    .venv/bin/python benchmarks/profile_step.py [--iters 20000] [--repeats 5]

Each component runs in a compiled loop (no Python in between) from a state of a default flight
(rigid coupling, dt = 2.5 ms, PitchHold's task), best of ``--repeats``, CPU time (so that other
load on the machine changes the figures less):

* the rigid RKMK4 step (:func:`~aerobat_gym.physics.integrate.rk_step`), chained;
* its parts: four derivative evaluations (:func:`~aerobat_gym.physics.integrate.derivative_rigid`:
  the body rows of the mass matrix and right-hand side (``assemble_body``, aerodynamics off),
  the aerodynamics of both wings (``aero_wing``, 2 x 32 elements) and the 6 x 6 Cholesky
  solve), two KS solves (position, velocity and acceleration level, ``solve_ks``), and the rest
  (the crank and FDC loops, the SO(3) updates, the health checks);
* the Python side: ``Simulator.step`` for one physics step, less the compiled step, and the env's
  compiled control step with its physics taken out (dispatch, observation, reward, info values).

It also says whether the aerodynamics' element loop compiled to SIMD code (its packed AVX
instructions), which the kernel's speed depends on.
"""

from __future__ import annotations

import argparse
import inspect
import re
import sys
import time

import numpy as np
from numba import njit

import aerobat_gym  # noqa: F401  (first: OpenMP's wait policy)
from aerobat_gym.envs import kernels as K
from aerobat_gym.physics import Simulator, aero
from aerobat_gym.physics import integrate as it
from aerobat_gym.physics.dynamics import MP, assemble_body, cholesky_solve


@njit(cache=False)
def loop_step(n, st, ref, wind, kin, lo, hi, g, mp, el):
    ws = it.make_workspace()
    sc = it.make_stage_scratch()
    s = st.copy()
    for _ in range(n):
        it.rk_step(s, ref, wind, kin, lo, hi, g, mp, el, ws, sc)
    return s[0]


def _stage_inputs(st, ref, kin, lo, hi, g, ws, sc):
    y0, R0, crank, lens, lensd, lensdd, ks = sc[0], sc[6], sc[14], sc[15], sc[16], sc[17], sc[18]
    for i in range(3):
        y0[i] = st[it.S.position + i]
        y0[3 + i] = st[it.S.velocity + i]
        y0[6 + i] = st[it.S.omega_body + i]
        for j in range(3):
            R0[i, j] = st[it.S.R_world_body + 3 * i + j]
    # the stage and with_acc as run-time values, as the step passes them (a literal would
    # compile and time a copy of its own)
    it.kinematic_inputs(np.int64(0), st, ref, kin, lo, hi, crank, lens, lensd, lensdd)
    it.solve_ks(
        crank,
        lens,
        lensd,
        lensdd,
        st[it.S.ks_angles : it.S.ks_angles + 12].copy(),
        ks,
        kin,
        g,
        ws,
        np.bool_(True),
    )


stage_inputs = njit(cache=False)(_stage_inputs)


@njit(cache=False)
def loop_derivative(n, st, ref, wind, kin, lo, hi, g, mp, el):
    ws = it.make_workspace()
    sc = it.make_stage_scratch()
    stage_inputs(st, ref, kin, lo, hi, g, ws, sc)
    y0, dy, R0, lens, lensd, lensdd, ks = sc[0], sc[2], sc[6], sc[15], sc[16], sc[17], sc[18]
    acc = 0.0
    for _ in range(n):
        it.derivative_rigid(y0, R0, ks, lens, lensd, lensdd, wind, g, mp, el, ws, dy)
        acc += dy[0]
    return acc


@njit(cache=False)
def loop_assemble(n, st, ref, wind, kin, lo, hi, g, mp, el):
    ws = it.make_workspace()
    sc = it.make_stage_scratch()
    stage_inputs(st, ref, kin, lo, hi, g, ws, sc)
    y0, R0, lens, lensd, lensdd, ks = sc[0], sc[6], sc[15], sc[16], sc[17], sc[18]
    th = np.array([ks[0, 0], ks[0, 1], ks[1, 0], ks[1, 1]])
    thd = np.array([ks[0, 2], ks[0, 3], ks[1, 2], ks[1, 3]])
    thdd = np.array([ks[0, 4], ks[0, 5], ks[1, 4], ks[1, 5]])
    acc = 0.0
    for _ in range(n):
        assemble_body(y0[3:6], th, thd, thdd, R0, y0[6:9], lens, lensd, lensdd, wind, g, mp, el,
                      ws[17], ws[18], ws[1], ws[3], ws[5], ws[6], ws[7], ws[20],
                      ws[28])  # fmt: skip
        acc += ws[17][0, 0]
    return acc


@njit(cache=False)
def loop_aero(n, st, ref, wind, kin, lo, hi, g, mp, el):
    o = np.empty(aero.AO_SIZE)
    skip = np.empty((aero.AO_ROWS, 0))
    wc = np.empty(aero.AERO_WC_SIZE)
    Q = np.zeros(10)
    v = st[it.S.velocity : it.S.velocity + 3].copy()
    om = st[it.S.omega_body : it.S.omega_body + 3].copy()
    acc = 0.0
    for _ in range(n):
        Q[:] = 0.0
        for w in range(2):
            side = 1.0 if w == 0 else -1.0
            aero.aero_wing(
                side,
                st[it.S.wing_angles + 2 * w],
                st[it.S.wing_angles + 2 * w + 1],
                st[it.S.wing_rates + 2 * w],
                st[it.S.wing_rates + 2 * w + 1],
                st[it.S.fdc_lengths + 1],
                0.0,
                v,
                om,
                wind,
                g,
                el,
                1.225,
                1.0,
                0.016,
                3 + 2 * w,
                Q,
                wc,
                o,
                skip,
            )
        acc += Q[2]
    return acc


@njit(cache=False)
def loop_cholesky(n, st, ref, wind, kin, lo, hi, g, mp, el):
    M = np.eye(6) * 2.0 + 0.1
    Mc = np.empty((6, 6))
    b = np.ones(6)
    x = np.empty(6)
    acc = 0.0
    for _ in range(n):
        Mc[:, :] = M
        cholesky_solve(Mc, b, x)
        acc += x[0]
    return acc


@njit(cache=False)
def loop_ks(n, st, ref, wind, kin, lo, hi, g, mp, el):
    ws = it.make_workspace()
    sc = it.make_stage_scratch()
    crank, lens, lensd, lensdd, ks = sc[14], sc[15], sc[16], sc[17], sc[18]
    q = st[it.S.ks_angles : it.S.ks_angles + 12].copy()
    for _ in range(n):
        q[:] = st[it.S.ks_angles : it.S.ks_angles + 12]
        it.kinematic_inputs(np.int64(1), st, ref, kin, lo, hi, crank, lens, lensd, lensdd)
        it.solve_ks(crank, lens, lensd, lensdd, q, ks, kin, g, ws, np.bool_(True))
    return ks[0, 0]


def best_us(fn, args, n: int, repeats: int) -> float:
    fn(10, *args)
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fn(n, *args)
        best = min(best, time.process_time() - t0)
    return best / n * 1e6


def simd_ops() -> int:
    """Packed AVX arithmetic instructions in the aerodynamics' element loop (compiled afresh:
    numba does not show the machine code of cached functions)."""
    src = inspect.getsource(aero._element_loop.py_func).replace("@njit(cache=True)\n", "")
    ns = dict(vars(aero))
    exec(compile(src, aero.__file__, "exec"), ns)
    f = njit(cache=False)(ns["_element_loop"])
    p = Simulator().params
    el = aero.pack_elements(p.aero)
    f(np.ones(aero.AERO_WC_SIZE), el[0], np.empty(aero.AO_SIZE))
    asm = next(iter(f.inspect_asm().values()))
    return len(re.findall(r"v(?:add|sub|mul|div|sqrt|fmadd\w*)pd\s+[^\n]*%[yz]mm", asm))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iters", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    sim = Simulator(num_robots=1, parallel=False)
    sim.reset(seed=0)
    sim.step(sim.fdc_nominal, 0.2)  # a state of a flight
    st = sim.get_state()[0]
    sa = sim.arrays
    kargs = (st, sa.refs[0].copy(), sa.wind[0].copy(), sa.kin[0], sa.lo, sa.hi, sa.g, sa.mp[0],
             sa.elements)  # fmt: skip
    mp_off = sa.mp[0].copy()
    mp_off[MP.aero_on] = 0.0
    n, r = args.iters, args.repeats
    step = best_us(loop_step, kargs, n, r)
    deriv = best_us(loop_derivative, kargs, n, r)
    asm = best_us(loop_assemble, (*kargs[:7], mp_off, kargs[8]), n, r)
    aer = best_us(loop_aero, kargs, n, r)
    chol = best_us(loop_cholesky, kargs, n, r)
    ks = best_us(loop_ks, kargs, n, r)
    # Python side: Simulator.step(ref, dt) of one step, and the env's step without physics
    ref = np.array(sim.fdc_nominal)
    sim.step(ref, sim.dt)
    t0 = time.process_time()
    for _ in range(n // 10):
        sim.step(ref, sim.dt)
    py_step = (time.process_time() - t0) / (n // 10) * 1e6
    import gymnasium as gym

    env = gym.make("Aerobat/PitchHold-v1")
    env.reset(seed=0)
    b = env.unwrapped._batch
    tc = b._tc.copy()
    tc[K.TC.n_substeps] = 0
    active = np.ones(1, dtype=np.bool_)
    cargs = (
        b.sim.arrays,
        b._actions,
        active,
        b._noise,
        b._ts,
        b._ti,
        tc,
        b.obs_low,
        b.obs_high,
        b._obs,
        b._reward,
        b._terminated,
        b._terms,
        b._info,
        b._codes,
        b._due,
    )
    K.control_step(*cargs)
    t0 = time.process_time()
    for _ in range(n // 10):
        K.control_step(*cargs)
    env_kernel = (time.process_time() - t0) / (n // 10) * 1e6
    rest = step - 4 * deriv - 2 * ks
    n_el = aero.element_count(sa.elements)
    simd = simd_ops()
    print(f"python {sys.version.split()[0]}; best of {r} x {n} iterations, CPU time; {n_el} "
          f"elements per wing; element loop SIMD: {simd} packed AVX instructions")  # fmt: skip
    rows = [
        ("rigid RKMK4 step (chained)", step, 1),
        ("  4 x derivative (body rows of M u' = f, its solve)", deriv, 4),
        ("      assemble_body: body rows of M and f, aero off", asm, 4),
        ("      aerodynamics, both wings (aero_wing x 2)", aer, 4),
        ("      Cholesky solve 6 x 6", chol, 4),
        ("  2 x KS solve (Newton + velocity + acceleration level)", ks, 2),
        ("  the rest (crank/FDC loops, SO(3) updates, checks)", rest, 1),
        ("Simulator.step(ref, dt) less the compiled step", py_step - step, 1),
        ("env control step without its physics (dispatch, task)", env_kernel, 1),
    ]
    print("| component | per call (us) | calls per step | per step (us) | share of the step |")
    print("|---|---|---|---|---|")
    for name, us, calls in rows:
        share = f"{us * calls / step:.0%}" if name.startswith(("  ", "rigid")) else ""
        print(f"| {name} | {us:.2f} | {calls} | {us * calls:.2f} | {share} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
