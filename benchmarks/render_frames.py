"""Cost of one ``rgb_array`` frame, for before/after comparisons of the renderer.

Usage (from the repository root)::

    nice python benchmarks/render_frames.py                      # this tree
    nice python benchmarks/render_frames.py --before /tmp/before # and a second tree, ratio

Each measurement runs in a fresh interpreter with the tree on ``PYTHONPATH``:
``Aerobat/GustRejection-v1`` from ``gym.make(render_mode="rgb_array")`` at ``--size`` pixels,
flown by the baseline policy (so the frames show a real flight, with wind), one
``env.render()`` after every control step. The first frame (figure or canvas set-up) is timed
apart; the others are timed one by one, both in wall time (``time.perf_counter``) and in CPU
time (``time.process_time``, which other load on the machine changes less). With ``--before``
the two trees alternate for ``--rounds`` rounds and each keeps its minimum of the per-round
medians; the last line is the ratio before / after.

Prints ``<label> first_frame_ms <ms> frame_ms <median wall> frame_cpu_ms <median cpu>``.
``--figure PATH`` also saves this tree's frame 3 s into the flight (``docs/figures/env_frame.png``
is made so, with ``--frames 150``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(frames: int, size: int, figure: str | None = None) -> dict[str, float]:
    """Time ``frames`` renders of one flight in this process (the tree on ``sys.path``); with
    ``figure``, save the frame after 150 control steps (3 s) there as PNG."""
    import gymnasium as gym

    import aerobat_gym  # noqa: F401  (registers the tasks)
    from agents.baseline import BaselinePolicy

    env = gym.make("Aerobat/GustRejection-v1", render_mode="rgb_array", render_size=(size, size))
    obs, _ = env.reset(seed=0)
    policy = BaselinePolicy.for_env(env)
    t0 = time.perf_counter()
    env.render()
    first = time.perf_counter() - t0
    wall, cpu = [], []
    for _ in range(frames):
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
        t0, c0 = time.perf_counter(), time.process_time()
        frame = env.render()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        if figure is not None and len(wall) == 150:
            from PIL import Image

            Image.fromarray(frame).save(figure)
    assert frame.shape == (size, size, 3)
    env.close()
    return {
        "first_frame_ms": 1e3 * first,
        "frame_ms": 1e3 * statistics.median(wall),
        "frame_cpu_ms": 1e3 * statistics.median(cpu),
    }


def run_tree(tree: Path, frames: int, size: int, figure: Path | None = None) -> dict[str, float]:
    """:func:`measure` in a fresh interpreter on ``tree`` (its package and its ``agents``)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    where = None if figure is None else str(figure)
    code = (
        f"import json, sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); "
        f"import render_frames as r; print(json.dumps(r.measure({frames}, {size}, {where!r})))"
    )
    res = subprocess.run(
        [sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True
    )
    if res.returncode != 0:
        raise SystemExit(f"measuring {tree} failed:\n{res.stderr}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", type=Path, help="a second source tree, measured alternately")
    ap.add_argument("--frames", type=int, default=200, help="frames per measurement (200)")
    ap.add_argument("--size", type=int, default=480, help="frame side, pixels (480)")
    ap.add_argument("--rounds", type=int, default=3, help="alternations with --before (3)")
    ap.add_argument("--figure", type=Path, help="save this tree's frame at 3 s here (PNG)")
    args = ap.parse_args(argv)
    trees = {"after": ROOT} if args.before is None else {"before": args.before, "after": ROOT}
    best: dict[str, dict[str, float]] = {}
    for _ in range(args.rounds if args.before is not None else 1):
        for label, tree in trees.items():
            figure = args.figure.resolve() if args.figure and label == "after" else None
            got = run_tree(tree.resolve(), args.frames, args.size, figure)
            print(
                f"{label} first_frame_ms {got['first_frame_ms']:.1f} frame_ms "
                f"{got['frame_ms']:.2f} frame_cpu_ms {got['frame_cpu_ms']:.2f}",
                flush=True,
            )
            keep = best.setdefault(label, got)
            best[label] = {k: min(keep[k], got[k]) for k in got}
    if "before" in best:
        b, a = best["before"], best["after"]
        print(
            f"ratio before/after: frame_ms {b['frame_ms'] / a['frame_ms']:.1f}x "
            f"frame_cpu_ms {b['frame_cpu_ms'] / a['frame_cpu_ms']:.1f}x "
            f"(before {b['frame_ms']:.2f} ms, after {a['frame_ms']:.2f} ms at {args.size} px)"
        )


if __name__ == "__main__":
    main()
