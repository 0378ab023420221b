"""Time of an evaluation's episodes flown one at a time against flown as one batch per policy.

Usage::

    nice .venv/bin/python benchmarks/evaluate_speed.py                         # PitchHold-v2
    nice .venv/bin/python benchmarks/evaluate_speed.py --env Aerobat/GustRejection-v1 \\
        --runs agents/trained/GustRejection-v1/seed0 --seeds 20 --repeats 3

For each policy of one task (the baseline, then every ``--runs`` folder; default: the runs
shipped in ``agents/trained/<task>/``) it flies the held-out seeds 1000, 1001, ... with
:func:`~agents.evaluation.episodes.run_episode` on one ``gym.make`` env (``sequential``), and
with :func:`~agents.evaluation.episodes.run_episodes` as the rows of one vector env
(``batched``, what ``evaluate.py`` does), alternating the two ``--repeats`` times, so that a
change of load on the machine reaches both. Each line prints user CPU seconds
(``resource.getrusage``: less sensitive to other load than wall time) and wall seconds; the
summary keeps each mode's minimum over the repeats and the ratio sequential / batched. Every
repeat also checks that both modes recorded the same episodes (every metric and trace, bit for
bit) and stops if not. The kernels are compiled (or loaded) before the first timing.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _user_cpu() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_utime


def _same(a, b) -> bool:
    return json.dumps(a.row) == json.dumps(b.row) and all(
        np.array_equal(a.trace[k], b.trace[k], equal_nan=True) for k in a.trace
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", default="Aerobat/PitchHold-v2", help="task (default %(default)s)")
    ap.add_argument("--runs", nargs="*", type=Path, default=None, help="run folders")
    ap.add_argument("--seeds", type=int, default=50, help="episodes per policy (default 50)")
    ap.add_argument("--repeats", type=int, default=3, help="alternations (default 3)")
    ap.add_argument("--torch-threads", type=int, default=None, help="torch.set_num_threads")
    args = ap.parse_args(argv)
    if args.seeds < 1 or args.repeats < 1:
        ap.error("--seeds and --repeats must be >= 1")

    import torch

    import aerobat_gym  # noqa: F401  (registers the tasks)
    from agents.baseline import BaselinePolicy
    from agents.evaluation.episodes import run_episode, run_episodes
    from agents.evaluation.policies import RunPolicy, make_env, make_vector_env

    if args.torch_threads:
        torch.set_num_threads(args.torch_threads)
    runs = args.runs
    if runs is None:
        task = ROOT / "agents" / "trained" / args.env.split("/")[-1]
        runs = sorted(p for p in task.glob("seed*") if p.is_dir())
    seeds = list(range(1000, 1000 + args.seeds))
    policies: list[tuple[str, Any, dict]] = [("baseline", None, {})]
    for run in runs:
        pol = RunPolicy(run)
        policies.append((run.name, pol, pol.env_kwargs))
    print(
        f"{args.env}: {len(policies)} policies x {len(seeds)} episodes, torch threads "
        f"{torch.get_num_threads()}",
        flush=True,
    )
    env = make_env(args.env, {}, "the baseline")
    run_episode(env, BaselinePolicy.for_env(env), seeds[0])  # compile or load the kernels
    run_episodes(lambda n: make_vector_env(args.env, {}, "", n), BaselinePolicy.for_env(env), [0])
    env.close()

    best = {"sequential": [np.inf, np.inf], "batched": [np.inf, np.inf]}
    for r in range(args.repeats):
        flown: dict[str, list] = {}
        for mode in ("sequential", "batched") if r % 2 == 0 else ("batched", "sequential"):
            c0, w0 = _user_cpu(), time.perf_counter()
            flown[mode] = []
            for _, pol, kw in policies:
                env = make_env(args.env, kw, "")
                policy: Any = pol if pol is not None else BaselinePolicy.for_env(env)
                if mode == "sequential":
                    flown[mode] += [run_episode(env, policy, s) for s in seeds]
                else:

                    def make(n, kw=kw):
                        return make_vector_env(args.env, kw, "", n)

                    flown[mode] += run_episodes(make, policy, seeds)
                env.close()
            cpu, wall = _user_cpu() - c0, time.perf_counter() - w0
            best[mode] = [min(best[mode][0], cpu), min(best[mode][1], wall)]
            print(f"repeat {r} {mode:10s} user_cpu_s {cpu:7.2f} wall_s {wall:7.2f}", flush=True)
        if not all(map(_same, flown["sequential"], flown["batched"])):
            print("error: the two modes recorded different episodes", file=sys.stderr)
            return 1
    (sc, sw), (bc, bw) = best["sequential"], best["batched"]
    print(
        f"minimum over {args.repeats}: sequential user_cpu_s {sc:.2f} wall_s {sw:.2f}; "
        f"batched user_cpu_s {bc:.2f} wall_s {bw:.2f}; ratio cpu {sc / bc:.2f}x wall "
        f"{sw / bw:.2f}x; episodes identical"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
