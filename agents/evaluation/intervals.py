"""Interquartile means and means with stratified-bootstrap confidence intervals (rliable), and
the issue's target as a check on them.

Scores of one policy row are a matrix (E episodes, S training runs): rliable's (runs, tasks)
layout with the training runs as its strata. The stratified bootstrap resamples the E
episodes of each run independently, so every run keeps its weight (a run that failed more
episodes does not count more); the baseline and a single run are one stratum (a plain
bootstrap over episodes). The aggregates are over all E x S scores (rliable's IQM: the 25 %
trimmed mean of the pooled scores). The intervals are conditional on the trained runs: three
seeds cannot estimate the spread of training itself, which is why each run also has its own
row.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Bootstrap settings (rliable's percentile method).
CONFIDENCE = 0.95
DEFAULT_REPS = 10_000
BOOTSTRAP_SEED = 0
#: The benchmark's target: PPO's wingbeat-mean pitch RMSE at least this fraction below the
#: paper's controller's.
TARGET_REDUCTION = 0.30
TARGET_METRIC = "pitch_rmse_wingbeat_deg"
#: The v2 tasks' target metric: the same RMSE over the settled window (after the first second).
#: They start in flight, so what is left of the start's transient is the controller's doing;
#: the v1 tasks start at rest, and their verdicts stay on the whole episode (docs/evaluation.md).
SETTLED_TARGET_METRIC = "pitch_rmse_settled_deg"
#: How a verdict line names each target metric.
METRIC_WORDS = {
    TARGET_METRIC: "wingbeat-mean pitch RMSE",
    SETTLED_TARGET_METRIC: "settled-window wingbeat-mean pitch RMSE",
}
#: The protocol's minimum held-out episodes per policy and training runs of the trained
#: policy (docs/evaluation.md).
MIN_EPISODES = 50
MIN_TRAINING_SEEDS = 3


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its confidence interval."""

    value: float
    low: float
    high: float

    def to_json(self) -> dict[str, Any]:
        return {"value": self.value, "ci": [self.low, self.high]}


@contextlib.contextmanager
def _seeded_global_rng(seed: int) -> Iterator[None]:
    """rliable's bootstrap draws from NumPy's global generator (``np.random.choice``): seed it
    for reproducible intervals and give the caller's state back afterwards."""
    state = np.random.get_state()  # noqa: NPY002  (rliable's generator)
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def interval_estimates(
    scores: Mapping[Any, np.ndarray],
    *,
    reps: int = DEFAULT_REPS,
    confidence: float = CONFIDENCE,
    seed: int = BOOTSTRAP_SEED,
) -> dict[Any, dict[str, list[Estimate]]]:
    """IQM and mean of every metric, each with its stratified-bootstrap interval (rliable).

    Args:
        scores: per row, (E, S, M) scores: E episodes of S runs, M metrics, all finite.
        reps: bootstrap replications.
        confidence: interval coverage.
        seed: seed of the bootstrap draws.

    Returns:
        Per row, ``{"iqm": [M estimates], "mean": [M estimates]}``.

    Each metric's interval is that of its own bootstrap distribution: rliable draws the
    resampled episode of each score independently, so the metrics of one episode are not
    resampled together, which leaves every metric's interval as it would be alone.
    """
    from rliable import library as rly

    def aggregates(x: np.ndarray) -> np.ndarray:
        flat = x.reshape(-1, x.shape[-1])
        return np.concatenate([iqm_columns(flat), flat.mean(axis=0)])

    arrays = {}
    for name, x in scores.items():
        x = np.asarray(x, dtype=float)
        if x.ndim != 3 or not np.all(np.isfinite(x)):
            raise ValueError(f"{name}: scores must be a finite (episodes, runs, metrics) array")
        arrays[name] = x
    with _seeded_global_rng(seed):
        points, intervals = rly.get_interval_estimates(
            arrays, aggregates, reps=reps, confidence_interval_size=confidence
        )
    out = {}
    for name, x in arrays.items():
        m = x.shape[-1]
        est = [
            Estimate(float(p), float(lo), float(hi))
            for p, lo, hi in zip(points[name], *intervals[name], strict=True)
        ]
        out[name] = {"iqm": est[:m], "mean": est[m:]}
    return out


def iqm_columns(x: np.ndarray) -> np.ndarray:
    """The interquartile mean of each column of (n, M) ``x``: sorted, floor(n / 4) values
    dropped at each end, the rest averaged. This is rliable's ``aggregate_iqm``
    (``scipy.stats.trim_mean(column, 0.25)``) for M columns in one sort, which makes the
    bootstrap ~10x faster; tests/test_evaluation.py checks that they agree."""
    v = np.sort(np.asarray(x, dtype=float), axis=0)
    k = v.shape[0] // 4
    return v[k : v.shape[0] - k].mean(axis=0)


def target_metric(env_id: str) -> str:
    """The metric a task's verdict is judged on: :data:`SETTLED_TARGET_METRIC` for a v2 id
    (its episodes start in flight), else :data:`TARGET_METRIC` (the whole episode)."""
    return SETTLED_TARGET_METRIC if env_id.endswith("-v2") else TARGET_METRIC


def target_verdict(
    baseline_rmse: Estimate,
    ppo_rmse: Estimate,
    baseline_survival: float,
    ppo_survival: float,
    reduction: float = TARGET_REDUCTION,
    metric: str = TARGET_METRIC,
) -> dict[str, Any]:
    """The benchmark's target on one task: PPO's pitch RMSE (IQM of ``metric``, a key of
    :data:`METRIC_WORDS`) at least ``reduction`` below the baseline's, with survival (fraction
    of episodes) at least as high, and the RMSE confidence intervals apart (PPO's upper bound
    below the baseline's lower).

    Returns:
        ``status`` ("PASS" when all three hold, else "FAIL"), ``met`` (the same as a bool),
        ``metric`` and each condition with its numbers (JSON-ready).
    """
    cut = 1.0 - ppo_rmse.value / baseline_rmse.value if baseline_rmse.value > 0 else -math.inf
    checks = {
        "rmse_reduction_ok": bool(cut >= reduction),
        "intervals_apart": bool(ppo_rmse.high < baseline_rmse.low),
        "survival_ok": bool(ppo_survival >= baseline_survival),
    }
    met = all(checks.values())
    return {
        "status": "PASS" if met else "FAIL",
        "met": met,
        "metric": metric,
        **checks,
        "rmse_reduction": cut,
        "required_reduction": reduction,
        "ppo_rmse_deg": ppo_rmse.to_json(),
        "baseline_rmse_deg": baseline_rmse.to_json(),
        "ppo_survival": ppo_survival,
        "baseline_survival": baseline_survival,
    }


def protocol_shortfalls(episodes: int, training_runs: int, overlapping_seeds: bool) -> list[str]:
    """Why an evaluation is not the protocol's (docs/evaluation.md), empty if it is: at least
    :data:`MIN_EPISODES` held-out episodes per policy and :data:`MIN_TRAINING_SEEDS` training
    runs. The verdict is still computed; its line says it is not a protocol evaluation."""
    out = []
    if episodes < MIN_EPISODES:
        out.append(f"{episodes} episodes < {MIN_EPISODES}")
    if training_runs < MIN_TRAINING_SEEDS:
        out.append(f"{training_runs} training run(s) < {MIN_TRAINING_SEEDS}")
    if overlapping_seeds:
        out.append("some episode seeds were used in training")
    return out


def verdict_line(env_id: str, v: Mapping[str, Any]) -> str:
    """One line: PASS / FAIL with the numbers, or n/a with the reason."""
    if v["status"] == "n/a":
        return f"{env_id}: target n/a: {v['reason']}"
    p, b = v["ppo_rmse_deg"], v["baseline_rmse_deg"]
    failed = [
        what
        for key, what in (
            ("rmse_reduction_ok", f"RMSE cut below {v['required_reduction']:.0%}"),
            ("intervals_apart", "intervals overlap"),
            ("survival_ok", "lower survival"),
        )
        if not v[key]
    ]
    head = v["status"] + ("" if v["met"] else " (" + ", ".join(failed) + ")")
    cut = v["rmse_reduction"]
    change = f"{cut:.0%} below" if cut >= 0 else f"{-cut:.0%} above"
    line = (
        f"{env_id}: target {head}: {METRIC_WORDS[v.get('metric', TARGET_METRIC)]} IQM "
        f"{v.get('ppo_row', 'PPO')} "
        f"{p['value']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}] deg vs baseline "
        f"{b['value']:.2f} [{b['ci'][0]:.2f}, {b['ci'][1]:.2f}] deg ({change} the baseline; "
        f"needs >= {v['required_reduction']:.0%} below, intervals apart); survival "
        f"{v['ppo_survival']:.0%} vs {v['baseline_survival']:.0%} (needs >=)"
    )
    if v.get("protocol"):
        line += "; NOT a protocol evaluation: " + ", ".join(v["protocol"])
    return line
