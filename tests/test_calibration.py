"""The calibration study's machinery: axes as data (tied and rule keys), the models it starts
from, the generic report and plot, the grid-edge warning, the regrade of a saved
``calibration.json`` and the as-built model's tiny budget end to end."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams, BodyDragParams, ParameterError
from aerobat_gym.studies.calibration import PUBLISHED_VALUES, CalibrationGrid, PointResult
from aerobat_gym.studies.calibration.__main__ import edge_line, load_calibration, markdown, plot
from aerobat_gym.studies.calibration.grid import AS_BUILT_GRID, GRIDS, MODELS, TINY_GRIDS
from aerobat_gym.studies.calibration.sensitivity import PERTURBATIONS
from aerobat_gym.studies.reproduction.targets import TargetResult

ROOT = Path(__file__).resolve().parent.parent
SAVED = ROOT / "docs" / "data" / "calibration"
TARGET_NAMES = ["open_loop_no_flip", "closed_loop_hold", "closed_loop_transient",
                "closed_loop_limit_cycle", "swing", "hover_lift"]  # fmt: skip

THREE_AXES = CalibrationGrid(
    axes={
        "mass.balance": (-0.02, 0.0, 0.02),
        "feathering.stiffness_radius": (0.02, 0.04),
        "body_drag.scale": (0.5, 1.0),
    },
    tied={"feathering.stiffness_humerus": ("feathering.stiffness_radius", 0.05)},
)


def _result(point: dict, n_met: int, grid: CalibrationGrid, model: str = "as_built"):
    targets = [TargetResult(n, "", 0.0 if i < n_met else 10.0, "", i < n_met)
               for i, n in enumerate(TARGET_NAMES)]  # fmt: skip
    summary = {
        "hold_window_range_deg": [32.0, 33.0], "transient_s": 1.5, "final_change": 0.001,
        "swing_deg": 12.0, "sink_rate_m_s": 1.0, "forward_speed_m_s": 0.5,
        "open_loop_max_pitch_2s_deg": 40.0, "hover_lift_to_weight": 0.9,
    }  # fmt: skip
    return PointResult(grid.overrides(point, MODELS[model]()), np.full(4, 0.006), np.zeros(4),
                       targets, summary, point=point, model=model)  # fmt: skip


def test_grid_points_tied_and_rule_keys_expand_on_the_model() -> None:
    pts = THREE_AXES.points()
    assert len(pts) == 3 * 2 * 2 and list(pts[0]) == list(THREE_AXES.axes)
    base = AerobatParams.as_built()
    pt = {"mass.balance": 0.02, "feathering.stiffness_radius": 0.04, "body_drag.scale": 2.0}
    ov = THREE_AXES.overrides(pt, base)
    assert ov["feathering.stiffness_humerus"] == pytest.approx(0.002)
    assert "body_drag.scale" not in ov
    # the rule is the streamlined preset of the point's body, scaled: twice the as-built areas
    assert ov["body_drag.cda_axial"] == pytest.approx(2.0 * base.body_drag.cda_axial)
    assert ov["body_drag.cda_y"] == pytest.approx(2.0 * base.body_drag.cda_y)
    p = base.replace(ov)
    assert (p.mass.balance, p.feathering.stiffness_radius) == (0.02, 0.04)
    # at scale 1 the rule gives back the as-built body exactly
    one = THREE_AXES.overrides({**pt, "body_drag.scale": 1.0}, base)
    assert {k: one[k] for k in one if k.startswith("body_drag")} == BodyDragParams.preset(
        "streamlined", base.mass
    )


def test_grid_refuses_bad_axes_naming_the_value() -> None:
    with pytest.raises(ValueError, match=r"mass\.balance"):
        CalibrationGrid(axes={"mass.balance": ()})
    with pytest.raises(ValueError, match="distinct"):
        CalibrationGrid(axes={"mass.balance": (0.0, 0.0)})
    with pytest.raises(ValueError, match=r"aero\.plate_chord"):
        CalibrationGrid(axes={"mass.balance": (0.0,)},
                        tied={"mass.body_length": ("aero.plate_chord", 1.0)})  # fmt: skip
    # an unknown parameter key is refused when the point's parameters are built
    with pytest.raises(ParameterError, match=r"mass\.balanse"):
        AerobatParams.as_built().replace(
            CalibrationGrid(axes={"mass.balanse": (0.0,)}).overrides(
                {"mass.balanse": 0.0}, AerobatParams.as_built()
            )
        )


def test_grid_round_trips_and_reads_the_three_fixed_axes_of_old_files() -> None:
    assert CalibrationGrid.from_dict(json.loads(json.dumps(THREE_AXES.to_dict()))) == THREE_AXES
    old = {"balance_m": [-0.016, -0.019], "body_length_m": [0.1], "plate_chord_m": [0.1, 0.12]}
    g = CalibrationGrid.from_dict(old)
    assert list(g.axes) == ["mass.balance", "mass.body_length", "aero.plate_chord"]
    assert len(g.points()) == 4


def test_as_built_grid_keeps_the_humerus_stiffness_at_the_same_cauchy_number() -> None:
    base = AerobatParams.as_built()
    for pt in AS_BUILT_GRID.points():
        p = base.replace(AS_BUILT_GRID.overrides(pt, base))  # every point is a valid model
        assert p.feathering.stiffness_humerus == pytest.approx(p.feathering.stiffness_radius / 20)
    assert set(GRIDS) == set(TINY_GRIDS) == set(MODELS) == set(PUBLISHED_VALUES)
    # above the plates' feathering resonance (0.027 N m/rad, where the hover lift is gone), and
    # the first points' best stiffness, 0.09, inside the grid rather than on its edge
    ks = AS_BUILT_GRID.axes["feathering.stiffness_radius"]
    assert min(ks) > 0.027 and min(ks) < 0.09 < max(ks)
    assert min(AS_BUILT_GRID.axes["mass.balance"]) < 0.0 < max(AS_BUILT_GRID.axes["mass.balance"])


def test_edge_warning_names_the_axes_the_chosen_point_sits_on() -> None:
    inner = {"mass.balance": 0.0, "feathering.stiffness_radius": 0.02, "body_drag.scale": 0.5}
    assert THREE_AXES.edges(inner) == ["feathering.stiffness_radius", "body_drag.scale"]
    # an axis of one value is fixed, not calibrated: never an edge
    one = CalibrationGrid(axes={"mass.balance": (0.0,), "aero.plate_chord": (0.1, 0.12)})
    assert one.edges({"mass.balance": 0.0, "aero.plate_chord": 0.12}) == ["aero.plate_chord"]
    results = [_result(pt, 3, THREE_AXES) for pt in THREE_AXES.points()]
    mid = next(r for r in results if r.point["mass.balance"] == 0.0)
    mid.targets = [TargetResult(n, "", 0.0, "", True) for n in TARGET_NAMES]
    best = min(results, key=PointResult.rank_key)
    assert best is mid
    md = markdown(results, best, [], THREE_AXES, "cmd", 1.0, model="as_built")
    edge = [line for line in md.splitlines() if line.startswith("On the grid's edge:")]
    assert len(edge) == 1
    assert "feathering stiffness" in edge[0] and "balance" not in edge[0]
    # a chosen point inside every axis gets no warning
    inside = CalibrationGrid(axes={"mass.balance": (-0.02, 0.0, 0.02)})
    r = _result({"mass.balance": 0.0}, 6, inside)
    assert edge_line(inside, r) is None
    assert "grid's edge" not in markdown([r], r, [], inside, "cmd", 1.0, model="as_built")


def test_markdown_and_plot_are_generic_over_the_axes(tmp_path) -> None:
    grid4 = CalibrationGrid(
        axes={**THREE_AXES.axes, "aero.plate_chord": (0.11, 0.13)}, tied=THREE_AXES.tied
    )
    for grid in (CalibrationGrid(axes={"mass.balance": (-0.02, 0.0)}), THREE_AXES, grid4):
        results = [_result(pt, 1 + i % 5, grid) for i, pt in enumerate(grid.points())]
        best = min(results, key=PointResult.rank_key)
        md = markdown(results, best, [], grid, "cmd", 1.0, model="as_built")
        header = next(line for line in md.splitlines() if line.startswith("| balance (mm)"))
        assert header.count("|") - 1 == len(grid.axes) + 11
        rows = [line for line in md.splitlines() if line.startswith("| ") and "/6 |" in line]
        assert len(rows) == len(grid.points())
        assert f"{best.targets_met}/6 targets" in md
        path = plot(results, grid, tmp_path / f"cal{len(grid.axes)}.png")
        assert path.stat().st_size > 1000


def test_regrade_reads_the_saved_calibration_and_rebuilds_its_table() -> None:
    """The saved three-axis grid of the paper model reads back, ranks to the documented choice
    and gives the documented table (the columns that do not re-fly), row for row."""
    c = load_calibration(SAVED / "calibration.json")
    assert c["model"] == "paper_2021" and c["budget"] == "full" and c["seed"] == 0
    grid, results = c["grid"], c["results"]
    assert list(grid.axes) == ["mass.balance", "mass.body_length", "aero.plate_chord"]
    assert len(results) == len(grid.points()) == 24
    best = min(results, key=PointResult.rank_key)
    assert best.point == {"mass.balance": -0.022, "mass.body_length": 0.2, "aero.plate_chord": 0.12}
    assert best.to_dict()["targets"] == c["data"]["chosen"]["targets"]
    assert best.departures == c["data"]["chosen"]["departures"] == 2
    md = markdown(results, best, [], grid, "cmd", 1.0, model=c["model"])
    saved = (SAVED / "calibration.md").read_text(encoding="utf-8").splitlines()
    table = [line for line in md.splitlines() if line.startswith("| ")][: 2 + len(results)]
    assert table == [line for line in saved if line.startswith("| ")][: 2 + len(results)]
    # the documented caveat: two of the chosen values sit on the grid's edge
    assert grid.edges(best.point) == ["mass.body_length", "aero.plate_chord"]


def test_as_built_perturbations_are_the_issue_list() -> None:
    p = AerobatParams.as_built()
    rows = {pert.label: pert.overrides(p) for pert in PERTURBATIONS["as_built"]}
    assert rows["body drag x 2"]["body_drag.cda_axial"] == pytest.approx(2 * p.body_drag.cda_axial)
    assert rows["body drag x 0.5"]["body_drag.cda_z"] == pytest.approx(0.5 * p.body_drag.cda_z)
    assert rows["plate chord +10 %"] == {
        "aero.plate_chord": pytest.approx(1.1 * p.aero.plate_chord)
    }
    soft = rows["feathering stiffness -30 %"]
    assert soft["feathering.stiffness_radius"] == pytest.approx(0.7 * p.feathering.stiffness_radius)
    assert soft["feathering.stiffness_humerus"] == pytest.approx(
        0.7 * p.feathering.stiffness_humerus
    )
    slow = p.replace(rows["FDC bandwidth x 0.5"]).fdc
    assert slow.bandwidth_hz == pytest.approx(0.5 * p.fdc.bandwidth_hz)
    assert slow.v_max == p.fdc.v_max and slow.damping_ratio == pytest.approx(1.0)
    assert len(rows) == 7
    # the paper model's rows are today's
    labels = [pert.label for pert in PERTURBATIONS["paper_2021"]]
    assert labels[0] == "balance -2 mm" and len(labels) == 9


def test_search_bounds_are_the_budget_s_and_refuse_bad_values() -> None:
    from aerobat_gym.studies.calibration.grid import CALIBRATION_BUDGETS
    from aerobat_gym.studies.reproduction import BUDGETS, K_C_MAX, K_C_MIN
    from aerobat_gym.studies.reproduction.optimize import gain_bounds

    assert gain_bounds(CALIBRATION_BUDGETS["paper_2021"]) == (K_C_MIN, K_C_MAX)
    # as built: each FDC's range over a 20 deg swing, none above 0.03 m/rad
    p = AerobatParams.as_built()
    lo, hi = gain_bounds(CALIBRATION_BUDGETS["as_built"], p)
    ranges = np.array(p.fdc_max) - np.array(p.fdc_min)
    assert np.allclose(hi, np.minimum(0.03, ranges / math.radians(20.0)), rtol=1e-12)
    assert np.array_equal(lo, -np.array(hi)) and hi[0] == 0.03 and hi[3] < 0.006
    assert CALIBRATION_BUDGETS["paper_2021"].zp_margin == 0.0
    # the reproduction command line takes each model's bounds as the calibration does
    from aerobat_gym.studies.reproduction.budgets import for_model

    for model in ("paper_2021", "as_built"):
        b = for_model(BUDGETS["full"], model)
        c = CALIBRATION_BUDGETS[model]
        assert (b.kc_bound, b.kc_swing_deg, b.zp_margin) == (
            c.kc_bound,
            c.kc_swing_deg,
            c.zp_margin,
        )
    assert for_model(BUDGETS["fast"], "paper_2021") == BUDGETS["fast"]
    with pytest.raises(ValueError, match="v3"):
        for_model(BUDGETS["fast"], "v3")
    for field, bad in (("kc_bound", 0.0), ("kc_bound", math.nan), ("zp_margin", 0.5),
                       ("zp_margin", -0.1), ("kc_swing_deg", 0.0)):  # fmt: skip
        with pytest.raises(ValueError, match=f"{field} {bad!r}"):
            dataclasses.replace(BUDGETS["tiny"], **{field: bad})


def test_departures_count_the_model_s_published_values() -> None:
    pt = {"mass.body_length": 0.2, "aero.plate_chord": 0.12}
    paper = PointResult(dict(pt), np.zeros(4), np.zeros(4), [], model="paper_2021")
    built = PointResult(dict(pt), np.zeros(4), np.zeros(4), [], model="as_built")
    assert (paper.departures, built.departures) == (2, 1)
    with pytest.raises(ValueError, match="v3"):
        PointResult({}, np.zeros(4), np.zeros(4), [], model="v3")
    q = PointResult.from_dict(json.loads(json.dumps(built.to_dict())))
    assert q.model == "as_built" and q.point == pt and q.to_dict() == built.to_dict()


def test_as_built_tiny_budget_runs_end_to_end(tmp_path) -> None:
    out = tmp_path / "cal"
    cmd = [sys.executable, "-m", "aerobat_gym.studies.calibration", "--model", "as_built",
           "--budget", "tiny", "--out", str(out)]  # fmt: skip
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "calibration.json").read_text())
    assert data["model"] == "as_built"
    assert data["grid"] == TINY_GRIDS["as_built"].to_dict()
    assert len(data["points"]) == 2
    assert {p["point"]["feathering.stiffness_radius"] for p in data["points"]} == {0.04, 0.09}
    for p in data["points"]:
        ov = p["overrides"]
        assert ov["feathering.stiffness_humerus"] == pytest.approx(
            ov["feathering.stiffness_radius"] / 20
        )
    labels = [row["label"] for row in data["sensitivity"]]
    assert labels == ["calibrated"] + [pert.label for pert in PERTURBATIONS["as_built"]]
    # the chosen stiffness is one of the two tried, so it sits on the edge and the report says so
    assert data["on_grid_edge"] == ["feathering.stiffness_radius"]
    md = (out / "calibration.md").read_text()
    assert "On the grid's edge: feathering stiffness" in md and "Model: `as_built`" in md
    assert (out / "calibration.png").stat().st_size > 1000
    assert all(math.isfinite(p["l_ref_zp_mm"][0]) for p in data["points"])
    # the as-built searches: each gain within its FDC's range over a 20 deg swing and 0.03
    # m/rad, the zero path 10 % inside the box
    assert (data["kc_bound_m_per_rad"], data["kc_swing_deg"], data["zp_margin"]) == (0.03, 20, 0.1)
    p0 = AerobatParams.as_built()
    lo, hi = np.array(p0.fdc_min) * 1e3, np.array(p0.fdc_max) * 1e3
    k_max = np.minimum(0.03, (hi - lo) * 1e-3 / math.radians(20.0))
    for p in data["points"]:
        assert np.all(np.abs(p["K_c_m_per_rad"]) <= k_max + 1e-12)
        zp, inner = np.array(p["l_ref_zp_mm"]), 0.1 * (hi - lo) - 1e-9
        assert np.all(zp >= lo + inner) and np.all(zp <= hi - inner)
    # each point was written to points.jsonl as it finished; an interrupted run (one point
    # written, no report) resumes with that point as it was and flies only the other
    lines = (out / "points.jsonl").read_text().splitlines()
    assert [json.loads(line)["point"] for line in lines] == [p["point"] for p in data["points"]]
    part = tmp_path / "interrupted"
    part.mkdir()
    (part / "points.jsonl").write_text(lines[0] + "\n")
    cmd2 = [*cmd[:-1], str(part)]
    refused = subprocess.run(cmd2, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and "--resume" in refused.stderr
    proc = subprocess.run([*cmd2, "--resume"], cwd=ROOT, capture_output=True, text=True,
                          timeout=900)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "resuming" in proc.stdout and "1 of 2 points done" in proc.stdout
    resumed = json.loads((part / "calibration.json").read_text())
    first, kept = data["points"][0], resumed["points"][0]
    # as saved; the zero path to the last digit of the mm -> m -> mm round trip
    assert kept["l_ref_zp_mm"] == pytest.approx(first["l_ref_zp_mm"], rel=1e-14)
    assert {**kept, "l_ref_zp_mm": None} == {**first, "l_ref_zp_mm": None}
    assert len((part / "points.jsonl").read_text().splitlines()) == 2
    # a points file of another seed is refused, naming the line
    other = tmp_path / "other-seed"
    other.mkdir()
    (other / "points.jsonl").write_text(lines[0] + "\n")
    proc = subprocess.run([*cmd[:-1], str(other), "--resume", "--seed", "1"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 2 and "points.jsonl:1" in proc.stderr and "seed 0" in proc.stderr


def test_regrade_command_on_the_saved_calibration_reproduces_its_tables(tmp_path) -> None:
    """``--regrade`` of the documented paper-model calibration flies the robustness grading and
    the sensitivity again on ``paper_2021`` and gives both documented tables line for line."""
    out = tmp_path / "regraded"
    proc = subprocess.run(
        [sys.executable, "-m", "aerobat_gym.studies.calibration", "--regrade",
         str(SAVED / "calibration.json"), "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "calibration.json").read_text())
    assert data["model"] == "paper_2021"
    assert data["on_grid_edge"] == ["mass.body_length", "aero.plate_chord"]
    assert data["regraded_from"]["path"] == str(SAVED / "calibration.json")

    def tables(path: Path) -> list[str]:
        return [line for line in path.read_text(encoding="utf-8").splitlines() if line[:2] == "| "]

    assert tables(out / "calibration.md") == tables(SAVED / "calibration.md")
