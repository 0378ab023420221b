"""The two searches of the paper's procedure, by differential evolution: constant zero-path FDC
lengths (``l_ref,zp``) and the eq. (8) gains ``K_c`` by eq. (9)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator
from aerobat_gym.physics.loads import held_body_loads, wing_cycle

from .budgets import Budget
from .costs import eq9_cost, zero_path_cost
from .flights import fly

#: Bounds of the gain search K_c,min <= K_c <= K_c,max of eq. (9), m/rad per FDC [ours], the
#: default :attr:`Budget.kc_bound`. At 0.5 m/rad a 1 deg error moves an FDC by 8.7 mm, more
#: than the widest range but L3b's: larger gains only saturate sooner, and a bound of 0.1 m/rad
#: holds the searches at it.
K_C_MAX = (0.5, 0.5, 0.5, 0.5)
K_C_MIN = (-0.5, -0.5, -0.5, -0.5)
#: Crank samples of the hover-lift check of a zero-path candidate.
LIFT_POINTS = 24


@dataclass
class OptimizationResult:
    """Best point, its cost, evaluations, generations and wall time of one search."""

    x: np.ndarray
    cost: float
    evaluations: int
    generations: int
    wall_time_s: float
    history: list[float] = field(default_factory=list)
    history_x: list[np.ndarray] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "x": self.x.tolist(),
            "cost": self.cost,
            "evaluations": self.evaluations,
            "generations": self.generations,
            "wall_time_s": self.wall_time_s,
            "best_cost_per_generation": self.history,
            "best_x_per_generation": [np.asarray(v).tolist() for v in self.history_x],
        }


class _BatchObjective:
    """Vectorized objective for scipy's differential evolution: one batched flight per call,
    with a cache of already-flown candidates (DE re-evaluates survivors' neighbours rarely,
    but the polish-free deferred updating re-sends identical trial vectors on convergence)."""

    def __init__(self, evaluate: Callable[[np.ndarray], np.ndarray], tick: Callable[[], None]):
        self._evaluate = evaluate
        self._tick = tick
        self._cache: dict[bytes, float] = {}
        self.evaluations = 0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(x, dtype=float).T)  # (S, dims)
        keys = [np.round(pt, 12).tobytes() for pt in pts]
        todo = [j for j, k in enumerate(keys) if k not in self._cache]
        if todo:
            costs = self._evaluate(pts[todo])
            self.evaluations += len(todo)
            for j, c in zip(todo, costs, strict=True):
                self._cache[keys[j]] = float(c)
        self._tick()
        return np.array([self._cache[k] for k in keys])


def _differential_evolution(objective, bounds, popsize, maxiter, seed, x0, on_generation):
    from scipy.optimize import differential_evolution

    history: list[float] = []
    history_x: list[np.ndarray] = []

    def callback(intermediate_result) -> None:
        history.append(float(intermediate_result.fun))
        history_x.append(np.array(intermediate_result.x))
        on_generation()

    t0 = time.perf_counter()
    res = differential_evolution(
        objective,
        bounds,
        popsize=popsize,
        maxiter=maxiter,
        seed=seed,
        x0=x0,
        tol=0.0,
        polish=False,
        vectorized=True,
        updating="deferred",
        init="sobol",
        callback=callback,
    )
    return res, (history, history_x), time.perf_counter() - t0


def gain_bounds(
    budget: Budget, params: AerobatParams | None = None
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(K_c,min, K_c,max) of the gain search, m/rad per FDC: +-``budget.kc_bound``, and with
    ``budget.kc_swing_deg`` set, at most each FDC's range over that swing (the box of
    ``params``, default the model's defaults)."""
    b = np.full(4, float(budget.kc_bound))
    if budget.kc_swing_deg is not None:
        p = params or AerobatParams()
        ranges = np.asarray(p.fdc_max) - np.asarray(p.fdc_min)
        b = np.minimum(b, ranges / math.radians(budget.kc_swing_deg))
    return tuple(float(-v) for v in b), tuple(float(v) for v in b)


def hover_lift_ratio(fdc_lengths, params: AerobatParams) -> float:
    """Cycle-mean lift over weight with the body held at rest (``-inf`` where the linkage
    cannot close: such a candidate cannot fly): held level for rigid plates, whose force is
    vertical there; with feathering, whose force leans forward (thrust), at the hover trim
    pitch that makes it vertical (:attr:`~aerobat_gym.physics.loads.CycleLoads.trim_lift_to_weight`;
    held level, the as-built robot's lift would read 0.2-0.3 of what it can hover with)."""
    from aerobat_gym.physics import LinkageError

    try:
        cycle = wing_cycle(fdc_lengths, params, LIFT_POINTS)
    except LinkageError:
        return -math.inf
    loads = held_body_loads(cycle, params=params)
    return loads.trim_lift_to_weight if params.feathering.enabled else loads.lift_to_weight


def optimize_zero_path(
    budget: Budget,
    *,
    params: AerobatParams | None = None,
    seed: int = 0,
    maxiter: int | None = None,
    x0=None,
    progress: Callable[[], None] = lambda: None,
) -> OptimizationResult:
    """Constant FDC lengths in the box minimizing :func:`zero_path_cost` (differential
    evolution on box-normalized coordinates) over open-loop flights from the documented start,
    with the hover lift of each candidate (:func:`hover_lift_ratio`) in the cost. Each FDC stays
    ``budget.zp_margin`` of its range away from the box's ends.

    Args:
        x0: (4,) starting point, m (default the nominal lengths).
    """
    p = params or AerobatParams()
    lo, hi = np.array(p.fdc_min), np.array(p.fdc_max)
    sim_cache: dict[int, Simulator] = {}

    def evaluate(u: np.ndarray) -> np.ndarray:
        lens = lo + u * (hi - lo)
        n = lens.shape[0]
        sim_cache.setdefault(n, Simulator(p, num_robots=n, parallel=n > 1))
        fl = fly(lens, None, None, budget.zp_duration, params=p, sim=sim_cache[n])
        lift = np.array([hover_lift_ratio(x, p) for x in lens])
        return zero_path_cost(fl, lift, p)

    obj = _BatchObjective(evaluate, progress)
    start = np.array(p.linkage.fdc_nominal if x0 is None else x0, dtype=float)
    m = budget.zp_margin
    u0 = np.clip((start - lo) / (hi - lo), m, 1.0 - m)
    iters = budget.zp_maxiter if maxiter is None else maxiter
    res, hist, wall = _differential_evolution(
        obj, [(m, 1.0 - m)] * 4, budget.zp_popsize, iters, seed, u0, lambda: None
    )
    return OptimizationResult(
        lo + res.x * (hi - lo),
        float(res.fun),
        obj.evaluations,
        res.nit,
        wall,
        hist[0],
        [lo + x * (hi - lo) for x in hist[1]],
    )


def optimize_gains(
    budget: Budget,
    l_ref_zp,
    pitch_ref: float,
    *,
    params: AerobatParams | None = None,
    seed: int = 0,
    maxiter: int | None = None,
    x0=None,
    progress: Callable[[], None] = lambda: None,
) -> OptimizationResult:
    """K_c within :func:`gain_bounds` (default :data:`K_C_MIN`, :data:`K_C_MAX`) minimizing
    eq. (9) over ``budget.kc_duration`` flights from
    the documented start, with the controller at CONTROL_DT, saturated to the box
    (differential evolution).

    Args:
        pitch_ref: the reference, rad.
        x0: starting point of the search (default K_c = 0, the open loop at l_ref,zp).
    """
    p = params or AerobatParams()
    zp = np.asarray(l_ref_zp, dtype=float)
    sim_cache: dict[int, Simulator] = {}

    def evaluate(k: np.ndarray) -> np.ndarray:
        n = k.shape[0]
        sim_cache.setdefault(n, Simulator(p, num_robots=n, parallel=n > 1))
        fl = fly(np.tile(zp, (n, 1)), k, pitch_ref, budget.kc_duration, params=p,
                 sim=sim_cache[n])  # fmt: skip
        return eq9_cost(fl)

    obj = _BatchObjective(evaluate, progress)
    kc_min, kc_max = gain_bounds(budget, p)
    bounds = list(zip(kc_min, kc_max, strict=True))
    start = np.clip(np.zeros(4) if x0 is None else np.asarray(x0, dtype=float), kc_min, kc_max)
    iters = budget.kc_maxiter if maxiter is None else maxiter
    res, hist, wall = _differential_evolution(
        obj, bounds, budget.kc_popsize, iters, seed, start, lambda: None
    )
    return OptimizationResult(
        np.asarray(res.x), float(res.fun), obj.evaluations, res.nit, wall, hist[0], hist[1]
    )
