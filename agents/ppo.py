"""PPO for the Aerobat tasks: hyperparameters from YAML and the model factory.

Run folders (what a training run writes, resume and safe loading) are :mod:`agents.runs`.
"""

from __future__ import annotations

import copy
import math
import platform
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from aerobat_gym._files import git_commit, load_yaml
from agents.errors import ConfigError
from agents.frame_stack import MAX_FRAME_STACK

__all__ = ["DEFAULT_HYPERPARAMS", "ConfigError", "load_hyperparams", "validate_hyperparams"]

DEFAULT_HYPERPARAMS = Path(__file__).parent / "hyperparams" / "ppo.yml"

#: keys of a hyperparameter block that are not PPO constructor arguments
_NON_PPO_KEYS = {
    "n_envs", "n_timesteps", "normalize", "env_kwargs", "train_env_kwargs", "eval_freq",
    "eval_episodes", "torch_threads", "frame_stack",
}  # fmt: skip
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
_NORMALIZE_KEYS = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon"}


def load_hyperparams(env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """The hyperparameters of ``env_id`` from a YAML file keyed by env id (safe_load),
    resolved: the zoo's Python text parsed into plain values (never run, see
    :func:`agents.zoo.from_zoo`), train.py's own settings of the file's ``train.py`` block
    added (a key in the env id's block wins), defaults filled in.

    Raises:
        ConfigError: the file is missing or not valid YAML, has no block for ``env_id``, or the
            block holds unknown keys or bad values (the message names them).
    """
    from agents.zoo import TRAINER_BLOCK, from_zoo, trainer_settings

    path = Path(path) if path is not None else DEFAULT_HYPERPARAMS
    data = load_yaml(path, what="hyperparameter file", error=ConfigError)
    if not isinstance(data, Mapping):
        raise ConfigError(f"hyperparameter file {path} must map env ids to settings")
    if env_id not in data or env_id == TRAINER_BLOCK:
        ids = sorted(k for k in data if "/" in str(k))
        raise ConfigError(f"no hyperparameters for {env_id!r} in {path}; it has {ids}")
    if not isinstance(data[env_id], Mapping):
        raise ConfigError(f"{path} [{env_id}] must be a mapping of settings")
    where = f"{path} [{env_id}]"
    block = from_zoo(copy.deepcopy(dict(data[env_id])), where)
    hp = {**trainer_settings(data, env_id, str(path)), **block}
    validate_hyperparams(hp, where)
    hp.setdefault("policy", "MlpPolicy")
    hp.setdefault("n_envs", 16)
    hp.setdefault("n_timesteps", 1_000_000)
    hp.setdefault("normalize", {"norm_obs": True, "norm_reward": True})
    hp.setdefault("env_kwargs", {})
    hp.setdefault("eval_freq", 50_000)
    hp.setdefault("eval_episodes", 8)
    return hp


#: most robots in one batch: the rollout buffer and the simulator grow with it
MAX_N_ENVS = 4096
#: most environment steps in one rollout (n_envs * n_steps), which PPO holds in memory
MAX_ROLLOUT_STEPS = 2**20
#: widest hidden layer and most hidden layers of a policy network
MAX_LAYER_WIDTH, MAX_LAYERS = 4096, 16
_POLICY_KWARGS = {
    "net_arch", "activation_fn", "ortho_init", "log_std_init", "full_std", "squash_output",
    "share_features_extractor",
}  # fmt: skip
_INT_BOUNDS = (
    ("n_envs", 1, MAX_N_ENVS),
    ("n_timesteps", 1, 10**12),
    ("n_steps", 2, MAX_ROLLOUT_STEPS),
    ("batch_size", 2, MAX_ROLLOUT_STEPS),
    ("n_epochs", 1, 1000),
    ("eval_freq", 1, 10**12),
    ("eval_episodes", 1, 10_000),
    ("torch_threads", 1, 1024),
    ("sde_sample_freq", -1, 10**9),
    ("frame_stack", 1, MAX_FRAME_STACK),
)
#: (key, lowest, lowest included, highest) of the real-valued settings
_REAL_BOUNDS: tuple[tuple[str, float, bool, float], ...] = (
    ("gamma", 0.0, False, 1.0),
    ("gae_lambda", 0.0, False, 1.0),
    ("learning_rate", 0.0, False, 1.0),
    ("clip_range", 0.0, False, 10.0),
    ("ent_coef", 0.0, True, 10.0),
    ("vf_coef", 0.0, True, 10.0),
    ("max_grad_norm", 0.0, False, 1e6),
)
_NORMALIZE_BOUNDS: tuple[tuple[str, float, bool, float], ...] = (
    ("clip_obs", 0.0, False, 1e9),
    ("clip_reward", 0.0, False, 1e9),
    ("gamma", 0.0, False, 1.0),
    ("epsilon", 0.0, False, 1.0),
)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_real(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_real(where: str, key: str, v: Any, lo: float, lo_in: bool, hi: float) -> None:
    ok = _is_real(v) and (v >= lo if lo_in else v > lo) and v <= hi
    if not ok:
        bracket = "[" if lo_in else "("
        raise ConfigError(
            f"{where}: {key} = {v!r} is invalid; valid: a number in {bracket}{lo:g}, {hi:g}]"
        )


def _check_layers(where: str, key: str, layers: Any) -> None:
    ok = (
        isinstance(layers, list)
        and len(layers) <= MAX_LAYERS
        and all(_is_int(n) and 1 <= n <= MAX_LAYER_WIDTH for n in layers)
    )
    if not ok:
        raise ConfigError(
            f"{where}: {key} = {layers!r} is invalid; valid: a list of at most {MAX_LAYERS} "
            f"layer widths, integers in [1, {MAX_LAYER_WIDTH}]"
        )


def validate_hyperparams(hp: Mapping[str, Any], where: str) -> None:
    """Raise :class:`ConfigError` (prefixed with ``where``) for unknown keys or bad values.

    Every value PPO, VecNormalize or the env batch would take is checked here, so a bad one
    is refused before anything is built or written (a bad ``ent_coef`` otherwise fails only
    at PPO's first update)."""
    unknown = sorted(set(hp) - _NON_PPO_KEYS - _PPO_KEYS, key=str)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}")
    for key, lo, hi in _INT_BOUNDS:
        v = hp.get(key)
        if v is not None and not (_is_int(v) and lo <= v <= hi):
            raise ConfigError(
                f"{where}: {key} = {v!r} is invalid; valid: an integer in [{lo}, {hi}]"
            )
    n_envs, n_steps = hp.get("n_envs", 1), hp.get("n_steps", 2048)
    if n_envs * n_steps > MAX_ROLLOUT_STEPS:
        raise ConfigError(
            f"{where}: n_envs * n_steps = {n_envs} * {n_steps} = {n_envs * n_steps} steps per "
            f"rollout; valid: at most {MAX_ROLLOUT_STEPS}"
        )
    for key, low, low_in, high in _REAL_BOUNDS:
        if hp.get(key) is not None:
            _check_real(where, key, hp[key], low, low_in, high)
    if hp.get("target_kl") is not None:
        _check_real(where, "target_kl", hp["target_kl"], 0.0, False, 1e3)
    for key in ("use_sde", "normalize_advantage"):
        v = hp.get(key)
        if v is not None and not isinstance(v, bool):
            raise ConfigError(f"{where}: {key} = {v!r} is invalid; valid: true or false")
    if hp.get("policy", "MlpPolicy") != "MlpPolicy":
        raise ConfigError(f"{where}: policy = {hp['policy']!r}; valid: 'MlpPolicy'")
    pk = hp.get("policy_kwargs") or {}
    if not isinstance(pk, Mapping):
        raise ConfigError(f"{where}: policy_kwargs = {pk!r} must be a mapping")
    bad = sorted(set(pk) - _POLICY_KWARGS, key=str)
    if bad:
        raise ConfigError(
            f"{where}: policy_kwargs has unknown key(s) {bad}; valid: {sorted(_POLICY_KWARGS)}"
        )
    act = pk.get("activation_fn", "tanh")
    if act not in _ACTIVATIONS:
        raise ConfigError(f"{where}: activation_fn = {act!r}; valid: {_ACTIVATIONS}")
    arch = pk.get("net_arch")
    if isinstance(arch, Mapping):
        if set(arch) != {"pi", "vf"}:
            raise ConfigError(
                f"{where}: net_arch = {dict(arch)!r} is invalid; valid: a list of layer widths "
                "or {pi: [...], vf: [...]}"
            )
        for part in ("pi", "vf"):
            _check_layers(where, f"net_arch.{part}", arch[part])
    elif arch is not None:
        _check_layers(where, "net_arch", arch)
    if pk.get("log_std_init") is not None:
        _check_real(where, "log_std_init", pk["log_std_init"], -20.0, True, 20.0)
    for key in ("ortho_init", "full_std", "squash_output", "share_features_extractor"):
        v = pk.get(key)
        if v is not None and not isinstance(v, bool):
            raise ConfigError(
                f"{where}: policy_kwargs.{key} = {v!r} is invalid; valid: true or false"
            )
    for key in ("normalize", "env_kwargs", "train_env_kwargs"):
        v = hp.get(key)
        if v not in (None, False) and not isinstance(v, Mapping):
            raise ConfigError(f"{where}: {key} = {v!r} must be a mapping (or false)")
    norm = hp.get("normalize") or {}
    bad = sorted(set(norm) - _NORMALIZE_KEYS, key=str)
    if bad:
        raise ConfigError(
            f"{where}: normalize has unknown key(s) {bad}; valid: {sorted(_NORMALIZE_KEYS)}"
        )
    for key in ("norm_obs", "norm_reward"):
        v = norm.get(key)
        if v is not None and not isinstance(v, bool):
            raise ConfigError(f"{where}: normalize.{key} = {v!r} is invalid; valid: true or false")
    for key, low, low_in, high in _NORMALIZE_BOUNDS:
        if norm.get(key) is not None:
            _check_real(where, f"normalize.{key}", norm[key], low, low_in, high)
    for key in ("env_kwargs", "train_env_kwargs"):
        if any(not isinstance(k, str) for k in hp.get(key) or {}):
            raise ConfigError(f"{where}: {key} keys must be argument names (strings)")


def ppo_kwargs(hp: Mapping[str, Any]) -> dict[str, Any]:
    """PPO constructor arguments from a hyperparameter block (activation names resolved)."""
    import torch

    kw = {k: copy.deepcopy(v) for k, v in hp.items() if k in _PPO_KEYS}
    pk = dict(kw.get("policy_kwargs") or {})
    act = pk.pop("activation_fn", "tanh")
    pk["activation_fn"] = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU}[act]
    kw["policy_kwargs"] = pk
    return kw


def set_torch_threads(hp: Mapping[str, Any]) -> None:
    """torch's intra-op threads from ``torch_threads`` (absent: torch's default, all cores).

    The 64x64 policy's updates gain little from a second thread, and on a 2-core machine the
    batch's own threads need the cores between updates: with one torch thread PPO ran 1.5x
    faster here (docs/benchmarks.md)."""
    n = hp.get("torch_threads")
    if n:
        import torch

        torch.set_num_threads(int(n))


def git_hash() -> str:
    """The repository's HEAD commit (with '-dirty' for local changes), or 'unknown'."""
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
