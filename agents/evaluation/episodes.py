"""One evaluation episode: fly it, record its traces, and compute its metrics with
:mod:`aerobat_gym.metrics` (the module the reproduction and the training callbacks use)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from aerobat_gym.metrics import episode_metrics, samples_per_beat, wingbeat_mean

#: Per-episode metrics aggregated over episodes: (key, table heading, cell format). The
#: survival and "settled" columns are fractions (their mean; an IQM of 0/1 values is not
#: informative).
METRICS: tuple[tuple[str, str, str], ...] = (
    ("return", "return", "{:.1f}"),
    ("pitch_rmse_wingbeat_deg", "pitch RMSE, wingbeat mean (deg)", "{:.2f}"),
    ("pitch_rmse_settled_deg", "pitch RMSE, settled window (deg)", "{:.2f}"),
    ("pitch_rmse_deg", "pitch RMSE, instantaneous (deg)", "{:.2f}"),
    ("settling_time_s", "settling time (s)", "{:.2f}"),
    ("survived", "survival", "{:.0%}"),
    ("fdc_effort", "FDC effort mean abs(a)", "{:.3f}"),
    ("sink_rate_m_s", "sink rate (m/s)", "{:.2f}"),
    ("settled", "settled", "{:.0%}"),
    ("fdc_travel_mm_s", "FDC travel (mm/s)", "{:.0f}"),
)
#: Metrics that are fractions of episodes: their mean is the statistic.
FRACTIONS = frozenset({"survived", "settled"})
#: The metrics of the Markdown tables and the interval plot (the rest are in the JSON).
TABLE_METRICS = METRICS[:8]


@dataclass
class Episode:
    """A recorded episode.

    Attributes:
        row: the metrics (:data:`METRICS`), every ``reward_*`` term summed, seed,
            termination reason.
        trace: (K,) arrays ``t`` (s), ``pitch_deg``, ``pitch_wingbeat_deg`` (trailing
            wingbeat mean, NaN over the first beat) and ``pitch_ref_deg``.
    """

    row: dict[str, Any]
    trace: dict[str, np.ndarray]


def beat_samples(env) -> int:
    """Control steps in one wingbeat of a (wrapped) Aerobat env.

    Raises:
        ValueError: the wingbeat is not a whole number of control steps.
    """
    base = env.unwrapped
    return samples_per_beat(1.0 / base.sim.params.crank.freq_hz, base.control_dt)


def run_episode(env, policy, seed: int | None) -> Episode:
    """One deterministic episode of ``policy`` on ``env`` (Gymnasium-wrapped, with its time
    limit) from ``reset(seed=seed)`` (None: the env's generator continues).

    Samples are taken at the reset and after every control step: pitch and its error from
    ``info`` (the true state, also under sensor noise), the vertical velocity from the
    simulator's ``body_velocity()``. ``policy.predict`` gets back at each step the state it
    returned at the previous one (None at the reset): a policy with memory (a trained run's
    frame stack, :mod:`agents.frame_stack`) keeps it there.
    """
    base = env.unwrapped
    spb = beat_samples(env)
    obs, info = env.reset(seed=seed)
    t, err, pitch, ref = [info["time"]], [info["pitch_error"]], [info["pitch"]], [info["pitch_ref"]]
    vz = [float(base.sim.body_velocity()[0, 2])]
    actions: list[np.ndarray] = []
    terms: dict[str, float] = {}
    total = 0.0
    terminated = truncated = False
    reason = ""
    state = None  # a policy's memory of the episode (a frame stack), none at the reset
    while not (terminated or truncated):
        action, state = policy.predict(obs, state=state, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        for key, value in info.items():
            if key.startswith("reward_"):
                terms[key] = terms.get(key, 0.0) + float(value)
        t.append(info["time"])
        err.append(info["pitch_error"])
        pitch.append(info["pitch"])
        ref.append(info["pitch_ref"])
        vz.append(float(base.sim.body_velocity()[0, 2]))
        actions.append(np.asarray(action, dtype=float))
        reason = info.get("termination_reason", "") if terminated else ""
    limit = env.spec.max_episode_steps if env.spec is not None else None
    half = 0.5 * (base.sim.fdc_max - base.sim.fdc_min)
    n_act = int(np.prod(env.action_space.shape))
    m = episode_metrics(
        np.asarray(t),
        np.asarray(err),
        np.asarray(vz),
        np.asarray(actions).reshape(-1, n_act),
        samples_per_beat=spb,
        episode_samples=(limit or base.max_episode_steps) + 1,
        survived=not terminated,
        error_limit=base.task.pitch_error_limit,
        action_half_range=np.resize(half, n_act),
    )
    pitch_deg = np.degrees(np.asarray(pitch, dtype=float))
    row = {
        "seed": None if seed is None else int(seed),
        "return": float(total),
        **m.to_dict(),
        "termination_reason": reason,
        **terms,
    }
    trace = {
        "t": np.asarray(t, dtype=float),
        "pitch_deg": pitch_deg,
        "pitch_wingbeat_deg": wingbeat_mean(pitch_deg, spb),
        "pitch_ref_deg": np.degrees(np.asarray(ref, dtype=float)),
    }
    return Episode(row, trace)
