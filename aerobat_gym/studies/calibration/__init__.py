"""Calibrate what the paper does not publish against what it does (docs/model.md §10).

The paper gives the structure of its robot but not its balance, its planform sizes, its
body's inertia or its membrane's stiffness, and those decide whether the eq. (8) controller
can hold a pitch at all (docs/calibration.md). A grid (:class:`CalibrationGrid`) is an
ordered mapping of axes, dotted parameter keys to values, with derived keys tied to an axis
and rule axes such as the body-drag scale. Each of two models has its own (``--model``):

* ``paper_2021`` (:meth:`AerobatParams.paper_2021`, the default): ``mass.balance`` (d, the
  system CoM ahead of the wing line, m), ``mass.body_length`` (the body's pitch inertia) and
  ``aero.plate_chord`` (lift and pitch damping), the documented v1 calibration;
* ``as_built`` (:meth:`AerobatParams.as_built`): ``mass.balance`` and
  ``feathering.stiffness_radius`` (the humerus plate's at 1/20 of it, the same Cauchy number;
  docs/feathering.md).

At every point it runs the paper's whole procedure (zero-path search, eq. 9 gain search at
33 deg, the report's 5 s flights) and scores the targets of :mod:`..reproduction.targets`.
Each point meeting the most targets is then perturbed one parameter at a time with its own
zero path and gains fixed (:func:`grade_robustness`, the model's
:data:`.sensitivity.PERTURBATIONS`). The choice: most targets met; then the most perturbations
survived (a calibration on a knife edge says little about the robot); then the fewest
departures from published values (:data:`PUBLISHED_VALUES` of the model); then the smallest
total violation (:func:`violation`). The report says when the chosen point sits on the
grid's edge. The chosen point's sensitivity table is the report's.

Command line::

    python -m aerobat_gym.studies.calibration [--model {paper_2021,as_built}] [--out DIR]
        [--budget {tiny,full}] [--seed S] [--regrade CALIBRATION_JSON]

writes ``calibration.json``, ``calibration.md`` and ``calibration.png`` to a new folder under
``results/`` (never an existing one).
"""

from .grid import (
    GRIDS,
    MODELS,
    PUBLISHED_VALUES,
    CalibrationGrid,
    PointResult,
    evaluate_point,
    grade_robustness,
    run_grid,
    violation,
)
from .sensitivity import PERTURBATIONS, Perturbation, SensitivityRow, sensitivity

__all__ = [
    "GRIDS",
    "MODELS",
    "PERTURBATIONS",
    "PUBLISHED_VALUES",
    "CalibrationGrid",
    "Perturbation",
    "PointResult",
    "SensitivityRow",
    "evaluate_point",
    "grade_robustness",
    "run_grid",
    "sensitivity",
    "violation",
]
