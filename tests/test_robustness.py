"""evaluate.py --physics and agents.evaluation.robustness: each held-out physics condition's env
has the stated physics, bad names and runs that already randomize are refused, the default
output is the nominal evaluation's, and the combined table renders from robustness.json alone.
The CLI runs on the tiny trained runs of tests/conftest.py, never on agents/trained/."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import re
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from conftest import run_main

import aerobat_gym  # noqa: F401
from agents.errors import ConfigError
from agents.evaluation import robustness as rb
from agents.evaluation.policies import BASELINE_LABEL

ENV_ID = "Aerobat/PitchHold-v1"
FAST = ["--no-progress", "--bootstrap-reps", "200"]
DR_SCALES = ("spring_scale", "damper_scale", "aero_scale", "fdc_bandwidth_scale")
MASSES = ("mass_scale_body", "mass_scale_humerus", "mass_scale_radius")


def _env(name: str, env_id: str = ENV_ID, **own):
    return gym.make(env_id, **rb.condition_kwargs(name, env_id, own, "test"))


# the conditions' physics


def test_the_mass_condition_draws_masses_within_ten_percent_and_nothing_else() -> None:
    env = _env("mass")
    draws = []
    for seed in range(8):
        _, info = env.reset(seed=seed)
        draws += [info[f"dr_{k}"] for k in MASSES]
        for k in DR_SCALES:
            assert info[f"dr_{k}"] == 1.0, k
        assert info["dr_wind_speed"] == 0.0 and np.all(info["wind"] == 0.0)
    env.close()
    assert all(0.9 <= d <= 1.1 for d in draws)
    assert np.std(draws) > 0.02  # really drawn, not all nominal (uniform: std 0.058)


@pytest.mark.parametrize("env_id", [ENV_ID, "Aerobat/PitchHold-v2"])
def test_the_scales_a_condition_leaves_at_one_give_the_nominal_robot(env_id) -> None:
    """Domain randomization with every scale at 1 and no wind rebuilds the robot's parameters
    (a randomized robot keeps the base KS plane): the simulator's packed masses, gains,
    geometry and aerodynamics are the nominal ones, bit for bit."""
    clean, drawn = gym.make(env_id), gym.make(env_id, domain_randomization=rb._only())
    clean.reset(seed=1000)
    drawn.reset(seed=1000)
    a, b = clean.unwrapped.sim, drawn.unwrapped.sim
    for name in ("_mp", "_kin", "_g", "_aero_el"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    clean.close()
    drawn.close()


def test_the_bandwidth_condition_scales_the_fdc_gains_by_its_square(monkeypatch) -> None:
    env = _env("fdc_bandwidth")
    base = env.unwrapped
    given = []
    sim = base.sim
    original = sim.set_robot_params
    monkeypatch.setattr(sim, "set_robot_params", lambda i, p: (given.append(p), original(i, p)))
    _, info = env.reset(seed=3)
    env.close()
    assert info["dr_fdc_bandwidth_scale"] == 0.7
    assert all(info[f"dr_{k}"] == 1.0 for k in MASSES + DR_SCALES[:3])
    (p,) = given
    assert p.fdc.kp == pytest.approx(0.49 * sim.params.fdc.kp, rel=1e-12)
    assert p.fdc.kd == pytest.approx(0.7 * sim.params.fdc.kd, rel=1e-12)
    assert p.mass.body_mass == pytest.approx(sim.params.mass.body_mass, rel=1e-12)


def test_the_sensor_noise_condition_changes_the_observation_not_the_state() -> None:
    noisy, clean = _env("sensor_noise"), _env("nominal")
    assert noisy.unwrapped.task.sensor_noise == rb.CONDITIONS["sensor_noise"]["sensor_noise"]
    obs_n, info_n = noisy.reset(seed=5)
    obs_c, info_c = clean.reset(seed=5)
    assert info_n["pitch"] == info_c["pitch"]  # the same start: noise is drawn after it
    assert np.abs(obs_n - obs_c).max() > 1e-4
    a = np.zeros(noisy.action_space.shape)
    obs_n, *_ = noisy.step(a)
    obs_c, *_ = clean.step(a)
    assert np.abs(obs_n - obs_c).max() > 1e-4
    noisy.close()
    clean.close()


@pytest.mark.parametrize("env_id", [ENV_ID, "Aerobat/PitchHold-v2"])
def test_the_wind_condition_blows_one_metre_per_second(env_id) -> None:
    """|v| = 1 m/s horizontal; on the longitudinal v2 task head or tail wind only."""
    env = _env("wind", env_id)
    headings = []
    for seed in range(6):
        _, info = env.reset(seed=seed)
        w = np.asarray(info["wind"], dtype=float).reshape(3)
        assert math.hypot(*w) == pytest.approx(1.0, rel=1e-12) and w[2] == 0.0
        assert info["dr_wind_speed"] == 1.0 and info["dr_mass_scale_body"] == 1.0
        headings.append(math.atan2(w[1], w[0]))
        if env.unwrapped.task.longitudinal:
            assert w[1] == 0.0 and abs(w[0]) == 1.0
    env.close()
    assert np.ptp(headings) > 0.5  # the direction is drawn


def test_nominal_leaves_the_env_arguments_alone() -> None:
    own = {"episode_seconds": 2.0}
    assert rb.condition_kwargs("nominal", ENV_ID, own, "x") == own
    assert rb.condition_kwargs("mass", ENV_ID, own, "x")["episode_seconds"] == 2.0


# refusals


def test_unknown_condition_names_are_refused_naming_the_valid_ones(tmp_path, capsys) -> None:
    with pytest.raises(ValueError, match=r"\['heavy'\]; valid: \['nominal', 'mass', "):
        rb.parse_conditions(["mass", "heavy"])
    assert rb.parse_conditions(["wind", "mass", "wind"]) == ["mass", "wind"]
    assert rb.parse_conditions(["all"]) == list(rb.CONDITIONS)
    argv = ["--env", ENV_ID, "--baseline", "--physics", "heavy", "--out", str(tmp_path / "o")]
    code, _, err = run_main(argv, capsys)
    assert code == 2 and "heavy" in err and "fdc_bandwidth" in err and "all" in err
    assert not (tmp_path / "o").exists()


def test_the_help_names_every_condition(capsys) -> None:
    code, out, _ = run_main(["--help"], capsys)
    assert code == 0
    text = " ".join(out.split())
    for name in [*rb.CONDITIONS, rb.ALL]:
        assert name in text


@pytest.mark.parametrize("feature", [{"domain_randomization": True}, {"sensor_noise": {}}])
def test_a_run_that_already_has_the_feature_is_refused(tmp_path, capsys, tiny_run, feature):
    run = Path(shutil.copytree(tiny_run, tmp_path / "run"))
    config = yaml.safe_load((run / "config.yaml").read_text())
    config["hyperparams"]["env_kwargs"] = {**(config["hyperparams"].get("env_kwargs") or {}),
                                           **feature}  # fmt: skip
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    (arg,) = feature
    cond = "mass" if arg == "domain_randomization" else "sensor_noise"
    argv = ["--env", ENV_ID, "--baseline", "--runs", str(run), "--episodes", "1", "--out"]
    code, _, err = run_main(
        [*argv, str(tmp_path / "o"), "--physics", "nominal", cond, *FAST], capsys
    )
    assert code == 2, err
    assert f"{run}/config.yaml: env_kwargs set {arg}" in err and "not be held out" in err
    assert not (tmp_path / "o").exists()
    # the other conditions do not touch it
    other = "sensor_noise" if cond == "mass" else "wind"
    assert rb.condition_kwargs(other, ENV_ID, feature, "x")[arg] == feature[arg]


def test_a_task_whose_preset_has_the_feature_is_refused(monkeypatch) -> None:
    from aerobat_gym.envs.config import DomainRandomization

    monkeypatch.setattr(
        rb, "_task_features", lambda *_: {"domain_randomization": DomainRandomization(),
                                          "sensor_noise": None}
    )  # fmt: skip
    with pytest.raises(ConfigError, match=r"already has domain_randomization.*not be held out"):
        rb.condition_kwargs("wind", ENV_ID, {}, "the baseline")
    assert "sensor_noise" in rb.condition_kwargs("sensor_noise", ENV_ID, {}, "the baseline")


def test_a_condition_the_training_covered_is_refused_and_others_are_held_out(
    tmp_path, capsys, tiny_run
) -> None:
    """A run's ``train_env_kwargs`` decide what is held out: the same sensor noise, or draws
    each inside the training's ranges, are refused (naming both); noise of another size and
    draws outside the training's ranges are held out."""
    from aerobat_gym.envs.config import SensorNoise

    trained = {
        "sensor_noise": {"attitude": 0.03},
        "domain_randomization": {"mass_scale": [1.0, 1.0], "wind_speed": [0.0, 0.5],
                                 "fdc_bandwidth_scale": [0.8, 1.0]},
    }  # fmt: skip
    for name in ("nominal", "mass", "fdc_bandwidth", "sensor_noise", "wind"):
        rb.check_held_out(name, ENV_ID, {}, trained, "x")  # none of them was trained on
    for cover, name in (
        ({"sensor_noise": {}}, "sensor_noise"),  # SensorNoise() itself
        ({"domain_randomization": {"mass_scale": [0.85, 1.15]}}, "mass"),
        ({"domain_randomization": {"fdc_bandwidth_scale": [0.6, 1.0]}}, "fdc_bandwidth"),
        ({"domain_randomization": {"wind_speed": [0.0, 1.0]}}, "wind"),
    ):
        with pytest.raises(ConfigError, match=rf"trained on .* covers the '{name}' .*not held"):
            rb.check_held_out(name, ENV_ID, {}, cover, "runs/x/config.yaml")
    # a range that only overlaps the condition's is held out
    rb.check_held_out("mass", ENV_ID, {}, {"domain_randomization": {"mass_scale": [0.95, 1.05]}},
                      "x")  # fmt: skip
    assert SensorNoise(attitude=0.03) != SensorNoise()
    # through evaluate.py: the run's config names what it trained on, and the command refuses
    run = Path(shutil.copytree(tiny_run, tmp_path / "run"))
    config = yaml.safe_load((run / "config.yaml").read_text())
    config["hyperparams"]["train_env_kwargs"] = {"sensor_noise": {}}
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    argv = ["--env", ENV_ID, "--baseline", "--runs", str(run), "--episodes", "1", "--out"]
    code, _, err = run_main([*argv, str(tmp_path / "o"), "--physics", "sensor_noise", *FAST],
                            capsys)  # fmt: skip
    assert code == 2 and f"{run}/config.yaml: the policy trained on sensor_noise" in err, err
    assert not (tmp_path / "o").exists()
    code, _, err = run_main([*argv, str(tmp_path / "o"), "--physics", "wind", *FAST], capsys)
    assert code == 0, err
    data = json.loads((tmp_path / "o" / "robustness.json").read_text())
    assert data["tasks"][ENV_ID]["ppo_trained_on"] == {"run": {"sensor_noise": {}}}
    assert (
        'PPO trained with train_env_kwargs `{"sensor_noise": {}}` (every run).'
        in (tmp_path / "o" / "robustness.md").read_text()
    )


# the evaluation


def _capture(fn) -> str:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert fn() == 0
    return buf.getvalue()


@pytest.fixture(scope="module")
def physics_eval(tmp_path_factory, tiny_agents):
    """``evaluate.py --all-shipped --physics all`` and the same without --physics, 2 episodes:
    (robustness folder, its stdout, default folder)."""
    from evaluate import main

    root = tmp_path_factory.mktemp("physics")
    argv = ["--all-shipped", "--agents-dir", str(tiny_agents), "--episodes", "2", *FAST]
    stdout = _capture(lambda: main([*argv, "--physics", "all", "--out", str(root / "rob")]))
    _capture(lambda: main([*argv, "--out", str(root / "plain")]))
    return root / "rob", stdout, root / "plain"


def test_the_default_is_the_nominal_evaluation_alone(physics_eval) -> None:
    """Without --physics: no subfolder, no robustness files, and the episodes and report of
    --physics's nominal subfolder (only the command and the physics setting differ)."""
    rob, _, plain = physics_eval
    assert sorted(p.name for p in plain.iterdir()) == [
        "episodes.csv", "episodes.json", "intervals_PitchHold-v1.png", "pitch_PitchHold-v1.png",
        "report.json", "report.md",
    ]  # fmt: skip
    nominal = rob / "nominal"
    assert (plain / "episodes.csv").read_bytes() == (nominal / "episodes.csv").read_bytes()
    a = json.loads((plain / "report.json").read_text())
    b = json.loads((nominal / "report.json").read_text())
    assert "physics" not in a and b.pop("physics") == {"name": "nominal", "env_kwargs": {}}
    assert a.pop("command") != b.pop("command")
    assert a == b
    assert (plain / "report.md").read_bytes() == (nominal / "report.md").read_bytes()


def test_every_condition_is_evaluated_into_its_folder(physics_eval) -> None:
    rob, stdout, _ = physics_eval
    assert sorted(p.name for p in rob.iterdir()) == sorted(
        [*rb.CONDITIONS, "robustness.json", "robustness.md"]
    )
    csvs = {}
    for c in rb.CONDITIONS:
        report = json.loads((rob / c / "report.json").read_text())
        assert report["physics"] == {"name": c, "env_kwargs": rb.condition_json(c)}
        assert report["seeds"] == [1000, 1001]  # the same held-out seeds
        assert f"physics {c}: {rb.DESCRIPTIONS[c]}" in stdout
        with open(rob / c / "episodes.csv", newline="") as fh:
            csvs[c] = [(r["policy"], r["seed"], r["pitch_rmse_deg"]) for r in csv.DictReader(fh)]
    # the same episodes, other physics: different pitch errors
    assert [r[:2] for r in csvs["mass"]] == [r[:2] for r in csvs["nominal"]]
    for c in ("mass", "fdc_bandwidth", "sensor_noise", "wind"):
        assert csvs[c] != csvs["nominal"], c


def test_the_combined_table_renders_from_robustness_json_alone(physics_eval, capsys) -> None:
    rob, stdout, _ = physics_eval
    data = json.loads((rob / "robustness.json").read_text())
    table = rb.markdown_robustness(data)
    assert table == rb.markdown_robustness(rob) == rb.markdown_robustness(rob / "robustness.json")
    assert (rob / "robustness.md").read_text() == "# Held-out physics (robustness)\n\n" + table
    assert table in stdout
    task = data["tasks"][ENV_ID]
    assert task["baseline_row"] == BASELINE_LABEL and task["ppo_row"] == "PPO (3 seeds)"
    assert task["metric"] == "pitch_rmse_wingbeat_deg"  # a v1 task: the whole episode
    lines = table.splitlines()
    header = lines.index(next(line for line in lines if line.startswith("| physics |")))
    rows = lines[header + 2 : header + 2 + len(rb.CONDITIONS)]
    assert [r.split(" | ")[0].lstrip("| ") for r in rows] == list(rb.CONDITIONS)
    for cond, row in zip(rb.CONDITIONS, rows, strict=True):
        # the numbers are those of the condition's own report.json
        report = json.loads((rob / cond / "report.json").read_text())
        b = report["tasks"][ENV_ID]["rows"][BASELINE_LABEL]["metrics"]
        p = report["tasks"][ENV_ID]["rows"]["PPO (3 seeds)"]["metrics"]
        b_rmse, p_rmse = (x["pitch_rmse_wingbeat_deg"]["iqm"]["value"] for x in (b, p))
        cells = row.strip("| ").split(" | ")
        assert cells[1].startswith(f"{b_rmse:.2f} [") and cells[3].startswith(f"{p_rmse:.2f} [")
        assert cells[5] == f"{100 * (p_rmse / b_rmse - 1):+.0f} %"
        v = task["conditions"][cond]["verdict"]
        assert v["required_reduction"] == rb.ROBUST_REDUCTION == 0.15
        assert v["met"] == (
            1 - p_rmse / b_rmse >= 0.15
            and v["ppo_rmse_deg"]["ci"][1] < v["baseline_rmse_deg"]["ci"][0]
            and p["survived"]["mean"]["value"] >= b["survived"]["mean"]["value"]
        )
    verdict = task["verdict"]
    assert verdict["line"] in table and "NOT a protocol evaluation: 2 episodes < 50" in table
    assert verdict["failing"] == [
        c for c in rb.CONDITIONS if not task["conditions"][c]["verdict"]["met"]
    ]
    assert rb.main([str(rob)]) == 0 and capsys.readouterr().out == table
    # a condition's own report is an evaluation report, not the combined one
    assert rb.main([str(rob / "nominal" / "report.json")]) == 2
    assert "not a robustness report" in capsys.readouterr().err
    assert rb.main([str(rob / "nominal")]) == 2 and "missing" in capsys.readouterr().err


# the verdict rule on synthetic numbers


def _report(
    conds: dict[str, tuple[float, float, float, float]], env_id=ENV_ID, base=BASELINE_LABEL
):
    """Per condition (baseline RMSE, PPO RMSE, baseline survival, PPO survival) as a report
    with intervals +-0.1 deg around each RMSE."""

    def row(group, aggregate, rmse, surv, seeds):
        m = {"iqm": {"value": rmse, "ci": [rmse - 0.1, rmse + 0.1]}}
        metrics = {"pitch_rmse_wingbeat_deg": m, "pitch_rmse_settled_deg": m,
                   "survived": {"mean": {"value": surv, "ci": [surv, surv]}}}  # fmt: skip
        return {"group": group, "aggregate": aggregate, "training_seeds": seeds, "metrics": metrics}

    out = {}
    for c, (br, pr, bs, ps) in conds.items():
        rows = {
            base: row("baseline", False, br, bs, []),
            "PPO (3 seeds)": row("PPO", True, pr, ps, [0, 1, 2]),
            "PPO seed0": row("PPO", False, 99.0, 0.0, [0]),
        }
        out[c] = {"seeds": list(range(50)), "episodes_per_policy": 50,
                  "tasks": {env_id: {"rows": rows, "not_held_out": {}}}}  # fmt: skip
    return out


def test_the_verdict_passes_only_when_every_condition_does() -> None:
    ok = (10.0, 8.5, 1.0, 1.0)  # exactly 15 % below
    rep = rb.robustness_report(_report({"nominal": ok, "mass": ok}))
    v = rep["tasks"][ENV_ID]["verdict"]
    assert v["status"] == "PASS" and v["failing"] == [] and v["protocol"] == []
    assert rep["tasks"][ENV_ID]["conditions"]["mass"]["change"] == pytest.approx(-0.15)
    rep = rb.robustness_report(
        _report({"nominal": ok, "mass": (10.0, 8.6, 1.0, 1.0), "wind": (10.0, 5.0, 1.0, 0.9),
                 "sensor_noise": (10.0, 8.0, 1.0, 1.0), "fdc_bandwidth": (1.0, 0.85, 1, 1)})
    )  # fmt: skip
    v = rep["tasks"][ENV_ID]["verdict"]
    assert v["status"] == "FAIL" and v["failing"] == ["mass", "wind", "fdc_bandwidth"]
    assert "fails on mass (RMSE cut below 15%), wind (lower survival)" in v["line"]
    assert "fdc_bandwidth (intervals overlap)" in v["line"]  # 0.85 + 0.1 > 1.0 - 0.1
    table = rb.markdown_robustness(rep)
    assert "| mass | 10.00 [9.90, 10.10] | 100 % [100, 100] | 8.60 [8.50, 8.70] |" in table
    assert re.search(r"- Aerobat/PitchHold-v1 \[wind\]: target FAIL \(lower survival\)", table)


def test_the_verdict_is_na_without_the_papers_controller_and_settled_on_v2() -> None:
    from agents.evaluation.policies import BASELINE_ROLL_LABEL

    conds = {"nominal": (10.0, 5.0, 1.0, 1.0)}
    rep = rb.robustness_report(_report(conds, "Aerobat/AttitudeHold-v1", BASELINE_ROLL_LABEL))
    assert rep["tasks"]["Aerobat/AttitudeHold-v1"]["verdict"]["status"] == "n/a"
    rep = rb.robustness_report(_report(conds, "Aerobat/PitchHold-v2"))
    task = rep["tasks"]["Aerobat/PitchHold-v2"]
    assert task["metric"] == "pitch_rmse_settled_deg" and task["verdict"]["status"] == "PASS"
    assert "settled-window wingbeat-mean pitch RMSE" in rb.markdown_robustness(rep)
