"""The FDC sensitivity study (paper Fig. 2D): physics properties of its result and its CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aerobat_gym.params import FDC_NAMES, MODELS, AerobatParams
from aerobat_gym.studies.sensitivity import (
    DEFAULT_MODEL,
    EXIT_REFUSED,
    OUTPUT_FILES,
    build_parser,
    main,
    run_sensitivity,
)

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def result():
    return run_sensitivity(num_levels=3, num_points=90)


def test_sweeps_span_the_verified_range(result) -> None:
    p = AerobatParams()
    for i, fdc in enumerate(FDC_NAMES):
        sweep = result.sweeps[fdc]
        assert len(sweep) == 3
        assert sweep[0].fdc_lengths[i] == pytest.approx(p.fdc_min[i], abs=1e-15)
        assert sweep[-1].fdc_lengths[i] == pytest.approx(p.fdc_max[i], abs=1e-15)
        others = np.delete(np.array(p.linkage.fdc_nominal), i)
        for lv in sweep:
            np.testing.assert_array_equal(np.delete(lv.fdc_lengths, i), others)


@pytest.mark.parametrize("fdc", ["L5a", "L5b"])
def test_rocker_fdcs_move_only_the_radius(result, fdc: str) -> None:
    # docs/model.md §3: like the paper's l8b/l10b, the rocker FDCs leave the humerus path untouched.
    nom = result.nominal
    for lv in (result.sweeps[fdc][0], result.sweeps[fdc][-1]):
        assert abs(lv.humerus_amplitude_deg - nom.humerus_amplitude_deg) < 1e-9
        assert abs(lv.radius_amplitude_deg - nom.radius_amplitude_deg) > 0.1
    assert abs(result.slopes[fdc]["humerus_amplitude_deg"]) < 1e-6
    np.testing.assert_allclose(result.sweeps[fdc][-1].elbow_ks, nom.elbow_ks, atol=1e-12)


@pytest.mark.parametrize("fdc", ["L3b", "L3c"])
def test_humerus_fdcs_move_the_humerus(result, fdc: str) -> None:
    nom = result.nominal
    assert abs(result.sweeps[fdc][-1].humerus_amplitude_deg - nom.humerus_amplitude_deg) > 1.0


def test_nominal_mean_lift_matches_model_estimate() -> None:
    # docs/model.md §5: a rough quasi-steady estimate of the hover cycle-mean lift of the lab's 2020
    # model is about 0.22 N: its plates (0.10 m chord; the default is calibrated to 0.12 m),
    # rigid, centred on their bones and without inflow, as on the v1 robot
    lab_2020 = AerobatParams.paper_2021().replace({"aero.plate_chord": 0.10})
    lift = run_sensitivity(lab_2020, num_levels=2, num_points=90).nominal.mean_lift
    assert lift == pytest.approx(0.22, rel=0.10)


def test_mirror_symmetric_wings_give_no_side_force_roll_or_yaw(result) -> None:
    for lv in [result.nominal, *(lv for s in result.sweeps.values() for lv in s)]:
        assert abs(lv.mean_force_world[1]) < 1e-12
        assert abs(lv.mean_moment_body[0]) < 1e-12
        assert abs(lv.mean_moment_body[2]) < 1e-12


def test_pitch_moment_sign_is_nose_up_positive(result) -> None:
    lv = result.nominal
    assert lv.mean_pitch_moment_up == -lv.mean_moment_body[1]


def _levels(res):
    return [res.nominal, *(lv for s in res.sweeps.values() for lv in s)]


def test_rigid_plates_lever_arm_is_the_balance() -> None:
    # the rigid plates' hover force is normal to the chord and acts at the wing line, so about
    # the system CoM the moment is the lift times the model's balance at every setting
    p = AerobatParams.paper_2021()
    res = run_sensitivity(p, num_levels=2, num_points=36)
    assert res.model == "paper_2021"
    assert res.nominal.hover_trim_pitch == pytest.approx(0.0, abs=1e-12)
    for lv in _levels(res):
        assert lv.moment_per_lift == pytest.approx(-p.balance, rel=1e-9)
        assert lv.hover_lift == pytest.approx(lv.mean_lift, rel=1e-12)


def test_default_study_flies_the_as_built_loads(result) -> None:
    # the default robot's feathered plates push mostly along body x (hover trim pitch far from
    # level) and give the FDCs a lever arm of their own: the moment per unit lift moves by the
    # hover-authority target's 5 mm (docs/as_built_flight.md) at least across the sweeps,
    # where the rigid plates hold it at the balance
    assert result.model == "as_built" == DEFAULT_MODEL
    assert math.degrees(result.nominal.hover_trim_pitch) > 45.0
    arms = np.array([lv.moment_per_lift for lv in _levels(result)])
    assert np.all(np.isfinite(arms))
    assert np.ptp(arms) > 5e-3
    for lv in _levels(result):
        assert lv.hover_trim_pitch == result.nominal.hover_trim_pitch


def test_cli_model_option_picks_the_model(tmp_path: Path) -> None:
    assert build_parser().parse_args([]).model == DEFAULT_MODEL
    assert MODELS[DEFAULT_MODEL]() == AerobatParams()
    out = tmp_path / "paper"
    args = ["--model", "paper_2021", "--out", str(out), "--levels", "2", "--points", "12"]
    assert main(args) == 0
    data = json.loads((out / "sensitivity.json").read_text())
    assert data["model"] == "paper_2021"
    assert data["mass_balance_mm"] == pytest.approx(-22.0)
    assert data["feathering"] is False and data["inflow"] is False
    direct = run_sensitivity(AerobatParams.paper_2021(), num_levels=2, num_points=12)
    assert data["nominal"]["mean_lift_mN"] == pytest.approx(direct.nominal.mean_lift * 1e3)
    assert "Model paper_2021" in (out / "sensitivity.md").read_text()


def test_cli_refuses_an_unknown_model(tmp_path: Path, capsys) -> None:
    out = tmp_path / "nope"
    with pytest.raises(SystemExit) as exc:
        main(["--model", "paper_2022", "--out", str(out)])
    assert exc.value.code == EXIT_REFUSED
    err = capsys.readouterr().err
    assert "paper_2022" in err
    for name in MODELS:
        assert name in err
    assert not out.exists()


def run_module(module: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_cli_writes_outputs_and_refuses_to_overwrite(tmp_path: Path) -> None:
    # the folder handling is the model's business nowhere: the rigid v1 plates make it cheap
    out = tmp_path / "study"
    args = ("--model", "paper_2021", "--out", str(out), "--levels", "3", "--points", "90")
    first = run_module("aerobat_gym.studies.sensitivity", *args)
    assert first.returncode == 0, first.stderr
    for name in OUTPUT_FILES:
        assert (out / name).stat().st_size > 0, name
        assert str(out / name) in first.stdout
    for png in ("sensitivity_paths.png", "sensitivity_metrics.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads((out / "sensitivity.json").read_text())
    assert data["fdc_names"] == list(FDC_NAMES)
    assert "| L5b | max |" in (out / "sensitivity.md").read_text()
    before = (out / "sensitivity.json").read_bytes()

    second = run_module("aerobat_gym.studies.sensitivity", *args)
    assert second.returncode == EXIT_REFUSED
    assert str(out) in second.stderr and "--force" in second.stderr
    assert (out / "sensitivity.json").read_bytes() == before

    forced = run_module("aerobat_gym.studies.sensitivity", *args, "--force")
    assert forced.returncode == 0, forced.stderr
