#!/usr/bin/env python3
"""Single entry point for a fresh machine: set up `.venv`, then run the main job or the tests.

Usage:
    python3 tools/dev.py setup
    python3 tools/dev.py run  [-- extra args for evaluate.py --shipped]
    python3 tools/dev.py test [--all] [-- extra pytest args]

`setup`, `run` and `test` install the project with its train and dev extras; `test --all` (and
`test` on CI, which runs the slow tests) adds the postgres and zoo extras that the slow tests
of sweep.py's workers and of rl-zoo3 need, and the docs and viewer extras; on CI `test` also
builds the docs site (`mkdocs build --strict` into a temporary folder, a few seconds). `test`
first compiles the numba kernels once into the checkout's cache (`benchmarks/compile_time.py
--warm`: about 100 s of CPU on a fresh clone, under a second afterwards), so that the test
processes load them instead; ruff, mypy (and on CI the docs build) run beside it on the other
core, and their output follows the tests'. pytest runs one worker per core (pytest-xdist, up
to 4; `-- -n 0` runs the tests in one process).

Standard library only, so it runs before anything is installed.

Environment:
    AEROBAT_TORCH_SPEC  torch requirement to install (default "torch==2.13.0").
    AEROBAT_SKIP_TORCH  set to 1 to leave torch alone.
    CI                  "true" on CI: `test` then includes the tests marked slow.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / ".venv"
STAMP = VENV / ".aerobat_stamp"
PYPROJECT = ROOT / "pyproject.toml"
# Windows venvs put executables in Scripts\, POSIX ones in bin/.
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PYTHON = BIN / ("python.exe" if os.name == "nt" else "python")

DEFAULT_TORCH_SPEC = "torch==2.13.0"
TORCH_CPU_INDEX = "https://download.pytorch.org/whl/cpu"
PYTEST_NO_TESTS = 5  # pytest's exit code when it collected nothing
EXTRAS = ("train", "dev")
# the slow tests also run the multi-worker sweep on PostgreSQL (psycopg), rl-zoo3 and the
# browser viewer (viser; its test also needs a chromium on PATH, and skips saying so without
# one); CI also builds the docs site (mkdocs)
SLOW_TEST_EXTRAS = (*EXTRAS, "postgres", "zoo", "docs", "viewer")


def step(message: str) -> None:
    print(f"[dev] {message}", flush=True)


def call(cmd: list[str | os.PathLike[str]], check: bool = True) -> int:
    """Run a command from the repo root, echoing it; exit on failure when `check`."""
    step("$ " + " ".join(str(c) for c in cmd))
    code = subprocess.call([str(c) for c in cmd], cwd=ROOT)
    if check and code != 0:
        step(f"command failed with exit code {code}")
        sys.exit(code)
    return code


def pip(*args: str, check: bool = True) -> int:
    return call([PYTHON, "-m", "pip", *args], check=check)


def ensure_venv() -> None:
    if PYTHON.exists():
        step(f"using existing {VENV.relative_to(ROOT)}")
        return
    step(f"creating {VENV.relative_to(ROOT)} with {sys.executable}")
    call([sys.executable, "-m", "venv", VENV])
    pip("install", "--quiet", "--upgrade", "pip")


def ensure_torch() -> None:
    """Install a CPU build of torch unless the venv already has one (e.g. a CUDA build)."""
    if os.environ.get("AEROBAT_SKIP_TORCH") == "1":
        step("AEROBAT_SKIP_TORCH=1: leaving torch alone")
        return
    if call([PYTHON, "-c", "import torch"], check=False) == 0:
        step("torch already importable in the venv: keeping it")
        return
    spec = os.environ.get("AEROBAT_TORCH_SPEC", DEFAULT_TORCH_SPEC)
    step(f"installing {spec} (CPU build) from the PyTorch CPU index")
    # Short timeout and no retries: on some machines that host is unreachable.
    cpu_index = ["--index-url", TORCH_CPU_INDEX, "--timeout", "15", "--retries", "0"]
    code = pip("install", spec, *cpu_index, check=False)
    if code != 0:
        # On the lab machines a plain install picks up a local CPU wheel.
        step("CPU index failed; falling back to the default index")
        pip("install", spec)


def ensure_project(extras: tuple[str, ...]) -> None:
    """Editable install with `extras`, skipped while pyproject.toml is unchanged and the
    extras installed for it include these."""
    digest = hashlib.sha256(PYPROJECT.read_bytes()).hexdigest()
    stamp = STAMP.read_text().split() if STAMP.exists() else []
    if stamp[:1] == [digest] and set(extras) <= set(stamp[1:]):
        step("project already installed for this pyproject.toml")
        return
    spec = ".[" + ",".join(extras) + "]"
    step(f"installing the project in editable mode with {spec}")
    pip("install", "-e", spec)
    STAMP.write_text(" ".join([digest, *extras]) + "\n")


def setup(extras: tuple[str, ...] = EXTRAS) -> None:
    ensure_venv()
    ensure_torch()
    ensure_project(extras)


def run_main(extra: list[str]) -> int:
    """The main job: the shipped PPO agents against the paper's controller (evaluate.py)."""
    step("running the main job: shipped PPO agents vs the paper's controller")
    return call([PYTHON, "evaluate.py", "--shipped", *extra], check=False)


def run_tests(include_slow: bool, extra: list[str]) -> int:
    # Locally: skip slow tests unless --all. On CI (CI=true) the slow ones run too: they are
    # the end-to-end train/evaluate run and fit CI's budget. Extra args come last, so a
    # caller's own `-m` wins over ours.
    on_ci = os.environ.get("CI") == "true"
    include_slow = include_slow or on_ci
    selection = [] if include_slow else ["-m", "not slow"]
    where = "on CI" if on_ci else "locally"
    scope = "all tests" if include_slow else "tests not marked slow"
    # The static checks need no compiled kernels, so they start first and run beside the
    # warm-up, which compiles on one core: a 2-core machine does both at once. Their output
    # and verdict come after the tests, so that a type or lint error does not hide what the
    # tests say; any of them fails the command (pyproject.toml configures ruff and mypy,
    # mkdocs.yml the docs site).
    checks = {
        "ruff check": [PYTHON, "-m", "ruff", "check", "."],
        "ruff format --check": [PYTHON, "-m", "ruff", "format", "--check", "."],
        "mypy": [PYTHON, "-m", "mypy"],
    }
    if on_ci:
        # --strict turns every warning (a broken link or anchor, a page left out of the nav)
        # into a failure; the site goes to a temporary folder, not into the checkout.
        os.environ.setdefault("NO_MKDOCS_2_WARNING", "1")  # Material's end-of-life banner
        site = tempfile.mkdtemp(prefix="aerobat-site-")
        checks["mkdocs build --strict"] = [
            PYTHON, "-m", "mkdocs", "build", "--strict", "--site-dir", site,
        ]  # fmt: skip
    step("starting the static checks beside the compilation (their output follows the tests)")
    running = {name: Background(cmd) for name, cmd in checks.items()}
    try:
        # One process compiles the numba kernels into the cache first, so that the test
        # processes (and any xdist workers) load them instead of each compiling them (minutes
        # of CPU on a fresh clone; about a second once the cache is full).
        step("compiling the numba kernels once (a fresh clone: a few minutes; then cached)")
        call([PYTHON, "benchmarks/compile_time.py", "--warm"])
        step(f"running {scope} {where}")
        # the 25 slowest tests close the log: where CI's time budget goes
        durations = ["--durations=25"] if on_ci else []
        code = call(
            [PYTHON, "-m", "pytest", *selection, *durations, *workers(), *extra],
            check=False,
        )
        if code == PYTEST_NO_TESTS:
            step("error: pytest collected no tests; treating that as a failure")
            return 1
        failed = [name for name, check in running.items() if check.finish() != 0]
    finally:
        for check in running.values():
            check.stop()
    if failed:
        step(f"error: {', '.join(failed)} failed")
        return code or 1
    return code


def workers() -> list[str]:
    """pytest-xdist arguments: one worker per core, up to 4, each test file kept on one worker
    (``--dist loadfile``: a file's module fixtures are built once, and its servers and run
    folders are its own). On the idle 2-core VM two workers halve pytest's time, for the fast
    suite (2 min 21 s against 4 min 46 s) and with the slow tests, which mostly wait on
    subprocesses (docs/benchmarks.md, "The test suite and the first run"). ``-- -n 0`` runs
    them in one process."""
    cores = usable_cores()
    if cores < 2:
        return []
    return ["-n", str(min(cores, 4)), "--dist", "loadfile"]


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS reports one, as in a
    container limited to some of the machine's cores), else the machine's count."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS and Windows have no affinity call
        return os.cpu_count() or 1


class Background:
    """A command started from the repo root with its output kept in a temporary file, shown
    when :meth:`finish` collects it."""

    def __init__(self, cmd: list[str | os.PathLike[str]]) -> None:
        self.args = [str(c) for c in cmd]
        self.out = tempfile.TemporaryFile(mode="w+")
        self.proc = subprocess.Popen(
            self.args, cwd=ROOT, stdout=self.out, stderr=subprocess.STDOUT, text=True
        )

    def finish(self) -> int:
        """Wait for the command, echo it and its output; its exit code."""
        code = self.proc.wait()
        step("$ " + " ".join(self.args))
        self.out.seek(0)
        sys.stdout.write(self.out.read())
        sys.stdout.flush()
        return code

    def stop(self) -> None:
        """End the command if it still runs (the tests were cut short) and drop its output."""
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait()
        self.out.close()


def main(argv: list[str]) -> int:
    # Everything after a bare `--` goes to the child untouched.
    extra: list[str] = []
    if "--" in argv:
        cut = argv.index("--")
        argv, extra = argv[:cut], argv[cut + 1 :]
    parser = argparse.ArgumentParser(prog="tools/dev.py", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("setup", help="create .venv and install everything")
    commands.add_parser("run", help="set up, then run python evaluate.py --shipped")
    test = commands.add_parser("test", help="set up, then run pytest")
    test.add_argument("--all", action="store_true", help="include tests marked slow")
    args = parser.parse_args(argv)

    slow = args.command == "test" and (args.all or os.environ.get("CI") == "true")
    setup(SLOW_TEST_EXTRAS if slow else EXTRAS)
    if args.command == "run":
        return run_main(extra)
    if args.command == "test":
        return run_tests(args.all, extra)
    step("setup complete")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
