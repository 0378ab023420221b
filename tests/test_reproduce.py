"""The paper's pitch stabilization reproduced on the calibrated model: the shipped
controller values, the targets they meet (and the one they cannot, with its mechanism), the
Floquet multipliers of the limit cycle, the pitch controller, the costs, and the command lines.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aerobat_gym.control import PitchController, pitch_law, shipped_pitch_controller
from aerobat_gym.params import AerobatParams
from aerobat_gym.studies import reproduction as rp

ROOT = Path(__file__).resolve().parent.parent
REF = math.radians(33.0)
# the reproduction of the paper is on its robot, the v1 tasks' (docs/reproduction.md); the
# robot as built misses the hover nose-down authority (docs/as_built_flight.md)
SHIPPED = AerobatParams.paper_2021().pitch_control  # the shipped eq. (8) values


@pytest.fixture(scope="module")
def params() -> AerobatParams:
    return AerobatParams.paper_2021()


@pytest.fixture(scope="module")
def flights(params):
    """5 s open loop at L_REF_ZP and 5 s closed loop with the shipped gains at 33 deg."""
    zp = np.array(SHIPPED.l_ref_zp)
    ol = rp.fly(zp, None, None, 5.0, params=params, record_momentum=False)
    cl = rp.fly(zp, SHIPPED.K_c, SHIPPED.pitch_ref, 5.0, params=params, record_momentum=False)
    return ol, cl


@pytest.fixture(scope="module")
def targets(flights, params):
    ol, cl = flights
    lift = rp.hover_lift_ratio(SHIPPED.l_ref_zp, params)
    return {
        t.name: t
        for t in rp.evaluate_targets(
            rp.flight_metrics(ol, params), rp.flight_metrics(cl, params), lift, 33.0
        )
    }


# shipped values
def test_shipped_values_are_consistent(params) -> None:
    lo, hi = np.array(params.fdc_min), np.array(params.fdc_max)
    zp = np.array(SHIPPED.l_ref_zp)
    assert zp.shape == (4,) and np.all(zp >= lo) and np.all(zp <= hi)
    k = np.array(SHIPPED.K_c)
    assert k.shape == (4,)
    assert np.all(k >= np.array(rp.K_C_MIN)) and np.all(k <= np.array(rp.K_C_MAX))
    assert SHIPPED.pitch_ref == pytest.approx(REF)  # the paper's reference, not a substitute
    n = SHIPPED.control_dt / params.dt
    assert abs(n - round(n)) < 1e-9 and SHIPPED.control_dt == pytest.approx(0.02)
    c = shipped_pitch_controller(params)
    np.testing.assert_array_equal(c.l_ref_zp, zp)
    np.testing.assert_array_equal(c.K_c, k)
    assert c.pitch_ref == SHIPPED.pitch_ref


# the targets (docs/reproduction.md)
@pytest.mark.parametrize(
    "name",
    [
        "closed_loop_hold",
        "closed_loop_transient",
        "closed_loop_limit_cycle",
        "swing",
        "hover_lift",
    ],
)
def test_shipped_values_meet_the_target(targets, name) -> None:
    t = targets[name]
    assert t.met, f"{t.requirement}: {t.value} {t.unit}"


@pytest.mark.xfail(
    strict=True,
    reason="in hover the stroke is perpendicular to the chord, so the lift acts at the wing "
    "line whatever the FDCs do: with the CoM behind it (needed for the closed loop's pitch "
    "authority) and the hover lift near the weight, the open loop pitches up within 0.5 s "
    "(docs/calibration.md)",
)
def test_open_loop_zero_path_does_not_flip_within_2_s(targets) -> None:
    assert targets["open_loop_no_flip"].met


def test_closed_loop_references_stay_in_the_box(flights, params) -> None:
    _, cl = flights
    fdc = cl.fdc[:, 0]
    assert np.all(fdc >= np.array(params.fdc_min) - 1e-6)
    assert np.all(fdc <= np.array(params.fdc_max) + 1e-6)


def test_limit_cycle_is_sampled_at_one_crank_phase(flights, params) -> None:
    _, cl = flights
    assert rp.flight_metrics(cl, params).crank_phase_spread_deg < 1e-6


# Floquet multipliers
@pytest.fixture(scope="module")
def floquet(params):
    return rp.floquet_multipliers(SHIPPED.l_ref_zp, SHIPPED.K_c, REF, params=params)


def test_limit_cycle_is_stable_by_its_floquet_multipliers(floquet) -> None:
    assert floquet.cycle_change < 0.01  # linearized on the cycle, not in the transient
    assert floquet.longitudinal_stable, np.abs(floquet.longitudinal)


def test_heading_is_a_neutral_floquet_direction(floquet) -> None:
    # a turn about the world vertical changes nothing: one lateral multiplier is 1, which
    # checks the finite-difference machinery against a known answer (to within how far the
    # base state is from the exact cycle, which maps the turn into body axes)
    assert np.min(np.abs(floquet.lateral - 1.0)) < max(1e-3, floquet.cycle_change)


# the pitch controller
def test_pitch_controller_saturates_at_the_box(params) -> None:
    lo, hi = np.array(params.fdc_min), np.array(params.fdc_max)
    zp = np.array(params.linkage.fdc_nominal)
    c = PitchController(zp, np.array([0.1, -0.1, 0.1, -0.1]), 0.5, lo, hi)
    up = c(np.array([-1.5]))  # error +2 rad: l = zp + 2 K
    np.testing.assert_array_equal(up[0], [hi[0], lo[1], hi[2], lo[3]])
    down = c(np.array([1.5]))  # error -1 rad
    np.testing.assert_array_equal(down[0], [lo[0], hi[1], lo[2], hi[3]])
    assert np.all(c.saturated(np.array([-1.5])))
    assert not np.any(c.saturated(np.array([0.5])))
    np.testing.assert_allclose(c(np.array([0.5]))[0], zp)


def test_pitch_controller_is_eq8_inside_the_box(params) -> None:
    c = shipped_pitch_controller(params)
    th = np.array([c.pitch_ref - 0.001, c.pitch_ref + 0.002])
    expected = c.l_ref_zp[None, :] + (c.pitch_ref - th)[:, None] * c.K_c[None, :]
    np.testing.assert_allclose(c(th), np.clip(expected, c.fdc_min, c.fdc_max), atol=0)
    assert c(0.3).shape == (1, 4)


def test_pitch_error_is_wrapped(params) -> None:
    # a body that looped (pitch + 2 pi) is commanded as if it had not
    c = shipped_pitch_controller(params)
    np.testing.assert_allclose(c(c.pitch_ref - 0.1 + 2 * math.pi), c(c.pitch_ref - 0.1))
    lo, hi = np.array(params.fdc_min), np.array(params.fdc_max)
    batch = pitch_law([0.1, 0.2], [0.3, 0.0], np.tile(c.l_ref_zp, (2, 1)), c.K_c, lo, hi)
    np.testing.assert_allclose(batch[1], c(0.2, pitch_ref=0.0)[0])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"l_ref_zp": np.zeros(3)}, "l_ref_zp must be 4 finite values"),
        ({"K_c": np.array([0.0, np.nan, 0.0, 0.0])}, "K_c must be 4 finite values"),
        ({"pitch_ref": 4.0}, "pitch_ref"),
        ({"pitch_ref": math.nan}, "pitch_ref"),
        ({"l_ref_zp": np.array([1.0, 0.006, 0.011, 0.01])}, "outside"),
        ({"fdc_min": np.full(4, 0.02), "fdc_max": np.full(4, 0.01)}, "must be below"),
    ],
)
def test_pitch_controller_validates_its_inputs(params, kwargs, match) -> None:
    args = {
        "l_ref_zp": np.array(params.linkage.fdc_nominal),
        "K_c": np.zeros(4),
        "pitch_ref": 0.5,
        "fdc_min": np.array(params.fdc_min),
        "fdc_max": np.array(params.fdc_max),
    } | kwargs
    with pytest.raises(ValueError, match=match):
        PitchController(**args)


# costs
def test_eq9_terms_follow_their_scales(params) -> None:
    zp = np.array(SHIPPED.l_ref_zp)
    fl = rp.fly(zp, np.zeros(4), REF, 0.4, params=params)
    terms = rp.eq9_terms(fl)[0]
    _, w2, w3 = rp.eq9_weights()
    dt = fl.t[1] - fl.t[0]
    e = REF - fl.pitch[1:, 0]
    assert terms[2] == pytest.approx(w3 * np.sum(e**2) * dt)
    assert terms[1] == pytest.approx(w2 * np.sum(fl.v_world[1:, 0] ** 2) * dt)
    assert w3 == pytest.approx(1.0 / rp.EQ9_SCALES[2] ** 2)
    # open loop (K_c = None) flies the same path as K_c = 0
    ol = rp.fly(zp, None, None, 0.4, params=params, record_momentum=False)
    np.testing.assert_array_equal(ol.pitch, fl.pitch)


def test_zero_path_cost_penalizes_flips_and_a_hover_lift_off_the_weight(params) -> None:
    zp = np.array(SHIPPED.l_ref_zp)
    fl = rp.fly(np.tile(zp, (2, 1)), None, None, 0.4, params=params)
    terms = rp.zero_path_terms(fl, np.array([1.0, 0.5]), params)
    names = rp.ZERO_PATH_TERMS
    lift = terms[:, names.index("lift")]
    assert lift[0] == 0.0 and lift[1] > 1.0  # inside the band: free; 50 % short: penalized
    fake = rp.fly(zp, None, None, 0.4, params=params)
    fake.pitch[:] = np.pi  # upside down throughout
    assert rp.zero_path_terms(fake, [1.0], params)[0, names.index("flip")] == pytest.approx(10.0)


def test_targets_are_judged_as_stated(flights, params) -> None:
    ol, cl = flights
    om, cm = rp.flight_metrics(ol, params), rp.flight_metrics(cl, params)
    ts = {t.name: t for t in rp.evaluate_targets(om, cm, 1.2, 33.0)}
    assert not ts["hover_lift"].met  # 20 % over the weight
    ts = {t.name: t for t in rp.evaluate_targets(om, cm, 0.9, 33.0)}
    assert ts["hover_lift"].met
    assert ts["swing"].met == (cm.swing_deg <= 25.0)
    assert ts["open_loop_no_flip"].met == (om.max_abs_pitch_early_deg < 90.0)


# command lines
def test_tiny_budget_runs_end_to_end(tmp_path) -> None:
    out = tmp_path / "tiny"
    proc = subprocess.run(
        [sys.executable, "-m", "aerobat_gym.reproduce", "--budget", "tiny", "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    for name in rp.OUTPUT_FILES:
        if name == "floquet.png":  # the tiny budget skips the Floquet analysis
            continue
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    data = json.loads((out / rp.DATA_JSON).read_text())
    assert data["budget"] == "tiny"
    assert data["paper"]["l_ref_zp_mm"] == [7.8, 10.5, 6.2, 7.2]
    assert len(data["ours"]["l_ref_zp_mm"]) == 4 and len(data["ours"]["K_c_m_per_rad"]) == 4
    assert {"zero_path", "gains"} <= set(data["smoke_optimizations"])
    assert len(data["targets"]) == 6
    assert "| quantity | paper | ours |" in (out / rp.TABLE_MD).read_text()


@pytest.mark.parametrize("module", ["aerobat_gym.reproduce", "aerobat_gym.studies.reproduction"])
def test_fast_budget_refuses_to_overwrite(tmp_path, module) -> None:
    (tmp_path / rp.TABLE_MD).write_text("earlier result")
    proc = subprocess.run(
        [sys.executable, "-m", module, "--budget", "fast", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == rp.EXIT_REFUSED
    assert "--force" in proc.stderr
    assert (tmp_path / rp.TABLE_MD).read_text() == "earlier result"


def test_calibration_tiny_budget_runs_and_never_overwrites(tmp_path) -> None:
    out = tmp_path / "cal"
    cmd = [sys.executable, "-m", "aerobat_gym.studies.calibration", "--budget", "tiny", "--out",
           str(out)]  # fmt: skip
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "calibration.json").read_text())
    assert len(data["points"]) == 2 and data["chosen"]["overrides"]
    assert data["sensitivity"][0]["label"] == "calibrated"
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and "already holds" in again.stderr
    # the finished grid graded again (the ranking rule alone): the same points, a new folder
    regraded = tmp_path / "regraded"
    proc = subprocess.run(
        [sys.executable, "-m", "aerobat_gym.studies.calibration", "--regrade",
         str(out / "calibration.json"), "--out", str(regraded)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    data2 = json.loads((regraded / "calibration.json").read_text())
    assert [p["targets"] for p in data2["points"]] == [p["targets"] for p in data["points"]]
    assert data2["regraded_from"]["path"] == str(out / "calibration.json")


def _point(overrides: dict, met: list[bool], value: float = 1.0):
    from aerobat_gym.studies.calibration import PointResult
    from aerobat_gym.studies.reproduction.targets import TargetResult

    names = ["open_loop_no_flip", "closed_loop_hold", "closed_loop_transient",
             "closed_loop_limit_cycle", "swing", "hover_lift"]  # fmt: skip
    targets = [
        TargetResult(n, "", 0.0 if m else value, "", m) for n, m in zip(names, met, strict=True)
    ]
    return PointResult(overrides, np.zeros(4), np.zeros(4), targets)


def test_calibration_ranking_prefers_published_values_at_equal_targets() -> None:
    """Between points meeting as many targets, the one changing fewer published values wins
    even with a larger violation; more targets met still beats fewer departures."""
    five = [False, True, True, True, True, True]
    published = {"mass.balance": -0.016, "mass.body_length": 0.10, "aero.plate_chord": 0.10}
    one_change = {**published, "mass.body_length": 0.15}
    two_changes = {**one_change, "aero.plate_chord": 0.12}
    a = _point(two_changes, five, value=91.0)  # barely misses: tiny violation
    b = _point(one_change, five, value=200.0)  # misses by more
    assert (a.departures, b.departures) == (2, 1)
    assert a.violation < b.violation
    assert min([a, b], key=type(a).rank_key) is b
    c = _point(two_changes, [True] * 6)
    assert min([a, b, c], key=type(a).rank_key) is c
    # robustness first among equals: surviving more perturbations beats changing fewer values
    a.robust_to, a.fragile_to = ["balance -2 mm", "plate chord -10 %"], ["balance +2 mm"]
    b.robust_to, b.fragile_to = ["balance -2 mm"], ["balance +2 mm", "plate chord -10 %"]
    assert (a.perturbations_held, b.perturbations_held) == (2, 1)
    assert min([a, b], key=type(a).rank_key) is a


def test_calibration_point_round_trips_through_its_dict() -> None:
    from aerobat_gym.studies.calibration import PointResult

    p = _point({"mass.balance": -0.019, "mass.body_length": 0.15, "aero.plate_chord": 0.12},
               [False, True, True, True, False, True], value=math.inf)  # fmt: skip
    q = PointResult.from_dict(json.loads(json.dumps(p.to_dict())))
    assert q.to_dict() == p.to_dict() and q.rank_key() == p.rank_key()
