"""What an evaluation writes and how its tables read: per-episode CSV and JSON, ``report.json``
and the Markdown tables (one per task: rows = policies, columns = metrics, IQM [95 % CI]),
rendered from ``report.json`` alone, so a finished evaluation's tables can be made again at
any time (the README's per-task tables are :func:`markdown_table` of the main job's folder)::

    from agents.evaluation.report import markdown_table

    print(markdown_table("results/shipped-20270101-120000"))

or ``python -m agents.evaluation.report results/shipped-20270101-120000 [--env ID]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from aerobat_gym._files import load_json
from agents.evaluation.episodes import FRACTIONS, METRICS, TABLE_METRICS
from agents.evaluation.intervals import verdict_line

#: ``report.json``'s format tag.
FORMAT = "aerobat_gym.evaluation.v1"
REPORT_JSON = "report.json"
REPORT_MD = "report.md"


def statistic(key: str) -> str:
    """The statistic a metric is reported by: the mean for fractions, else the IQM."""
    return "mean" if key in FRACTIONS else "iqm"


def seeds_text(seeds: Sequence[int]) -> str:
    """``1000-1049`` for a consecutive range, else the list."""
    s = list(seeds)
    if s == list(range(s[0], s[0] + len(s))):
        return f"{s[0]}-{s[-1]}" if len(s) > 1 else str(s[0])
    return ",".join(map(str, s))


def load_tagged(
    results: Mapping[str, Any] | str | Path, file: str, fmt: str, what: str
) -> Mapping[str, Any]:
    """A finished evaluation's JSON record ``file`` (format tag ``fmt``) as a dict, from the
    dict itself, the file, or the evaluation folder; ``what`` names it in errors.

    Raises:
        ValueError: not such a record.
    """
    if isinstance(results, Mapping):
        data = results
    else:
        path = Path(results)
        if path.is_dir():
            path = path / file
        data = load_json(path, what=what)
    if not isinstance(data, Mapping) or data.get("format") != fmt:
        article = "an" if what[0] in "aeiou" else "a"
        raise ValueError(f"not {article} {what} (format {fmt!r})")
    return data


def load_results(results: Mapping[str, Any] | str | Path) -> Mapping[str, Any]:
    """A finished evaluation: its ``report.json`` as a dict, from the dict itself, the file,
    or the evaluation folder.

    Raises:
        ValueError: not an evaluation's report.
    """
    return load_tagged(results, REPORT_JSON, FORMAT, "evaluation report")


def _cell(est: Mapping[str, Any] | None, fmt: str) -> str:
    """A table cell: value [low, high]; "n/a" where it is not finite, or missing (a report
    written before the metric existed)."""
    if est is None:
        return "n/a"
    vals = [est["value"], *est["ci"]]
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
        return "n/a"
    if fmt.endswith("%}"):  # fractions: "96 % [90, 100]"
        v, lo, hi = (round(100 * x) for x in vals)
        return f"{v} % [{lo}, {hi}]"
    return f"{fmt.format(vals[0])} [{fmt.format(vals[1])}, {fmt.format(vals[2])}]"


def _task_table(env_id: str, task: Mapping[str, Any], seeds: Sequence[int], stat: str | None):
    what = {None: "IQM [95 % CI]", "iqm": "IQM [95 % CI]", "mean": "mean [95 % CI]"}[stat]
    if stat is None:
        what += "; survival: mean [95 % CI]"
    head = f"{env_id}: {what} over {len(seeds)} held-out episodes (seeds {seeds_text(seeds)})"
    lines = [
        head + ", deterministic actions; stratified bootstrap over each training run's episodes",
        "",
        "| policy | " + " | ".join(label for _, label, _ in TABLE_METRICS) + " |",
        "|---|" + "---|" * len(TABLE_METRICS),
    ]
    for name, row in task["rows"].items():
        metrics = row["metrics"]
        cells = [
            _cell(metrics.get(key, {}).get(stat or statistic(key)), fmt)
            for key, _, fmt in TABLE_METRICS
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown_table(
    results: Mapping[str, Any] | str | Path,
    env_id: str | None = None,
    *,
    stat: str | None = None,
    verdict: bool = True,
) -> str:
    """The per-task Markdown tables of a finished evaluation (the README's format).

    Args:
        results: the evaluation (its folder, its ``report.json`` or that file's dict).
        env_id: one task (default: every task of the evaluation, in its order).
        stat: ``"iqm"`` or ``"mean"`` for every column; None: the IQM, and the mean for the
            fractions (survival).
        verdict: end each task's table with its target line (PASS / FAIL / n/a).

    Returns:
        Per task: a heading line, the table and (``verdict``) the target line.

    Raises:
        ValueError: not an evaluation, or ``env_id`` not in it.
    """
    data = load_results(results)
    tasks = data["tasks"]
    if env_id is not None and env_id not in tasks:
        raise ValueError(f"{env_id} was not evaluated; valid: {sorted(tasks)}")
    blocks = []
    for name, task in tasks.items():
        if env_id is not None and name != env_id:
            continue
        block = _task_table(name, task, data["seeds"], stat)
        if verdict and task.get("target") is not None:
            block += "\n\n" + verdict_line(name, task["target"])
        blocks.append(block)
    return "\n\n".join(blocks) + "\n"


def markdown_report(results: Mapping[str, Any] | str | Path) -> str:
    """``report.md``: the IQM tables with the verdicts, then the same tables as means."""
    data = load_results(results)
    return (
        "# Evaluation\n\n"
        + markdown_table(data)
        + "\n## Means\n\n"
        + markdown_table(data, stat="mean", verdict=False)
        + "\nMetric definitions, the held-out seeds, the intervals and the verdict rule: "
        "docs/evaluation.md.\n"
    )


def write_episodes(out: Path, episodes: list[dict[str, Any]]) -> list[Path]:
    """``episodes.csv`` and ``episodes.json``: one row per (task, policy, run, seed); the
    union of the tasks' columns (reward terms differ), blank where a task has none."""
    fields: list[str] = []
    for ep in episodes:
        fields += [k for k in ep if k not in fields]
    with open(out / "episodes.csv", "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        writer.writerows(episodes)
    (out / "episodes.json").write_text(json.dumps(episodes, indent=1) + "\n", encoding="utf-8")
    return [out / "episodes.csv", out / "episodes.json"]


def row_json(meta: Mapping[str, Any], estimates: Mapping[str, Mapping[str, Any]]) -> dict:
    """A policy row of ``report.json``: its metadata and, per metric of :data:`METRICS`, the
    IQM and mean as ``{"value": v, "ci": [low, high]}``."""
    return {
        **meta,
        "metrics": {
            key: {s: est.to_json() for s, est in estimates[key].items()} for key, _, _ in METRICS
        },
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m agents.evaluation.report",
        description="Print the Markdown tables of a finished evaluation (its folder or "
        "report.json).",
    )
    ap.add_argument("results", type=Path, help="the evaluation folder or its report.json")
    ap.add_argument("--env", default=None, help="one task (default: all)")
    ap.add_argument("--stat", choices=("iqm", "mean"), default=None, help="one statistic")
    args = ap.parse_args(argv)
    try:
        print(markdown_table(args.results, args.env, stat=args.stat), end="")
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
