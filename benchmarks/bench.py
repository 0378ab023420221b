"""Speed of the simulator and the envs, next to the anchors: every figure of docs/benchmarks.md.

Usage (from the repo root, the project's venv)::

    .venv/bin/python benchmarks/bench.py                  # all figures, about 3 minutes
    .venv/bin/python benchmarks/bench.py --only physics single reset --seconds 3
    .venv/bin/python benchmarks/bench.py --json out.json  # also write the figures
    .venv/bin/python benchmarks/bench.py --env-id Aerobat/PitchHold-v2  # the env on the v2 robot

Figures (each the best of ``--repeats`` runs of about ``--seconds`` of wall time, after a
warm-up that compiles or loads the numba kernels):

* ``physics``: one robot on one core, default configuration (rigid coupling, dt = 2.5 ms),
  stepped in 0.02 s calls from Python as an env does: real-time factor and us per physics step;
  and in one 2 s call (the compiled loop alone).
* ``single``: one env from ``gym.make`` with all its default wrappers (TimeLimit,
  OrderEnforcing, PassiveEnvChecker), uniform random actions drawn beforehand (Gymnasium's
  ``action_space.sample()`` costs 10-20 us a call), resets included: env steps per second.
* ``vector``: the Gymnasium vector env (``make_vec``, ``vector_entry_point``) with N = 16 and
  64 on one and on two threads: env steps per second (summed over the rows) and the scaling.
* ``sb3``: the SB3 VecEnv (``agents.AerobatSB3VecEnv``) at N = 16 on all threads.
* ``reset``: ``env.reset()`` of the ``gym.make`` env, without and with a seed, microseconds.
* ``ppo``: SB3 PPO with the shipped hyperparameters (``agents/hyperparams/ppo.yml``: 16 envs,
  4096 steps per update, 10 epochs) on VecNormalize(AerobatSB3VecEnv): env steps per second
  of ``learn`` (rollouts and updates), after one warm-up update.
* ``anchors``: MuJoCo Hopper-v5 and Ant-v5 through ``gym.make``, measured by the same loop as
  ``single`` (needs ``pip install -e .[bench]``, i.e. ``mujoco``); gym-pybullet-drones
  (712 steps/s) and PyFlyt (415) are quoted figures (docs/benchmarks.md), not measured here.

Speed is printed, never asserted in tests (docs/contributing.md). Time on an idle machine;
otherwise run the before/after pairs with ``benchmarks/compare.py``, which alternates them in
one run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import aerobat_gym  # first: it sets OpenMP's wait policy (see its docstring)

# agents/ is not installed: take it from the checkout the package comes from
_TREE = str(Path(aerobat_gym.__file__).resolve().parent.parent)
if _TREE not in sys.path:
    sys.path.insert(1, _TREE)

ENV_ID = "Aerobat/PitchHold-v1"
QUOTED = {"gym-pybullet-drones": 712.0, "PyFlyt": 415.0}  # env steps/s, quoted, not measured
TARGETS = {
    "physics_rtf": 100.0,
    "single_steps_per_s": 5000.0,
    "vector64_2t_steps_per_s": 10000.0,
    "vector64_scaling": 1.8,
    "reset_us": 100.0,
    "ppo_steps_per_s": 1500.0,
}
ALL = ("physics", "single", "vector", "sb3", "reset", "ppo", "anchors")


def best_rate(step: Callable[[], int], seconds: float, repeats: int) -> float:
    """Best of ``repeats`` runs of calls of ``step()`` (returning the work it did) for about
    ``seconds`` of wall time each: work per second."""
    step()
    best = 0.0
    for _ in range(repeats):
        done, t0 = 0, time.perf_counter()
        while True:
            done += step()
            wall = time.perf_counter() - t0
            if wall >= seconds:
                break
        best = max(best, done / wall)
    return best


def random_actions(space, n: int = 4096, seed: int = 0) -> np.ndarray:
    """(n, *shape) actions uniform in a Box space, drawn beforehand: Gymnasium's
    ``space.sample()`` costs 10-20 us a call, which would be timed with the env."""
    rng = np.random.default_rng(seed)
    return rng.uniform(space.low, space.high, (n, *space.shape)).astype(space.dtype)


def env_loop(env) -> Callable[[], int]:
    """One step of a Gymnasium env with the next of a table of random actions, resetting when
    an episode ends (the same loop for our envs and the anchors)."""
    env.reset(seed=0)
    actions = random_actions(env.action_space)
    k = [0]

    def step() -> int:
        _, _, term, trunc, _ = env.step(actions[k[0] % len(actions)])
        k[0] += 1
        if term or trunc:
            env.reset()
        return 1

    return step


#: the physics bench's model: "default" (``AerobatParams()``) or a preset's name; set by
#: ``--physics-model``
PHYSICS_MODEL = "default"


def physics_params(params_cls, model: str):
    """The bench's parameters: ``params_cls()`` for "default", else the preset ``model``. A
    tree older than the presets (benchmarks/compare.py runs this script against old trees)
    has only the paper's model, which its default is, so "paper_2021" falls back to it."""
    if model == "default":
        return params_cls()
    preset = getattr(params_cls, model, None)
    if preset is None:
        if model == "paper_2021" and not hasattr(params_cls, "as_built"):
            return params_cls()
        raise SystemExit(f"error: --physics-model {model!r}: this tree has no such preset")
    return preset()


def bench_physics(seconds: float, repeats: int) -> dict[str, float]:
    from aerobat_gym.params import AerobatParams
    from aerobat_gym.physics import Simulator

    p = physics_params(AerobatParams, PHYSICS_MODEL)
    sim = Simulator(p, num_robots=1, parallel=False)
    sim.reset(seed=0)
    ref = np.array(sim.fdc_nominal)
    dt = float(p.dt)

    def control_period() -> int:
        sim.step(ref, 0.02)
        return round(0.02 / dt)

    steps_per_s = best_rate(control_period, seconds, repeats)

    def long_call() -> int:
        sim.step(ref, 2.0)
        return round(2.0 / dt)

    steps_long = best_rate(long_call, seconds, repeats)
    return {
        "physics_dt": dt,
        "physics_rtf": steps_per_s * dt,
        "physics_us_per_step": 1e6 / steps_per_s,
        "physics_rtf_compiled": steps_long * dt,
        "physics_us_per_step_compiled": 1e6 / steps_long,
    }


def bench_single(seconds: float, repeats: int, env_id: str | None = None) -> dict[str, float]:
    import gymnasium as gym

    env = gym.make(env_id or ENV_ID)
    rate = best_rate(env_loop(env), seconds, repeats)
    env.close()
    return {"single_steps_per_s": rate}


def _vector_rate(n: int, threads: int, seconds: float, repeats: int) -> float:
    import gymnasium as gym
    import numba

    numba.set_num_threads(threads)
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    actions = random_actions(venv.action_space, 256)
    k = [0]

    def step() -> int:
        venv.step(actions[k[0] % len(actions)])
        k[0] += 1
        return n

    rate = best_rate(step, seconds, repeats)
    venv.close()
    return rate


def bench_vector(seconds: float, repeats: int) -> dict[str, float]:
    import numba

    threads = numba.config.NUMBA_NUM_THREADS
    out: dict[str, float] = {"threads": float(threads)}
    for n in (16, 64):
        one = _vector_rate(n, 1, seconds, repeats)
        many = _vector_rate(n, threads, seconds, repeats)
        out[f"vector{n}_1t_steps_per_s"] = one
        out[f"vector{n}_2t_steps_per_s"] = many
        out[f"vector{n}_scaling"] = many / one
    numba.set_num_threads(threads)
    return out


def bench_sb3(seconds: float, repeats: int) -> dict[str, float]:
    try:
        from agents import AerobatSB3VecEnv
    except ImportError:  # stable-baselines3 missing
        return {}
    n = 16
    venv = AerobatSB3VecEnv(ENV_ID, num_envs=n)
    venv.seed(0)
    venv.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (256, n, *venv.action_space.shape))
    actions = actions.astype(np.float32)
    k = [0]

    def step() -> int:
        venv.step(actions[k[0] % len(actions)])
        k[0] += 1
        return n

    rate = best_rate(step, seconds, repeats)
    venv.close()
    return {"sb3_16_steps_per_s": rate}


def bench_reset(seconds: float, repeats: int) -> dict[str, float]:
    import gymnasium as gym

    env = gym.make(ENV_ID)
    env.reset(seed=0)

    def plain() -> int:
        env.reset()
        return 1

    seed = iter(range(10**9))

    def seeded() -> int:
        env.reset(seed=next(seed))
        return 1

    out = {
        "reset_us": 1e6 / best_rate(plain, seconds, repeats),
        "reset_seeded_us": 1e6 / best_rate(seeded, seconds, repeats),
    }
    env.close()
    return out


def bench_ppo(seconds: float, repeats: int) -> dict[str, float]:
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

        from agents import AerobatSB3VecEnv
        from agents.ppo import load_hyperparams, ppo_kwargs
    except ImportError:
        return {}
    hp = load_hyperparams(ENV_ID)
    try:
        from agents.ppo import set_torch_threads
    except ImportError:  # a tree from before torch_threads: torch's default
        hp.pop("torch_threads", None)
    else:
        set_torch_threads(hp)
    hp.pop("torch_threads", None)
    venv = VecMonitor(AerobatSB3VecEnv(ENV_ID, num_envs=hp["n_envs"]))
    venv = VecNormalize(venv, gamma=hp.get("gamma", 0.99), **hp["normalize"])
    model = PPO(env=venv, seed=0, verbose=0, device="cpu", **ppo_kwargs(hp))
    per_update = hp["n_envs"] * hp["n_steps"]
    model.learn(per_update)  # warm-up: torch and the kernels
    updates = max(1, round(seconds * 1500.0 / per_update))
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.learn(updates * per_update, reset_num_timesteps=False)
        best = max(best, updates * per_update / (time.perf_counter() - t0))
    venv.close()
    return {"ppo_steps_per_s": best, "ppo_steps_per_update": float(per_update)}


def bench_anchors(seconds: float, repeats: int) -> dict[str, float]:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return {}
    import gymnasium as gym

    out = {}
    for env_id in ("Hopper-v5", "Ant-v5"):
        env = gym.make(env_id)
        out[f"{env_id}_steps_per_s"] = best_rate(env_loop(env), seconds, repeats)
        env.close()
    return out


BENCHES = {
    "physics": bench_physics,
    "single": bench_single,
    "vector": bench_vector,
    "sb3": bench_sb3,
    "reset": bench_reset,
    "ppo": bench_ppo,
    "anchors": bench_anchors,
}


def machine() -> dict[str, str]:
    import numba

    info = {
        "python": platform.python_version(),
        "numba": numba.__version__,
        "numpy": np.__version__,
        "machine": platform.machine(),
        "cores": str(os.cpu_count()),
        "numba_threads": str(numba.config.NUMBA_NUM_THREADS),
        "load_average": " ".join(f"{x:.2f}" for x in os.getloadavg()),
    }

    info["aerobat_gym"] = str(Path(aerobat_gym.__file__).resolve().parent.parent)
    return info


def report(fig: dict[str, float]) -> str:
    """The figures as a table, with the targets and the ratios to the anchors."""
    hopper, ant = fig.get("Hopper-v5_steps_per_s"), fig.get("Ant-v5_steps_per_s")
    rows = [
        ("one robot, one core (0.02 s calls)", "physics_rtf", "x real time"),
        ("  us per physics step", "physics_us_per_step", "us"),
        ("  one 2 s call (compiled loop)", "physics_rtf_compiled", "x real time"),
        ("single env, gym.make, resets included", "single_steps_per_s", "steps/s"),
        ("vector env N = 16, 1 thread", "vector16_1t_steps_per_s", "steps/s"),
        ("vector env N = 16, 2 threads", "vector16_2t_steps_per_s", "steps/s"),
        ("  scaling over 2 threads", "vector16_scaling", "x"),
        ("vector env N = 64, 1 thread", "vector64_1t_steps_per_s", "steps/s"),
        ("vector env N = 64, 2 threads", "vector64_2t_steps_per_s", "steps/s"),
        ("  scaling over 2 threads", "vector64_scaling", "x"),
        ("SB3 VecEnv N = 16", "sb3_16_steps_per_s", "steps/s"),
        ("env.reset()", "reset_us", "us"),
        ("env.reset(seed=...)", "reset_seeded_us", "us"),
        ("SB3 PPO on the vector env", "ppo_steps_per_s", "steps/s"),
        ("MuJoCo Hopper-v5 (measured)", "Hopper-v5_steps_per_s", "steps/s"),
        ("MuJoCo Ant-v5 (measured)", "Ant-v5_steps_per_s", "steps/s"),
    ]
    lines = ["| what | figure | unit | target | / Hopper | / Ant | / drones (712, quoted) | "
             "/ PyFlyt (415, quoted) |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, key, unit in rows:
        if key not in fig:
            continue
        v = fig[key]
        target = TARGETS.get(key)
        tgt = "" if target is None else (f"< {target:g}" if unit == "us" else f">= {target:g}")
        ratios = ["", "", "", ""]
        if unit == "steps/s" and "Hopper" not in key and "Ant" not in key:
            for k, anchor in enumerate((hopper, ant, QUOTED["gym-pybullet-drones"],
                                        QUOTED["PyFlyt"])):  # fmt: skip
                if anchor:
                    ratios[k] = f"{v / anchor:.2f}x"
        shown = f"{v:,.0f}" if v >= 100 else f"{v:.2f}"
        lines.append(f"| {name} | {shown} | {unit} | {tgt} | " + " | ".join(ratios) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", choices=ALL, default=list(ALL))
    ap.add_argument("--seconds", type=float, default=2.0, help="wall time per measurement")
    ap.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    ap.add_argument("--json", type=Path, help="also write the figures to this file")
    ap.add_argument("--quiet", action="store_true", help="no table (with --json)")
    ap.add_argument(
        "--env-id", default=ENV_ID, help=f"env of single, vector, sb3, reset, ppo ({ENV_ID})"
    )
    ap.add_argument(
        "--physics-model",
        default="default",
        help="model of the physics bench: default (AerobatParams()) or a preset, e.g. "
        "paper_2021 (what the v1 env flies; on trees older than the presets, their default)",
    )
    args = ap.parse_args(argv)
    globals()["ENV_ID"] = args.env_id  # the benches read the module's ENV_ID
    globals()["PHYSICS_MODEL"] = args.physics_model
    fig: dict[str, float] = {}
    for name in args.only:
        fig.update(BENCHES[name](args.seconds, args.repeats))
    info = machine()
    if args.json:
        args.json.write_text(json.dumps({"machine": info, "figures": fig}, indent=1))
    if not args.quiet:
        print("machine: " + ", ".join(f"{k} {v}" for k, v in info.items()))
        print(report(fig))
    return 0


if __name__ == "__main__":
    sys.exit(main())
