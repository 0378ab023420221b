"""python -m agents.export: a run's statistics as SB3's VecNormalize pickle, which
``VecNormalize.load`` reads with the run's values and (slow, the ``zoo`` extra)
``rl_zoo3.enjoy`` uses in a zoo run folder."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.export import main as export_main
from agents.stats import NormStats

ROOT = Path(__file__).resolve().parent.parent
ENV_ID = "Aerobat/PitchHold-v1"


def _load(path: Path):
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import aerobat_gym  # noqa: F401

    return VecNormalize.load(str(path), DummyVecEnv([lambda: gym.make(ENV_ID)]))


def test_exported_pickle_loads_with_the_runs_statistics(tiny_run, tmp_path, capsys) -> None:
    out = tmp_path / "vecnormalize.pkl"
    assert export_main([str(tiny_run), str(out)]) == 0
    captured = capsys.readouterr()
    assert f"{out} is a pickle, i.e. code" in captured.err
    vn = _load(out)
    best = NormStats.load(tiny_run / "best" / "vecnormalize.npz")  # --model best, by default
    assert np.array_equal(vn.obs_rms.mean, best.obs_mean)
    assert np.array_equal(vn.obs_rms.var, best.obs_var)
    assert vn.obs_rms.count == best.obs_count
    assert (vn.clip_obs, vn.clip_reward) == (best.clip_obs, best.clip_reward)
    assert (vn.gamma, vn.epsilon) == (best.gamma, best.epsilon)
    assert (vn.norm_obs, vn.norm_reward) == (best.norm_obs, best.norm_reward)
    assert float(vn.ret_rms.var) == best.ret_var and vn.ret_rms.count == best.ret_count
    assert vn.training is False  # frozen, as evaluation uses it
    obs = np.random.default_rng(0).normal(size=(5, best.obs_mean.size)) * 3.0
    assert np.allclose(vn.normalize_obs(obs), best.normalize_obs(obs))
    # the final model's statistics, and a statistics file named directly
    final = tmp_path / "final.pkl"
    assert export_main([str(tiny_run), str(final), "--model", "final"]) == 0
    stats = NormStats.load(tiny_run / "vecnormalize.npz")
    assert np.array_equal(_load(final).obs_rms.mean, stats.obs_mean)
    named = tmp_path / "named.pkl"
    assert export_main([str(tiny_run / "best" / "vecnormalize.npz"), str(named)]) == 0
    assert np.array_equal(_load(named).obs_rms.var, best.obs_var)


def test_export_refuses_what_it_cannot_do(tiny_run, tmp_path, capsys) -> None:
    out = tmp_path / "v.pkl"
    out.write_bytes(b"")
    assert export_main([str(tiny_run), str(out)]) == 2
    assert "v.pkl exists; valid: a new file" in capsys.readouterr().err
    assert export_main([str(tmp_path / "nowhere"), str(tmp_path / "w.pkl")]) == 2
    assert "nowhere is missing; valid: a run folder" in capsys.readouterr().err
    assert export_main([str(tiny_run), str(tmp_path / "no" / "w.pkl")]) == 2
    assert "does not exist" in capsys.readouterr().err
    loose = tmp_path / "loose"
    loose.mkdir()
    shutil.copy(tiny_run / "vecnormalize.npz", loose)
    assert export_main([str(loose / "vecnormalize.npz"), str(tmp_path / "w.pkl")]) == 2
    assert "no config.yaml in its folder" in capsys.readouterr().err
    assert not (tmp_path / "w.pkl").exists()


@pytest.mark.slow
def test_rl_zoo3_enjoy_runs_our_agent_with_the_exported_statistics(tiny_run, tmp_path) -> None:
    """Our model and exported statistics laid out as a zoo run folder: ``rl_zoo3.enjoy``
    loads both and flies the policy (it would fail on statistics of the wrong shape)."""
    if importlib.util.find_spec("rl_zoo3") is None:
        pytest.skip("rl_zoo3 is not installed (pip install -e '.[zoo]')")
    name = ENV_ID.replace("/", "-")
    run = tmp_path / "logs" / "ppo" / f"{name}_1"
    (run / name).mkdir(parents=True)
    shutil.copy(tiny_run / "model.zip", run / f"{name}.zip")
    assert (
        export_main([str(tiny_run), str(run / name / "vecnormalize.pkl"), "--model", "final"]) == 0
    )
    # enjoy normalizes only when the folder's config.yml says so (without one it looks for
    # an obs_rms.pkl of old zoo versions)
    (run / name / "config.yml").write_text("normalize: true\n")
    cmd = [
        sys.executable, "-m", "rl_zoo3.enjoy", "--algo", "ppo", "--env", ENV_ID,
        "--gym-packages", "aerobat_gym", "-f", str(tmp_path / "logs"), "--exp-id", "1",
        "-n", "60", "--no-render", "--deterministic", "--device", "cpu",
    ]  # fmt: skip
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    assert "Loading running average" in r.stdout
