"""The command-line flags train.py, evaluate.py and sweep.py share, checked when parsed.

Each ``add_*`` function adds one flag with its help and a ``type=`` that refuses a bad value
with argparse's own error (usage, the value, the valid range, exit status 2), so a bad value
never reaches the work. Light to import: nothing here imports torch, SB3 or the simulator.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from agents.errors import ConfigError

#: numpy's legacy seeding range, which SB3's ``set_random_seed`` uses
MAX_SEED = 2**32 - 1
_DEVICE = re.compile(r"^(cpu|auto|mps|cuda(:\d{1,3})?)$")
DEVICES = "cpu, cuda, cuda:N, mps or auto"
#: the package's own tasks: the only env ids a run folder may name unless allowed more
PACKAGE_PREFIX = "Aerobat/"
#: how the installed package's console scripts are named (``aerobat-train``, ...)
CONSOLE_PREFIX = "aerobat-"


def launcher(script: str) -> list[str]:
    """The start of the running command as a user would type it again: ``[name]`` when it runs
    as a console script (``aerobat-train``), else ``["python", script]`` (``python train.py``).

    Args:
        script: the script's path as it should be shown when it runs as ``python SCRIPT``.
    """
    name = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else ""
    return [name] if name.startswith(CONSOLE_PREFIX) else ["python", script]


def int_in(low: int, high: int | None = None):
    """An argparse ``type``: a decimal integer in ``[low, high]`` (``high`` None: no bound)."""

    def parse(text: str) -> int:
        ok = re.fullmatch(r"-?\d{1,30}", text.strip()) is not None
        value = int(text) if ok else None
        if value is None or value < low or (high is not None and value > high):
            valid = f">= {low}" if high is None else f"in [{low}, {high}]"
            raise argparse.ArgumentTypeError(f"{text!r} is invalid; valid: an integer {valid}")
        return value

    parse.__name__ = "integer"
    return parse


def seed(text: str) -> int:
    """An argparse ``type``: a seed in [0, 2**32 - 1]."""
    return int_in(0, MAX_SEED)(text)


def device(text: str) -> str:
    """An argparse ``type``: a torch device name."""
    if not _DEVICE.match(text):
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; valid: {DEVICES}")
    return text


def runs_dir(text: str) -> Path:
    """An argparse ``type``: a folder to hold run folders (new or existing, never a file,
    and no file on its way)."""
    path = Path(text)
    for p in (path, *path.parents):
        if p.exists() and not p.is_dir():
            raise argparse.ArgumentTypeError(
                f"{text!r} is invalid: {p} is a file; valid: a folder (new or existing)"
            )
    return path


def add_env(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--env", default=None, help="registered env id, e.g. Aerobat/PitchHold-v1")


def add_seed(ap: argparse.ArgumentParser, help: str = "(default 0)") -> None:
    ap.add_argument("--seed", type=seed, default=None, help=f"integer in [0, 2**32 - 1] {help}")


def add_device(ap: argparse.ArgumentParser) -> None:
    ap.add_argument(
        "--device", type=device, default="cpu", help=f"torch device: {DEVICES} (default cpu)"
    )


def add_runs_dir(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--runs-dir", type=runs_dir, default=Path("runs"), help="parent of run folders")


def add_progress(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")


def add_trust_pickle(ap: argparse.ArgumentParser, help: str) -> None:
    ap.add_argument("--trust-pickle", action="store_true", help=help)


def add_foreign_envs(ap: argparse.ArgumentParser) -> None:
    ap.add_argument(
        "--allow-foreign-env",
        action="store_true",
        help="allow a run folder's env_id to name a task of another package ('module:Id' "
        "imports that module); without it only this package's Aerobat/ tasks are accepted",
    )


def check_env_id(
    env_id: object, where: str, allow_foreign: bool = False, *, foreign_flag: bool = True
) -> str:
    """``env_id`` if it is one of this package's registered tasks (any id gymnasium knows,
    including ``module:Id``, with ``allow_foreign``).

    Args:
        foreign_flag: the command has ``--allow-foreign-env`` (the message then names it).

    Raises:
        ConfigError: any other value (the message names it and the valid ids).
    """
    import aerobat_gym

    known = sorted(aerobat_gym.ENV_IDS)
    if isinstance(env_id, str) and (env_id in known or allow_foreign):
        return env_id
    raise ConfigError(
        f"{where}: env_id = {env_id!r} is not a task of this package; valid: {known}"
        + (" (--allow-foreign-env accepts others)" if foreign_flag else "")
    )


def check_device_available(name: str) -> None:
    """Refuse a CUDA or MPS device this machine does not have (imports torch).

    Raises:
        ConfigError: naming the device and what is available.
    """
    import torch

    if name.startswith("cuda"):
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        index = int(name.split(":")[1]) if ":" in name else 0
        if index >= count:
            raise ConfigError(
                f"--device {name}: this machine has {count} CUDA device(s); valid: cpu"
                + (f" or cuda:0 to cuda:{count - 1}" if count else "")
            )
    if name == "mps" and not torch.backends.mps.is_available():
        raise ConfigError("--device mps: MPS is not available here; valid: cpu")
