"""The paper's procedure on the robot as built, the default model (docs/calibration_as_built.md):
the calibrated zero path and gains inside the as-built search bounds, the eight targets they
meet, the flight they make (nose first, the flow off the chord), the converged step, and the
hover authority the physics does not give (nose down at lift)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams
from aerobat_gym.studies import reproduction as rp
from aerobat_gym.studies.calibration.grid import CALIBRATION_BUDGETS
from aerobat_gym.studies.reproduction.optimize import gain_bounds
from tests.scripts import load_script

P = AerobatParams()
SHIPPED = P.pitch_control


@pytest.fixture(scope="module")
def flights():
    """5 s open loop at the zero path and 5 s closed loop with the calibrated gains at 33 deg."""
    zp = np.array(SHIPPED.l_ref_zp)
    ol = rp.fly(zp, None, None, 5.0, params=P, record_momentum=False)
    cl = rp.fly(zp, SHIPPED.K_c, SHIPPED.pitch_ref, 5.0, params=P, record_momentum=False)
    return ol, cl


@pytest.fixture(scope="module")
def targets(flights):
    ol, cl = flights
    lift = rp.hover_lift_ratio(SHIPPED.l_ref_zp, P)
    found = rp.evaluate_targets(
        rp.flight_metrics(ol, P), rp.flight_metrics(cl, P), lift, 33.0, extended=True
    )
    return {t.name: t for t in found}


def test_the_default_is_the_robot_as_built_with_its_calibrated_controller() -> None:
    assert P.feathering.enabled and P.inflow.enabled and P.aero.reverse_flow == "spar_led"
    budget = CALIBRATION_BUDGETS["as_built"]
    lo, hi = np.array(P.fdc_min), np.array(P.fdc_max)
    margin = budget.zp_margin * (hi - lo)
    zp = np.array(SHIPPED.l_ref_zp)
    assert np.all(zp >= lo + margin - 1e-12) and np.all(zp <= hi - margin + 1e-12)
    k_lo, k_hi = gain_bounds(budget, P)
    assert np.all(np.array(SHIPPED.K_c) >= k_lo) and np.all(np.array(SHIPPED.K_c) <= k_hi)
    assert SHIPPED.pitch_ref == pytest.approx(math.radians(33.0))


@pytest.mark.parametrize(
    "name",
    [
        "open_loop_no_flip",
        "closed_loop_hold",
        "closed_loop_transient",
        "closed_loop_limit_cycle",
        "swing",
        "hover_lift",
        "not_a_dive",
        "fdc_off_box",
    ],
)
def test_calibrated_values_meet_the_target(targets, name) -> None:
    t = targets[name]
    assert t.met, f"{t.requirement}: {t.value} {t.unit}"


def test_the_hold_is_flight_nose_first_with_the_flow_off_the_chord(flights) -> None:
    _, cl = flights
    m = rp.flight_metrics(cl, P)
    assert m.forward_speed_body > 0.5  # m/s along the nose, not tail first
    assert m.flow_angle_deg >= 10.0
    assert abs(m.sink_rate) < 1.0  # m/s: nearly level, not a dive


def test_the_hold_is_converged_at_the_default_step() -> None:
    """The hold's wingbeat-mean pitch over the last 2 s and its sink rate at the default dt lie
    within 1 % of their values at dt/4 (the issue's criterion; measured: 0.00 % and 0.19 %)."""
    out = []
    for div in (1, 4):
        p = P.replace({"sim.dt": P.dt / div})
        fl = rp.fly(SHIPPED.l_ref_zp, SHIPPED.K_c, SHIPPED.pitch_ref, 5.0, params=p,
                    record_momentum=False)  # fmt: skip
        m = rp.flight_metrics(fl, p)
        lo, hi = m.hold_window_range_deg
        out.append((0.5 * (lo + hi), m.sink_rate))
    (pitch, sink), (pitch4, sink4) = out
    assert abs(pitch - pitch4) <= 0.01 * abs(pitch4)
    assert abs(sink - sink4) <= 0.01 * abs(sink4)


@pytest.mark.slow
def test_hover_authority_over_the_box_corners() -> None:
    """Body held, cycle-mean loads about the system CoM at the 16 corners of the FDC box: the
    moment / lift varies by far more than 5 mm, and every corner that lifts 0.8 W pitches nose
    up (the nose-down half of the target is missed: docs/as_built_flight.md)."""
    from aerobat_gym.physics.loads import held_body_loads, wing_cycle

    lo, hi = np.array(P.fdc_min), np.array(P.fdc_max)
    nominal = held_body_loads(wing_cycle(np.array(P.linkage.fdc_nominal), P, 24), params=P)
    fx, fz = nominal.mean_force_world[0], nominal.mean_force_world[2]
    trim = math.atan2(fx, fz)  # the hover trim pitch: the nominal force vertical
    weight = P.mass.total_mass * P.world.gravity
    rows = []
    for corner in range(16):
        lens = np.where([(corner >> i) & 1 for i in range(4)], hi, lo)
        c = held_body_loads(wing_cycle(lens, P, 24), params=P)
        f = c.mean_force_world
        lift = f[0] * math.sin(trim) + f[2] * math.cos(trim)
        rows.append((lift, c.pitch_moment_nose_up))
    lift, moment = np.array(rows).T
    ratio = moment / lift
    assert np.ptp(ratio) > 0.005  # m
    lifting = lift >= 0.8 * weight
    assert lifting.any()
    assert np.all(moment[lifting] > 0.0)


def test_trim_map_leaves_a_gap_where_the_held_inflow_has_no_fixed_point(monkeypatch) -> None:
    """A (pitch, speed) cell whose held-body inflow iteration finds no fixed point is NaN in the
    map (None in its JSON), and the other cells are computed."""
    import json

    from aerobat_gym.physics.loads import InflowConvergenceError
    from aerobat_gym.studies.reproduction import trim

    real = trim.held_body_loads

    def held(cycle, *, pitch, v_world, params):
        if v_world[0] < -1.0:
            raise InflowConvergenceError("no fixed point (test)")
        return real(cycle, pitch=pitch, v_world=v_world, params=params)

    monkeypatch.setattr(trim, "held_body_loads", held)
    tm = trim.trim_map(SHIPPED.l_ref_zp, (0.0, 30.0), (-2.0, 0.0), params=P, num_points=8)
    assert np.all(np.isnan(tm.lift[0, 0])) and np.all(np.isfinite(tm.lift[0, 1]))
    d = json.loads(json.dumps(tm.to_dict()))
    assert d["lift_mN"][0][0] == [None, None] and None not in d["lift_mN"][0][1]


def _tool(name: str):
    """tools/<name>.py as a module (tools/ is no package)."""
    return load_script(f"tools/{name}.py")


def test_the_authority_tool_defaults_to_the_calibrated_model() -> None:
    """tools/as_built_authority.py without flags studies AerobatParams() itself; a named
    stiffness keeps the model's humerus-to-radius ratio."""
    tool = _tool("as_built_authority")
    args = tool.parser().parse_args([])
    assert args.stiffness == P.feathering.stiffness_radius
    assert args.balance_mm * 1e-3 == pytest.approx(P.mass.balance, abs=1e-15)
    p = tool.authority_params(args.stiffness, args.balance_mm)
    assert p.feathering.stiffness_radius == P.feathering.stiffness_radius
    assert p.feathering.stiffness_humerus == pytest.approx(P.feathering.stiffness_humerus)
    assert p.mass.balance == pytest.approx(P.mass.balance, abs=1e-15)
    assert p.replace({"feathering.stiffness_humerus": P.feathering.stiffness_humerus,
                      "mass.balance": P.mass.balance}) == P  # fmt: skip
    first = tool.authority_params(0.04, -22.0)  # the first calibration point's tables
    assert first.feathering.stiffness_humerus == pytest.approx(0.002)
    assert first.mass.balance == pytest.approx(-0.022)
    with pytest.raises(ValueError, match="stiffness"):
        tool.authority_params(0.0, 0.0)
