"""aerobat_gym.metrics: the wingbeat mean, settling time, RMS, limit-cycle change and the
per-episode metrics of an evaluation, checked on signals whose answer is known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerobat_gym.metrics import (
    beat_relative_change,
    episode_metrics,
    failed_error,
    judged_error,
    limit_cycle_time,
    rms,
    samples_per,
    samples_per_beat,
    settling_time,
    tail_mean,
    time_from_which,
    wingbeat_mean,
    wingbeat_rmse,
)

SPB = 20  # samples per wingbeat
DT = 0.005  # s, so one wingbeat is 0.1 s (10 Hz)


def test_wingbeat_mean_is_a_trailing_average_nan_over_the_first_beat() -> None:
    m = wingbeat_mean(np.arange(10.0), 4)
    assert np.all(np.isnan(m[:4]))
    np.testing.assert_allclose(m[4:], [2.5, 3.5, 4.5, 5.5, 6.5, 7.5])


@pytest.mark.parametrize("phase", [0.0, 0.7, 2.0])
def test_wingbeat_mean_of_a_sinusoid_at_the_wingbeat_frequency_is_its_offset(phase) -> None:
    t = np.arange(10 * SPB + 1) * DT
    offset = 0.6
    x = offset + 0.3 * np.sin(2 * math.pi * t / (SPB * DT) + phase)
    m = wingbeat_mean(x, SPB)
    np.testing.assert_allclose(m[SPB:], offset, atol=1e-12)


def test_wingbeat_mean_averages_each_column_along_axis_0() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 2, 3))
    m = wingbeat_mean(x, 5)
    assert m.shape == x.shape
    np.testing.assert_allclose(m[17], x[13:18].mean(axis=0), rtol=1e-12)


def test_time_from_which() -> None:
    t = np.arange(5.0)
    assert time_from_which(np.array([True, False, True, True, True]), t) == 2.0
    assert time_from_which(np.ones(5, bool), t) == 0.0
    assert time_from_which(np.array([True, False]), t[:2]) is None
    assert time_from_which(np.array([], bool), t[:0]) is None


def test_settling_time_of_a_first_order_step_response() -> None:
    # x = 1 - exp(-t / tau) enters the 2 % band at t = tau ln 50 and stays there
    tau = 0.2
    t = np.arange(0.0, 3.0, 1e-3)
    x = 1.0 - np.exp(-t / tau)
    ts = settling_time(t, x, 1.0, 0.02)
    assert ts is not None
    assert tau * math.log(50.0) <= ts < tau * math.log(50.0) + 1e-3


def test_settling_time_counts_the_last_excursion_not_the_first_entry() -> None:
    t = np.arange(7.0)
    x = np.array([1.0, 0.0, 0.05, 0.5, 0.05, 0.0, 0.0])  # in the band at t = 1, out at t = 3
    assert settling_time(t, x, 0.0, 0.1) == 4.0


def test_settling_time_skips_nan_and_reports_not_settled() -> None:
    t = np.arange(6.0)
    x = np.array([np.nan, np.nan, 0.5, 0.01, 0.0, 0.0])
    assert settling_time(t, x, 0.0, 0.1) == 3.0
    assert settling_time(t, np.array([np.nan, np.nan, 0.0, 0.0, 0.0, 0.0]), 0.0, 0.1) == 2.0
    assert settling_time(t, x + 1.0, 0.0, 0.1) is None
    assert settling_time(t, np.full(6, np.nan), 0.0, 0.1) is None


def test_rms() -> None:
    t = np.arange(4 * SPB) * DT
    assert rms(2.0 * np.sin(2 * math.pi * t / (SPB * DT))) == pytest.approx(math.sqrt(2.0))
    assert rms(np.full(7, -3.0)) == pytest.approx(3.0)
    assert rms(np.array([3.0, -4.0])) == pytest.approx(math.sqrt(12.5))


def test_limit_cycle_change_of_an_exactly_periodic_signal_is_zero() -> None:
    t = np.arange(30 * SPB + 1) * DT
    w = 2 * math.pi / (SPB * DT)
    states = np.column_stack([0.5 + 0.2 * np.sin(w * t), np.cos(w * t + 0.3), np.full_like(t, 2.0)])
    beats = np.arange(0, t.size, SPB)
    change = beat_relative_change(states[beats])
    assert change.shape == (30,)
    assert np.all(change < 1e-12)
    assert limit_cycle_time(t[beats], change, 0.01) == pytest.approx(t[beats][1])


def test_limit_cycle_change_of_a_decaying_transient() -> None:
    # x_k = 1 + 0.5^k: |x_k - x_(k-1)| / |x_k| = 0.5^k / (1 + 0.5^k), below 1 % from k = 7
    k = np.arange(12)
    states = (1.0 + 0.5**k)[:, None]
    change = beat_relative_change(states)
    np.testing.assert_allclose(change, 0.5 ** k[1:] / (1.0 + 0.5 ** k[1:]), rtol=1e-12)
    assert limit_cycle_time(0.1 * k, change, 0.01) == pytest.approx(0.7)


def test_limit_cycle_time_needs_two_beats_and_a_final_change_below_tol() -> None:
    assert beat_relative_change(np.ones((1, 7))).shape == (0,)
    assert limit_cycle_time(np.array([0.0]), np.array([]), 0.01) is None
    assert limit_cycle_time(np.arange(3.0), np.array([0.0, 0.5]), 0.01) is None


# per-episode metrics of an evaluation (aerobat_gym.metrics.episode_metrics)

CONTROL_DT = 0.02  # s: an env's 50 Hz control step, 5 samples per 10 Hz wingbeat
M = 5


def test_samples_per_beat() -> None:
    assert samples_per_beat(0.1, CONTROL_DT) == M
    assert samples_per_beat(0.1, 0.1 / 3) == 3
    for dt in (0.03, 0.2):
        with pytest.raises(ValueError, match="whole number of samples"):
            samples_per_beat(0.1, dt)


def test_samples_per_names_the_span_it_cannot_divide() -> None:
    assert samples_per(5.0, CONTROL_DT, "duration") == 250
    assert samples_per(0.02, 0.005, "control_dt") == 4
    with pytest.raises(ValueError, match=r"duration = 5.01 s is not a whole number of samples"):
        samples_per(5.01, CONTROL_DT, "duration")


def test_wingbeat_rmse_of_an_offset_sinusoid_is_its_offset() -> None:
    t = np.arange(251) * CONTROL_DT
    err = 0.05 + 0.3 * np.sin(2 * math.pi * 10.0 * t + 1.1)  # 10 Hz swing about 0.05 rad
    assert wingbeat_rmse(err, M) == pytest.approx(0.05, rel=1e-9)
    assert rms(err) == pytest.approx(math.sqrt(0.05**2 + 0.3**2 / 2), rel=1e-2)
    assert wingbeat_rmse(np.array([0.0, 2.0]), M) == pytest.approx(math.sqrt(2.0))  # < 1 beat


def test_judged_error_keeps_a_survived_episode_and_charges_a_terminated_one() -> None:
    err = np.array([0.1, -0.2])
    np.testing.assert_array_equal(
        judged_error(err, episode_samples=4, survived=True, error_limit=1.5), err
    )
    np.testing.assert_array_equal(
        judged_error(err, episode_samples=4, survived=False, error_limit=1.5),
        failed_error(err, 4, 1.5),
    )


def test_tail_mean_takes_whole_wingbeats() -> None:
    x = np.arange(23.0)
    assert tail_mean(x, 10, M) == pytest.approx(np.mean(x[-10:]))
    assert tail_mean(x, 12, M) == pytest.approx(np.mean(x[-10:]))  # rounded down to 2 beats
    assert tail_mean(x, 3, M) == pytest.approx(np.mean(x[-5:]))  # at least one beat
    assert tail_mean(x[:4], 100, M) == pytest.approx(1.5)  # all of a short series
    xy = np.column_stack([x, 2 * x])  # along axis 0, column by column
    np.testing.assert_allclose(tail_mean(xy, 10, M), [np.mean(x[-10:]), 2 * np.mean(x[-10:])])


def test_failed_error_carries_the_limit_with_the_last_sign() -> None:
    np.testing.assert_array_equal(
        failed_error(np.array([0.1, -0.5]), 4, 1.5), [0.1, -0.5, -1.5, -1.5]
    )
    np.testing.assert_array_equal(failed_error(np.array([0.2, np.nan]), 3, 1.5), [0.2, 1.5, 1.5])
    np.testing.assert_array_equal(failed_error(np.array([0.3]), 1, 1.5), [0.3])


def _episode(err, vz=None, actions=None, *, survived=True, steps=None, half=(1.0,)):
    """episode_metrics of a recorded error series at the control rate."""
    err = np.asarray(err, dtype=float)
    k = err.size
    t = np.arange(k) * CONTROL_DT
    vz = np.zeros(k) if vz is None else np.asarray(vz, dtype=float)
    actions = np.zeros((k - 1, len(half))) if actions is None else np.asarray(actions, float)
    return episode_metrics(
        t, err, vz, actions, samples_per_beat=M, episode_samples=(steps or k - 1) + 1,
        survived=survived, error_limit=math.pi / 2, action_half_range=np.asarray(half),
    )  # fmt: skip


def test_a_constant_error_has_that_rmse_and_never_settles_outside_the_band() -> None:
    m = _episode(np.full(251, math.radians(5.0)))
    assert m.pitch_rmse == pytest.approx(math.radians(5.0))
    assert m.pitch_rmse_wingbeat == pytest.approx(math.radians(5.0))
    assert not m.settled and m.settling_time_s == pytest.approx(5.0)  # censored at T
    inside = _episode(np.full(251, math.radians(2.0)))
    assert inside.settled and inside.settling_time_s == pytest.approx(M * CONTROL_DT)


def test_the_wingbeat_swing_counts_in_the_instantaneous_rmse_only() -> None:
    # a 17 deg swing at the wingbeat frequency about the reference: the wingbeat mean is on it
    t = np.arange(251) * CONTROL_DT
    amp = math.radians(8.5)
    err = amp * np.sin(2 * math.pi * 10.0 * t + 0.4)
    m = _episode(err)
    assert m.pitch_rmse == pytest.approx(amp / math.sqrt(2), rel=1e-2)
    assert m.pitch_rmse_wingbeat < 1e-12
    assert m.settled and m.settling_time_s == pytest.approx(0.1)  # from the first full beat


def test_settling_time_is_when_the_wingbeat_mean_enters_the_band_for_good() -> None:
    t = np.arange(251) * CONTROL_DT
    err = np.where(t < 1.0, math.radians(20.0), 0.0)
    m = _episode(err)
    # one 20 deg sample puts the 5-sample mean at 4 deg: inside once a whole beat from 1 s is
    # averaged
    assert m.settled and m.settling_time_s == pytest.approx(1.0 + (M - 1) * CONTROL_DT)


def test_a_terminated_episode_is_charged_the_limit_for_the_rest_of_its_time() -> None:
    err = np.full(51, math.radians(2.0))  # 1 s flown of a 5 s episode, inside the band
    m = _episode(err, survived=False, steps=250)
    assert not m.survived and not m.settled and m.settling_time_s == pytest.approx(5.0)
    assert m.duration_s == pytest.approx(1.0)
    expected = math.sqrt((51 * math.radians(2.0) ** 2 + 200 * (math.pi / 2) ** 2) / 251)
    assert m.pitch_rmse == pytest.approx(expected)
    assert m.pitch_rmse_wingbeat > math.radians(60.0)
    # flying well until failing never beats flying badly to the end
    assert m.pitch_rmse > _episode(np.full(251, math.radians(45.0))).pitch_rmse


def test_effort_travel_and_sink_rate() -> None:
    k = 251
    actions = np.tile([[0.5, -0.5]], (k - 1, 1))
    actions[::2] *= -1.0  # every step the references swap ends: travel 2 * 0.5 per component
    half = (2e-3, 1e-3)  # m per unit action
    vz = np.where(np.arange(k) < k - 100, 1.0, -5.5)  # sinking 5.5 m/s over the last 2 s
    m = _episode(np.zeros(k), vz, actions, half=half)
    assert m.fdc_effort == pytest.approx(0.5)
    assert m.fdc_travel == pytest.approx((k - 2) * 1.0 * (2e-3 + 1e-3) / 5.0)
    assert m.sink_rate == pytest.approx(5.5)
    d = m.to_dict()
    assert d["fdc_travel_mm_s"] == pytest.approx(m.fdc_travel * 1e3)
    assert d["pitch_rmse_deg"] == pytest.approx(0.0) and d["sink_rate_m_s"] == 5.5
    clipped = _episode(np.zeros(k), actions=np.full((k - 1, 1), 3.0))
    assert clipped.fdc_effort == 1.0  # the env clips actions into [-1, 1]


def test_settled_rmse_leaves_out_the_first_second() -> None:
    from aerobat_gym.metrics import settled_rmse, wingbeat_rmse

    dt, spb = 0.02, 5
    t = np.arange(251) * dt
    err = np.where(t < 0.9, math.radians(40.0), math.radians(2.0))  # a transient, then 2 deg
    assert settled_rmse(err, spb, dt, 1.0) == pytest.approx(math.radians(2.0))
    assert wingbeat_rmse(err, spb) > math.radians(10.0)  # the whole episode keeps it
    assert math.isnan(settled_rmse(err[:40], spb, dt, 1.0))  # shorter than the window
