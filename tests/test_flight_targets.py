"""The as-built model's flight targets (not a dive, FDCs off the box) on recorded flights."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams
from aerobat_gym.studies.reproduction import evaluate_targets
from aerobat_gym.studies.reproduction.flight_metrics import flight_metrics
from aerobat_gym.studies.reproduction.flights import fly

# the first calibration point of the as-built model (docs/as_built_flight.md): balance -22 mm,
# stiffness 0.04 N m/rad, its zero path (m) and gains (m/rad) from the calibration budget
AS_BUILT_ZP = np.array([8.9956, 6.3118, 10.9351, 10.1395]) * 1e-3
AS_BUILT_KC = np.array([-0.12296, -0.34975, 0.32307, 0.32061])
#: that point on the robot as built (the defaults carry the calibrated point's values instead)
FIRST_POINT = {
    "mass.balance": -0.022,
    "feathering.stiffness_radius": 0.04,
    "feathering.stiffness_humerus": 0.002,
}


def _targets(p, zp, kc, duration=5.0):
    ol = fly(zp, None, None, 2.0, params=p, record_momentum=False)
    cl = fly(zp, kc, math.radians(33.0), duration, params=p, record_momentum=False)
    om, cm = flight_metrics(ol, p), flight_metrics(cl, p)
    return cm, {t.name: t for t in evaluate_targets(om, cm, 1.0, 33.0, extended=True)}


def test_the_v1_hold_is_a_tail_first_dive_on_the_box():
    """The paper preset's 33 deg hold: the flow comes from behind along the body axis and the
    FDCs sit on the box most of the time, so both flight targets fail."""
    p = AerobatParams.paper_2021()
    cm, t = _targets(p, p.pitch_control.l_ref_zp, p.pitch_control.K_c)
    assert cm.forward_speed_body < -5.0  # about 10 m/s backward along the body
    assert cm.flow_angle_deg < 10.0
    assert not t["not_a_dive"].met
    assert cm.fdc_on_box_fraction > 0.5
    assert not t["fdc_off_box"].met


def test_the_as_built_loop_flies_nose_first_but_bang_bang():
    p = AerobatParams.as_built(**FIRST_POINT)
    cm, t = _targets(p, AS_BUILT_ZP, AS_BUILT_KC)
    assert cm.forward_speed_body > 0.5
    assert cm.flow_angle_deg > 30.0
    assert t["not_a_dive"].met
    assert cm.fdc_on_box_fraction == pytest.approx(1.0)
    assert not t["fdc_off_box"].met


def test_without_extended_the_six_targets_stay():
    p = AerobatParams.paper_2021()
    ol = fly(p.pitch_control.l_ref_zp, None, None, 0.5, params=p, record_momentum=False)
    om = flight_metrics(ol, p)
    names = [t.name for t in evaluate_targets(om, om, 1.0, 33.0)]
    assert names == ["open_loop_no_flip", "closed_loop_hold", "closed_loop_transient",
                     "closed_loop_limit_cycle", "swing", "hover_lift"]  # fmt: skip


def test_hover_lift_of_feathered_plates_is_taken_at_the_trim_pitch():
    """The as-built force leans forward (thrust): its hover lift is the force's size in the
    symmetry plane, what a hover at the trim pitch lifts; the rigid plates' stays the level
    body's."""
    from aerobat_gym.physics.loads import held_body_loads, wing_cycle
    from aerobat_gym.studies.reproduction import hover_lift_ratio

    for p, feathered in ((AerobatParams.as_built(), True), (AerobatParams.paper_2021(), False)):
        zp = np.array(p.linkage.fdc_nominal)
        loads = held_body_loads(wing_cycle(zp, p, 24), params=p)
        f = loads.mean_force_world
        ratio = hover_lift_ratio(zp, p)
        if feathered:
            assert ratio == pytest.approx(math.hypot(f[0], f[2]) / loads.weight)
            assert ratio > 1.5 * loads.lift_to_weight
        else:
            assert ratio == loads.lift_to_weight
