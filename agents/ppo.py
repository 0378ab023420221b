"""PPO for the Aerobat tasks: hyperparameters from YAML, the model factory, run folders.

A run folder holds everything needed to rerun or evaluate it (STYLE.md, "Training runs are
folders")::

    runs/<env>/<timestamp>-seed<S>/
        model.zip              final (or interrupted) model
        vecnormalize.pkl       observation/reward normalization statistics
        best/best_model.zip    best model by the evaluation callback
        best/vecnormalize.pkl  statistics saved with the best model
        config.yaml            the resolved hyperparameters and settings
        command.txt            the command line
        meta.json              package version, git hash, library versions, steps, wall time
        eval/evaluations.npz   evaluation log
        checkpoints/           periodic checkpoints (with their statistics)
        tb/                    tensorboard events (reward terms included)
"""

from __future__ import annotations

import copy
import json
import platform
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

DEFAULT_HYPERPARAMS = Path(__file__).parent / "hyperparams" / "ppo.yml"

#: keys of a hyperparameter block that are not PPO constructor arguments
_NON_PPO_KEYS = {"n_envs", "n_timesteps", "normalize", "env_kwargs", "eval_freq", "eval_episodes"}
_PPO_KEYS = {
    "policy",
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "learning_rate",
    "clip_range",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "policy_kwargs",
    "target_kl",
    "use_sde",
    "sde_sample_freq",
    "normalize_advantage",
}
_ACTIVATIONS = ("tanh", "relu", "elu")


class ConfigError(ValueError):
    """A hyperparameter file or run folder is missing, malformed or inconsistent."""


def load_hyperparams(env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """The hyperparameter block of ``env_id`` from a zoo-style YAML file (safe_load).

    Raises:
        ConfigError: the file is missing or not valid YAML, has no block for ``env_id``, or the
            block holds unknown keys or bad values (the message names them).
    """
    path = Path(path) if path is not None else DEFAULT_HYPERPARAMS
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read hyperparameter file {path}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"hyperparameter file {path} is not valid YAML: {exc}") from exc
    if not isinstance(data, Mapping):
        raise ConfigError(f"hyperparameter file {path} must map env ids to settings")
    if env_id not in data:
        ids = sorted(k for k in data if "/" in str(k))
        raise ConfigError(f"no hyperparameters for {env_id!r} in {path}; it has {ids}")
    hp = copy.deepcopy(dict(data[env_id]))
    unknown = sorted(set(hp) - _NON_PPO_KEYS - _PPO_KEYS)
    if unknown:
        raise ConfigError(f"{path} [{env_id}]: unknown key(s) {unknown}")
    for key, kind, lo in (
        ("n_envs", int, 1),
        ("n_timesteps", int, 1),
        ("n_steps", int, 2),
        ("batch_size", int, 2),
        ("n_epochs", int, 1),
    ):
        v = hp.get(key)
        if v is not None and (not isinstance(v, kind) or isinstance(v, bool) or v < lo):
            raise ConfigError(f"{path} [{env_id}]: {key} = {v!r} must be an integer >= {lo}")
    for key in ("gamma", "gae_lambda"):
        v = hp.get(key)
        if v is not None and not (isinstance(v, (int, float)) and 0 < v <= 1):
            raise ConfigError(f"{path} [{env_id}]: {key} = {v!r} must lie in (0, 1]")
    act = (hp.get("policy_kwargs") or {}).get("activation_fn", "tanh")
    if act not in _ACTIVATIONS:
        raise ConfigError(f"{path} [{env_id}]: activation_fn = {act!r}; valid: {_ACTIVATIONS}")
    hp.setdefault("policy", "MlpPolicy")
    hp.setdefault("n_envs", 16)
    hp.setdefault("n_timesteps", 1_000_000)
    hp.setdefault("normalize", {"norm_obs": True, "norm_reward": True})
    hp.setdefault("env_kwargs", {})
    hp.setdefault("eval_freq", 50_000)
    hp.setdefault("eval_episodes", 8)
    return hp


def ppo_kwargs(hp: Mapping[str, Any]) -> dict[str, Any]:
    """PPO constructor arguments from a hyperparameter block (activation names resolved)."""
    import torch

    kw = {k: copy.deepcopy(v) for k, v in hp.items() if k in _PPO_KEYS}
    pk = dict(kw.get("policy_kwargs") or {})
    act = pk.pop("activation_fn", "tanh")
    pk["activation_fn"] = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU}[act]
    kw["policy_kwargs"] = pk
    return kw


def git_hash() -> str:
    """The repository's HEAD commit (with '-dirty' for local changes), or 'unknown'."""
    from aerobat_gym.studies._io import git_commit

    return git_commit(dirty_mark=True) or "unknown"


def environment_info() -> dict[str, str]:
    """Versions of Python and the libraries a run depends on."""
    import gymnasium
    import numba
    import numpy
    import stable_baselines3
    import torch

    import aerobat_gym

    return {
        "aerobat_gym": aerobat_gym.__version__,
        "git": git_hash(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "numpy": numpy.__version__,
        "numba": numba.__version__,
        "gymnasium": gymnasium.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }


def new_run_dir(runs_dir: str | Path, env_id: str, seed: int, name: str | None = None) -> Path:
    """A new, empty run folder ``runs_dir/<env>/<timestamp>-seed<seed>`` (never an old one)."""
    base = Path(runs_dir) / env_id.replace("/", "_")
    stem = name or time.strftime("%Y%m%d-%H%M%S") + f"-seed{seed}"
    path = base / stem
    k = 1
    while path.exists():
        path = base / f"{stem}-{k}"
        k += 1
    path.mkdir(parents=True)
    return path


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")


def read_run_config(run_dir: str | Path) -> dict[str, Any]:
    """The resolved config of a run folder.

    Raises:
        ConfigError: not a run folder (no config.yaml) or the file is corrupt.
    """
    run_dir = Path(run_dir)
    cfg = run_dir / "config.yaml"
    if not cfg.is_file():
        raise ConfigError(f"{run_dir} is not a run folder: {cfg.name} is missing")
    try:
        data = yaml.safe_load(cfg.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{cfg} is corrupt: {exc}") from exc
    if not isinstance(data, Mapping) or "env_id" not in data:
        raise ConfigError(f"{cfg} is corrupt: no env_id")
    return dict(data)
