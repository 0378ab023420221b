"""The as-built model's flight targets (not a dive, FDCs off the box) on recorded flights."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams
from aerobat_gym.studies.reproduction import evaluate_targets
from aerobat_gym.studies.reproduction.flight_metrics import (
    flight_metrics,
    flow_angle_deg,
    window_means,
    window_samples,
)
from aerobat_gym.studies.reproduction.flights import SAMPLE_DT, Flight, fly
from tests.scripts import load_script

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


def _synthetic_flight(n_samples: int, dt: float, signal) -> Flight:
    """A recorded flight of one robot whose every velocity component is ``signal(t)``."""
    t = np.arange(n_samples) * dt
    x = signal(t)
    v3 = np.repeat(x[:, None, None], 3, axis=2)
    zeros = np.zeros((n_samples, 1))
    return Flight(t=t, pitch=x[:, None], v_world=v3, omega_body=np.zeros_like(v3),
                  angular_momentum=np.full_like(v3, np.nan), fdc=np.zeros((n_samples, 1, 4)),
                  crank=zeros, diverged=np.array([False]), pitch_ref=np.array([np.nan]),
                  v_body=v3.copy(), air_wings_body=v3.copy())  # fmt: skip


def test_window_means_take_whole_wingbeats_once_each():
    """The means over the last 2 s take 20 whole 10 Hz wingbeats, each phase once, so a
    wingbeat harmonic (here the 5th, 50 Hz) drops out of the mean; 5 samples per wingbeat at
    fixed phases (one per 20 ms control tick) would fold it in whole."""
    p = AerobatParams()
    mean, amp = 0.15, 0.09
    fl = _synthetic_flight(1001, SAMPLE_DT, lambda t: mean + amp * np.cos(2 * np.pi * 50.0 * t))
    assert window_samples(fl, p) == 400
    means = window_means(fl, p)
    assert means["velocity"] == pytest.approx(np.full(3, mean), abs=1e-12)
    assert means["air_wings_body"] == pytest.approx(np.full(3, mean), abs=1e-12)
    assert math.radians(means["pitch_deg"]) == pytest.approx(mean, abs=1e-12)
    per_tick = fl.v_world[-400:, 0, 2][3::4]  # the sample at the end of each 20 ms tick
    assert per_tick.mean() == pytest.approx(mean + amp)
    # the window counts the flight's own samples: 20 wingbeats at any interval that divides one
    assert window_samples(_synthetic_flight(2001, 0.0025, np.cos), p) == 800
    assert window_samples(_synthetic_flight(251, 0.02, np.cos), p) == 100
    assert window_samples(_synthetic_flight(41, SAMPLE_DT, np.cos), p) == 40  # a 0.2 s flight
    with pytest.raises(ValueError, match="wingbeat period"):
        window_samples(_synthetic_flight(101, 0.03, np.cos), p)


def test_flow_angle_is_off_the_chord_line_either_way_along_it():
    assert flow_angle_deg([-2.0, 0.0, 2.0]) == pytest.approx(45.0)
    assert flow_angle_deg([2.0, 0.0, 2.0]) == pytest.approx(45.0)  # from behind, tail first
    assert flow_angle_deg([-1.0, 0.0, -math.sqrt(3.0)]) == pytest.approx(60.0)
    assert flow_angle_deg([-1.0, 1.0, 0.0]) == pytest.approx(45.0)  # sideslip counts
    assert flow_angle_deg([-3.0, 0.0, 0.0]) == 0.0


def test_the_calibrated_holds_flight_means_do_not_depend_on_the_sampling():
    """The default robot's 33 deg hold: its flow angle and sink over the last 2 s, recorded at
    5 ms (the reproduction's) and at every 2.5 ms physics step, agree; recorded once per 20 ms
    control tick they do not (the 5th wingbeat harmonic of the vertical velocity folds in)."""
    p = AerobatParams()
    pc = p.pitch_control
    out = {}
    for sample in (0.02, SAMPLE_DT, p.dt):
        fl = fly(pc.l_ref_zp, pc.K_c, pc.pitch_ref, 5.0, params=p, sample_dt=sample,
                 record_momentum=False)  # fmt: skip
        m = flight_metrics(fl, p)
        out[sample] = (m.flow_angle_deg, m.window_sink_rate, m.forward_speed_body)
    (flow, sink, u), (flow_fine, sink_fine, u_fine) = out[SAMPLE_DT], out[p.dt]
    assert flow == pytest.approx(flow_fine, abs=0.01)
    assert sink == pytest.approx(sink_fine, abs=0.001)
    assert u == pytest.approx(u_fine, abs=0.001)
    flow_tick, sink_tick, _ = out[0.02]
    assert abs(flow_tick - flow_fine) > 1.0
    assert abs(sink_tick - sink_fine) > 0.05


def test_the_flight_tool_reports_the_calibrations_flight_metrics():
    """tools/as_built_flight.py prints the figures of the same flight and the same functions
    the calibration's targets use."""
    tool = load_script("tools/as_built_flight.py")
    p = AerobatParams()
    pc = p.pitch_control
    figures = tool.flight_figures(p, pc.l_ref_zp, pc.K_c)
    m = flight_metrics(fly(pc.l_ref_zp, pc.K_c, pc.pitch_ref, 5.0, params=p,
                           record_momentum=False), p)  # fmt: skip
    assert figures["flow_angle_at_wings_deg"] == m.flow_angle_deg
    assert figures["u_body_m_s"] == m.forward_speed_body
    assert figures["sink_last_wingbeat_m_s"] == m.sink_rate
    assert figures["sink_m_s"] == m.window_sink_rate
    assert figures["fdc_on_box"] == m.fdc_on_box_fraction
    assert figures["pitch_deg"] == m.window_pitch_deg
