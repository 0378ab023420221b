"""Held-out physics: the evaluation flown again on robots the agents were not trained on, and
the table that compares PPO with the baseline on each (``evaluate.py --physics``).

Each condition is a mapping of env constructor arguments (:data:`CONDITIONS`), applied on top
of every policy's own env_kwargs, the baseline's too, with the env's own features
(:class:`~aerobat_gym.envs.config.DomainRandomization`,
:class:`~aerobat_gym.envs.config.SensorNoise`). A policy whose task already has the feature a
condition sets (its run trained with domain randomization, say) is refused: the condition would
replace what it trained on, and would not be held out.

The combined table (``robustness.md``) is rendered from ``robustness.json`` alone::

    from agents.evaluation.robustness import markdown_robustness

    print(markdown_robustness("results/robustness"))

or ``python -m agents.evaluation.robustness results/robustness``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

from aerobat_gym.envs.config import DomainRandomization, SensorNoise
from agents.errors import ConfigError
from agents.evaluation.intervals import (
    METRIC_WORDS,
    Estimate,
    protocol_shortfalls,
    target_metric,
    target_verdict,
    verdict_line,
)
from agents.evaluation.policies import (
    BASELINE_GROUP,
    PPO_GROUP,
    TaskJob,
    baseline_is_judged,
)
from agents.evaluation.report import _cell, load_tagged, seeds_text

#: ``robustness.json``'s format tag.
FORMAT = "aerobat_gym.robustness.v1"
ROBUSTNESS_JSON = "robustness.json"
ROBUSTNESS_MD = "robustness.md"
#: The held-out-physics target: PPO's RMSE at least this fraction below the baseline's on
#: every condition (the nominal target is :data:`~agents.evaluation.intervals.TARGET_REDUCTION`).
ROBUST_REDUCTION = 0.15
#: ``--physics all``: every condition.
ALL = "all"

#: Every scale of :class:`DomainRandomization` at 1 and no wind: the nominal robot, drawn.
_FIXED = {f.name: (1.0, 1.0) for f in dataclasses.fields(DomainRandomization)} | {
    "wind_speed": (0.0, 0.0)
}


def _only(**ranges: tuple[float, float]) -> DomainRandomization:
    """Domain randomization that changes only ``ranges``; every other draw is nominal."""
    unknown = sorted(set(ranges) - set(_FIXED))
    if unknown:
        raise ValueError(f"unknown DomainRandomization field(s) {unknown}; valid: {sorted(_FIXED)}")
    return DomainRandomization(**{**_FIXED, **ranges})


#: The held-out physics conditions: env constructor arguments, by name.
CONDITIONS: Mapping[str, Mapping[str, Any]] = MappingProxyType(
    {
        "nominal": MappingProxyType({}),
        "mass": MappingProxyType({"domain_randomization": _only(mass_scale=(0.9, 1.1))}),
        "fdc_bandwidth": MappingProxyType(
            {"domain_randomization": _only(fdc_bandwidth_scale=(0.7, 0.7))}
        ),
        "sensor_noise": MappingProxyType({"sensor_noise": SensorNoise()}),
        "wind": MappingProxyType({"domain_randomization": _only(wind_speed=(1.0, 1.0))}),
    }
)
#: What each condition is, for the tables and docs/evaluation.md.
DESCRIPTIONS: Mapping[str, str] = MappingProxyType(
    {
        "nominal": "the task as registered",
        "mass": "body, humerus and radius masses each x U(0.9, 1.1) per episode (inertias "
        "with them); every other parameter nominal",
        "fdc_bandwidth": "FDC loop bandwidth x 0.7 (kp x 0.49, kd x 0.7: more actuator lag)",
        "sensor_noise": "Gaussian observation noise, SensorNoise() (1 deg attitude, 0.05 rad/s, "
        "0.05 m/s, 1 deg crank, 0.02 mm FDC)",
        "wind": "a constant mean wind of 1 m/s, uniform horizontal direction (head or tail wind "
        "on the longitudinal tasks)",
    }
)


def parse_conditions(names: Iterable[str]) -> list[str]:
    """``--physics`` names as condition names, in :data:`CONDITIONS` order (``all``: every one).

    Raises:
        ValueError: an unknown name, naming the valid ones.
    """
    names = list(names)
    unknown = [n for n in names if n != ALL and n not in CONDITIONS]
    if unknown:
        raise ValueError(f"unknown physics condition(s) {unknown}; valid: {[*CONDITIONS, ALL]}")
    chosen = set(CONDITIONS) if ALL in names else set(names)
    return [n for n in CONDITIONS if n in chosen]


def condition_json(name: str) -> dict[str, Any]:
    """A condition's env arguments as JSON data (dataclasses as their fields, pairs as lists),
    as ``report.json`` stores them."""
    plain = {
        k: dataclasses.asdict(v) if dataclasses.is_dataclass(v) and not isinstance(v, type) else v
        for k, v in CONDITIONS[name].items()
    }
    return json.loads(json.dumps(plain))


def _task_features(env_id: str, env_kwargs: Mapping[str, Any]) -> dict[str, Any] | None:
    """The task's value of each argument a condition may set, for ``env_kwargs`` on
    ``env_id``'s preset (None when the env class cannot tell without being made)."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    spec = gym.spec(env_id)
    entry = spec.entry_point
    cls: Any = load_env_creator(entry) if isinstance(entry, str) else entry
    if not hasattr(cls, "build_task"):
        return None
    from aerobat_gym.envs.tasks import ARGUMENTS

    # the task's arguments only (not render_mode, render_size, viewer_port)
    keep = {"model", "params", "version", *ARGUMENTS}
    args = {k: v for k, v in {**spec.kwargs, **env_kwargs}.items() if k in keep}
    task, _, _ = cls.build_task(**args)
    return {arg: getattr(task, ARGUMENTS[arg][0]) for c in CONDITIONS.values() for arg in c}


def condition_kwargs(
    name: str, env_id: str, env_kwargs: Mapping[str, Any], where: str
) -> dict[str, Any]:
    """``env_kwargs`` with condition ``name``'s arguments on top.

    Args:
        name: a key of :data:`CONDITIONS`.
        env_id: the task.
        env_kwargs: the policy's own env arguments (a run's config; the baseline's: none).
        where: whose they are, for the message (``"runs/x/config.yaml"``).

    Raises:
        ConfigError: the policy's task already has a feature the condition sets.
    """
    cond = CONDITIONS[name]
    if not cond:
        return dict(env_kwargs)
    for arg in cond:
        if env_kwargs.get(arg) not in (None, False):
            raise ConfigError(
                f"{where}: env_kwargs set {arg} = {env_kwargs[arg]!r}, which the {name!r} "
                f"physics condition sets too; the condition would replace what the policy "
                f"trained on, so it would not be held out (valid: a run without {arg}, or "
                f"--physics without {name})"
            )
    try:
        features = _task_features(env_id, env_kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            f"{where}: env_kwargs {dict(env_kwargs)} are not accepted by {env_id}: {exc}"
        ) from None
    for arg in cond:
        if features is not None and features[arg] is not None:
            raise ConfigError(
                f"{where}: {env_id} already has {arg} = {features[arg]!r}, which the {name!r} "
                f"physics condition sets too; the condition would replace it, so it would not "
                f"be held out (valid: --physics without {name})"
            )
    return {**env_kwargs, **cond}


def _changed_ranges(dr: DomainRandomization) -> dict[str, tuple[float, float]]:
    """The draws of a condition's randomization that differ from the nominal robot."""
    return {
        f.name: getattr(dr, f.name)
        for f in dataclasses.fields(dr)
        if getattr(dr, f.name) != _FIXED[f.name]
    }


def check_held_out(
    name: str,
    env_id: str,
    env_kwargs: Mapping[str, Any],
    train_env_kwargs: Mapping[str, Any],
    where: str,
) -> None:
    """Refuse condition ``name`` for a policy that trained on it: the same sensor noise, or
    randomized draws each inside the training's ranges (every robot the condition draws
    was a training robot). A condition that overlaps the training's ranges only in part, or
    sets noise of another size, is held out.

    Args:
        train_env_kwargs: what the policy's training robots flew on top of ``env_kwargs``
            (a run's ``train_env_kwargs``).

    Raises:
        ConfigError: the condition is not held out for this policy (names both settings).
    """
    cond = CONDITIONS[name]
    if not cond or not train_env_kwargs:
        return
    trained = _task_features(env_id, {**env_kwargs, **train_env_kwargs})
    held = _task_features(env_id, {**env_kwargs, **cond})
    if trained is None or held is None:
        return
    for arg in cond:
        t, h = trained[arg], held[arg]
        if t is None:
            continue
        if isinstance(h, DomainRandomization):
            inside = all(
                t_lo <= lo and hi <= t_hi
                for field, (lo, hi) in _changed_ranges(h).items()
                for t_lo, t_hi in [getattr(t, field)]
            )
        else:
            inside = t == h
        if inside:
            raise ConfigError(
                f"{where}: the policy trained on {arg} = {t!r}, which covers the {name!r} "
                f"physics condition ({h!r}), so the condition is not held out (valid: "
                f"--physics without {name}, or a run trained without it)"
            )


def apply_condition(job: TaskJob, name: str) -> TaskJob:
    """``job`` with every entry's env_kwargs under condition ``name`` (:func:`condition_kwargs`).

    Raises:
        ConfigError: an entry's task already has a feature the condition sets, or a policy
            trained on the condition (:func:`check_held_out`).
    """
    for e in job.entries:
        trained = getattr(e.policy, "train_env_kwargs", None)
        if trained:
            check_held_out(name, job.env_id, e.env_kwargs, trained, f"{e.run}/config.yaml")
    entries = [
        dataclasses.replace(
            e,
            env_kwargs=condition_kwargs(
                name,
                job.env_id,
                e.env_kwargs,
                "the baseline" if e.run is None else f"{e.run}/config.yaml",
            ),
        )
        for e in job.entries
    ]
    return TaskJob(job.env_id, entries)


# the combined table


def _rows(rows: Mapping[str, Mapping[str, Any]]) -> tuple[str | None, str | None]:
    """The baseline row and PPO's row over all its runs (the aggregate when there are several),
    as the nominal verdict takes them."""
    base = next((n for n, r in rows.items() if r["group"] == BASELINE_GROUP), None)
    ppo_rows = [n for n, r in rows.items() if r["group"] == PPO_GROUP]
    ppo = next((n for n in ppo_rows if rows[n]["aggregate"]), ppo_rows[0] if ppo_rows else None)
    return base, ppo


def _estimate(e: Mapping[str, Any]) -> Estimate:
    return Estimate(float(e["value"]), float(e["ci"][0]), float(e["ci"][1]))


def _side(row: Mapping[str, Any] | None, metric: str) -> dict[str, Any] | None:
    if row is None:
        return None
    return {"rmse": row["metrics"][metric]["iqm"], "survival": row["metrics"]["survived"]["mean"]}


#: The robustness target, as robustness.json states it.
VERDICT_RULE = (
    f"per task, PASS when on every condition PPO's pitch RMSE IQM (the task's target metric: on "
    f"the v2 tasks the settled-window wingbeat-mean RMSE, on v1 the whole episode's) over all "
    f"its training runs' episodes is at least {ROBUST_REDUCTION:.0%} below the baseline's, its "
    f"95 % interval lies entirely below the baseline's, and its survival is at least the "
    f"baseline's; else FAIL, naming the conditions that fail; n/a where the baseline is not the "
    f"paper's controller (AttitudeHold)"
)


def training_settings(jobs: Iterable[TaskJob]) -> dict[str, dict[str, Any]]:
    """Per task, each PPO run's ``train_env_kwargs`` as JSON data (dataclasses as their
    fields), by run folder name: what the table's robots are held out from."""
    out: dict[str, dict[str, Any]] = {}
    for job in jobs:
        for e in job.entries:
            if e.run is not None:
                kw = dict(getattr(e.policy, "train_env_kwargs", None) or {})
                out.setdefault(job.env_id, {})[Path(e.run).name] = json.loads(json.dumps(kw))
    return out


def _training_line(trained: Mapping[str, Any]) -> str | None:
    """One line naming what the PPO runs trained on (None without a record)."""
    if not trained:
        return None
    kinds = {json.dumps(v, sort_keys=True) for v in trained.values()}
    if kinds == {"{}"}:
        return "PPO trained on the task as registered (no train_env_kwargs)."
    if len(kinds) == 1:
        return f"PPO trained with train_env_kwargs `{next(iter(kinds))}` (every run)."
    return "PPO's runs trained with train_env_kwargs: " + "; ".join(
        f"{run} `{json.dumps(v, sort_keys=True)}`" for run, v in trained.items()
    )


def robustness_report(
    reports: Mapping[str, Mapping[str, Any]],
    settings: Mapping[str, Any] | None = None,
    training: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, Any]:
    """``robustness.json``: per task and condition the baseline's and PPO's target RMSE (IQM)
    and survival (mean), each with its 95 % interval, PPO's change against the baseline, and
    the verdict on :data:`ROBUST_REDUCTION`.

    Args:
        reports: per condition name, that condition's evaluation report (``report.json``).
        settings: the command and versions, stored as given.
        training: per task, what each PPO run trained on (:func:`training_settings`).
    """
    first = next(iter(reports.values()))
    tasks: dict[str, dict[str, Any]] = {}
    for env_id in first["tasks"]:
        metric = target_metric(env_id)
        per: dict[str, dict[str, Any]] = {}
        base_name = ppo_name = None
        shortfalls: list[str] = []
        for cond, rep in reports.items():
            task = rep["tasks"][env_id]
            base_name, ppo_name = _rows(task["rows"])
            b = _side(task["rows"].get(base_name), metric) if base_name else None
            p = _side(task["rows"].get(ppo_name), metric) if ppo_name else None
            entry: dict[str, Any] = {"baseline": b, "ppo": p, "change": None, "verdict": None}
            if b is not None and p is not None:
                b_rmse = b["rmse"]["value"]
                entry["change"] = p["rmse"]["value"] / b_rmse - 1.0 if b_rmse > 0 else None
                if base_name is not None and baseline_is_judged(env_id, base_name):
                    v = target_verdict(
                        _estimate(b["rmse"]), _estimate(p["rmse"]), b["survival"]["value"],
                        p["survival"]["value"], reduction=ROBUST_REDUCTION, metric=metric,
                    )  # fmt: skip
                    v["ppo_row"], v["baseline_row"] = ppo_name, base_name
                    v["line"] = verdict_line(f"{env_id} [{cond}]", v)
                    entry["verdict"] = v
                assert ppo_name is not None
                runs = len(task["rows"][ppo_name]["training_seeds"])
                shortfalls = protocol_shortfalls(
                    rep["episodes_per_policy"], runs, bool(task.get("not_held_out"))
                )
            per[cond] = entry
        tasks[env_id] = {
            "metric": metric,
            "baseline_row": base_name,
            "ppo_row": ppo_name,
            "conditions": per,
            "verdict": _task_verdict(env_id, base_name, per, shortfalls),
            "ppo_trained_on": dict((training or {}).get(env_id) or {}),
        }
    return {
        "format": FORMAT,
        **(settings or {}),
        "seeds": first["seeds"],
        "episodes_per_policy": first["episodes_per_policy"],
        "conditions": {
            c: {"folder": c, "description": DESCRIPTIONS[c], "env_kwargs": condition_json(c)}
            for c in reports
        },
        "required_reduction": ROBUST_REDUCTION,
        "verdict_rule": VERDICT_RULE,
        "tasks": tasks,
    }


def _task_verdict(
    env_id: str, base: str | None, per: Mapping[str, Mapping[str, Any]], shortfalls: list[str]
) -> dict[str, Any] | None:
    """PASS / FAIL over every condition, n/a where the baseline is not judged
    (:func:`~agents.evaluation.policies.baseline_is_judged`), None
    without both a baseline and PPO."""
    if base is None or any(c["ppo"] is None for c in per.values()):
        return None
    if not baseline_is_judged(env_id, base):
        from agents.evaluation.run import NOT_APPLICABLE

        v: dict[str, Any] = {"status": "n/a", "met": None, "reason": NOT_APPLICABLE}
        v["line"] = f"{env_id}: robustness target n/a: {NOT_APPLICABLE}"
        return v
    failing = {c: e["verdict"] for c, e in per.items() if not e["verdict"]["met"]}
    met = not failing
    reasons = [
        f"{c} ("
        + ", ".join(
            what
            for key, what in (
                ("rmse_reduction_ok", f"RMSE cut below {ROBUST_REDUCTION:.0%}"),
                ("intervals_apart", "intervals overlap"),
                ("survival_ok", "lower survival"),
            )
            if not v[key]
        )
        + ")"
        for c, v in failing.items()
    ]
    line = (
        f"{env_id}: robustness target {'PASS' if met else 'FAIL'}: PPO's "
        f"{METRIC_WORDS[target_metric(env_id)]} IQM >= {ROBUST_REDUCTION:.0%} below the "
        f"baseline's, intervals apart, survival at least as high, on every condition "
        f"({', '.join(per)})" + ("" if met else "; fails on " + ", ".join(reasons))
    )
    if shortfalls:
        line += "; NOT a protocol evaluation: " + ", ".join(shortfalls)
    return {
        "status": "PASS" if met else "FAIL",
        "met": met,
        "failing": list(failing),
        "protocol": shortfalls,
        "line": line,
    }


def load_robustness(results: Mapping[str, Any] | str | Path) -> Mapping[str, Any]:
    """A finished robustness evaluation: ``robustness.json`` as a dict, from the dict itself,
    the file, or the evaluation folder.

    Raises:
        ValueError: not a robustness report.
    """
    return load_tagged(results, ROBUSTNESS_JSON, FORMAT, "robustness report")


def _change(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:+.0f} %"


def markdown_robustness(results: Mapping[str, Any] | str | Path) -> str:
    """``robustness.md``'s tables from ``robustness.json`` alone: per task, rows = conditions,
    per policy the target RMSE IQM [95 % CI] and survival mean [95 % CI], PPO's change against
    the baseline, then the verdict line and each failing condition's own line.

    Raises:
        ValueError: not a robustness report.
    """
    data = load_robustness(results)
    seeds = data["seeds"]
    blocks = []
    for env_id, task in data["tasks"].items():
        words = METRIC_WORDS[task["metric"]]
        cols: list[tuple[str, str]] = []
        if task["baseline_row"] is not None:
            cols.append(("baseline", task["baseline_row"]))
        if task["ppo_row"] is not None:
            cols.append(("ppo", task["ppo_row"]))
        head = [
            f"{env_id}: held-out physics; {words} IQM [95 % CI] (deg) and survival mean "
            f"[95 % CI] over {len(seeds)} held-out episodes (seeds {seeds_text(seeds)}) per "
            "policy and condition"
            + ("; change: PPO's RMSE IQM against the baseline's" if len(cols) == 2 else ""),
            "",
        ]
        header = ["physics"]
        for _, label in cols:
            header += [f"{label}: RMSE (deg)", f"{label}: survival"]
        if len(cols) == 2:
            header.append("change")
        lines = [*head, "| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
        for cond, entry in task["conditions"].items():
            cells = [cond]
            for side, _ in cols:
                s = entry[side]
                cells += [_cell(s["rmse"], "{:.2f}"), _cell(s["survival"], "{:.0%}")]
            if len(cols) == 2:
                cells.append(_change(entry["change"]))
            lines.append("| " + " | ".join(cells) + " |")
        trained_line = _training_line(task.get("ppo_trained_on") or {})
        if trained_line is not None:
            lines += ["", trained_line]
        v = task["verdict"]
        if v is not None:
            lines += ["", v["line"]]
            failing = [task["conditions"][c]["verdict"]["line"] for c in v.get("failing", [])]
            lines += [f"- {line}" for line in failing]
        blocks.append("\n".join(lines))
    conds = "\n".join(f"- `{c}`: {meta['description']}" for c, meta in data["conditions"].items())
    return "\n\n".join(blocks) + "\n\nConditions:\n\n" + conds + "\n"


def write_robustness(out: Path, report: Mapping[str, Any]) -> list[Path]:
    """Write ``robustness.json`` and ``robustness.md`` (rendered from the JSON) into ``out``."""
    (out / ROBUSTNESS_JSON).write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    text = "# Held-out physics (robustness)\n\n" + markdown_robustness(report)
    (out / ROBUSTNESS_MD).write_text(text, encoding="utf-8")
    return [out / ROBUSTNESS_JSON, out / ROBUSTNESS_MD]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m agents.evaluation.robustness",
        description="Print the held-out-physics tables of a finished evaluate.py --physics "
        "run (its folder or robustness.json).",
    )
    ap.add_argument("results", type=Path, help="the evaluation folder or its robustness.json")
    args = ap.parse_args(argv)
    try:
        print(markdown_robustness(args.results), end="")
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
