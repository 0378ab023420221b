"""rl-zoo3, both ways: its hyperparameter text read without running it, and its run folders.

``agents/hyperparams/ppo.yml`` is in the zoo's format, so both ``train.py`` and

    python -m rl_zoo3.train --algo ppo --env Aerobat/PitchHold-v1 --gym-packages aerobat_gym \\
        -conf agents/hyperparams/ppo.yml --eval-freq 50000 --eval-episodes 8 --num-threads 1

read it. The zoo evaluates ``policy_kwargs`` and ``normalize`` as Python;
:func:`from_zoo` parses the same text with :mod:`ast` and accepts only ``dict(...)`` calls,
``{...}`` and ``[...]`` literals, plain values and the activations ``nn.Tanh``, ``nn.ReLU`` and
``nn.ELU``, so reading a hyperparameter file never runs code. The settings of ``train.py`` that
the zoo does not know (:data:`TRAINER_KEYS`) sit under a top-level ``train.py`` key, which the
zoo never reads (it reads the block of the env id it trains); its flags set them instead.

A zoo run folder (what ``rl_zoo3.train`` writes: ``<log>/ppo/<Env-Id>_<n>/`` with
``<Env-Id>.zip``, ``<Env-Id>/config.yml``, ``<Env-Id>/args.yml`` and, when it normalizes,
``<Env-Id>/vecnormalize.pkl``) is read by :func:`read_zoo_run`: the two YAML files with a safe
loader, the model without unpickling (:mod:`agents.model_io`), and the statistics, a pickle,
only when the caller trusts it.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from agents.errors import ConfigError

#: the top-level key of a hyperparameter file that holds train.py's own settings
TRAINER_BLOCK = "train.py"
#: train.py's settings the zoo does not know, and the zoo's flags that set them
TRAINER_KEYS = {
    "eval_freq": "--eval-freq",
    "eval_episodes": "--eval-episodes",
    "torch_threads": "--num-threads",
    # the training robots' extra env arguments (sensor noise, domain randomization): the zoo's
    # --env-kwargs, with the block's env_kwargs given to its --eval-env-kwargs
    "train_env_kwargs": "--env-kwargs",
}
#: activations as the zoo's Python text names them, and as a run's config.yaml names them
ACTIVATIONS = {"nn.Tanh": "tanh", "nn.ReLU": "relu", "nn.ELU": "elu"}
#: the keys whose value the zoo evaluates as Python text
PYTHON_KEYS = ("policy_kwargs", "normalize")
_VALID_TEXT = (
    "dict(key=value, ...), {...}, [...], numbers, True/False/None, strings and "
    + ", ".join(ACTIVATIONS)
)


def _activation(node: ast.Attribute) -> str | None:
    """``nn.Tanh`` (also ``th.nn.Tanh``, ``torch.nn.Tanh``) as ``"tanh"``; None otherwise."""
    parts = [node.attr]
    value: ast.AST = node.value
    while isinstance(value, ast.Attribute):
        parts.append(value.attr)
        value = value.value
    if not isinstance(value, ast.Name):
        return None
    parts.append(value.id)
    dotted = ".".join(reversed(parts))
    for prefix in ("", "th.", "torch."):
        if dotted.startswith(prefix) and dotted[len(prefix) :] in ACTIVATIONS:
            return ACTIVATIONS[dotted[len(prefix) :]]
    return None


def _literal(node: ast.AST, text: str, where: str) -> Any:
    def bad() -> ConfigError:
        return ConfigError(
            f"{where} = {text!r} is invalid: {ast.unparse(node)!r} is not plain data; "
            f"valid: {_VALID_TEXT}"
        )

    if isinstance(node, ast.Call):
        if not (isinstance(node.func, ast.Name) and node.func.id == "dict") or node.args:
            raise bad()
        if any(kw.arg is None for kw in node.keywords):  # dict(**x)
            raise bad()
        return {kw.arg: _literal(kw.value, text, where) for kw in node.keywords}
    if isinstance(node, ast.Attribute):
        name = _activation(node)
        if name is None:
            raise bad()
        return name
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_literal(e, text, where) for e in node.elts]
    if isinstance(node, ast.Dict):
        if any(k is None for k in node.keys):  # {**x}
            raise bad()
        return {
            _literal(k, text, where): _literal(v, text, where)
            for k, v in zip(node.keys, node.values, strict=True)
            if k is not None
        }
    try:
        return ast.literal_eval(node)
    except (ValueError, TypeError, SyntaxError):
        raise bad() from None


def parse_python_text(text: str, where: str) -> Any:
    """The value of the zoo's Python text ``text`` (``"dict(net_arch=[64], activation_fn=
    nn.Tanh)"``), parsed and never run; activations come back as names (``"tanh"``).

    Raises:
        ConfigError: the text is not Python, or not plain data (a call other than ``dict``,
            a name other than an activation); the message names ``where`` and the text.
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ConfigError(
            f"{where} = {text!r} is not valid Python text ({exc.msg}); valid: {_VALID_TEXT}"
        ) from None
    return _literal(tree.body, text, where)


def from_zoo(block: Mapping[str, Any], where: str) -> dict[str, Any]:
    """A hyperparameter block with the zoo's Python text read into plain values:
    ``policy_kwargs`` and ``normalize`` as mappings (``normalize: true`` as VecNormalize's
    defaults). A block already in that form is returned as it is (a run's config.yaml, the
    files tests and sweeps write).

    Raises:
        ConfigError: text that is not plain data (see :func:`parse_python_text`).
    """
    out = dict(block)
    for key in PYTHON_KEYS:
        if isinstance(out.get(key), str):
            out[key] = parse_python_text(out[key], f"{where}: {key}")
    if out.get("normalize") is True:
        out["normalize"] = {"norm_obs": True, "norm_reward": True}
    return out


def trainer_settings(data: Mapping[str, Any], env_id: str, where: str) -> dict[str, Any]:
    """The settings of the ``train.py`` block of a hyperparameter file for ``env_id``: its
    top-level :data:`TRAINER_KEYS`, updated by a mapping under ``env_id`` if it has one.

    Raises:
        ConfigError: the block is not a mapping, or holds other keys (named, with the valid).
    """
    block = data.get(TRAINER_BLOCK)
    if block is None:
        return {}
    here = f"{where} [{TRAINER_BLOCK}]"
    if not isinstance(block, Mapping):
        raise ConfigError(
            f"{here} = {block!r} is invalid; valid: a mapping of {list(TRAINER_KEYS)}"
        )
    own = {k: v for k, v in block.items() if not (isinstance(k, str) and "/" in k)}
    per_env = block.get(env_id) or {}
    if not isinstance(per_env, Mapping):
        raise ConfigError(f"{here} [{env_id}] = {per_env!r} is invalid; valid: a mapping")
    for keys, at in ((own, here), (per_env, f"{here} [{env_id}]")):
        bad = sorted(set(keys) - set(TRAINER_KEYS), key=str)
        if bad:
            raise ConfigError(
                f"{at}: unknown key(s) {bad}; valid: {sorted(TRAINER_KEYS)} and env ids (the "
                "zoo's hyperparameters go in the env id blocks)"
            )
    return {**own, **per_env}


# zoo run folders
ZOO_STATS_FILE = "vecnormalize.pkl"


@dataclass(frozen=True)
class ZooRun:
    """What a zoo run folder holds, read without running anything.

    Attributes:
        path: the run folder (``<log>/ppo/<Env-Id>_<n>``).
        env_id: the task it trained on (its args.yml's ``env``).
        seed: its seed (args.yml).
        hyperparams: its config.yml in a run config's form (:func:`from_zoo`, with the
            evaluation settings of args.yml).
        model: the final model (``<Env-Id>.zip``).
        best_model: ``best_model.zip`` if the zoo evaluated during training, else None.
        stats: ``<Env-Id>/vecnormalize.pkl`` (a pickle), or None without normalization.
    """

    path: Path
    env_id: str
    seed: int
    hyperparams: dict[str, Any]
    model: Path
    best_model: Path | None
    stats: Path | None

    def config(self, timesteps: int) -> dict[str, Any]:
        """In the form of our run folders' config.yaml."""
        return {
            "env_id": self.env_id,
            "seed": self.seed,
            "timesteps": int(timesteps),
            "hyperparams": self.hyperparams,
        }


def _params_dir(path: Path) -> Path | None:
    """The ``<Env-Id>/`` folder of a zoo run (the one holding config.yml and args.yml)."""
    found = [
        p.parent for p in sorted(path.glob("*/args.yml")) if (p.parent / "config.yml").is_file()
    ]
    return found[0] if len(found) == 1 else None


def is_zoo_run(path: str | Path) -> bool:
    """A folder in rl_zoo3.train's layout (``<Env-Id>/args.yml`` and ``config.yml`` beside
    ``<Env-Id>.zip``) and not one of ours (no config.yaml)."""
    path = Path(path)
    if not path.is_dir() or (path / "config.yaml").exists():
        return False
    params = _params_dir(path)
    return params is not None and (path / f"{params.name}.zip").is_file()


class _ZooLoader(yaml.SafeLoader):
    """A safe loader that reads the zoo's ``!!python/object/apply:collections.OrderedDict``
    as a mapping (a list of pairs) and runs no other tag."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[Any, Any]:
    if not isinstance(node, yaml.SequenceNode) or len(node.value) != 1:
        raise yaml.constructor.ConstructorError(
            None, None, "an OrderedDict of pairs", node.start_mark
        )
    pairs = loader.construct_sequence(node.value[0], deep=True)
    return {k: v for k, v in pairs}


_ZooLoader.add_constructor(
    "tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict
)


def load_zoo_yaml(path: Path) -> Any:
    """A zoo YAML file (config.yml, args.yml) with a safe loader.

    Raises:
        ConfigError: missing, unreadable, or holding a Python tag other than OrderedDict.
    """
    try:
        return yaml.load(path.read_text(), Loader=_ZooLoader)  # a safe loader
    except OSError as exc:
        raise ConfigError(f"{path} is unreadable: {exc}") from None
    except yaml.YAMLError as exc:
        first = str(exc).strip().splitlines()[0]
        raise ConfigError(
            f"{path} is not YAML a safe loader reads ({first}); valid: plain YAML and the "
            "zoo's OrderedDict"
        ) from None


def read_zoo_run(path: str | Path, allow_foreign_env: bool = False) -> ZooRun:
    """A zoo run folder's files (see :class:`ZooRun`); nothing is unpickled.

    Raises:
        ConfigError: not a zoo run folder, or its config.yml / args.yml is bad (named).
    """
    from agents.cli import check_env_id
    from agents.ppo import validate_hyperparams

    path = Path(path)
    params = _params_dir(path)
    if params is None:
        raise ConfigError(
            f"{path} is not an rl-zoo3 run folder (<Env-Id>/config.yml and args.yml beside "
            "<Env-Id>.zip)"
        )
    args = load_zoo_yaml(params / "args.yml")
    config = load_zoo_yaml(params / "config.yml")
    if not isinstance(args, Mapping) or not isinstance(config, Mapping):
        raise ConfigError(f"{params}: args.yml and config.yml must be mappings")
    env_id = check_env_id(args.get("env"), f"{params / 'args.yml'}: env", allow_foreign_env)
    if args.get("algo") != "ppo":
        raise ConfigError(f"{params / 'args.yml'}: algo = {args.get('algo')!r}; valid: 'ppo'")
    seed = args.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ConfigError(f"{params / 'args.yml'}: seed = {seed!r}; valid: an integer >= 0")
    where = str(params / "config.yml")
    hp = from_zoo(config, where)
    if hp.get("env_kwargs") is None:
        hp["env_kwargs"] = dict(args.get("env_kwargs") or {})
    for key, arg in (("eval_freq", "eval_freq"), ("eval_episodes", "eval_episodes")):
        value = args.get(arg)
        if isinstance(value, int) and not isinstance(value, bool) and value > 0:
            hp[key] = value
    hp.setdefault("n_envs", 1)
    hp.setdefault("normalize", False)
    for key in ("learning_rate", "clip_range"):
        if isinstance(hp.get(key), str):  # the zoo's "lin_3e-4" schedules
            raise ConfigError(
                f"{where}: {key} = {hp[key]!r}; valid here: a constant (a schedule's text "
                "cannot rebuild the model without unpickling it)"
            )
    validate_hyperparams(hp, where)
    model = path / f"{params.name}.zip"
    best = path / "best_model.zip"
    stats = params / ZOO_STATS_FILE
    if hp.get("normalize") and not stats.is_file():
        raise ConfigError(f"{path}: config.yml normalizes, but {stats} is missing")
    return ZooRun(
        path=path,
        env_id=env_id,
        seed=int(seed),
        hyperparams=hp,
        model=model,
        best_model=best if best.is_file() else None,
        stats=stats if hp.get("normalize") else None,
    )


def training_seeds(run: ZooRun) -> set[int]:
    """Episode seeds a zoo run's training and evaluations reset with: rl_zoo3 seeds its
    ``n_envs`` training envs and its one evaluation env with ``make_vec_env(seed=seed)``,
    i.e. ``seed + i`` for env ``i``."""
    n = int(run.hyperparams.get("n_envs", 1))
    return {run.seed + i for i in range(max(n, 1))}
