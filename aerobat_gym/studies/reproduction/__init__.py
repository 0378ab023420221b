"""Reproduce the paper's pitch stabilization (§3.2, eqs. 8-9) on this project's model.

The paper first finds constant "zero-path" FDC lengths ``l_ref,zp`` for which open-loop flight
is nearly stable, then the gains ``K_c`` of eq. (8),

    l_ref = l_ref,zp + K_c (theta_y,ref - theta_y),   saturated to the FDC box,

by minimizing eq. (9) over a simulated flight, and shows pitch held near 33 deg with a limit
cycle after about 2 s. This package repeats that procedure:

1. **Zero path** (``--budget full``): differential evolution over the FDC box. Each candidate
   flies open loop for :attr:`Budget.zp_duration` from the simulator's documented initial state
   (level, at rest, no net momentum); the cost is :func:`zero_path_cost` (flips past the
   vertical, wingbeat-to-wingbeat pitch drift, body velocity, angular momentum, and the hover
   lift outside 1 +- 15 % of the weight). A whole population is one batched
   :class:`~aerobat_gym.physics.Simulator` call.
2. **Gains** (``--budget full``): differential evolution over ``K_c`` in
   [:data:`K_C_MIN`, :data:`K_C_MAX`] minimizing eq. (9), :func:`eq9_cost` (weights
   :data:`EQ9_SCALES`), at theta_ref = 33 deg, with the controller sampled every
   ``CONTROL_DT`` (50 Hz) and saturated to the box.
3. **Report**: 5 s open-loop (at ``l_ref,zp``) and closed-loop flights, the targets
   (:mod:`.targets`), the Floquet multipliers of the closed-loop limit cycle
   (:mod:`.floquet`), a sweep of references with the found gains, and a trim map of the
   cycle-mean loads about the system CoM against pitch and speed (:func:`trim_map`), with the
   side-by-side table (Markdown and JSON) and the figures.

Everything is judged on the unfolded pitch (:func:`aerobat_gym.physics.so3.pitch_of`, reaching
+-180 deg) and, for holds, on its wingbeat mean: the wings carry half the robot's mass and sit
off its CoM, so the body swings within every wingbeat.

Command line (``python -m aerobat_gym.reproduce`` is the same command)::

    python -m aerobat_gym.studies.reproduction [--out DIR] [--budget {tiny,fast,full}] [--seed S]
        [--model {paper_2021,as_built}] [--force]

``--model`` picks the robot: ``paper_2021`` (the default, the paper's robot of the v1 tasks,
``AerobatParams.paper_2021()``, on which docs/reproduction.md reproduces the paper) or
``as_built`` (the default parameters, the v2 tasks'). ``fast`` (the default) simulates the
model's shipped values of ``AerobatParams.pitch_control`` without optimizing; ``full`` runs
both optimizations; ``tiny`` is a smoke test of every step
(shipped values on short flights plus a one-generation run of each optimizer). Outputs go to
``results/reproduce-YYYYmmdd-HHMMSS`` unless ``--out`` is given; a folder that already holds a
reproduction is refused (exit code 2) unless ``--force``.

One idea a module: :mod:`.budgets` (how much a run computes), :mod:`.flights` (flying and
recording), :mod:`.flight_metrics` (hold, transient, limit cycle, swing of one flight, on
:mod:`aerobat_gym.metrics`), :mod:`.costs` (eq. 9 and the zero-path cost), :mod:`.optimize` (the
two searches), :mod:`.targets` (the checks), :mod:`.floquet` (stability of the cycle),
:mod:`.trim` (reference sweep and trim map), :mod:`.run` (the procedure), :mod:`.plots`,
:mod:`.report` (tables, JSON, output folder), :mod:`.paper` (the paper's numbers) and
``__main__`` (the command line).
"""

from .budgets import BUDGETS, Budget
from .costs import (
    DIVERGED_COST,
    EQ9_SCALES,
    EQ9_TERMS,
    ZERO_PATH_TERMS,
    eq9_cost,
    eq9_terms,
    eq9_weights,
    zero_path_cost,
    zero_path_terms,
)
from .flight_metrics import (
    HOLD_TOL,
    HOLD_WINDOW_S,
    LIMIT_CYCLE_TOL,
    FlightMetrics,
    beat_states,
    flight_metrics,
)
from .flights import SAMPLE_DT, Flight, fly, samples_per_beat, wingbeat_period
from .floquet import FloquetResult, floquet_multipliers
from .optimize import (
    K_C_MAX,
    K_C_MIN,
    OptimizationResult,
    hover_lift_ratio,
    optimize_gains,
    optimize_zero_path,
)
from .report import (
    DATA_JSON,
    EXIT_REFUSED,
    OUTPUT_FILES,
    TABLE_MD,
    side_by_side,
    table_markdown,
    targets_markdown,
    to_dict,
    write_outputs,
)
from .run import Reproduction, progress_total, run_reproduction
from .targets import TargetResult, evaluate_targets
from .trim import SweepResult, TrimMap, reference_sweep, reference_sweeps, trim_map

__all__ = [
    "BUDGETS",
    "DATA_JSON",
    "DIVERGED_COST",
    "EQ9_SCALES",
    "EQ9_TERMS",
    "EXIT_REFUSED",
    "HOLD_TOL",
    "HOLD_WINDOW_S",
    "K_C_MAX",
    "K_C_MIN",
    "LIMIT_CYCLE_TOL",
    "OUTPUT_FILES",
    "SAMPLE_DT",
    "TABLE_MD",
    "ZERO_PATH_TERMS",
    "Budget",
    "Flight",
    "FlightMetrics",
    "FloquetResult",
    "OptimizationResult",
    "Reproduction",
    "SweepResult",
    "TargetResult",
    "TrimMap",
    "beat_states",
    "eq9_cost",
    "eq9_terms",
    "eq9_weights",
    "evaluate_targets",
    "flight_metrics",
    "floquet_multipliers",
    "fly",
    "hover_lift_ratio",
    "optimize_gains",
    "optimize_zero_path",
    "progress_total",
    "reference_sweep",
    "reference_sweeps",
    "run_reproduction",
    "samples_per_beat",
    "side_by_side",
    "table_markdown",
    "targets_markdown",
    "to_dict",
    "trim_map",
    "wingbeat_period",
    "write_outputs",
    "zero_path_cost",
    "zero_path_terms",
]
