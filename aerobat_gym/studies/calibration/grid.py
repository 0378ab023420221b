"""The calibration grid: the paper's procedure at every point, scored on the targets."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aerobat_gym.params import MODELS as PARAMS_MODELS
from aerobat_gym.params import AerobatParams, BodyDragParams
from aerobat_gym.studies.reproduction import BUDGETS, Budget, TargetResult, run_reproduction
from aerobat_gym.studies.reproduction.budgets import for_model

#: The reproduction's full searches, without the Floquet analysis, the reference sweep and
#: the trim map of its report (one flight and one load point stand in for them).
CALIBRATION_BUDGET = dataclasses.replace(
    BUDGETS["full"],
    name="calibration",
    floquet=False,
    sweep_refs_deg=(33.0,),
    sweep_duration=1.0,
    trim_pitch_deg=(33.0,),
    trim_speed=(0.0,),
    trim_points=12,
)
#: A smoke test of the study: one generation of each search on short flights.
TINY_CALIBRATION_BUDGET = dataclasses.replace(
    BUDGETS["tiny"], name="calibration-tiny", optimize=True, smoke_optimize=False,
    sweep_refs_deg=(33.0,), trim_pitch_deg=(33.0,), trim_speed=(0.0,),
)  # fmt: skip

#: How far past its threshold each target's value may go before it counts fully (the
#: normalization of :func:`violation`) and the cap of one target's share.
_SCALES = {
    "open_loop_no_flip": (90.0, "above"),
    "closed_loop_hold": (3.0, "above"),
    "closed_loop_transient": (2.5, "above"),
    "closed_loop_limit_cycle": (0.01, "above"),
    "swing": (25.0, "above"),
    "hover_lift": (0.15, "band"),
    "not_a_dive": (10.0, "below"),
    "fdc_off_box": (0.5, "above"),
}
_CAP = 3.0

#: The models a calibration can start from (``--model``), :data:`aerobat_gym.params.MODELS`:
#: the paper's v1 robot (:meth:`AerobatParams.paper_2021`, whose documented calibration the
#: default reproduces) and the robot as built (:meth:`AerobatParams.as_built`, the default
#: parameters: plates behind the bones, passive feathering, inflow, body drag, micro-servo FDCs).
MODELS: dict[str, Callable[[], AerobatParams]] = PARAMS_MODELS

#: The calibration budget of each model: the same searches, within the model's bounds
#: (:data:`~aerobat_gym.studies.reproduction.budgets.MODEL_SEARCH_BOUNDS`).
CALIBRATION_BUDGETS: dict[str, Budget] = {m: for_model(CALIBRATION_BUDGET, m) for m in MODELS}
#: The tiny calibration budget of each model.
TINY_CALIBRATION_BUDGETS: dict[str, Budget] = {
    m: for_model(TINY_CALIBRATION_BUDGET, m) for m in MODELS
}

#: The published values of the calibrated parameters, per model, where one exists: a grid
#: point counts a departure for each it changes. The balance has none (the paper publishes no
#: balance), so it is always calibrated; the body length is the lab's 100 mm [docs/model.md §5]
#: and the plate chord the lab's 2020 0.10 m [docs/model.md §10]. On the as-built model the
#: feathering stiffness and the body-drag scale have no published value either (ours, from
#: docs/as_built_wing_sources.md §2-3), so only the chord counts. Balance first, the others
#: only if needed.
PUBLISHED_VALUES: dict[str, dict[str, float]] = {
    "paper_2021": {"mass.body_length": 0.10, "aero.plate_chord": 0.10},
    "as_built": {"aero.plate_chord": 0.10},
}


def violation(targets: list[TargetResult]) -> float:
    """Sum over the targets of the relative exceedance of their thresholds, each capped at 3
    (0 when all are met): a continuous tie-breaker between points meeting as many targets."""
    total = 0.0
    for t in targets:
        scale, kind = _SCALES[t.name]
        if t.met:
            continue
        if not math.isfinite(t.value):
            total += _CAP
            continue
        if kind == "band":
            excess = (abs(t.value - 1.0) - scale) / scale
        elif kind == "below":
            excess = (scale - t.value) / scale
        else:
            excess = (t.value - scale) / scale
        total += min(_CAP, max(excess, 0.0))
    return total


#: Axes whose key is not a parameter but a rule: the value gives overrides of the point's
#: parameters (computed after the plain axes and the tied keys are applied). The body-drag
#: scale multiplies every drag area of the streamlined preset sized from the point's body
#: (:meth:`BodyDragParams.preset`, the as-built body).
RULE_AXES: dict[str, Callable[[AerobatParams, float], dict[str, Any]]] = {
    "body_drag.scale": lambda p, s: BodyDragParams.preset("streamlined", p.mass, s),
}

#: How the markdown and the plot show an axis: label, unit, factor from SI, number format.
#: An axis not listed shows its key and its SI value.
AXIS_DISPLAY: dict[str, tuple[str, str, float, str]] = {
    "mass.balance": ("balance", "mm", 1e3, "{:+.0f}"),
    "mass.body_length": ("body length", "mm", 1e3, "{:.0f}"),
    "aero.plate_chord": ("chord", "mm", 1e3, "{:.0f}"),
    "feathering.stiffness_radius": ("feathering stiffness", "N m/rad", 1.0, "{:.3g}"),
    "body_drag.scale": ("body drag scale", "", 1.0, "{:.3g}"),
}


def axis_label(key: str) -> str:
    """``"balance (mm)"``: the axis' name and unit as the table and the plot head it."""
    name, unit, _, _ = AXIS_DISPLAY.get(key, (key, "", 1.0, "{:.4g}"))
    return f"{name} ({unit})" if unit else name


def axis_value(key: str, value: float) -> str:
    """One value of an axis in its display unit (``-0.022`` of the balance: ``"-22"``)."""
    _, _, factor, fmt = AXIS_DISPLAY.get(key, (key, "", 1.0, "{:.4g}"))
    return fmt.format(value * factor)


def _legacy_axes(d: dict[str, Any]) -> dict[str, tuple[float, ...]]:
    """The three fixed axes of a ``calibration.json`` written before the axes were data."""
    return {
        "mass.balance": tuple(d["balance_m"]),
        "mass.body_length": tuple(d["body_length_m"]),
        "aero.plate_chord": tuple(d["plate_chord_m"]),
    }


@dataclass(frozen=True)
class CalibrationGrid:
    """The points of the calibration: every combination of the axes' values.

    Attributes:
        axes: ordered mapping of a dotted parameter key (``"mass.balance"``, SI units) or a
            :data:`RULE_AXES` key to its values; the first axis varies slowest. The first two
            are the plot's image axes, the third its panels.
        tied: derived keys, ``{key: (axis key, factor)}``: at every point ``key`` is the
            factor times that axis' value (the humerus plate's feathering stiffness at 1/20
            of the radius plate's: the same Cauchy number, docs/feathering.md).

    Raises:
        ValueError: an axis with no values, a repeated or non-finite value, or a tied key
            naming an axis the grid does not have.
    """

    axes: dict[str, tuple[float, ...]] = field(
        default_factory=lambda: {
            "mass.balance": (-0.016, -0.019, -0.022, -0.025),
            "mass.body_length": (0.10, 0.15, 0.20),
            "aero.plate_chord": (0.10, 0.12),
        }
    )
    tied: dict[str, tuple[str, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        axes = {str(k): tuple(float(v) for v in vs) for k, vs in self.axes.items()}
        if not axes:
            raise ValueError("CalibrationGrid.axes is empty; valid: at least one axis")
        for key, values in axes.items():
            if not values or len(set(values)) != len(values):
                raise ValueError(
                    f"CalibrationGrid axis {key!r} = {values}; valid: one or more distinct values"
                )
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"CalibrationGrid axis {key!r} = {values}; valid: finite values")
        for key, (src, factor) in self.tied.items():
            if src not in axes:
                raise ValueError(
                    f"CalibrationGrid.tied[{key!r}] follows {src!r}; valid: one of the axes "
                    f"{list(axes)}"
                )
            if key in axes:
                raise ValueError(f"CalibrationGrid.tied key {key!r} is also an axis")
            if not (isinstance(factor, (int, float)) and math.isfinite(factor)):
                raise ValueError(f"CalibrationGrid.tied[{key!r}] factor {factor!r}; valid: finite")
        object.__setattr__(self, "axes", axes)
        object.__setattr__(
            self, "tied", {str(k): (str(s), float(f)) for k, (s, f) in self.tied.items()}
        )

    def points(self) -> list[dict[str, float]]:
        """Every combination of the axes' values, ``{axis key: value}``, the last axis fastest."""
        keys = list(self.axes)
        return [dict(zip(keys, vs, strict=True)) for vs in itertools.product(*self.axes.values())]

    def overrides(self, point: dict[str, float], base: AerobatParams) -> dict[str, Any]:
        """The :meth:`AerobatParams.replace` overrides of one point on ``base``: the plain axes,
        the tied keys, then the :data:`RULE_AXES` rules evaluated on the result."""
        plain = {k: v for k, v in point.items() if k not in RULE_AXES}
        plain.update({key: factor * point[src] for key, (src, factor) in self.tied.items()})
        out: dict[str, Any] = dict(plain)
        p = base.replace(plain)
        for key, value in point.items():
            if key in RULE_AXES:
                out.update(RULE_AXES[key](p, value))
        return out

    def edges(self, point: dict[str, float]) -> list[str]:
        """The axes (of two or more values) on which ``point`` takes the lowest or the highest
        value: a calibrated value there may sit short of the best one."""
        out = []
        for key, values in self.axes.items():
            if len(values) > 1 and key in point:
                v = point[key]
                if math.isclose(v, min(values), abs_tol=1e-12) or math.isclose(
                    v, max(values), abs_tol=1e-12
                ):
                    out.append(key)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "axes": {k: list(v) for k, v in self.axes.items()},
            "tied": {k: [s, f] for k, (s, f) in self.tied.items()},
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CalibrationGrid:
        """Inverse of :meth:`to_dict`; also reads the three fixed axes of an older
        ``calibration.json`` (``balance_m``, ``body_length_m``, ``plate_chord_m``)."""
        if "axes" not in d:
            return cls(axes=_legacy_axes(d))
        return cls(
            axes={k: tuple(v) for k, v in d["axes"].items()},
            tied={k: (s, f) for k, (s, f) in d.get("tied", {}).items()},
        )


#: The paper model's grid: balance, body length and chord (docs/calibration.md).
PAPER_2021_GRID = CalibrationGrid()

#: The as-built model's grid: balance x feathering stiffness (the humerus plate's tied at
#: 1/20), the chord left at 0.12 m (a third axis would triple the cost; the robustness grading
#: moves it +-10 %).
#:
#: Balance, -25 to +25 mm. With the body held (nominal FDCs, inflow on) the feathered plates'
#: force lies mostly along body x (forward 0.53 W, lift 0.16 W at 0.04 N m/rad), so the balance
#: moves the hover moment only by -d L, 0.03 mN m per mm against +8.3 mN m nose up: no balance
#: inside the body trims the hover (docs/as_built_flight.md). In flight it sets the static
#: margin; the first points (docs/data/calibration/as-built-first-points.jsonl) flipped at the
#: v1 -22 mm and flew at 0 mm, so the grid spans both and as far again nose heavy.
#:
#: Stiffness, 0.04-0.13 N m/rad, log-spaced. Below 0.035 the plates approach their feathering
#: resonance (10 Hz at 0.027) and the hover lift falls under half the weight; 0.09 met the
#: most targets of the first points; 0.13 lies past the sources' plausible 0.02-0.09
#: (docs/feathering.md: the twist falls below 20-45 deg) so that 0.09 is not the grid's edge.
AS_BUILT_GRID = CalibrationGrid(
    axes={
        "mass.balance": (-0.025, 0.0, 0.025),
        "feathering.stiffness_radius": (0.04, 0.06, 0.09, 0.13),
    },
    tied={"feathering.stiffness_humerus": ("feathering.stiffness_radius", 1.0 / 20.0)},
)

#: The full grid of each model.
GRIDS: dict[str, CalibrationGrid] = {"paper_2021": PAPER_2021_GRID, "as_built": AS_BUILT_GRID}

#: The tiny budget's grid of each model: two points, to exercise every step.
TINY_GRIDS: dict[str, CalibrationGrid] = {
    "paper_2021": CalibrationGrid(
        axes={
            "mass.balance": (-0.02,),
            "mass.body_length": (0.15,),
            "aero.plate_chord": (0.10, 0.12),
        }
    ),
    "as_built": CalibrationGrid(
        axes={"mass.balance": (-0.022,), "feathering.stiffness_radius": (0.04, 0.09)},
        tied=dict(AS_BUILT_GRID.tied),
    ),
}


@dataclass
class PointResult:
    """The procedure's outcome at one grid point.

    ``point`` holds the grid coordinates (axis key -> value, SI; default: ``overrides``, as in
    a ``calibration.json`` written before the axes were data) and ``overrides`` the parameter
    overrides they give on the model ``model`` (a :data:`MODELS` key), tied and rule keys
    expanded.
    """

    overrides: dict[str, Any]
    l_ref_zp: np.ndarray
    K_c: np.ndarray
    targets: list[TargetResult]
    summary: dict[str, Any] = field(default_factory=dict)
    #: labels of the sensitivity perturbations under which the closed loop still holds, and
    #: of those under which it does not (None until :func:`grade_robustness` has run)
    robust_to: list[str] | None = None
    fragile_to: list[str] | None = None
    point: dict[str, float] | None = None
    model: str = "paper_2021"

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"PointResult.model {self.model!r}; valid: one of {list(MODELS)}")
        if self.point is None:
            self.point = {k: float(v) for k, v in self.overrides.items()}

    @property
    def targets_met(self) -> int:
        return sum(t.met for t in self.targets)

    @property
    def violation(self) -> float:
        return violation(self.targets)

    @property
    def departures(self) -> int:
        """How many calibrated values differ from their published ones
        (``PUBLISHED_VALUES[model]``)."""
        return sum(
            1
            for key, published in PUBLISHED_VALUES[self.model].items()
            if key in self.overrides and abs(self.overrides[key] - published) > 1e-9
        )

    @property
    def perturbations_held(self) -> int:
        """How many of the sensitivity perturbations the result survives (0 if not graded)."""
        return len(self.robust_to or [])

    def rank_key(self) -> tuple[int, int, int, float]:
        """Sort key: more targets met; then robustness, more of the one-at-a-time perturbations
        (:data:`.sensitivity.PERTURBATIONS` of the model) under which the hold survives with
        the point's own zero path and gains (a calibration on a knife edge says little about
        the robot); then fewer departures from published values (a value is changed only if
        needed); then less violation."""
        return (-self.targets_met, -self.perturbations_held, self.departures, self.violation)

    def params(self) -> AerobatParams:
        """The point's parameters: the model's with ``overrides``."""
        return MODELS[self.model]().replace(self.overrides)

    @classmethod
    def from_dict(cls, d: dict[str, Any], model: str = "paper_2021") -> PointResult:
        """Inverse of :meth:`to_dict` (a point of a saved ``calibration.json``); ``model`` is
        the file's, for a point that does not record its own."""
        targets = [
            TargetResult(
                name=t["name"],
                requirement=t["requirement"],
                value=math.inf if t["value"] is None else float(t["value"]),
                unit=t["unit"],
                met=bool(t["met"]),
            )
            for t in d["targets"]
        ]
        point = d.get("point")
        return cls(
            overrides={k: _number(v) for k, v in d["overrides"].items()},
            l_ref_zp=np.asarray(d["l_ref_zp_mm"], dtype=float) * 1e-3,
            K_c=np.asarray(d["K_c_m_per_rad"], dtype=float),
            targets=targets,
            summary=dict(d.get("summary", {})),
            robust_to=d.get("robust_to"),
            fragile_to=d.get("fragile_to"),
            point=None if point is None else {k: float(v) for k, v in point.items()},
            model=str(d.get("model", model)),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "point": self.point,
            "overrides": self.overrides,
            "l_ref_zp_mm": (self.l_ref_zp * 1e3).tolist(),
            "K_c_m_per_rad": self.K_c.tolist(),
            "targets": [t.to_dict() for t in self.targets],
            "targets_met": self.targets_met,
            "violation": self.violation,
            "departures": self.departures,
            "robust_to": self.robust_to,
            "fragile_to": self.fragile_to,
            "summary": self.summary,
        }


def _number(v: Any) -> Any:
    """A saved override: numbers as float, anything else (a bool, a name) as saved."""
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v


def evaluate_point(
    overrides: dict[str, Any],
    budget: Budget,
    *,
    seed: int = 0,
    base: AerobatParams | None = None,
    model: str = "paper_2021",
    point: dict[str, float] | None = None,
) -> PointResult:
    """Run the paper's procedure (the reproduction at ``budget``; :data:`CALIBRATION_BUDGET`
    leaves out the report's extras) with the parameters ``overrides`` on ``base`` (default the
    model's, ``MODELS[model]()``); ``point`` is the grid coordinates to record (default
    ``overrides``)."""
    p = (base or MODELS[model]()).replace(overrides)
    rep = run_reproduction(budget, seed=seed, params=p)
    cm = rep.closed_metrics
    return PointResult(
        overrides=dict(overrides),
        l_ref_zp=np.asarray(rep.l_ref_zp),
        K_c=np.asarray(rep.K_c),
        targets=rep.targets,
        summary={
            "hold_window_range_deg": list(cm.hold_window_range_deg),
            "transient_s": cm.transient_s,
            "final_change": cm.final_change,
            "swing_deg": cm.swing_deg,
            "sink_rate_m_s": cm.sink_rate,
            "forward_speed_m_s": cm.forward_speed,
            "open_loop_max_pitch_2s_deg": rep.open_metrics.max_abs_pitch_early_deg,
            "hover_lift_to_weight": rep.lift_to_weight,
        },
        point=None if point is None else dict(point),
        model=model,
    )


def point_label(point: dict[str, float]) -> str:
    """``"balance -22 mm, chord 120 mm"``: a point in its axes' display units."""
    parts = []
    for key, value in point.items():
        name, unit, _, _ = AXIS_DISPLAY.get(key, (key, "", 1.0, ""))
        parts.append(f"{name} {axis_value(key, value)}{' ' + unit if unit else ''}")
    return ", ".join(parts)


def point_key(point: dict[str, float]) -> tuple[tuple[str, float], ...]:
    """A grid point as a hashable key, its values rounded to 1e-12 (a point read back from
    JSON matches the grid's)."""
    return tuple((k, round(float(v), 12)) for k, v in point.items())


def run_grid(
    grid: CalibrationGrid,
    budget: Budget,
    *,
    seed: int = 0,
    model: str = "paper_2021",
    progress: Callable[[str], None] = lambda label: None,
    done: list[PointResult] | None = None,
    on_point: Callable[[PointResult], None] = lambda result: None,
) -> list[PointResult]:
    """Evaluate every point of ``grid`` on the model ``model`` (a :data:`MODELS` key), in the
    grid's order; ``progress`` is called after each with a label and ``on_point`` with its
    result as soon as it is known (the command line appends it to ``points.jsonl``). Points in
    ``done`` (a resumed run's) are taken as they are, not flown again."""
    if model not in MODELS:
        raise ValueError(f"calibration model {model!r}; valid: one of {list(MODELS)}")
    base = MODELS[model]()
    finished = {point_key(r.point or {}): r for r in done or []}
    out = []
    for pt in grid.points():
        r = finished.get(point_key(pt))
        if r is None:
            r = evaluate_point(
                grid.overrides(pt, base), budget, seed=seed, base=base, model=model, point=pt
            )
            on_point(r)
        out.append(r)
        progress(f"{point_label(pt)}: {r.targets_met}/{len(r.targets)}")
    return out


def grade_robustness(
    results: list[PointResult],
    *,
    duration: float = 5.0,
    progress: Callable[[str], None] = lambda label: None,
) -> None:
    """Fill each point's ``robust_to``/``fragile_to`` from :func:`.sensitivity.sensitivity` at
    that point (its own zero path and gains, its model's perturbations), for the points
    meeting the most targets (only they can be chosen); ``progress`` is called after each."""
    from .sensitivity import PERTURBATIONS, sensitivity

    best = max(r.targets_met for r in results)
    for r in results:
        if r.targets_met < best:
            continue
        rows = sensitivity(
            r.params(), r.l_ref_zp, r.K_c, duration=duration,
            perturbations=PERTURBATIONS[r.model],
        )[1:]  # fmt: skip
        r.robust_to = [row.label for row in rows if row.held]
        r.fragile_to = [row.label for row in rows if not row.held]
        progress(f"robustness {point_label(r.point or {})}: {r.perturbations_held}/{len(rows)}")
