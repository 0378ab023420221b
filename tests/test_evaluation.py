"""evaluate.py and agents.evaluation: every file and metric of an evaluation on tiny trained
runs and the baseline, rliable's IQM and intervals against direct computations, the target's
verdict on synthetic numbers, held-out seeds against the seeds train.py really resets with,
the training callback against the evaluation, the shipped layout, the tables of a finished
evaluation, and the README's evaluate command as written. No test reads agents/trained/."""

from __future__ import annotations

import csv
import gc
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import run_main

import aerobat_gym  # noqa: F401
from agents.evaluation.episodes import METRICS, TABLE_METRICS
from agents.evaluation.intervals import (
    Estimate,
    interval_estimates,
    iqm_columns,
    protocol_shortfalls,
    target_verdict,
    verdict_line,
)
from agents.evaluation.run import DEFAULT_SEEDS

ROOT = Path(__file__).resolve().parent.parent
ENV_ID = "Aerobat/PitchHold-v1"
FAST = ["--no-progress", "--bootstrap-reps", "200"]
BASELINE = "baseline (paper eq. 8)"


# statistics


def test_iqm_is_rliables_on_a_known_array() -> None:
    from rliable.metrics import aggregate_iqm

    x = np.arange(100.0)
    assert iqm_columns(x[:, None])[0] == pytest.approx(49.5)  # mean of 25..74
    assert aggregate_iqm(x) == pytest.approx(49.5)
    rng = np.random.default_rng(0)
    for n in (4, 5, 7, 50, 150, 151):  # floor(n / 4) dropped at each end, as scipy does
        cols = rng.lognormal(size=(n, 3))
        np.testing.assert_allclose(
            iqm_columns(cols), [aggregate_iqm(cols[:, j]) for j in range(3)], rtol=1e-12
        )


def test_intervals_agree_with_a_direct_bootstrap() -> None:
    x = np.arange(100.0)
    est = interval_estimates({"a": x[:, None, None]}, reps=20_000)["a"]
    rng = np.random.default_rng(1)
    draws = x[rng.integers(0, 100, size=(20_000, 100))]
    iqm_draws = iqm_columns(draws.T)
    direct = {
        "iqm": (49.5, *np.percentile(iqm_draws, [2.5, 97.5])),
        "mean": (49.5, *np.percentile(draws.mean(axis=1), [2.5, 97.5])),
    }
    for stat, (value, lo, hi) in direct.items():
        (e,) = est[stat]
        assert e.value == pytest.approx(value)
        assert e.low == pytest.approx(lo, abs=0.6) and e.high == pytest.approx(hi, abs=0.6)
    # the mean's interval is the normal one, mean +- 1.96 sd / sqrt(n)
    half = 1.96 * np.std(x) / 10.0
    (m,) = est["mean"]
    assert m.low == pytest.approx(49.5 - half, rel=0.02) and m.high == pytest.approx(
        49.5 + half, rel=0.02
    )


def test_the_bootstrap_is_stratified_by_training_run() -> None:
    """Each run's episodes are resampled within the run: two runs of constant scores 0 and 1
    always pool to a mean of 0.5 (pooled resampling would spread it)."""
    scores = np.stack([np.zeros(40), np.ones(40)], axis=1)[:, :, None]
    (m,) = interval_estimates({"ppo": scores}, reps=500)["ppo"]["mean"]
    assert (m.value, m.low, m.high) == (0.5, 0.5, 0.5)


def test_intervals_are_reproducible_and_leave_numpys_generator_alone() -> None:
    x = np.random.default_rng(2).normal(size=(30, 2, 3))
    # rliable draws from NumPy's global (legacy) generator
    np.random.seed(123)  # noqa: NPY002
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    a = interval_estimates({"p": x}, reps=300)
    after = np.random.get_state()[1]  # noqa: NPY002
    np.testing.assert_array_equal(before, after)
    assert a == interval_estimates({"p": x}, reps=300)
    with pytest.raises(ValueError, match="finite"):
        interval_estimates({"p": np.full((3, 1, 1), np.nan)}, reps=100)


@pytest.mark.parametrize(
    ("ppo", "ppo_survival", "met", "failed"),
    [
        (Estimate(6.0, 5.0, 7.0), 0.9, True, None),  # 40 % below, apart, survives as much
        (Estimate(7.0, 6.0, 7.9), 0.9, True, None),  # exactly 30 % below
        (Estimate(7.5, 6.5, 7.9), 0.9, False, "rmse_reduction_ok"),  # 25 % below
        (Estimate(6.0, 5.0, 8.5), 0.9, False, "intervals_apart"),  # overlaps [8, 12]
        (Estimate(6.0, 5.0, 7.0), 0.8, False, "survival_ok"),
    ],
)
def test_target_verdict(ppo, ppo_survival, met, failed) -> None:
    v = target_verdict(Estimate(10.0, 8.0, 12.0), ppo, 0.9, ppo_survival)
    assert v["met"] is met
    checks = ("rmse_reduction_ok", "intervals_apart", "survival_ok")
    assert [k for k in checks if not v[k]] == ([failed] if failed else [])
    assert v["rmse_reduction"] == pytest.approx(1.0 - ppo.value / 10.0)
    json.dumps(v)  # JSON-ready
    assert v["status"] == ("PASS" if met else "FAIL")
    line = verdict_line(ENV_ID, {**v, "ppo_row": "PPO (3 seeds)"})
    assert line.startswith(f"{ENV_ID}: target {'PASS' if met else 'FAIL'}")
    assert f"PPO (3 seeds) {ppo.value:.2f} [{ppo.low:.2f}, {ppo.high:.2f}]" in line
    assert "NOT a protocol evaluation" not in line


@pytest.mark.parametrize("dist", ["normal", "lognormal", "bimodal"])
def test_every_interval_contains_its_point_estimate(dist) -> None:
    """The IQM and the mean of the data lie inside their own percentile intervals, for one
    run or three (stratified), on skewed and two-peaked scores too."""
    rng = np.random.default_rng(3)
    shape = (50, 3, 2)
    x = {
        "normal": rng.normal(size=shape),
        "lognormal": rng.lognormal(sigma=1.5, size=shape),
        "bimodal": np.where(rng.random(shape) < 0.2, 90.0, 5.0) + rng.normal(size=shape),
    }[dist]
    est = interval_estimates({"one": x[:, :1], "three": x}, reps=500)
    for name, data in (("one", x[:, :1]), ("three", x)):
        flat = data.reshape(-1, 2)
        for stat, point in (("iqm", iqm_columns(flat)), ("mean", flat.mean(axis=0))):
            for e, p in zip(est[name][stat], point, strict=True):
                assert e.value == pytest.approx(p)
                assert e.low <= e.value <= e.high


def _meta(**rows) -> dict:
    """Row metadata of a task: label -> (group, aggregate, training seeds)."""
    return {
        name: {"group": g, "aggregate": agg, "training_seeds": seeds, "runs": [None] * len(seeds)}
        for name, (g, agg, seeds) in rows.items()
    }


def _estimates(base_rmse: Estimate, ppo_rmse: Estimate, base_surv: float, ppo_surv: float):
    def row(rmse, surv):
        return {
            "pitch_rmse_wingbeat_deg": {"iqm": rmse},
            "survived": {"mean": Estimate(surv, surv, surv)},
        }

    return row(base_rmse, base_surv), row(ppo_rmse, ppo_surv)


def test_the_verdict_judges_the_aggregate_row_and_states_the_protocol() -> None:
    """PPO is judged on its row over all training runs, not on its best seed; fewer than 50
    episodes, fewer than 3 training seeds or seeds used in training are said on the line."""
    from agents.evaluation.run import _verdict

    meta = _meta(
        **{BASELINE: ("baseline", False, [])},
        **{"PPO (3 seeds)": ("PPO", True, [0, 1, 2])},
        **{"PPO seed0": ("PPO", False, [0])},
    )
    base, agg = _estimates(Estimate(10, 9, 11), Estimate(8, 7, 8.5), 0.9, 0.9)
    _, best = _estimates(Estimate(10, 9, 11), Estimate(3, 2, 4), 0.9, 1.0)
    est = {BASELINE: base, "PPO (3 seeds)": agg, "PPO seed0": best}
    v = _verdict(meta, est, episodes=50, overlapping=False)
    assert v["ppo_row"] == "PPO (3 seeds)" and v["status"] == "FAIL"  # seed0 alone would pass
    assert v["protocol"] == []
    v = _verdict(meta, est, episodes=10, overlapping=True)
    line = verdict_line(ENV_ID, v)
    assert "NOT a protocol evaluation: 10 episodes < 50" in line
    assert "some episode seeds were used in training" in line
    assert protocol_shortfalls(50, 2, False) == ["2 training run(s) < 3"]


def test_the_target_is_not_applicable_where_the_baseline_is_not_the_papers() -> None:
    from agents.evaluation.policies import BASELINE_ROLL_LABEL
    from agents.evaluation.run import _verdict

    meta = _meta(**{BASELINE_ROLL_LABEL: ("baseline", False, []), "PPO s": ("PPO", False, [0])})
    base, ppo = _estimates(Estimate(10, 9, 11), Estimate(1, 0.5, 1.5), 0.5, 1.0)
    v = _verdict(meta, {BASELINE_ROLL_LABEL: base, "PPO s": ppo}, 50, False)
    assert v["status"] == "n/a" and "pitch only" in verdict_line("Aerobat/AttitudeHold-v1", v)
    assert _verdict(_meta(**{"PPO s": ("PPO", False, [0])}), {"PPO s": ppo}, 50, False) is None
    # from v2 on the target names eq. 8 plus the roll term: it is judged
    est = {BASELINE_ROLL_LABEL: base, "PPO s": ppo}
    v1 = _verdict(meta, est, 50, False, env_id="Aerobat/AttitudeHold-v1")
    v2 = _verdict(meta, est, 50, False, env_id="Aerobat/AttitudeHold-v2")
    assert (
        v1["status"] == "n/a"
        and v2["status"] == "PASS"
        and v2["baseline_row"] == BASELINE_ROLL_LABEL
    )


# held-out seeds


def test_held_out_seeds_are_disjoint_from_every_seed_train_py_resets_with(
    tmp_path, monkeypatch
) -> None:
    """Record every seed the vector env is reset with while train.py trains a tiny run and
    then resumes it: all are in the run's training_seeds(), none is a default evaluation
    seed; a resume that starts at step 990 is reconstructed from its session seed."""
    from conftest import TINY_HYPERPARAMS, signals_kept

    from aerobat_gym.envs.vector import AerobatVectorEnv
    from agents.evaluation.policies import RunPolicy, training_seeds
    from train import main as train

    seen: set[int] = set()
    reset = AerobatVectorEnv.reset

    def recording(self, *, seed=None, options=None):
        for s in [seed] if isinstance(seed, int) else seed or []:
            if s is not None:
                seen.add(int(s))
        return reset(self, seed=seed, options=options)

    monkeypatch.setattr(AerobatVectorEnv, "reset", recording)
    hp = tmp_path / "tiny.yml"
    hp.write_text(TINY_HYPERPARAMS)
    argv = ["--no-progress", "--checkpoint-freq", "0"]
    new = ["--env", ENV_ID, "--seed", "7", "--hyperparams", str(hp), "--name", "r"]
    with signals_kept():
        assert train([*new, "--runs-dir", str(tmp_path), *argv]) == 0
    run = tmp_path / ENV_ID.replace("/", "_") / "r"
    first = set(seen)
    gc.collect()  # the finished session (its signal handlers are gone) and its run lock
    with signals_kept():
        assert train(["--resume", str(run), "--timesteps", "128", *argv]) == 0
    assert first and seen > first  # the resume reset with new seeds
    used = RunPolicy(run).training_seeds()
    assert seen <= used and not used & set(DEFAULT_SEEDS)
    config = {"seed": 2, "hyperparams": {"n_envs": 16}}  # the shipped runs' settings
    assert not training_seeds(config, None) & set(DEFAULT_SEEDS)
    from agents.training import session_seed

    late = {"num_timesteps": 1200, "steps_this_session": 210, "history": []}
    resumed = session_seed(2, 990)
    assert resumed != 2 + 990 and 0 <= resumed < 2**32  # drawn, not the run's seed + start
    assert {resumed + i for i in range(16)} <= training_seeds(config, late)


# the evaluation end to end


@pytest.fixture(scope="module")
def shipped_eval(tmp_path_factory, tiny_agents):
    """``evaluate.py --all-shipped`` on the tiny agents, 3 episodes: (folder, stdout)."""
    from evaluate import main

    out = tmp_path_factory.mktemp("eval") / "out"
    argv = ["--all-shipped", "--agents-dir", str(tiny_agents), "--episodes", "3", "--out"]
    stdout = _capture(lambda: main([*argv, str(out), *FAST]))
    return out, stdout


def _capture(fn) -> str:
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert fn() == 0
    return buf.getvalue()


def test_shipped_evaluation_writes_every_file_and_metric(shipped_eval, tiny_agents) -> None:
    out, stdout = shipped_eval
    for f in (
        "episodes.csv",
        "episodes.json",
        "report.json",
        "report.md",
        "intervals_PitchHold-v1.png",
        "pitch_PitchHold-v1.png",
    ):
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    with open(out / "episodes.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 * 3  # the baseline and three seeds, three episodes each
    assert {r["seed"] for r in rows} == {"1000", "1001", "1002"}  # --episodes 3
    for r in rows:
        for key, _, _ in METRICS:
            assert r[key] != "", (r["policy"], key)
        assert math.isfinite(float(r["pitch_rmse_wingbeat_deg"]))
        assert float(r["pitch_rmse_deg"]) >= 0 and 0 <= float(r["fdc_effort"]) <= 1
    assert json.loads((out / "episodes.json").read_text())[0].keys() == rows[0].keys()
    report = json.loads((out / "report.json").read_text())
    assert report["seeds"] == [1000, 1001, 1002] and report["bootstrap"]["reps"] == 200
    assert set(report["definitions"]) == {key for key, _, _ in METRICS}
    assert "1000-1049" in report["held_out"] and "PASS" in report["verdict_rule"]
    task = report["tasks"][ENV_ID]
    best = json.loads((tiny_agents / "PitchHold-v1" / "shipped.json").read_text())["best"]
    assert list(task["rows"]) == [
        BASELINE,
        "PPO (3 seeds)",
        *(f"PPO seed{k}" + (" (shipped)" if f"seed{k}" == best else "") for k in range(3)),
    ]
    agg = task["rows"]["PPO (3 seeds)"]
    assert agg["aggregate"] and agg["episodes"] == 9 and agg["training_seeds"] == [0, 1, 2]
    for row in task["rows"].values():
        for key, _, _ in METRICS:
            for stat in ("iqm", "mean"):
                e = row["metrics"][key][stat]
                assert e["ci"][0] <= e["value"] <= e["ci"][1], (key, stat)
    target = task["target"]
    assert target["status"] in ("PASS", "FAIL") and target["ppo_row"] == "PPO (3 seeds)"
    assert target["protocol"] == ["3 episodes < 50"] and task["not_held_out"] == {}
    assert target["line"] in stdout and target["line"] in (out / "report.md").read_text()
    assert "NOT a protocol evaluation: 3 episodes < 50" in target["line"]
    table = (out / "report.md").read_text()
    for _, label, _ in TABLE_METRICS:
        assert label in table
    assert "| PPO (3 seeds) |" in stdout and "IQM [95 % CI]" in stdout


def test_the_tables_are_made_again_from_a_finished_evaluation(shipped_eval, capsys) -> None:
    """markdown_table of the folder, of report.json or of its dict is what evaluate.py
    printed and what report.md holds; the module's command line prints it too."""
    from agents.evaluation.report import main, markdown_table

    out, stdout = shipped_eval
    table = markdown_table(out)
    assert table == markdown_table(out / "report.json")
    assert table == markdown_table(json.loads((out / "report.json").read_text()))
    assert table in stdout and (out / "report.md").read_text().startswith(
        "# Evaluation\n\n" + table
    )
    assert table == markdown_table(out, ENV_ID)
    lines = table.splitlines()
    assert lines[2].startswith("| policy | return | pitch RMSE, wingbeat mean (deg) |")
    assert lines[4].startswith(f"| {BASELINE} | ") and lines[-1].startswith(f"{ENV_ID}: target")
    # every cell is "value [low, high]" with low <= value <= high
    for cell in lines[4].split(" | ")[1:]:
        nums = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", cell)]
        assert len(nums) == 3 and nums[1] <= nums[0] <= nums[2], cell
    with pytest.raises(ValueError, match="was not evaluated"):
        markdown_table(out, "Aerobat/PitchTrack-v1")
    with pytest.raises(ValueError, match=r"cannot read evaluation report .*nope.*missing"):
        markdown_table(out / "nope")
    assert main([str(out), "--stat", "mean"]) == 0
    assert "mean [95 % CI]" in capsys.readouterr().out
    assert main([str(out / "nope")]) == 2 and "error:" in capsys.readouterr().err


def test_one_shipped_task_and_the_run_and_episodes_options(tmp_path, capsys, tiny_agents):
    """--shipped --env reads that task's shipped.json; --run is --runs (repeatable);
    --episodes N is seeds 1000 to 999 + N and excludes --seeds."""
    argv = ["--shipped", "--env", ENV_ID, "--agents-dir", str(tiny_agents), "--episodes", "1"]
    code, _, err = run_main([*argv, "--out", str(tmp_path / "a"), *FAST], capsys)
    assert code == 0, err
    report = json.loads((tmp_path / "a" / "report.json").read_text())
    assert list(report["tasks"]) == [ENV_ID] and report["seeds"] == [1000]
    runs = [str(tiny_agents / "PitchHold-v1" / f"seed{k}") for k in (0, 1)]
    argv = ["--env", ENV_ID, "--run", runs[0], "--run", runs[1], "--seeds", "1001"]
    code, _, err = run_main([*argv, "--out", str(tmp_path / "b"), *FAST], capsys)
    assert code == 0, err
    rows = json.loads((tmp_path / "b" / "report.json").read_text())["tasks"][ENV_ID]["rows"]
    assert list(rows) == ["PPO (2 seeds)", "PPO seed0", "PPO seed1"]
    for bad, says in (
        (["--env", ENV_ID, "--baseline", "--seeds", "1", "--episodes", "2"], "exclude each other"),
        (["--env", ENV_ID, "--baseline", "--episodes", "0"], r"valid: an integer in \[1, 10000\]"),
        (["--all-shipped", "--env", ENV_ID], "--all-shipped evaluates every task"),
    ):
        code, _, err = run_main([*bad, "--out", str(tmp_path / "c")], capsys)
        assert code == 2 and re.search(says, err), err
        assert not (tmp_path / "c").exists()


def test_the_baseline_on_attitudehold_is_labelled_as_ours(tmp_path, capsys) -> None:
    from agents.evaluation.policies import BASELINE_ROLL_LABEL

    argv = ["--env", "Aerobat/AttitudeHold-v1", "--baseline", "--episodes", "1"]
    code, _, err = run_main([*argv, "--out", str(tmp_path / "o"), *FAST], capsys)
    assert code == 0, err
    task = json.loads((tmp_path / "o" / "report.json").read_text())["tasks"]
    assert list(task["Aerobat/AttitudeHold-v1"]["rows"]) == [BASELINE_ROLL_LABEL]


def test_the_training_callback_measures_episodes_as_the_evaluation_does() -> None:
    """The callback's wingbeat-mean pitch RMSE (whole episode and settled window) and survival
    (agents/callbacks.py) equal
    evaluate.py's for the same episodes, a terminated one included (GustRejection's
    second episode from seed 1000 ends early under the baseline)."""
    import gymnasium as gym
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.baseline import BaselinePolicy
    from agents.callbacks import PitchEpisodes
    from agents.evaluation.episodes import run_episode
    from agents.vec_env import AerobatSB3VecEnv

    env_id = "Aerobat/GustRejection-v1"
    venv = VecMonitor(AerobatSB3VecEnv(env_id, num_envs=1))
    env = gym.make(env_id)
    policy = BaselinePolicy.for_env(env)
    venv.seed(1000)
    cb = PitchEpisodes(venv)
    evaluate_policy(policy, venv, n_eval_episodes=2, deterministic=True, callback=cb)
    rows = [run_episode(env, policy, seed).row for seed in (1000, None)]
    venv.close()
    env.close()
    assert cb.survived == [r["survived"] for r in rows] and not all(cb.survived)
    np.testing.assert_allclose(
        np.degrees(cb.rmse), [r["pitch_rmse_wingbeat_deg"] for r in rows], rtol=1e-12
    )
    np.testing.assert_allclose(
        np.degrees(cb.rmse_settled), [r["pitch_rmse_settled_deg"] for r in rows], rtol=1e-12
    )


def test_a_run_evaluated_on_its_training_seeds_is_not_held_out(tmp_path, capsys, tiny_run):
    argv = ["--env", ENV_ID, "--runs", str(tiny_run), "--seeds", "1-2", "--out"]
    code, stdout, err = run_main([*argv, str(tmp_path / "out"), *FAST], capsys)
    assert code == 0, err
    # seed 0 with 2 robots: training reset with seeds 0 and 1
    assert f"note: seeds 1 reset {tiny_run}'s training or its evaluations" in stdout


def test_evaluations_never_share_a_folder(tmp_path, monkeypatch) -> None:
    import time

    from agents.evaluation.run import claim_output

    monkeypatch.setattr(time, "strftime", lambda fmt: "20300101-000000")
    got = [claim_output(None, "eval", tmp_path) for _ in range(3)]
    assert [p.name for p in got] == [
        "eval-20300101-000000",
        "eval-20300101-000000-1",
        "eval-20300101-000000-2",
    ]


def _agents_copy(tiny_agents: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(tiny_agents, tmp_path / "agents"))


@pytest.mark.parametrize(
    ("edit", "says"),
    [
        (lambda d: d.update(format="x"), "format is not 'aerobat_gym.shipped.v1'"),
        (lambda d: d.update(best="seed7"), r"best = 'seed7'; valid: one of \['seed0'"),
        (lambda d: d.update(runs=["../seed0"]), "valid: a non-empty list of distinct folder"),
        (lambda d: d.update(runs=["seed0", "seed0"], best="seed0"), "distinct folder names"),
        (lambda d: d.update(runs=["seed9"], best="seed9"), "seed9 is not a run folder"),
        (lambda d: d.update(env_id="Aerobat/GustRejection-v1"), "was trained on Aerobat/Pitch"),
        (lambda d: d.update(env_id="Aerobat/Nope-v1"), "was trained on"),
    ],
)
def test_bad_shipped_json_gives_one_clear_error(tmp_path, capsys, tiny_agents, edit, says):
    agents = _agents_copy(tiny_agents, tmp_path)
    path = agents / "PitchHold-v1" / "shipped.json"
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    out = tmp_path / "out"
    code, _, err = run_main(["--shipped", "--agents-dir", str(agents), "--out", str(out)], capsys)
    lines = [ln for ln in err.splitlines() if "error:" in ln]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert re.search(says, lines[0]), lines[0]
    assert not out.exists()


def test_no_shipped_agents_is_a_clear_error(tmp_path, capsys) -> None:
    (tmp_path / "agents" / "PitchHold-v0").mkdir(parents=True)  # a stale folder: skipped
    argv = ["--shipped", "--agents-dir", str(tmp_path / "agents"), "--out", str(tmp_path / "o")]
    code, _, err = run_main(argv, capsys)
    assert code == 2 and "error: no shipped agents in" in err and "shipped.json" in err
    assert not (tmp_path / "o").exists()


def test_write_shipped_chooses_by_the_training_evaluations(tmp_path, tiny_agents) -> None:
    from agents.evaluation.shipped import main, read_shipped, training_score

    agents = _agents_copy(tiny_agents, tmp_path)
    task = agents / "PitchHold-v1"
    (task / "shipped.json").unlink()
    assert main([str(task)]) == 0
    shipped = read_shipped(task)
    scores = {r.name: training_score(r) for r in shipped.runs}
    assert shipped.best == max(scores, key=scores.get)
    assert [r.name for r in shipped.runs] == ["seed0", "seed1", "seed2"]
    assert main([str(task), "--best", "seed2"]) == 0 and read_shipped(task).best == "seed2"
    assert main([str(task), "--best", "seed5"]) == 2


# the README's command


def _readme_evaluate_command() -> str:
    section = (ROOT / "README.md").read_text().split("## Train your own", 1)[1]
    return next(ln for ln in section.splitlines() if "evaluate.py" in ln)


@pytest.mark.slow
def test_readme_evaluate_command_as_written(tmp_path, tiny_agents) -> None:
    """The README's line, unchanged, run by the shell in a copy of the scripts with the three
    tiny runs under runs/ (where train.py puts them): default seeds, default bootstrap."""
    line = _readme_evaluate_command()
    argv = shlex.split(line)
    assert argv[:2] == [".venv/bin/python", "evaluate.py"] and "--seeds" not in argv
    repo = tmp_path / "repo"
    repo.mkdir()
    shutil.copy(ROOT / "evaluate.py", repo / "evaluate.py")
    shutil.copytree(
        ROOT / "agents", repo / "agents", ignore=shutil.ignore_patterns("__pycache__", "trained")
    )
    runs = repo / "runs" / ENV_ID.replace("/", "_")
    shutil.copytree(tiny_agents / "PitchHold-v1", runs, ignore=shutil.ignore_patterns("*.json"))
    venv_python = Path(sys.prefix) / "bin" / "python"
    if venv_python.exists():
        (repo / ".venv").symlink_to(sys.prefix)
    else:  # not in a venv: the only other change, the interpreter's path
        line = line.replace(".venv/bin/python", shlex.quote(sys.executable), 1)
    env = {**os.environ, "PYTHONPATH": ""}
    r = subprocess.run(
        ["bash", "-c", line], cwd=repo, capture_output=True, text=True, timeout=900, env=env
    )
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    (out,) = (repo / "results").iterdir()
    report = json.loads((out / "report.json").read_text())
    assert report["seeds"] == list(range(1000, 1050))
    rows = report["tasks"][ENV_ID]["rows"]
    assert "PPO (3 seeds)" in rows and rows["PPO (3 seeds)"]["episodes"] == 150
    assert "target" in r.stdout and (out / "intervals_PitchHold-v1.png").is_file()


def test_video_option_writes_the_episode_in_real_time(tmp_path, capsys) -> None:
    """--video: one file per policy that plays for the episode's simulated duration (the
    first seed's), within one frame."""
    pytest.importorskip("imageio_ffmpeg")
    from agents.evaluation.video import frame_stride, video_duration

    argv = ["--env", ENV_ID, "--baseline", "--episodes", "1", "--video"]
    code, _, err = run_main([*argv, "--out", str(tmp_path / "o"), *FAST], capsys)
    assert code == 0, err
    (video,) = (tmp_path / "o").glob("video_*")
    assert video.name == "video_PitchHold-v1_baseline__paper_eq__8_.mp4"
    episode = json.loads((tmp_path / "o" / "episodes.json").read_text())[0]
    _, fps = frame_stride(50.0)
    assert abs(video_duration(video) - episode["duration_s"]) <= 1.0 / fps + 1e-9
