"""Where numba's compilation time goes: each entry point's first call, cold and from the cache.

Usage (from the repository root):

    nice python benchmarks/compile_time.py [--json out.json] [--source DIR] [--only NAME ...]
    python benchmarks/compile_time.py --warm        # fill the cache for this checkout, quietly

The default run starts a fresh interpreter with an empty temporary ``NUMBA_CACHE_DIR`` (the
*cold* run), calls each entry point twice in the order of :data:`ENTRY_POINTS` (a user's first
``gym.make`` + ``reset`` + ``step`` comes first: the Simulator's reset, the env's reset, its
step), then starts a second interpreter on the same,
now filled, cache (the *warm* run) and does the same. An entry point's compile cost is its first
call minus its second call; in the cold run that is compilation (what the entry point adds to
the earlier ones: shared callees compile once), in the warm run it is the cache load. Times are
CPU seconds of the process (``time.process_time``, the honest figure on a shared machine) and
wall seconds.

numba's own information explains the figures: a listener on numba's ``numba:compile`` events
times every compilation (inclusive, and exclusive of the nested compilations of its callees),
the dispatchers list their specializations (``dispatcher.signatures``; two signatures that differ
only by array layout, read-only flag or integer-vs-float scalars are duplicates), and
``dispatcher.stats`` counts cache hits and misses. ``--source DIR`` runs a copy of the package
(``DIR/aerobat_gym``): a prototype of a kernel change, measured without editing the checkout.

``--warm`` compiles every entry point into the checkout's own cache (or ``NUMBA_CACHE_DIR``) in
this process, so that test processes (pytest-xdist workers) load the kernels instead of each
compiling them again; it is what ``tools/dev.py test`` runs first.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


# --------------------------------------------------------------------------- entry points
def _entry_points():
    """(name, what it compiles, callable) in call order; the callables share a state dict."""
    import gymnasium as gym
    import numpy as np

    import aerobat_gym  # noqa: F401  (registers the ids)
    from aerobat_gym.envs import PitchHoldVectorEnv
    from aerobat_gym.physics import Simulator, solve_linkage
    from aerobat_gym.physics.aero import evaluate_aero

    s: dict = {}

    def sim_reset():
        Simulator(num_robots=1, parallel=False).reset(seed=0)

    def env_reset():
        if "env" not in s:
            s["env"] = gym.make("Aerobat/PitchHold-v1")
        s["env"].reset(seed=0)

    def env_step():
        s["env"].step(np.zeros(s["env"].action_space.shape, dtype=np.float32))

    def env_step_parallel():
        if "venv" not in s:
            s["venv"] = PitchHoldVectorEnv(num_envs=2, parallel=True)
            s["venv"].reset(seed=0)
        s["venv"].step(np.zeros(s["venv"].action_space.shape, dtype=np.float32))

    def sim_step(parallel):
        key = f"sim{parallel}"
        if key not in s:
            s[key] = Simulator(num_robots=2, parallel=parallel)
        sim = s[key]
        sim.step(np.tile(sim.fdc_nominal, (2, 1)), sim.dt)

    def energetics():
        if "simFalse" not in s:
            s["simFalse"] = Simulator(num_robots=2, parallel=False)
        s["simFalse"].total_energy()

    return [
        ("Simulator reset", "initial.reset_rows", sim_reset),
        ("env reset", "kernels.observe_rows", env_reset),
        ("env step (serial)", "kernels.control_step", env_step),
        ("Simulator.step (serial)", "integrate.run_serial", lambda: sim_step(False)),
        ("Simulator.step (parallel)", "integrate.run_parallel", lambda: sim_step(True)),
        ("env step (parallel)", "kernels.control_step_parallel", env_step_parallel),
        ("energetics", "readout.batch_energetics", energetics),
        (
            "linkage solver",
            "linkage.ks_solve_cold, ks_solve_rates, ks_joints",
            lambda: solve_linkage(0.3),
        ),
        ("aero", "aero.aero_wing", lambda: evaluate_aero(np.array([0.3, 0.2, 0.3, 0.2]))),
    ]


ENTRY_POINTS = [
    "Simulator reset",
    "env reset",
    "env step (serial)",
    "Simulator.step (serial)",
    "Simulator.step (parallel)",
    "env step (parallel)",
    "energetics",
    "linkage solver",
    "aero",
]


# --------------------------------------------------------------------------- the child run
class _Recorder:
    """Times numba's compile events (CPU and wall), nested ones subtracted for self time."""

    def __init__(self):
        from numba.core import event

        self.stack: list[list] = []
        self.records: list[dict] = []
        self.llvm_cpu = 0.0
        rec = self

        class Compile(event.Listener):
            def on_start(self, ev):
                disp = ev.data["dispatcher"]
                rec.stack.append([_name(disp), str(ev.data["args"]), time.process_time(), 0.0])

            def on_end(self, ev):
                name, args, t0, child = rec.stack.pop()
                total = time.process_time() - t0
                if rec.stack:
                    rec.stack[-1][3] += total
                rec.records.append(
                    {"function": name, "args": args, "cpu": total, "self_cpu": total - child}
                )

        class Llvm(event.Listener):
            def on_start(self, ev):
                self.t0 = time.process_time()

            def on_end(self, ev):
                rec.llvm_cpu += time.process_time() - self.t0

        event.register("numba:compile", Compile())
        event.register("numba:llvm_lock", Llvm())


def _name(disp) -> str:
    f = disp.py_func
    return f"{f.__module__.removeprefix('aerobat_gym.')}.{f.__qualname__}"


def _dispatchers() -> dict:
    from numba.core.registry import CPUDispatcher

    found = {}
    for modname, mod in list(sys.modules.items()):
        if not (modname == "aerobat_gym" or modname.startswith("aerobat_gym.")):
            continue
        for obj in vars(mod).values():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == modname:
                found[_name(obj)] = obj
    return found


def _kind(t) -> str:
    """A numba type with layout, read-only flag and integer/float width folded away: two
    signatures of one dispatcher with equal kinds are duplicate specializations."""
    from numba.core import types

    if isinstance(t, types.Array):
        return f"array({t.dtype}, {t.ndim}d)"
    if isinstance(t, (types.Integer, types.Float, types.Boolean)):
        return "scalar"
    if isinstance(t, types.BaseTuple):
        return "(" + ", ".join(_kind(x) for x in getattr(t, "types", ())) + ")"
    return str(t)


def child(only: list[str] | None) -> dict:
    t_start, c_start = time.perf_counter(), time.process_time()
    import numba  # noqa: F401

    recorder = _Recorder()
    c0, w0 = time.process_time(), time.perf_counter()
    points = _entry_points()
    import aerobat_gym

    source = Path(os.environ["PYTHONPATH"].split(os.pathsep)[0]).resolve()
    if not Path(aerobat_gym.__file__).resolve().is_relative_to(source):
        raise SystemExit(f"measured {aerobat_gym.__file__}, not the package in {source}")
    out: dict = {
        "import_cpu": time.process_time() - c0,
        "import_wall": time.perf_counter() - w0,
        "entries": [],
    }
    for name, what, fn in points:
        if only and name not in only:
            continue
        n_before, llvm_before = len(recorder.records), recorder.llvm_cpu
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        c1, w1 = time.process_time(), time.perf_counter()
        fn()
        c2, w2 = time.process_time(), time.perf_counter()
        compiled = recorder.records[n_before:]
        out["entries"].append(
            {
                "name": name, "kernels": what, "first_cpu": c1 - c0, "first_wall": w1 - w0,
                "second_cpu": c2 - c1, "second_wall": w2 - w1,
                "compile_cpu": max(0.0, (c1 - c0) - (c2 - c1)),
                "compile_wall": max(0.0, (w1 - w0) - (w2 - w1)),
                "llvm_cpu": recorder.llvm_cpu - llvm_before,
                "compiled": sorted(compiled, key=lambda r: -r["self_cpu"]),
            }
        )  # fmt: skip
    disp = {}
    for name, d in sorted(_dispatchers().items()):
        sigs = [str(s) for s in d.signatures]
        kinds = defaultdict(list)
        for s in d.signatures:
            kinds[tuple(_kind(t) for t in s)].append(str(s))
        st = d.stats
        disp[name] = {
            "signatures": sigs,
            "duplicates": [v for v in kinds.values() if len(v) > 1],
            "cache_hits": sum(st.cache_hits.values()),
            "cache_misses": sum(st.cache_misses.values()),
            "parallel": bool(d.targetoptions.get("parallel")),
        }
    out["dispatchers"] = disp
    out["total_cpu"] = time.process_time() - c_start
    out["total_wall"] = time.perf_counter() - t_start
    return out


# --------------------------------------------------------------------------- the parent run
def _run_child(cache: Path, source: Path, only: list[str] | None) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(source)}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child"]
    if only:
        cmd += ["--only", *only]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=source, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"the measuring process failed:\n{proc.stderr}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["process_wall"] = time.perf_counter() - t0
    result["stderr"] = proc.stderr
    return result


def _cache_bytes(cache: Path) -> dict[str, int]:
    sizes: dict[str, int] = defaultdict(int)
    for f in cache.rglob("*.nbc"):
        sizes[f.name.split("-")[0]] += f.stat().st_size
    return dict(sizes)


def _differences(sigs: list[str]) -> str:
    """The argument positions where a dispatcher's signatures differ, as Markdown with each type
    in a code span (``Literal[int](0)`` reads as a link otherwise), e.g. ``arg 0:
    `Literal[int](0)` / `int64```."""
    from numba.core import types  # noqa: F401  (the signatures below are numba types)

    parts = [_split_args(sg) for sg in sigs]
    if len({len(p) for p in parts}) != 1:
        return " / ".join(f"`{sg}`" for sg in sigs)
    diffs = []
    for i, vals in enumerate(zip(*parts, strict=True)):
        if len(set(vals)) > 1:
            types_i = (v.replace(", aligned=True", "") for v in vals)
            diffs.append(f"arg {i}: " + " / ".join(f"`{v}`" for v in types_i))
    return "; ".join(diffs)


def _split_args(sig: str) -> list[str]:
    """Top-level comma split of a signature's text ``(a, b, Tuple((c, d)), ...)``."""
    body, out, depth, cur = sig.strip()[1:-1], [], 0, ""
    for ch in body:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        if ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
        else:
            cur += ch
    return [*out, cur.strip()] if cur.strip() else out


def _ours(records: list[dict]) -> list[dict]:
    """The package's compilations (numba compiles its own overloads too, a few s in all)."""
    return [r for r in records if not r["function"].startswith("numba.")]


def report(cold: dict, warm: dict, sizes: dict[str, int]) -> str:
    """Markdown summary of a cold and a warm run (:func:`child` results)."""
    lines = [
        f"cold process: {cold['total_cpu']:.1f} s CPU, {cold['process_wall']:.1f} s wall; "
        f"warm process: {warm['total_cpu']:.1f} s CPU, {warm['process_wall']:.1f} s wall",
        "",
        "| entry point | top-level kernels | cold CPU s | of which LLVM | warm-cache load "
        "CPU s | specializations compiled |",
        "|---|---|---:|---:|---:|---:|",
    ]
    warm_by = {e["name"]: e for e in warm["entries"]}
    for e in cold["entries"]:
        w = warm_by.get(e["name"], {})
        lines.append(
            f"| {e['name']} | {e['kernels']} | {e['compile_cpu']:.1f} | {e['llvm_cpu']:.1f} | "
            f"{w.get('compile_cpu', float('nan')):.2f} | {len(_ours(e['compiled']))} |"
        )
    total = sum(e["compile_cpu"] for e in cold["entries"])
    llvm = sum(e["llvm_cpu"] for e in cold["entries"])
    load = sum(e["compile_cpu"] for e in warm["entries"])
    n = sum(len(_ours(e["compiled"])) for e in cold["entries"])
    lines.append(f"| all | | {total:.1f} | {llvm:.1f} | {load:.2f} | {n} |")
    lines += ["", "Largest self compile times (cold run, CPU s, callees subtracted):", ""]
    recs = [r for e in cold["entries"] for r in e["compiled"]]
    for r in sorted(recs, key=lambda r: -r["self_cpu"])[:15]:
        lines.append(f"- {r['function']}: {r['self_cpu']:.1f} s ({r['cpu']:.1f} s with callees)")
    lines += ["", "Dispatchers compiled more than once (where their signatures differ):", ""]
    disp = cold["dispatchers"]
    for name, d in disp.items():
        if len(d["signatures"]) > 1:
            self_cpu = sum(r["self_cpu"] for r in recs if r["function"] == name)
            lines.append(
                f"- {name}: {len(d['signatures'])} specializations, {self_cpu:.1f} s self: "
                + _differences(d["signatures"])
            )
    lines += [
        "",
        f"{len(disp)} dispatchers, {n} specializations compiled; warm run: "
        f"{sum(d['cache_hits'] for d in warm['dispatchers'].values())} loaded from the cache, "
        f"{sum(d['cache_misses'] for d in warm['dispatchers'].values())} compiled; cache "
        f"{sum(sizes.values()) / 1e6:.1f} MB, largest files: "
        + ", ".join(
            f"{k} {v / 1e6:.1f} MB" for k, v in sorted(sizes.items(), key=lambda kv: -kv[1])[:6]
        ),
    ]
    return "\n".join(lines)


def warm_cache() -> int:
    """Compile every entry point into this checkout's cache (no measurement). A marker beside
    the cache (keyed to the kernel sources like the cache) makes a second call return at once."""
    sys.path.insert(0, str(ROOT))  # this checkout's package, not an installed one
    from aerobat_gym import _numba_cache
    from aerobat_gym.physics import Simulator  # noqa: F401  (installs the cache locator)

    marker = _numba_cache.marker_path()
    done = marker.with_name("entry-points") if marker is not None else None
    if done is not None and done.exists():
        print("[compile_time] kernels already in the cache", flush=True)
        return 0
    t0 = time.process_time()
    for _, _, fn in _entry_points():
        fn()
    print(f"[compile_time] kernels ready ({time.process_time() - t0:.1f} s CPU)", flush=True)
    if done is not None:
        try:
            done.parent.mkdir(parents=True, exist_ok=True)
            done.write_text("\n".join(ENTRY_POINTS) + "\n")
        except OSError:  # a read-only cache: the next call loads each kernel instead
            pass
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="write both runs' figures here")
    ap.add_argument("--report", type=Path, help="only print the report of a --json file")
    ap.add_argument("--source", type=Path, default=ROOT, help="folder holding aerobat_gym/")
    ap.add_argument("--only", nargs="+", choices=ENTRY_POINTS, metavar="NAME")
    ap.add_argument("--cache", type=Path, help="cache folder (default: a new temporary one)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--warm", action="store_true", help="fill the cache, measure nothing")
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.only)))
        return 0
    if args.warm:
        return warm_cache()
    if args.report:
        saved = json.loads(args.report.read_text())
        print(report(saved["cold"], saved["warm"], saved["cache_bytes"]))
        return 0
    source = args.source.resolve()
    if not (source / "aerobat_gym" / "__init__.py").is_file():
        raise SystemExit(f"--source must hold aerobat_gym/, got {source}")
    with tempfile.TemporaryDirectory(prefix="aerobat-numba-") as tmp:
        cache = args.cache or Path(tmp)
        if any(cache.iterdir()):
            raise SystemExit(f"--cache must be an empty folder, got {cache}")
        cold = _run_child(cache, source, args.only)
        warm = _run_child(cache, source, args.only)
        sizes = _cache_bytes(cache)
    print(report(cold, warm, sizes))
    if args.json:
        args.json.write_text(json.dumps({"cold": cold, "warm": warm, "cache_bytes": sizes}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
