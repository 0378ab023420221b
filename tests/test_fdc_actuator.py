"""The FDC actuator with a rate limit |l'| <= v_max (docs/fdc_actuator.md).

The loop l'' = Kp2 (l_ref - l) - Kd2 l' [paper eq. 7] is integrated in closed form per phase
(linear, constant velocity) by ``integrate.fdc_propagate``. These tests hold it to the linear
loop where the limit is idle, to a hand calculation of a full-range move, to an independent
fine-step model, to the box, to the step size and to the domain randomization's bandwidth scale.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from aerobat_gym.params import AerobatParams, FDCParams, ParameterError
from aerobat_gym.physics import Simulator
from aerobat_gym.physics import integrate as it

SERVO = FDCParams.micro_servo()  # 5 Hz, 50 mm/s
STILL = {"aero.enabled": False, "world.gravity": 0.0}


def _servo_params(**extra) -> AerobatParams:
    return AerobatParams().replace({**SERVO, **STILL, **extra})


def test_micro_servo_preset_has_the_documented_bandwidth_and_speed():
    p = _servo_params()
    assert p.fdc.bandwidth_hz == pytest.approx(5.0, rel=1e-12)
    assert p.fdc.damping_ratio == pytest.approx(1.0, rel=1e-12)
    assert p.fdc.v_max == 0.05
    # the v1 loop: omega_n 200 rad/s, critically damped: 0.6436 omega_n = 20.5 Hz, no limit
    d = AerobatParams.paper_2021().fdc
    assert d.bandwidth_hz == pytest.approx(200.0 * math.sqrt(math.sqrt(2) - 1) / (2 * math.pi))
    assert d.v_max == math.inf
    # the default is the micro servo
    assert AerobatParams().fdc == _servo_params().fdc


@pytest.mark.parametrize("bad", [0.0, -0.05, float("nan")])
def test_bad_rate_limit_is_refused_with_its_range(bad):
    with pytest.raises(ParameterError, match=r"FDCParams.v_max.*speed > 0 m/s, or inf"):
        AerobatParams().replace({"fdc.v_max": bad})
    with pytest.raises(ParameterError, match=r"v_max = True is invalid; valid: a number"):
        AerobatParams().replace({"fdc.v_max": True})


@pytest.mark.parametrize("kp, kd", [(4e4, 400.0), (4e4, 250.0), (4e4, 600.0), (2382.7, 97.6)])
def test_without_rate_limit_the_propagation_is_the_linear_transition(kp, kd):
    rng = np.random.default_rng(1)
    for _ in range(20):
        x0, v0 = rng.uniform(-0.015, 0.015), rng.uniform(-1.0, 1.0)
        tau = rng.uniform(1e-4, 5e-3)
        P = it.fdc_transition(kp, kd, tau)
        x, v, a = it.fdc_propagate(x0, v0, tau, kp, kd, math.inf)
        want = P @ np.array([x0, v0])
        assert x == pytest.approx(want[0], rel=1e-11, abs=1e-16)
        assert v == pytest.approx(want[1], rel=1e-11, abs=1e-14)
        assert a == pytest.approx(-kp * want[0] - kd * want[1], rel=1e-9, abs=1e-9)


def test_default_is_no_limit_and_an_idle_limit_changes_nothing():
    """v_max = inf is the v1 robot's; a finite limit that the loop never reaches runs the
    rate-limited code and gives the same flight to round-off."""
    base = AerobatParams.paper_2021()
    assert base.fdc.v_max == math.inf
    sim_a = Simulator(base)
    sim_b = Simulator(base.replace({"fdc.v_max": 1e3}))
    kin = sim_a.named.step_constants
    assert kin.fdc_vmax[0] == math.inf and sim_b.named.step_constants.fdc_vmax[0] == 1e3
    target = sim_a.fdc_min + 0.7 * (sim_a.fdc_max - sim_a.fdc_min)
    for sim in (sim_a, sim_b):
        sim.reset()
        sim.step(target, 0.05)
    sa, sb = sim_a.get_state()[0], sim_b.get_state()[0]
    fdc = slice(it.S.fdc_lengths, it.S.fdc_lengths + 8)
    np.testing.assert_allclose(sb[fdc], sa[fdc], rtol=0, atol=1e-13)
    np.testing.assert_allclose(sb, sa, rtol=1e-9, atol=1e-11)


def _arrival_time(x0, kp, kd, vmax, band):
    """First time |x| <= band after a step from x0 at rest: bisection on fdc_propagate."""
    lo, hi = 0.0, 2.0
    ts = np.linspace(0.0, hi, 4001)
    xs = np.array([it.fdc_propagate(x0, 0.0, t, kp, kd, vmax)[0] for t in ts])
    k = int(np.argmax(np.abs(xs) <= band))
    lo, hi = ts[k - 1], ts[k]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if abs(it.fdc_propagate(x0, 0.0, mid, kp, kd, vmax)[0]) <= band:
            hi = mid
        else:
            lo = mid
    return hi


def test_full_range_step_takes_range_over_vmax_plus_the_linear_settling():
    """From the bottom of L3b's range at rest to its top: the loop accelerates to v_max, moves
    at v_max until x = -Kd2 v_max / Kp2, then settles as the linear loop. Hand calculation of the
    critically damped phases (omega = sqrt(Kp2)):

    * acceleration: v(t) = -x0 omega^2 t e^{-omega t} reaches v_max at t1 (root), having moved
      d1 = -x0 (1 - (1 + omega t1) e^{-omega t1});
    * constant velocity from x0 + d1 to -2 v_max / omega;
    * linear: x(t) = -(2 / omega + t) v_max e^{-omega t}, within 2 % of the range at t3.
    """
    p = _servo_params()
    kp, kd, vmax = p.fdc.kp, p.fdc.kd, p.fdc.v_max
    w = math.sqrt(kp)
    rng_ = p.fdc_max[0] - p.fdc_min[0]  # 13.76 mm
    x0 = -rng_
    t1 = brentq(lambda t: -x0 * w * w * t * math.exp(-w * t) - vmax, 0.0, 1.0 / w)
    d1 = -x0 * (1.0 - (1.0 + w * t1) * math.exp(-w * t1))
    t2 = (x0 + d1 - (-2.0 * vmax / w)) / -vmax
    band = 0.02 * rng_
    t3 = brentq(lambda t: (2.0 / w + t) * vmax * math.exp(-w * t) - band, 0.0, 1.0)
    hand = t1 + t2 + t3
    got = _arrival_time(x0, kp, kd, vmax, band)
    assert got == pytest.approx(hand, abs=1e-9)
    # about range / v_max (0.275 s) plus the linear settling (60 ms)
    assert rng_ / vmax < got < rng_ / vmax + 0.07
    assert got == pytest.approx(0.2947, abs=5e-4)
    # the peak speed is v_max, held while the loop pushes outward
    ts = np.linspace(0.0, 0.4, 801)
    vs = np.array([it.fdc_propagate(x0, 0.0, t, kp, kd, vmax)[1] for t in ts])
    assert vs.max() == pytest.approx(vmax, rel=1e-12)
    assert np.mean(np.isclose(vs, vmax, rtol=1e-12)) > 0.5


def test_rate_limited_loop_matches_an_independent_fine_step_model():
    """A few-line NumPy model of the same loop: RK4 at 2 us on x'' = -kp x - kd x' with the
    speed clipped to v_max (the projection of the velocity on the admissible set)."""
    p = _servo_params()
    kp, kd, vmax = p.fdc.kp, p.fdc.kd, p.fdc.v_max
    x0, v0 = -0.012, 0.02
    h = 2e-6
    x, v = x0, v0
    t_end = 0.4
    samples = {}
    marks = {round(t / h): t for t in (0.05, 0.15, 0.25, 0.3, 0.4)}

    def acc(x, v):
        a = -kp * x - kd * v
        return 0.0 if abs(v) >= vmax and a * v > 0 else a

    for k in range(1, round(t_end / h) + 1):
        k1x, k1v = v, acc(x, v)
        k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
        k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
        k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v)
        x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        v = min(max(v, -vmax), vmax)
        if k in marks:
            samples[marks[k]] = (x, v)
    for t, (xr, vr) in samples.items():
        xe, ve, _ = it.fdc_propagate(x0, v0, t, kp, kd, vmax)
        assert xe == pytest.approx(xr, abs=1e-7), t
        assert ve == pytest.approx(vr, abs=1e-5), t


@pytest.mark.parametrize("kp, kd", [(2382.7, 97.6), (2382.7, 40.0), (4e4, 400.0), (4e4, 900.0)])
def test_propagation_is_exact_across_any_split_of_the_interval(kp, kd):
    """Exact integration: going T in one piece equals going T/2 twice (semigroup), through
    saturation entries and exits, for critically, under- and overdamped loops."""
    rng = np.random.default_rng(7)
    vmax = 0.05
    for _ in range(60):
        x0 = rng.uniform(-0.015, 0.015)
        v0 = rng.uniform(-vmax, vmax)
        T = rng.uniform(1e-3, 0.2)
        one = it.fdc_propagate(x0, v0, T, kp, kd, vmax)
        half = it.fdc_propagate(x0, v0, 0.5 * T, kp, kd, vmax)
        two = it.fdc_propagate(half[0], half[1], 0.5 * T, kp, kd, vmax)
        assert two[0] == pytest.approx(one[0], abs=1e-13)
        assert two[1] == pytest.approx(one[1], abs=1e-11)
        assert abs(one[1]) <= vmax * (1 + 1e-12)


def _fdc_run(params, dt, duration, refs_every, seed=3):
    p = params.replace({"sim.dt": dt})
    sim = Simulator(p)
    sim.reset()
    rng = np.random.default_rng(seed)
    lengths, rates = [sim.fdc_lengths()[0].copy()], [sim.fdc_rates()[0].copy()]
    n_per = round(refs_every / dt)
    for _ in range(round(duration / refs_every)):
        ref = sim.fdc_min + rng.uniform(0, 1, 4) * (sim.fdc_max - sim.fdc_min)
        for _ in range(n_per):
            sim.step(ref, dt)
            lengths.append(sim.fdc_lengths()[0].copy())
            rates.append(sim.fdc_rates()[0].copy())
    return np.array(lengths), np.array(rates), sim


def test_fdc_lengths_are_continuous_rate_limited_and_stay_in_the_box():
    dt = 2.5e-3
    lengths, rates, sim = _fdc_run(_servo_params(), dt, 1.0, 0.04)
    lo8, hi8 = np.tile(sim.fdc_min, 2), np.tile(sim.fdc_max, 2)
    assert np.all(lengths >= lo8 - 1e-15) and np.all(lengths <= hi8 + 1e-15)
    # continuous and rate limited: no step moves an FDC farther than v_max dt
    assert np.abs(np.diff(lengths, axis=0)).max() <= 0.05 * dt * (1 + 1e-9)
    assert np.abs(rates).max() <= 0.05 * (1 + 1e-12)
    # the references jump across the box every 40 ms: the limit is active (15 % of the samples
    # over the four FDCs; L3b, the longest range, most)
    assert np.mean(np.isclose(np.abs(rates), 0.05, rtol=1e-9)) > 0.1
    # and the default loop, no limit, also stays in the box under the same commands
    lengths_d, _, _ = _fdc_run(AerobatParams().replace(STILL), dt, 0.4, 0.04)
    assert np.all(lengths_d >= lo8 - 1e-15) and np.all(lengths_d <= hi8 + 1e-15)


def test_fdc_lengths_do_not_depend_on_the_step():
    """References held over 40 ms windows: the lengths at the window ends are the same at dt,
    dt/2 and dt/4 (to round-off): the loop is integrated exactly, not approximated."""
    ends = []
    for dt in (2.5e-3, 1.25e-3, 6.25e-4):
        lengths, _, _ = _fdc_run(_servo_params(), dt, 0.4, 0.04)
        ends.append(lengths[:: round(0.04 / dt)])
    np.testing.assert_allclose(ends[1], ends[0], rtol=0, atol=1e-13)
    np.testing.assert_allclose(ends[2], ends[0], rtol=0, atol=1e-13)


def test_bandwidth_scale_sweep_has_no_cliff():
    """DomainRandomization.fdc_bandwidth_scale multiplies omega_n (kp by s^2, kd by s) and leaves
    v_max. Over s in [0.5, 2] (its default range is [0.7, 1.0]) the actuator's response to a
    full-range step changes smoothly: the change between neighbouring scales varies slowly
    along the sweep (a cliff would put one change far above its neighbours), and the move time
    is monotone in s."""
    p = _servo_params()
    scales = np.linspace(0.5, 2.0, 61)
    ts = np.linspace(0.0, 0.5, 201)
    x0 = -(p.fdc_max[0] - p.fdc_min[0])
    band = 0.02 * -x0
    trajs, arrivals = [], []
    for s in scales:
        kp, kd = p.fdc.kp * s * s, p.fdc.kd * s
        trajs.append([it.fdc_propagate(x0, 0.0, t, kp, kd, p.fdc.v_max)[0] for t in ts])
        arrivals.append(_arrival_time(x0, kp, kd, p.fdc.v_max, band))
    trajs = np.array(trajs)
    step = np.abs(np.diff(trajs, axis=0)).max(axis=1)
    ratio = step[1:] / step[:-1]
    assert 1 / 1.3 < ratio.min() and ratio.max() < 1.3, (ratio.min(), ratio.max())
    arrivals = np.array(arrivals)
    assert np.all(np.diff(arrivals) < 0)  # faster loop, earlier arrival
    jumps = np.abs(np.diff(arrivals))
    ratio = jumps[1:] / jumps[:-1]
    assert 1 / 1.3 < ratio.min() and ratio.max() < 1.3, (ratio.min(), ratio.max())
    # the rate limit dominates: over a 4x bandwidth range the move time changes by 27 %
    # (0.351 s at s = 0.5, 0.275 s at s = 2), against 4x for the linear loop alone
    assert arrivals[0] / arrivals[-1] < 1.3
