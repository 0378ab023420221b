"""Figures of an evaluation: rliable's interval-estimate plot and pitch traces."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation.episodes import FRACTIONS, TABLE_METRICS
from agents.evaluation.report import statistic

#: Episodes drawn in the pitch-trace figure (the first seeds).
TRACE_EPISODES = 3
#: Panel titles of the interval plot (two lines where the table's heading is long).
PLOT_TITLES = {
    "pitch_rmse_wingbeat_deg": "pitch RMSE (deg)\nwingbeat mean",
    "pitch_rmse_settled_deg": "pitch RMSE (deg)\nsettled window",
    "pitch_rmse_deg": "pitch RMSE (deg)\ninstantaneous",
    "fdc_effort": "FDC effort\nmean abs(a)",
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def interval_plot(env_id: str, rows: Mapping[str, Mapping[str, Any]], path: Path) -> Path:
    """rliable's ``plot_interval_estimates``: one panel per table metric, one bar per policy
    row (its 95 % interval) with the point estimate (IQM; survival: mean).

    Args:
        env_id: the task (in the label).
        rows: the task's rows of ``report.json`` (``tasks[env_id]["rows"]``).
        path: the PNG to write.
    """
    plt = _pyplot()
    from rliable import plot_utils

    names = list(rows)
    points, intervals = {}, {}
    for name in names:
        est = [rows[name]["metrics"][key][statistic(key)] for key, _, _ in TABLE_METRICS]
        points[name] = np.array([e["value"] for e in est])
        intervals[name] = np.array([[e["ci"][0] for e in est], [e["ci"][1] for e in est]])
    titles = [
        PLOT_TITLES.get(key, label) + (", mean" if key in FRACTIONS else ", IQM")
        for key, label, _ in TABLE_METRICS
    ]
    height = 0.45 * len(names) + 1.3  # inches: rliable sizes rows only, titles need room
    fig, _ = plot_utils.plot_interval_estimates(
        points,
        intervals,
        metric_names=titles,
        algorithms=names[::-1],  # rliable draws the first at the bottom
        subfigure_width=2.7,
        row_height=height / len(names),
        xlabel=f"{env_id}: point estimate (line) and 95 % stratified-bootstrap interval (bar)",
        xlabel_y_coordinate=-0.02,
    )
    fig.texts[-1].set_fontsize("large")
    for ax in fig.axes:
        ax.title.set_fontsize("medium")
        ax.tick_params(labelsize="small")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def pitch_traces(
    env_id: str, traces: Mapping[str, list[tuple[int, dict[str, np.ndarray]]]], path: Path
) -> Path:
    """Pitch over time of the first episodes: instantaneous (thin) and wingbeat mean (thick)
    of each policy, and the reference (dashed), one panel per episode.

    Args:
        traces: per policy, (seed, trace) of its first episodes (see
            :class:`~agents.evaluation.episodes.Episode`).
    """
    plt = _pyplot()
    n = max(len(v) for v in traces.values())
    fig, axes = plt.subplots(1, n, figsize=(5.0 * n, 3.8), squeeze=False, sharex=True, sharey=True)
    for j, ax in enumerate(axes[0]):
        drawn = [(k, name, eps[j]) for k, (name, eps) in enumerate(traces.items()) if j < len(eps)]
        for k, name, (seed, tr) in drawn:
            color = f"C{k}"
            ax.plot(tr["t"], tr["pitch_deg"], color=color, lw=0.8, alpha=0.35)
            ax.plot(tr["t"], tr["pitch_wingbeat_deg"], color=color, lw=2.0, label=name)
            ax.set_title(f"seed {seed}")
        # the same seed draws the same reference for every policy: the longest episode's
        longest = max((tr for _, _, (_, tr) in drawn), key=lambda tr: tr["t"].size)
        ax.plot(longest["t"], longest["pitch_ref_deg"], "k--", lw=1.0, label="reference")
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("pitch (deg)")
    axes[0][0].legend(fontsize="small", loc="best")
    fig.suptitle(f"{env_id}: pitch, wingbeat mean (thick) and instantaneous (thin)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
