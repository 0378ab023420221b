"""Loading PPO models without unpickling anything.

An SB3 ``model.zip`` holds ``data`` (JSON; the entries JSON cannot hold are cloudpickled into
it, base64 under a ``":serialized:"`` key) and torch state dicts (``*.pth``). ``PPO.load``
unpickles the cloudpickled entries, so a crafted file runs code when loaded. Here:

1. ``data`` is parsed as JSON, never unpickled. Every entry must be one PPO writes: each of
   the entries SB3 pickles (:data:`PICKLED_ENTRIES`) is supplied through ``custom_objects``
   (``json_to_data`` then never decodes it), rebuilt from the run's ``config.yaml`` and its
   env's spaces; every other entry must be a plain JSON value. An unknown entry refuses the
   file.
2. Every ``*.pth`` entry must be one of :data:`TORCH_ENTRIES` and is first read with
   ``torch.load(weights_only=True)``, which refuses any pickled object other than tensors and
   containers (SB3 2.9 reads them that way too; the check holds if a version did not).

Loading a file that needs more (an unknown pickled entry) takes ``trust_pickle=True``: the
file can then run code, as any pickle can.
"""

from __future__ import annotations

import io
import pickle
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from aerobat_gym._files import parse_json

#: "data" entries SB3's PPO cloudpickles, each replaced through ``custom_objects``.
PICKLED_ENTRIES = frozenset(
    {
        "policy_class",
        "policy_kwargs",
        "observation_space",
        "action_space",
        "lr_schedule",
        "clip_range",
        "rollout_buffer_class",
        "_last_obs",
        "_last_episode_starts",
        "_last_original_obs",
        "ep_info_buffer",
        "ep_success_buffer",
    }
)
#: "data" entries PPO writes as plain JSON.
PLAIN_ENTRIES = frozenset(
    {
        "verbose",
        "num_timesteps",
        "_total_timesteps",
        "_num_timesteps_at_start",
        "seed",
        "action_noise",
        "start_time",
        "learning_rate",
        "tensorboard_log",
        "_episode_num",
        "use_sde",
        "sde_sample_freq",
        "_current_progress_remaining",
        "_stats_window_size",
        "_n_updates",
        "n_envs",
        "n_steps",
        "gamma",
        "gae_lambda",
        "ent_coef",
        "vf_coef",
        "max_grad_norm",
        "rollout_buffer_kwargs",
        "batch_size",
        "n_epochs",
        "clip_range_vf",
        "normalize_advantage",
        "target_kl",
    }
)
TORCH_ENTRIES = frozenset({"policy.pth", "policy.optimizer.pth", "pytorch_variables.pth"})
TEXT_ENTRIES = frozenset({"data", "_stable_baselines3_version", "system_info.txt"})


#: Largest ``data`` entry (bytes, inflated): a PPO's is a few kB.
MAX_DATA_BYTES = 16 * 2**20
#: Largest weights entry (bytes, inflated): a 4096-wide policy's optimizer state is ~200 MB.
MAX_WEIGHTS_BYTES = 512 * 2**20
#: Most entries in a model file (PPO writes 6).
MAX_ENTRIES = 32


class LoadError(ValueError):
    """A model file is unreadable, not a PPO model of this run, or would need pickle."""


def _checked_entries(path: Path, zf: zipfile.ZipFile) -> dict[str, zipfile.ZipInfo]:
    """The entries of an open model file by name, after refusing a name that leaves the
    archive (zip slip) and any entry that inflates past its cap (zip bomb). The sizes are
    the headers' and zipfile never inflates past them, so nothing below reads more."""
    infos = zf.infolist()
    if len(infos) > MAX_ENTRIES:
        raise LoadError(f"{path} holds {len(infos)} entries; valid: at most {MAX_ENTRIES}")
    out = {}
    for info in infos:
        name = info.filename
        parts = name.replace("\\", "/").split("/")
        if name.startswith(("/", "\\")) or ".." in parts or ":" in parts[0]:
            raise LoadError(
                f"{path}: entry {name!r} names a path outside the archive (zip slip); refused"
            )
        cap = MAX_DATA_BYTES if name in TEXT_ENTRIES else MAX_WEIGHTS_BYTES
        if info.file_size > cap:
            raise LoadError(
                f"{path}: entry {name!r} inflates to {info.file_size} bytes; valid: at most {cap}"
            )
        out[name] = info
    return out


def _is_plain(value: Any) -> bool:
    if isinstance(value, Mapping):
        return ":serialized:" not in value and all(_is_plain(v) for v in value.values())
    if isinstance(value, list):
        return all(_is_plain(v) for v in value)
    return value is None or isinstance(value, (bool, int, float, str))


def read_model_data(path: str | Path) -> dict[str, Any]:
    """The ``data`` entry of an SB3 model file as parsed JSON (nothing unpickled).

    Raises:
        LoadError: missing, truncated or not an SB3 model file.
    """
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as zf:
            entries = _checked_entries(path, zf)
            if "data" not in entries:
                raise LoadError(f"{path} is truncated or not an SB3 model file (no 'data' entry)")
            raw = zf.read(entries["data"])
    except FileNotFoundError:
        raise LoadError(f"{path} is missing") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
        raise LoadError(f"{path} is truncated or not a zip file ({exc})") from None
    data = parse_json(raw, f"{path} (its data entry)", error=LoadError)
    if not isinstance(data, dict):
        raise LoadError(f"{path} is not an SB3 model file (its data is not a mapping)")
    return data


def model_num_timesteps(path: str | Path) -> int:
    """The step counter stored in a model file."""
    steps = read_model_data(path).get("num_timesteps")
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 0:
        raise LoadError(f"{path}: num_timesteps = {steps!r} is not a step counter")
    return steps


def check_model_file(path: str | Path, stand_ins: frozenset[str] = frozenset()) -> dict[str, Any]:
    """Everything :func:`load_ppo` checks before SB3 reads the file; returns ``data``.

    Args:
        stand_ins: more entries that the caller replaces (they may hold pickled objects,
            which are then never decoded).

    Raises:
        LoadError: naming the entry that is unknown, pickled where it may not be, or refused
            by torch's weights-only loader.
    """
    import torch

    path = Path(path)
    data = read_model_data(path)
    for key, value in data.items():
        if key in PICKLED_ENTRIES or key in stand_ins:
            continue
        if key not in PLAIN_ENTRIES:
            raise LoadError(
                f"{path}: entry {key!r} is not one a PPO model writes; loading it could run "
                "code (pass --trust-pickle only for files you trust)"
            )
        if not _is_plain(value):
            raise LoadError(
                f"{path}: entry {key!r} holds a pickled object; loading it could run code "
                "(pass --trust-pickle only for files you trust)"
            )
    missing = sorted(
        {"policy_class", "observation_space", "action_space", "num_timesteps"} - set(data)
    )
    if missing:
        raise LoadError(f"{path} is not a PPO model file (no {', '.join(missing)})")
    try:
        with zipfile.ZipFile(path) as zf:
            for name, info in _checked_entries(path, zf).items():
                if name in TEXT_ENTRIES:
                    continue
                if name not in TORCH_ENTRIES:
                    raise LoadError(f"{path}: unexpected entry {name!r} in the model file")
                torch.load(io.BytesIO(zf.read(info)), map_location="cpu", weights_only=True)
    except LoadError:
        raise  # already says what is wrong (a ValueError, caught below otherwise)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
        raise LoadError(f"{path} is truncated or corrupt ({exc})") from None
    except (pickle.UnpicklingError, RuntimeError, ValueError, TypeError, AttributeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise LoadError(
            f"{path}: a weights entry holds more than tensors (torch's weights-only loader "
            f"refused it: {first})"
        ) from None
    return data


def _replacements(hp: Mapping[str, Any], observation_space, action_space) -> dict[str, Any]:
    """What stands in for each entry of :data:`PICKLED_ENTRIES`, from the run's config."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.buffers import RolloutBuffer

    from agents.ppo import ppo_kwargs

    kw = ppo_kwargs(hp)
    policy = hp.get("policy", "MlpPolicy")
    if policy not in PPO.policy_aliases:
        raise LoadError(f"policy {policy!r}; valid: {sorted(PPO.policy_aliases)}")
    return {
        "policy_class": PPO.policy_aliases[policy],
        "policy_kwargs": kw["policy_kwargs"],
        "observation_space": observation_space,
        "action_space": action_space,
        # PPO._setup_model rebuilds both schedules from these (plain numbers from the config)
        "lr_schedule": None,
        "clip_range": kw.get("clip_range", 0.2),
        "rollout_buffer_class": RolloutBuffer,
        "rollout_buffer_kwargs": {},
        "_last_obs": None,  # learn() resets the env when it finds None
        "_last_episode_starts": None,
        "_last_original_obs": None,
        "ep_info_buffer": None,
        "ep_success_buffer": None,
    }


def load_ppo(
    path: str | Path,
    hp: Mapping[str, Any],
    observation_space,
    action_space,
    *,
    env=None,
    device: str = "cpu",
    tensorboard_log: str | None = None,
    trust_pickle: bool = False,
    stand_ins: Mapping[str, Any] | None = None,
):
    """A PPO model from ``path`` without unpickling (see the module docstring).

    Args:
        path: the model file.
        hp: the run's hyperparameters (``config.yaml``), which rebuild the pickled entries.
        observation_space: the observation space of the run's env.
        action_space: the action space of the run's env.
        env: the VecEnv to train on (None to only predict).
        device: torch device.
        tensorboard_log: where a resumed run logs (the file's own path is never used).
        trust_pickle: load with SB3's own unpickling (the file can then run code).
        stand_ins: values for more entries of ``data`` (rl-zoo3 saves ``learning_rate`` as a
            pickled schedule; a model loaded to predict needs only its constant).

    Raises:
        LoadError: unreadable, not a PPO model for these spaces and hyperparameters, or a
            file that needs pickle without ``trust_pickle``.
    """
    from stable_baselines3 import PPO

    path = Path(path)
    custom: dict[str, Any] = {"tensorboard_log": tensorboard_log}
    data = read_model_data(path)  # sizes, names and nesting, even for a file trusted with pickle
    _check_shapes(path, _saved_shapes(data), observation_space, action_space)
    extra = dict(stand_ins or {})
    if not trust_pickle:
        data = check_model_file(path, frozenset(extra))
        custom.update(_replacements(hp, observation_space, action_space))
        custom.update(extra)
        custom = {k: v for k, v in custom.items() if k in data or k == "tensorboard_log"}
        left = sorted(PICKLED_ENTRIES & set(data) - set(custom))
        if left:  # cannot happen (every pickled entry has a stand-in): never let SB3 decode one
            raise LoadError(f"{path}: no stand-in for the pickled entries {left}")
    try:
        model = PPO.load(path, env=env, device=device, custom_objects=custom)
    except (ValueError, KeyError, RuntimeError, TypeError, EOFError, zipfile.BadZipFile) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise LoadError(f"{path} does not load as this run's PPO model: {first}") from None
    got = {"observation": model.observation_space.shape, "action": model.action_space.shape}
    _check_shapes(path, got, observation_space, action_space)
    return model


def _saved_shapes(data: Mapping[str, Any]) -> dict[str, tuple[int, ...] | None]:
    """The shapes of a model file's spaces, from the plain ``_shape`` SB3 writes beside their
    pickles (None where the file has none)."""
    out: dict[str, tuple[int, ...] | None] = {}
    for name in ("observation", "action"):
        space = data.get(f"{name}_space")
        shape = space.get("_shape") if isinstance(space, Mapping) else None
        out[name] = tuple(shape) if isinstance(shape, list) else None
    return out


def _check_shapes(
    path: Path, shapes: Mapping[str, tuple[int, ...] | None], observation_space, action_space
) -> None:
    """Refuse a model whose spaces (``shapes`` by name; None: unknown) are not the run's (a
    frame-stacked run's observations are N times as wide), before its weights meet a policy
    of the wrong width."""
    for name, space in (("observation", observation_space), ("action", action_space)):
        got = shapes.get(name)
        if got is not None and got != space.shape:
            raise LoadError(
                f"{path} was trained on {name}s of shape {got}; this run's env has {space.shape}"
            )
