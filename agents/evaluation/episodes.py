"""One evaluation episode: fly it, record its traces, and compute its metrics with
:mod:`aerobat_gym.metrics` (the module the reproduction and the training callbacks use)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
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

    :func:`run_episodes` flies many seeds at once, with the same samples.
    """
    base = env.unwrapped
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
    n_act = int(np.prod(env.action_space.shape))
    samples = {
        "t": np.asarray(t),
        "err": np.asarray(err),
        "pitch": np.asarray(pitch, dtype=float),
        "ref": np.asarray(ref, dtype=float),
        "vz": np.asarray(vz),
        "actions": np.asarray(actions).reshape(-1, n_act),
    }
    limit = limit or base.max_episode_steps
    return _episode(base, seed, samples, limit, total, terms, terminated, reason)


#: Most robots in one batch of :func:`run_episodes` (more seeds fly in several batches).
MAX_BATCH = 100


def run_episodes(
    make_venv, policy, seeds: Sequence[int], on_end: Callable[[int], Any] | None = None
) -> list[Episode]:
    """The episodes of :func:`run_episode` for every seed, flown together: row i of a vector
    env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``, whose rows are the
    single env's, seeded alike) flies ``seeds[i]``, with one batched ``policy.predict`` per
    control step for all rows. Each episode is exactly the one :func:`run_episode` records on
    a single env made with the same arguments, from ``reset(seed=seeds[i])``.

    Rows end at their own step (termination or the time limit) and are recorded up to it; what
    the vector env does with them afterwards (its autoreset) is not looked at. The policy gets
    back its (rows, ...) state at every step, None at the reset.

    Args:
        make_venv: ``make_venv(n)`` returns a new vector env of n rows (it is closed here).
        policy: ``predict(obs (n, obs_dim), state, deterministic)`` -> ((n, act_dim), state),
            row i's action the one it gives for row i's observation alone.
        seeds: episode seeds, integers >= 0 (at most :data:`MAX_BATCH` fly per batch).
        on_end: called with the number of episodes that ended at a step (a progress bar's
            ``update``).

    Returns:
        One :class:`Episode` per seed, in order.
    """
    out: list[Episode] = []
    for start in range(0, len(seeds), MAX_BATCH):
        chunk = [int(s) for s in seeds[start : start + MAX_BATCH]]
        venv = make_venv(len(chunk))
        try:
            out += _run_batch(venv, policy, chunk, on_end)
        finally:
            venv.close()
    return out


def _run_batch(
    venv, policy, seeds: list[int], on_end: Callable[[int], Any] | None
) -> list[Episode]:
    base = venv.unwrapped
    n = len(seeds)
    if base.num_envs != n:
        raise ValueError(f"the vector env has {base.num_envs} rows for {n} seeds")
    limit = int(base.max_episode_steps)
    n_act = int(np.prod(base.single_action_space.shape))
    obs, info = venv.reset(seed=seeds)
    # (n, limit + 1) samples: column k after k control steps (every row alive at step k has
    # taken exactly k steps: all start together)
    names = ("t", "err", "pitch", "ref", "vz")
    rec = {name: np.empty((n, limit + 1)) for name in names}
    rec["actions"] = np.empty((n, limit, n_act))
    keys = {"t": "time", "err": "pitch_error", "pitch": "pitch", "ref": "pitch_ref"}
    for name, key in keys.items():
        rec[name][:, 0] = info[key]
    rec["vz"][:, 0] = base.sim.body_velocity()[:, 2]
    total = np.zeros(n)
    terms: dict[str, np.ndarray] = {}
    alive = np.ones(n, dtype=bool)
    steps = np.zeros(n, dtype=np.int64)
    ended_terminated = np.zeros(n, dtype=bool)
    reasons = [""] * n
    state = None
    k = 0
    while alive.any():
        action, state = policy.predict(obs, state=state, deterministic=True)
        obs, reward, terminated, truncated, info = venv.step(action)
        k += 1
        rows = np.flatnonzero(alive)
        total[rows] += reward[rows]
        for key, value in info.items():
            if key.startswith("reward_"):
                terms.setdefault(key, np.zeros(n))[rows] += value[rows]
        for name, key in keys.items():
            rec[name][rows, k] = info[key][rows]
        rec["vz"][rows, k] = base.sim.body_velocity()[rows, 2]
        rec["actions"][rows, k - 1] = np.asarray(action)[rows]
        ended = rows[terminated[rows] | truncated[rows]]
        for i in ended:
            alive[i] = False
            steps[i] = k
            ended_terminated[i] = bool(terminated[i])
            if terminated[i]:
                reasons[i] = info["termination_reason"][i]
        if on_end is not None and len(ended):
            on_end(len(ended))
    episodes = []
    for i, seed in enumerate(seeds):
        m = int(steps[i])
        samples = {name: rec[name][i, : m + 1] for name in names}
        samples["actions"] = rec["actions"][i, :m]
        row_terms = {key: float(v[i]) for key, v in terms.items()}
        end = (bool(ended_terminated[i]), reasons[i])
        episodes.append(_episode(base, seed, samples, limit, float(total[i]), row_terms, *end))
    return episodes


def _episode(
    base,
    seed: int | None,
    samples: dict[str, np.ndarray],
    limit: int,
    total: float,
    terms: dict[str, float],
    terminated: bool,
    reason: str,
) -> Episode:
    """An :class:`Episode` from its samples (K,) ``t``, ``err``, ``pitch``, ``ref``, ``vz``
    and (K - 1, act_dim) ``actions`` on an env (single or vector: ``base`` is unwrapped) whose
    time limit is ``limit`` steps."""
    spb = samples_per_beat(1.0 / base.sim.params.crank.freq_hz, base.control_dt)
    half = 0.5 * (base.sim.fdc_max - base.sim.fdc_min)
    n_act = samples["actions"].shape[1]
    m = episode_metrics(
        samples["t"],
        samples["err"],
        samples["vz"],
        samples["actions"],
        samples_per_beat=spb,
        episode_samples=limit + 1,
        survived=not terminated,
        error_limit=base.task.pitch_error_limit,
        action_half_range=np.resize(half, n_act),
    )
    pitch_deg = np.degrees(samples["pitch"])
    row = {
        "seed": None if seed is None else int(seed),
        "return": float(total),
        **m.to_dict(),
        "termination_reason": reason,
        **terms,
    }
    trace = {
        "t": np.asarray(samples["t"], dtype=float),
        "pitch_deg": pitch_deg,
        "pitch_wingbeat_deg": wingbeat_mean(pitch_deg, spb),
        "pitch_ref_deg": np.degrees(samples["ref"]),
    }
    return Episode(row, trace)
