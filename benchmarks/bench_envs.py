"""Env throughput: control steps per second through the Gymnasium and SB3 APIs.

Usage::

    PYTHONPATH=. python benchmarks/bench_envs.py [--seconds 2.0] [--batches 16 64] [--env-id ID]

(from the repo root: ``agents/`` is not part of the installed package).

Measured, each for about ``--seconds`` of wall time after a warm-up:

* one env from ``gym.make`` (with its TimeLimit and checker wrappers), random actions:
  "episodes" with the registered termination (episodes are short, so resets count) and
  "no termination" (limits opened up: pure stepping);
* the Gymnasium vector env (one batched Simulator) at each batch size, random actions;
* the SB3 VecEnv (``agents.AerobatSB3VecEnv``) at each batch size;
* the bound: the bare Simulator stepping one control period (no env), per robot and batched.

Steps/s of a batch counts every row's step (N per call). At 50 Hz one control step is
0.02 s / dt physics steps (60 at the default dt = 1/3000 s), so the physics bound is what the env
cannot beat.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

import aerobat_gym  # noqa: F401  (registers the ids)
from aerobat_gym.physics import Simulator

OPEN = {"pitch_error_limit_deg": 180.0, "roll_limit_deg": 180.0}


def timed(step, seconds: float) -> tuple[int, float]:
    """Call ``step()`` until ``seconds`` of wall time pass; (calls, wall seconds)."""
    step()
    n, t0 = 0, time.perf_counter()
    while True:
        step()
        n += 1
        wall = time.perf_counter() - t0
        if wall >= seconds:
            return n, wall


def bench_single(env_id: str, seconds: float, **kwargs) -> float:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)

    def step():
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()

    n, wall = timed(step, seconds)
    env.close()
    return n / wall


def bench_vector(env_id: str, num_envs: int, seconds: float, **kwargs) -> float:
    venv = gym.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs
    )
    venv.reset(seed=0)
    venv.action_space.seed(0)
    n, wall = timed(lambda: venv.step(venv.action_space.sample()), seconds)
    venv.close()
    return num_envs * n / wall


def bench_sb3(env_id: str, num_envs: int, seconds: float, **kwargs) -> float | None:
    try:
        from agents import AerobatSB3VecEnv
    except ImportError:  # stable-baselines3 not installed
        return None
    venv = AerobatSB3VecEnv(env_id, num_envs, **kwargs)
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(0)
    shape = (num_envs, *venv.action_space.shape)
    n, wall = timed(lambda: venv.step(rng.uniform(-1, 1, shape).astype(np.float32)), seconds)
    venv.close()
    return num_envs * n / wall


def bench_physics(num_robots: int, seconds: float, control_dt: float = 0.02) -> float:
    sim = Simulator(num_robots=num_robots)
    sim.reset(pitch=0.5)
    ref = np.tile(sim.fdc_nominal, (num_robots, 1))
    n, wall = timed(lambda: sim.step(ref, control_dt), seconds)
    return num_robots * n / wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="wall time per measurement")
    ap.add_argument("--batches", type=int, nargs="*", default=[16, 64])
    ap.add_argument("--env-id", default="Aerobat/PitchHold-v0")
    args = ap.parse_args(argv)
    try:
        import numba

        threads = numba.config.NUMBA_NUM_THREADS
    except Exception:  # pragma: no cover
        threads = os.cpu_count()
    machine = platform.processor() or platform.machine()
    print(f"machine: {machine}, {os.cpu_count()} cores, numba threads {threads}")
    from aerobat_gym.params import AerobatParams

    dt = AerobatParams().sim.dt
    print(
        f"env {args.env_id}, 50 Hz control: {round(0.02 / dt)} physics steps of {dt:.3g} s "
        "per env step"
    )
    s = args.seconds
    rows = [
        ("physics bound, 1 robot", bench_physics(1, s)),
        ("single env, episodes (resets included)", bench_single(args.env_id, s)),
        ("single env, no termination", bench_single(args.env_id, s, **OPEN)),
    ]
    for n in args.batches:
        rows.append((f"physics bound, batch of {n}", bench_physics(n, s)))
        rows.append((f"gymnasium vector env, N = {n}", bench_vector(args.env_id, n, s)))
        rows.append(
            (
                f"gymnasium vector env, N = {n}, no termination",
                bench_vector(args.env_id, n, s, **OPEN),
            )
        )
        rows.append((f"SB3 VecEnv, N = {n}", bench_sb3(args.env_id, n, s)))
    width = max(len(r[0]) for r in rows)
    for name, rate in rows:
        shown = "  (stable-baselines3 missing)" if rate is None else f"{rate:10.0f} env steps/s"
        print(f"{name:<{width}}  {shown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
