"""An evaluation from loaded policies to its output folder (``evaluate.py`` is the command
line over this)."""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.errors import ConfigError
from agents.evaluation.episodes import (
    METRICS,
    TABLE_METRICS,
    beat_samples,
    run_episode,
    run_episodes,
)
from agents.evaluation.intervals import (
    BOOTSTRAP_SEED,
    CONFIDENCE,
    DEFAULT_REPS,
    MIN_EPISODES,
    MIN_TRAINING_SEEDS,
    TARGET_METRIC,
    TARGET_REDUCTION,
    Estimate,
    interval_estimates,
    protocol_shortfalls,
    target_metric,
    target_verdict,
    verdict_line,
)
from agents.evaluation.plots import TRACE_EPISODES, interval_plot, pitch_traces
from agents.evaluation.policies import (
    BASELINE_GROUP,
    PPO_GROUP,
    Entry,
    TaskJob,
    baseline_is_judged,
    make_env,
    make_vector_env,
)
from agents.evaluation.report import (
    FORMAT,
    REPORT_JSON,
    REPORT_MD,
    markdown_report,
    markdown_table,
    row_json,
    seeds_text,
    write_episodes,
)
from agents.files import claim_new_folder

#: Held-out episode seeds by default (MIN_EPISODES = 50 episodes).
DEFAULT_SEEDS = range(1000, 1000 + MIN_EPISODES)
#: Why they are held out (also written to report.json; docs/evaluation.md).
HELD_OUT = (
    "train.py resets robot i of a run with seed s + i in its first session, and in a resumed "
    "session with s' + i, s' drawn from s and the step the resume began at by numpy's "
    "SeedSequence; every evaluation during training resets with 10000 + s; later episodes "
    "continue those generators and take no seed. The default seeds 1000-1049 are therefore "
    "never used by a first session with s + n_envs <= 1000 (e.g. seeds s = 0, 1, 2 with "
    "n_envs = 16 use 0-17 and 10000-10002); evaluate.py checks every run's sessions "
    "(meta.json) and flags any overlap"
)
#: The target, as report.json states it.
VERDICT_RULE = (
    f"PASS when PPO's wingbeat-mean pitch RMSE IQM (over all its training runs' episodes; on "
    f"the v2 tasks, which start in flight, over the settled window after the first second) is "
    f"at least {TARGET_REDUCTION:.0%} below the baseline's, its 95 % interval lies entirely "
    f"below the baseline's, and its survival (fraction of episodes) is at least the "
    f"baseline's; else FAIL. A protocol evaluation has >= {MIN_EPISODES} held-out episodes "
    f"per policy and >= {MIN_TRAINING_SEEDS} training runs; n/a on AttitudeHold"
)
#: Why the target is n/a on the tasks that also hold roll.
NOT_APPLICABLE = (
    "the paper's controller holds pitch only; the baseline row is eq. 8 plus our roll term "
    "on L5a (agents/baseline.py), shown for reference, not the paper's controller"
)

#: What each metric means (also written to report.json).
DEFINITIONS = {
    "return": "sum of the env's rewards (minus eq. 9) over the episode",
    "pitch_rmse_wingbeat_deg": "RMS over the episode of the one-wingbeat trailing mean of the "
    "pitch error (from the end of the first wingbeat); a terminated episode's error counts at "
    "the termination limit for the rest of its time",
    "pitch_rmse_settled_deg": "the same RMS over the settled window: the wingbeat means from "
    "t = 1 s to the end (the first second, the start's transient, left out); the v2 tasks' "
    "target metric",
    "pitch_rmse_deg": "RMS of the instantaneous pitch error, sampled at the control rate "
    "(including the reset state), same rule for terminated episodes",
    "settling_time_s": "time from which the wingbeat-mean pitch stays within +-3 deg of the "
    "reference to the end; the episode length if it never does or the episode terminated",
    "survived": "the episode reached its time limit (fraction of episodes)",
    "fdc_effort": "mean |a| over steps and FDC components, a in [-1, 1] the normalized FDC "
    "reference (0: the box centre, 1: an end of the box)",
    "sink_rate_m_s": "mean descent speed -v_z of the body CoM over the last 2 s (whole "
    "wingbeats) of the episode, or all of it if shorter, m/s, positive down",
    "settled": "the episode settled (fraction of episodes)",
    "fdc_travel_mm_s": "commanded FDC travel, sum over components of |l_ref(k) - l_ref(k-1)| "
    "per second flown",
}


def output_problem(out: Path) -> str | None:
    """Why ``out`` cannot take an evaluation (None if it can: new, or an empty folder)."""
    if out.exists() and not out.is_dir():
        return f"--out {out} is a file; valid: a new or empty folder"
    if out.is_dir() and (names := [p.name for p in out.iterdir()]):
        if CLAIM_FILE in names:
            return f"--out {out} is being written by another evaluation; valid: a new folder"
        return f"--out {out} exists and is not empty; valid: a new or empty folder"
    return None


#: Held in an output folder while an evaluation writes it: the claim of an existing empty one.
CLAIM_FILE = ".evaluating"


def claim_output(out: Path | None, prefix: str, parent: Path = Path("results")) -> Path:
    """Create the output folder: ``out`` (new or empty), or a new ``parent/<prefix>-<time>``
    (``-1``, ``-2``, ... if taken: an earlier evaluation is never written over).

    The claim is atomic, as run folders' are: whether ``out`` is new or an existing empty
    folder, an evaluation owns it once it has created :data:`CLAIM_FILE` in it exclusively
    (``O_EXCL``; removed by :func:`release_output`), so two evaluations started together never
    share one.

    Raises:
        ConfigError: ``out`` is taken by another evaluation, or is not an empty folder.
    """
    if out is None:
        return claim_new_folder(parent, f"{prefix}-{time.strftime('%Y%m%d-%H%M%S')}")
    out.mkdir(parents=True, exist_ok=True)
    if (problem := output_problem(out)) is not None:
        raise ConfigError(problem)
    try:
        os.close(os.open(out / CLAIM_FILE, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    except FileExistsError:
        raise ConfigError(
            f"--out {out} is being written by another evaluation; valid: a new or empty folder"
        ) from None
    if [p.name for p in out.iterdir()] != [CLAIM_FILE]:  # another one won the folder first
        (out / CLAIM_FILE).unlink()
        raise ConfigError(f"--out {out} exists and is not empty; valid: a new or empty folder")
    return out


def release_output(out: Path) -> None:
    """End the claim of :func:`claim_output` (the evaluation finished or failed)."""
    (out / CLAIM_FILE).unlink(missing_ok=True)


class Prepared:
    """A task's entries with their envs, made before anything is written.

    Raises:
        ConfigError: an env refuses a run's env_kwargs, or its wingbeat is not a whole number
            of control steps.
    """

    def __init__(self, job: TaskJob) -> None:
        self.job = job
        self.envs = []
        for e in job.entries:
            where = f"{e.run}/config.yaml" if e.run else "the baseline"
            env = make_env(job.env_id, e.env_kwargs, where)
            self.envs.append(env)
            try:
                beat_samples(env)
            except ValueError as exc:
                self.close()
                raise ConfigError(f"{job.env_id} ({where}): {exc}") from None

    def close(self) -> None:
        for env in self.envs:
            env.close()


def held_out_notes(jobs: Sequence[TaskJob], seeds: Sequence[int]) -> dict[str, list[int]]:
    """Per run folder, the evaluation seeds its training reset with (not held out)."""
    out = {}
    for job in jobs:
        for e in job.entries:
            if e.policy is not None:
                used = sorted(set(seeds) & e.policy.training_seeds())
                if used:
                    out[str(e.run)] = used
    return out


def _seed(entry: Entry) -> int:
    assert entry.policy is not None, entry.label
    return int(entry.policy.config["seed"])


def _group_label(entries: list[Entry]) -> str:
    seeds = {_seed(e) for e in entries if e.policy is not None}
    what = "seeds" if len(seeds) == len(entries) else "runs"
    return f"{entries[0].group} ({len(entries)} {what})"


def _scores(rows: list[dict[str, Any]]) -> np.ndarray:
    """(E, M) metric values of one run's episodes."""
    return np.array([[float(r[k]) for k, _, _ in METRICS] for r in rows], dtype=float)


def evaluate(
    prepared: Sequence[Prepared],
    seeds: Sequence[int],
    out: Path,
    *,
    reps: int = DEFAULT_REPS,
    progress: bool = True,
    video: bool = False,
    settings: dict[str, Any] | None = None,
    desc: str = "episodes",
    batched: bool = True,
) -> dict[str, Any]:
    """Fly every entry of every task on ``seeds``, then write the results to ``out``.

    ``desc`` names the progress bar (``evaluate.py --physics``: the condition). ``batched``
    flies each policy's episodes on a task together, as the rows of one vector env
    (:func:`~agents.evaluation.episodes.run_episodes`); False flies them one at a time on the
    prepared single env (:func:`~agents.evaluation.episodes.run_episode`). Both record the
    same episodes, bit for bit, so the outputs are the same files.

    Returns:
        The report (what ``report.json`` holds; :func:`~agents.evaluation.report.markdown_table`
        renders it).
    """
    from tqdm import tqdm

    from agents.baseline import BaselinePolicy

    total = sum(len(p.job.entries) for p in prepared) * len(seeds)
    bar = tqdm(total=total, desc=desc, unit="ep", disable=not progress)
    episodes: list[dict[str, Any]] = []
    tasks: dict[str, dict[str, Any]] = {}
    scores: dict[tuple[str, str], np.ndarray] = {}
    figures: list[Path] = []
    restore_threads = _one_torch_thread()
    try:
        for p in prepared:
            job = p.job
            per_entry: dict[str, np.ndarray] = {}
            traces: dict[str, list] = {}
            drawn = _drawn(job)
            for e, env in zip(job.entries, p.envs, strict=True):
                pol = e.policy if e.policy is not None else BaselinePolicy.for_env(env)
                if batched:
                    where = f"{e.run}/config.yaml" if e.run else "the baseline"

                    def make_venv(n: int, env_id=job.env_id, kw=e.env_kwargs, where=where):
                        return make_vector_env(env_id, kw, where, n)

                    flown = run_episodes(make_venv, pol, seeds, on_end=bar.update)
                else:
                    flown = []
                    for seed in seeds:
                        flown.append(run_episode(env, pol, seed))
                        bar.update()
                rows = []
                for seed, ep in zip(seeds, flown, strict=True):
                    rows.append(ep.row)
                    if e.label in drawn and len(traces.get(e.label, [])) < TRACE_EPISODES:
                        traces.setdefault(e.label, []).append((seed, ep.trace))
                episodes += [
                    {
                        "task": job.env_id,
                        "policy": e.label,
                        "group": e.group,
                        "run": "" if e.run is None else str(e.run),
                        **r,
                    }
                    for r in rows
                ]
                per_entry[e.label] = _scores(rows)
                if video:
                    figures.append(_video(job.env_id, e, pol, seeds[0], out))
            rows_meta: dict[str, dict[str, Any]] = {}
            for group, entries in job.groups().items():
                if len(entries) > 1:
                    label = _group_label(entries)
                    scores[(job.env_id, label)] = np.stack(
                        [per_entry[e.label] for e in entries], axis=1
                    )
                    rows_meta[label] = {
                        "group": group,
                        "runs": [str(e.run) for e in entries],
                        "training_seeds": sorted({_seed(e) for e in entries}),
                        "episodes": len(seeds) * len(entries),
                        "aggregate": True,
                    }
                for e in entries:
                    scores[(job.env_id, e.label)] = per_entry[e.label][:, None, :]
                    rows_meta[e.label] = {
                        "group": group,
                        "runs": [None if e.run is None else str(e.run)],
                        "training_seeds": [] if e.policy is None else [_seed(e)],
                        "episodes": len(seeds),
                        "aggregate": False,
                        "shipped": e.shipped,
                    }
            runs = {str(e.run) for e in job.entries if e.run is not None}
            tasks[job.env_id] = {"rows": rows_meta, "traces": traces, "runs": runs}
    finally:
        restore_threads()
        bar.close()
        for p in prepared:
            p.close()

    estimates = interval_estimates(scores, reps=reps)  # keyed (task, row)
    held_out = held_out_notes([p.job for p in prepared], seeds)
    report_tasks: dict[str, dict[str, Any]] = {}
    for env_id, task in tasks.items():
        row_estimates: dict[str, dict[str, dict[str, Estimate]]] = {}
        for name in task["rows"]:
            est = estimates[(env_id, name)]
            row_estimates[name] = {
                key: {"iqm": est["iqm"][j], "mean": est["mean"][j]}
                for j, (key, _, _) in enumerate(METRICS)
            }
        not_held_out = {r: s for r, s in held_out.items() if r in task["runs"]}
        target = _verdict(
            task["rows"], row_estimates, len(seeds), bool(not_held_out), target_metric(env_id),
            env_id,
        )  # fmt: skip
        if target is not None:
            target["line"] = verdict_line(env_id, target)
        report_tasks[env_id] = {
            "rows": {
                name: row_json(meta, row_estimates[name]) for name, meta in task["rows"].items()
            },
            "target": target,
            "not_held_out": not_held_out,
        }
    report = {
        "format": FORMAT,
        **(settings or {}),
        "seeds": list(seeds),
        "episodes_per_policy": len(seeds),
        "deterministic": True,
        "held_out": HELD_OUT,
        "bootstrap": {
            "library": "rliable",
            "method": "percentile",
            "reps": reps,
            "confidence": CONFIDENCE,
            "seed": BOOTSTRAP_SEED,
            "strata": "training runs (each run's episodes resampled independently)",
        },
        "definitions": DEFINITIONS,
        "verdict_rule": VERDICT_RULE,
        "tasks": report_tasks,
    }
    print("\n" + markdown_table(report), end="")
    for env_id, task in report_tasks.items():
        stem = env_id.split("/")[-1]
        figures.append(interval_plot(env_id, task["rows"], out / f"intervals_{stem}.png"))
        figures.append(pitch_traces(env_id, tasks[env_id]["traces"], out / f"pitch_{stem}.png"))
    written = write_episodes(out, episodes)
    (out / REPORT_JSON).write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    (out / REPORT_MD).write_text(markdown_report(report), encoding="utf-8")
    written += [out / REPORT_JSON, out / REPORT_MD, *figures]
    print(f"\nwrote {out}/: " + ", ".join(p.name for p in written))
    return report


def _one_torch_thread() -> Callable[[], None]:
    """Run torch on one intra-op thread while the episodes fly (when torch is loaded, i.e. a
    trained run is evaluated); returns the function that restores the previous count.

    A policy acts on one observation at a time (:meth:`RunPolicy.predict
    <agents.evaluation.policies.RunPolicy.predict>`), a product too small for a second thread
    to help, while handing it to one makes every step wait for that thread: on the 2-core
    machine, while other processes kept both cores busy, a 128-wide policy's ``predict`` took
    8 ms with torch's default two threads and 0.16 ms with one. A single row's actions do not
    depend on the count (checked for every shipped run on 1,500 observations each, and by
    tests/test_batched_evaluation.py)."""
    torch = sys.modules.get("torch")
    if torch is None:
        return lambda: None
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    return lambda: torch.set_num_threads(before)


def _drawn(job: TaskJob) -> set[str]:
    """Policies drawn in the pitch traces: the baseline and one run per group (the shipped
    one, else the first)."""
    out = set()
    for entries in job.groups().values():
        pick = next((e for e in entries if e.shipped), entries[0])
        out.add(pick.label)
    return out


def _verdict(
    meta: dict[str, dict[str, Any]],
    estimates: dict[str, dict[str, dict[str, Estimate]]],
    episodes: int,
    overlapping: bool,
    metric: str = TARGET_METRIC,
    env_id: str = "",
) -> dict[str, Any] | None:
    """The target on a task with a baseline row and PPO rows, judged on the PPO row over all
    its runs (the aggregate when there are several), on ``metric`` (the task's
    :func:`~agents.evaluation.intervals.target_metric`): PASS / FAIL, or n/a where the baseline
    is not judged (:func:`~agents.evaluation.policies.baseline_is_judged`: AttitudeHold-v1's
    eq. 8 plus roll term); None without both kinds of row."""
    base = next((n for n, r in meta.items() if r["group"] == BASELINE_GROUP), None)
    ppo_rows = [n for n, r in meta.items() if r["group"] == PPO_GROUP]
    if base is None or not ppo_rows:
        return None
    if not baseline_is_judged(env_id, base):
        return {"status": "n/a", "met": None, "reason": NOT_APPLICABLE}
    ppo = next((n for n in ppo_rows if meta[n]["aggregate"]), ppo_rows[0])
    b, p = estimates[base], estimates[ppo]
    v = target_verdict(
        b[metric]["iqm"], p[metric]["iqm"], b["survived"]["mean"].value,
        p["survived"]["mean"].value, metric=metric,
    )  # fmt: skip
    runs = len(meta[ppo]["training_seeds"])
    return {
        **v,
        "ppo_row": ppo,
        "baseline_row": base,
        "protocol": protocol_shortfalls(episodes, runs, overlapping),
    }


def _video(env_id: str, entry: Entry, policy, seed: int, out: Path) -> Path:
    """One episode written as a real-time video (:mod:`agents.evaluation.video`: MP4, or GIF
    without an MP4 encoder) named ``video_<Task>_<policy>``."""
    from agents.evaluation.video import record_episode, write_video

    env = make_env(env_id, entry.env_kwargs, str(entry.run), render_mode="rgb_array")
    try:
        frames, fps, _ = record_episode(env, policy, seed)
    finally:
        env.close()
    name = f"{env_id.split('/')[-1]}_{entry.label}"
    stem = "video_" + "".join(c if c.isalnum() or c == "-" else "_" for c in name)
    return write_video(frames, out / stem, fps)


__all__ = [
    "DEFAULT_SEEDS",
    "HELD_OUT",
    "TABLE_METRICS",
    "Prepared",
    "claim_output",
    "evaluate",
    "held_out_notes",
    "output_problem",
    "release_output",
    "seeds_text",
]
