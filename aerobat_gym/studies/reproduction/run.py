"""The whole reproduction (:func:`run_reproduction`): the searches (full budget), the report's
flights, the targets, the Floquet multipliers, the reference sweep and the trim map."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aerobat_gym.params import AerobatParams

from .budgets import BUDGETS, Budget
from .costs import eq9_terms
from .flight_metrics import FlightMetrics, flight_metrics
from .flights import Flight, fly, samples_per_beat
from .floquet import FloquetResult, floquet_multipliers
from .optimize import OptimizationResult, hover_lift_ratio, optimize_gains, optimize_zero_path
from .paper import PAPER_PITCH_REF_DEG
from .targets import TargetResult, evaluate_targets
from .trim import SweepResult, TrimMap, reference_sweep, trim_map


@dataclass
class Reproduction:
    """Everything one run computed (see :func:`run_reproduction`)."""

    budget: Budget
    seed: int
    params: AerobatParams
    l_ref_zp: np.ndarray
    K_c: np.ndarray
    pitch_ref: float
    open_loop: Flight
    closed_loop: Flight
    open_metrics: FlightMetrics
    closed_metrics: FlightMetrics
    eq9_terms: np.ndarray
    lift_to_weight: float
    targets: list[TargetResult]
    floquet: FloquetResult | None
    sweep: SweepResult
    trim: TrimMap
    optimizations: dict[str, OptimizationResult] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)
    smoke: dict[str, Any] = field(default_factory=dict)

    @property
    def targets_met(self) -> int:
        return sum(t.met for t in self.targets)


def progress_total(b: Budget) -> int:
    """Progress steps of :func:`run_reproduction` (plus one for writing the outputs)."""
    steps = 5  # flights, targets, Floquet, sweep, trim map
    if b.optimize:
        steps += (b.zp_maxiter + 1) + (b.kc_maxiter + 1)
    if b.smoke_optimize:
        steps += (b.zp_maxiter + 1) + (b.kc_maxiter + 1)
    return steps


def run_reproduction(
    budget: str | Budget = "fast",
    *,
    seed: int = 0,
    params: AerobatParams | None = None,
    values: tuple[Any, Any] | None = None,
    pitch_ref: float | None = None,
    bar: Any = None,
) -> Reproduction:
    """Run the reproduction at the given budget (see the package docstring).

    Args:
        budget: a :data:`BUDGETS` name or a :class:`Budget`.
        seed: seed of both differential evolutions.
        params: model parameters (default: the defaults, the robot as built; the command line
            reproduces the paper on ``AerobatParams.paper_2021()``).
        values: (l_ref_zp (4,), K_c (4,)) to simulate when the budget does not optimize
            (default: the shipped ``params.pitch_control``).
        pitch_ref: the reference, rad (default the paper's 33 deg).
        bar: a tqdm-like progress bar (``update``, ``set_postfix_str``), advanced once per
            optimizer generation and per report stage; total :func:`progress_total`.
    """
    b = BUDGETS[budget] if isinstance(budget, str) else budget
    p = params or AerobatParams()
    ref = math.radians(PAPER_PITCH_REF_DEG) if pitch_ref is None else float(pitch_ref)

    def tick(label: str | None = None) -> None:
        if bar is not None:
            if label:
                bar.set_postfix_str(label)
            bar.update()

    timings: dict[str, float] = {}
    opts: dict[str, OptimizationResult] = {}
    smoke: dict[str, Any] = {}

    def timed(name: str, fn, *a, **kw):
        t0 = time.perf_counter()
        out = fn(*a, **kw)
        timings[name] = time.perf_counter() - t0
        return out

    zp, kc = (p.pitch_control.l_ref_zp, p.pitch_control.K_c) if values is None else values
    zp, kc = np.array(zp, dtype=float), np.array(kc, dtype=float)
    if b.smoke_optimize:
        z = timed("smoke_zero_path", optimize_zero_path, b, params=p, seed=seed,
                  progress=lambda: tick("zero path (smoke)"))  # fmt: skip
        k = timed("smoke_gains", optimize_gains, b, zp, ref, params=p, seed=seed,
                  progress=lambda: tick("gains (smoke)"))  # fmt: skip
        smoke = {"zero_path": z.to_dict(), "gains": k.to_dict()}
    if b.optimize:
        z = timed("zero_path", optimize_zero_path, b, params=p, seed=seed,
                  progress=lambda: tick("zero path"))  # fmt: skip
        opts["zero_path"] = z
        zp = z.x
        k = timed("gains", optimize_gains, b, zp, ref, params=p, seed=seed,
                  progress=lambda: tick("gains"))  # fmt: skip
        opts["gains"] = k
        kc = k.x
    ol = timed("open_loop_flight", fly, zp, None, None, b.flight_duration, params=p)
    cl = timed("closed_loop_flight", fly, zp, kc, ref, b.flight_duration, params=p)
    tick("flights")
    om, cm = flight_metrics(ol, p), flight_metrics(cl, p)
    lift = hover_lift_ratio(zp, p)
    # the as-built model is judged on its flight too (targets.py); the paper's keeps its six
    targets = evaluate_targets(om, cm, lift, math.degrees(ref), extended=p.feathering.enabled)
    tick("targets")
    fq = None
    if b.floquet and not cm.diverged:
        fq = timed("floquet", floquet_multipliers, zp, kc, ref, params=p)
    tick("Floquet multipliers")
    sw = timed("sweep", reference_sweep, zp, kc, b.sweep_refs_deg, b.sweep_duration, params=p)
    tick("sweep")
    fdc_op = cl.fdc[-samples_per_beat(p) :, 0].mean(axis=0)
    climbs = (0.0, float(np.round(cm.final_velocity[2], 1)))
    tm = timed("trim_map", trim_map, fdc_op, b.trim_pitch_deg, b.trim_speed, climbs, params=p,
               num_points=b.trim_points)  # fmt: skip
    tick("trim map")
    return Reproduction(
        budget=b,
        seed=seed,
        params=p,
        l_ref_zp=zp,
        K_c=kc,
        pitch_ref=ref,
        open_loop=ol,
        closed_loop=cl,
        open_metrics=om,
        closed_metrics=cm,
        eq9_terms=eq9_terms(cl)[0],
        lift_to_weight=lift,
        targets=targets,
        floquet=fq,
        sweep=sw,
        trim=tm,
        optimizations=opts,
        timings_s=timings,
        smoke=smoke,
    )
