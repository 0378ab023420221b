"""rl-zoo3 with our env ids, both ways: the zoo reads our one hyperparameter file as it is and
gets our values; its Python text is parsed here, never run; (slow, the ``zoo`` extra)
``python -m rl_zoo3.train`` trains with it and ``evaluate.py`` evaluates the zoo's run."""

from __future__ import annotations

import importlib.util
import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import yaml

from agents.errors import ConfigError
from agents.ppo import DEFAULT_HYPERPARAMS, load_hyperparams
from agents.zoo import TRAINER_KEYS, load_zoo_yaml, parse_python_text

ROOT = Path(__file__).resolve().parent.parent
ENV_IDS = [k for k in yaml.safe_load(DEFAULT_HYPERPARAMS.read_text()) if "/" in str(k)]
HAVE_ZOO = importlib.util.find_spec("rl_zoo3") is not None
needs_zoo = pytest.mark.skipif(
    not HAVE_ZOO, reason="rl_zoo3 is not installed (pip install -e '.[zoo]')"
)


@needs_zoo
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_zoo_reads_our_file_and_gets_our_values(env_id: str, tmp_path) -> None:
    """rl-zoo3's own reader and preprocessor on ppo.yml: what it hands to PPO's constructor is
    only PPO's arguments (so train.py's block never reaches it), with our values."""
    import argparse
    import inspect

    import torch
    from rl_zoo3.exp_manager import ExperimentManager
    from stable_baselines3 import PPO

    import aerobat_gym  # noqa: F401  (registers the tasks the zoo looks up)
    from agents.ppo import ppo_kwargs

    em = ExperimentManager(
        argparse.Namespace(), "ppo", env_id, str(tmp_path), config=str(DEFAULT_HYPERPARAMS),
        verbose=0,
    )  # fmt: skip
    raw, _ = em.read_hyperparameters()
    kwargs, *_ = em._preprocess_hyperparams(dict(raw))
    assert set(kwargs) <= set(inspect.signature(PPO).parameters)
    assert not set(raw) & set(TRAINER_KEYS)
    ours = load_hyperparams(env_id)
    expected = ppo_kwargs(ours)
    assert set(kwargs) == set(expected)
    for key, value in expected.items():
        got = kwargs[key]
        if key in ("learning_rate", "clip_range"):  # the zoo wraps constants in schedules
            got = got(1.0)
        assert got == value, key
    assert kwargs["policy_kwargs"]["activation_fn"] is torch.nn.Tanh
    assert em.n_envs == ours["n_envs"] and em.n_timesteps == ours["n_timesteps"]
    assert em.normalize is True
    assert em.normalize_kwargs == {**ours["normalize"], "gamma": ours["gamma"]}
    assert em.env_kwargs == ours["env_kwargs"]


def test_train_py_settings_come_from_their_own_block(tmp_path) -> None:
    """The ``train.py`` block gives every task its settings, a mapping under an env id there
    overrides them, and a key in the env id's own block wins (older files, tests, sweeps)."""
    ours = load_hyperparams("Aerobat/PitchHold-v1")
    assert (ours["eval_freq"], ours["eval_episodes"], ours["torch_threads"]) == (50000, 8, 1)
    path = tmp_path / "hp.yml"
    path.write_text(
        "train.py:\n  eval_freq: 1000\n  torch_threads: 2\n"
        "  Aerobat/PitchTrack-v1: {eval_freq: 3000}\n"
        "Aerobat/PitchHold-v1: {n_envs: 2}\n"
        "Aerobat/PitchTrack-v1: {n_envs: 2}\n"
        "Aerobat/GustRejection-v1: {n_envs: 2, eval_freq: 7000}\n"
    )
    got = {e: load_hyperparams(e, path) for e in ENV_IDS[:3]}
    assert [got[e]["eval_freq"] for e in ENV_IDS[:3]] == [1000, 3000, 7000]
    assert all(h["torch_threads"] == 2 for h in got.values())
    path.write_text("train.py:\n  n_steps: 64\nAerobat/PitchHold-v1: {n_envs: 2}\n")
    with pytest.raises(
        ConfigError, match=r"unknown key\(s\) \['n_steps'\]; valid: \['eval_episodes'"
    ):
        load_hyperparams("Aerobat/PitchHold-v1", path)


def test_python_text_is_parsed_and_never_run(tmp_path) -> None:
    assert parse_python_text(
        "dict(net_arch=dict(pi=[8], vf=[8]), log_std_init=-1.0, activation_fn=nn.ReLU)", "x"
    ) == {"net_arch": {"pi": [8], "vf": [8]}, "log_std_init": -1.0, "activation_fn": "relu"}
    assert parse_python_text("{'norm_obs': True, 'clip_obs': 5.0}", "x") == {
        "norm_obs": True, "clip_obs": 5.0,
    }  # fmt: skip
    assert parse_python_text("dict(activation_fn=th.nn.ELU)", "x") == {"activation_fn": "elu"}
    marker = tmp_path / "ran"
    for text in (
        f"__import__('pathlib').Path({str(marker)!r}).touch()",
        "dict(net_arch=[8], activation_fn=os.system)",
        "dict(**globals())",
        "[x for x in range(3)]",
    ):
        path = tmp_path / "hp.yml"
        path.write_text(yaml.safe_dump({"Aerobat/PitchHold-v1": {"policy_kwargs": text}}))
        with pytest.raises(ConfigError, match=r"policy_kwargs = .* valid: dict\(key=value"):
            load_hyperparams("Aerobat/PitchHold-v1", path)
    assert not marker.exists()
    path.write_text(yaml.safe_dump({"Aerobat/PitchHold-v1": {"normalize": "dict(norm_obs=True"}}))
    with pytest.raises(ConfigError, match="normalize = 'dict\\(norm_obs=True' is not valid Python"):
        load_hyperparams("Aerobat/PitchHold-v1", path)


def test_zoo_yaml_reads_ordered_dicts_and_no_other_tag(tmp_path) -> None:
    path = tmp_path / "config.yml"
    path.write_text(
        "!!python/object/apply:collections.OrderedDict\n- - [n_envs, 2]\n  - [policy, MlpPolicy]\n"
    )
    assert load_zoo_yaml(path) == {"n_envs": 2, "policy": "MlpPolicy"}
    path.write_text("!!python/object/apply:os.system ['touch x']\n")
    with pytest.raises(ConfigError, match="is not YAML a safe loader reads"):
        load_zoo_yaml(path)


@pytest.mark.slow
@needs_zoo
def test_rl_zoo3_trains_with_our_file_and_evaluate_reads_its_run(tmp_path) -> None:
    """The documented zoo command on a tiny budget (``-n``, smaller batches by ``-params``),
    with one evaluation: it trains, evaluates and saves, with our hyperparameters; then
    ``evaluate.py --runs`` evaluates the zoo's run folder, with ``--trust-pickle`` only."""
    env_id = "Aerobat/PitchHold-v1"
    cmd = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id,
        "--gym-packages", "aerobat_gym", "-conf", str(DEFAULT_HYPERPARAMS),
        "--eval-freq", "128", "--eval-episodes", "1", "--num-threads", "1",
        "-n", "256", "--seed", "0", "--device", "cpu", "-f", str(tmp_path / "logs"),
        "-params", "n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1",
    ]  # fmt: skip
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    (run,) = (tmp_path / "logs" / "ppo").iterdir()
    name = env_id.replace("/", "-")
    assert (run / f"{name}.zip").is_file() and (run / "evaluations.npz").is_file()
    assert (run / name / "vecnormalize.pkl").is_file()
    saved = load_zoo_yaml(run / name / "config.yml")
    ours = yaml.safe_load(DEFAULT_HYPERPARAMS.read_text())[env_id]
    overridden = {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1}
    assert saved == {**ours, **overridden}
    assert "Normalization activated" in r.stdout
    # policy_kwargs reached the policy: its log std starts at ppo.yml's (SB3's default is 0),
    # two small updates move it little, and the network has ppo.yml's width
    import torch

    pk = load_hyperparams(env_id)["policy_kwargs"]
    width = pk["net_arch"]["vf"][-1]
    with zipfile.ZipFile(run / f"{name}.zip") as z, z.open("policy.pth") as fh:
        weights = torch.load(io.BytesIO(fh.read()), weights_only=True)
    assert torch.allclose(weights["log_std"], torch.tensor(pk["log_std_init"]), atol=0.05)
    assert weights["mlp_extractor.value_net.2.weight"].shape == (width, width)

    # evaluate.py on the zoo's run folder: refused without --trust-pickle, naming it
    evaluate = [
        sys.executable, "evaluate.py", "--env", env_id, "--runs", str(run), "--episodes", "1",
        "--no-progress", "--bootstrap-reps", "100",
    ]  # fmt: skip
    out = tmp_path / "eval"
    r = subprocess.run([*evaluate, "--out", str(out)], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 2, (r.stdout + r.stderr)[-3000:]
    assert "is an rl-zoo3 run" in r.stderr and "pass --trust-pickle" in r.stderr
    assert not out.exists()
    r = subprocess.run(
        [*evaluate, "--out", str(out), "--trust-pickle"],
        cwd=ROOT, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    assert "is an rl-zoo3 run; its final model" in r.stdout
    report = json.loads((out / "report.json").read_text())
    text = json.dumps(report)
    assert run.name in text and "Traceback" not in r.stderr
    episodes = list(out.glob("**/*episodes*.csv"))
    assert episodes, sorted(p.name for p in out.rglob("*"))


def _zoo_folder_from(run: Path, root: Path) -> Path:
    """One of our tiny runs laid out as rl_zoo3.train lays out its runs: the final model as
    ``<Env-Id>.zip``, its statistics exported to ``<Env-Id>/vecnormalize.pkl``, config.yml (in
    the zoo's OrderedDict form) and args.yml."""
    import shutil

    from agents.export import main as export_main

    hp = yaml.safe_load((run / "config.yaml").read_text())["hyperparams"]
    env_id = "Aerobat/PitchHold-v1"
    name = env_id.replace("/", "-")
    zoo = root / "logs" / "ppo" / f"{name}_1"
    (zoo / name).mkdir(parents=True)
    shutil.copy(run / "model.zip", zoo / f"{name}.zip")
    assert export_main([str(run), str(zoo / name / "vecnormalize.pkl"), "--model", "final"]) == 0
    norm = ", ".join(f"{k}={v!r}" for k, v in hp["normalize"].items())
    config = {
        "n_envs": hp["n_envs"], "n_timesteps": hp["n_timesteps"], "policy": "MlpPolicy",
        "n_steps": hp["n_steps"], "batch_size": hp["batch_size"], "n_epochs": hp["n_epochs"],
        "normalize": f"dict({norm})",
        "policy_kwargs": f"dict(net_arch={hp['policy_kwargs']['net_arch']!r})",
    }  # fmt: skip
    pairs = yaml.safe_dump([[k, v] for k, v in sorted(config.items())])
    (zoo / name / "config.yml").write_text(
        "!!python/object/apply:collections.OrderedDict\n- " + pairs.replace("\n", "\n  ")
    )
    args = {"algo": "ppo", "env": env_id, "seed": 0, "eval_freq": 128, "eval_episodes": 1}
    (zoo / name / "args.yml").write_text(yaml.safe_dump(args))
    return zoo


def test_evaluate_reads_a_zoo_run_folder_with_trust_pickle_only(tiny_run, tmp_path, capsys):
    """A zoo run folder holding one of our runs' final model and statistics scores exactly as
    that run does; without --trust-pickle it is refused with an error naming the flag."""
    import csv

    from conftest import signals_kept

    from evaluate import main as evaluate

    zoo = _zoo_folder_from(tiny_run, tmp_path)
    common = ["--env", "Aerobat/PitchHold-v1", "--episodes", "2", "--no-progress"]
    common += ["--bootstrap-reps", "100", "--model", "final"]
    capsys.readouterr()
    with signals_kept():
        assert evaluate([*common, "--runs", str(zoo), "--out", str(tmp_path / "no")]) == 2
    err = capsys.readouterr().err
    assert "is an rl-zoo3 run" in err and "pass --trust-pickle" in err
    assert not (tmp_path / "no").exists()
    out = tmp_path / "ev"
    argv = [*common, "--runs", str(tiny_run), str(zoo), "--trust-pickle", "--out", str(out)]
    with signals_kept():
        assert evaluate(argv) == 0
    with open(out / "episodes.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    by_run: dict[str, list[dict]] = {}
    for row in rows:
        by_run.setdefault(row["policy"], []).append(row)
    assert len(by_run) == 2, sorted(by_run)
    ours, theirs = by_run.values()
    assert len(ours) == len(theirs) == 2
    for a, b in zip(ours, theirs, strict=True):
        same = {k: v for k, v in a.items() if k not in ("policy", "run")}
        assert same == {k: v for k, v in b.items() if k not in ("policy", "run")}
