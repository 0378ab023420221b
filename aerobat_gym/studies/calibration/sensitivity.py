"""How much the calibrated result moves when one parameter moves, zero path and gains fixed."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from aerobat_gym.params import AerobatParams, FDCParams
from aerobat_gym.studies.reproduction import flight_metrics, fly


@dataclass(frozen=True)
class Perturbation:
    """One row of :func:`sensitivity`: a label and the overrides it applies to the calibrated
    parameters (a function of them, so that a relative change is relative to the point)."""

    label: str
    overrides: Callable[[AerobatParams], dict[str, Any]]


def _relative(key: str, label: str, rel: float) -> Perturbation:
    return Perturbation(label, lambda p: {key: _get(p, key) * (1.0 + rel)})


def _absolute(key: str, label: str, delta: float) -> Perturbation:
    return Perturbation(label, lambda p: {key: _get(p, key) + delta})


def _scaled(keys: tuple[str, ...], label: str, factor: float) -> Perturbation:
    """Every key of ``keys`` times ``factor`` together (tied values stay tied)."""
    return Perturbation(label, lambda p: {k: _get(p, k) * factor for k in keys})


def _fdc_bandwidth(label: str, factor: float) -> Perturbation:
    """The FDC loops at ``factor`` times their -3 dB bandwidth, critically damped
    (:meth:`FDCParams.micro_servo`), at the same top speed."""
    return Perturbation(
        label,
        lambda p: FDCParams.micro_servo(
            bandwidth_hz=p.fdc.bandwidth_hz * factor, v_max=p.fdc.v_max
        ),
    )


_DRAG = ("body_drag.cda_axial", "body_drag.cda_y", "body_drag.cda_z")
_FEATHERING = ("feathering.stiffness_radius", "feathering.stiffness_humerus")

#: Perturbations of :func:`sensitivity`, per model (a ``grid.MODELS`` key).
#:
#: * ``paper_2021``: the calibrated values first, then two the paper does not publish either
#:   but that were not calibrated (the friction coefficient is our choice, the wing masses the
#:   lab's, docs/model.md §5).
#: * ``as_built``: what the robot's hold must survive, one at a time: body drag x 0.5 and x 2
#:   (every drag area), chord +-10 %, feathering stiffness +-30 % (both plates, so the Cauchy
#:   numbers stay equal) and the FDC bandwidth halved (the micro servo's 2-10 Hz class).
PERTURBATIONS: dict[str, tuple[Perturbation, ...]] = {
    "paper_2021": (
        _absolute("mass.balance", "balance -2 mm", -0.002),
        _absolute("mass.balance", "balance +2 mm", +0.002),
        _relative("mass.body_length", "body length -20 %", -0.2),
        _relative("mass.body_length", "body length +20 %", +0.2),
        _relative("aero.plate_chord", "plate chord -10 %", -0.1),
        _relative("aero.plate_chord", "plate chord +10 %", +0.1),
        _relative("aero.friction_coefficient", "friction coefficient x 0.5", -0.5),
        _relative("aero.friction_coefficient", "friction coefficient x 2", +1.0),
        _relative("mass.radius_mass", "radius mass -20 %", -0.2),
    ),
    "as_built": (
        _scaled(_DRAG, "body drag x 0.5", 0.5),
        _scaled(_DRAG, "body drag x 2", 2.0),
        _relative("aero.plate_chord", "plate chord -10 %", -0.1),
        _relative("aero.plate_chord", "plate chord +10 %", +0.1),
        _scaled(_FEATHERING, "feathering stiffness -30 %", 0.7),
        _scaled(_FEATHERING, "feathering stiffness +30 %", 1.3),
        _fdc_bandwidth("FDC bandwidth x 0.5", 0.5),
    ),
}


@dataclass(frozen=True)
class SensitivityRow:
    """The closed loop at one perturbed parameter set (angles in degrees)."""

    label: str
    overrides: dict[str, float]
    held: bool
    hold_window_range_deg: tuple[float, float]
    final_mean_pitch_deg: float
    transient_s: float | None
    final_change: float
    swing_deg: float
    sink_rate_m_s: float
    forward_speed_m_s: float
    diverged: bool

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "overrides": self.overrides,
            "held": self.held,
            "hold_window_range_deg": list(self.hold_window_range_deg),
            "final_mean_pitch_deg": self.final_mean_pitch_deg,
            "transient_s": self.transient_s,
            "final_change": self.final_change,
            "swing_deg": self.swing_deg,
            "sink_rate_m_s": self.sink_rate_m_s,
            "forward_speed_m_s": self.forward_speed_m_s,
            "diverged": self.diverged,
        }


def _get(p: AerobatParams, key: str) -> float:
    sec, fld = key.split(".")
    return float(getattr(getattr(p, sec), fld))


def sensitivity(
    params: AerobatParams, l_ref_zp, K_c, pitch_ref: float = math.radians(33.0),
    duration: float = 5.0, perturbations: tuple[Perturbation, ...] | None = None,
) -> list[SensitivityRow]:  # fmt: skip
    """The closed loop (eq. 8 with ``l_ref_zp`` (4,), m, and ``K_c`` (4,), m/rad, at
    ``pitch_ref``, rad, for ``duration`` s) at the calibrated parameters (first row,
    "calibrated") and at each of ``perturbations`` (default ``PERTURBATIONS["paper_2021"]``),
    one flight per parameter set."""
    perts = PERTURBATIONS["paper_2021"] if perturbations is None else perturbations
    sets: list[tuple[str, dict]] = [("calibrated", {})]
    sets += [(pert.label, pert.overrides(params)) for pert in perts]
    rows = []
    for label, ov in sets:
        p = params.replace(ov)
        fl = fly(np.asarray(l_ref_zp), np.asarray(K_c), pitch_ref, duration, params=p,
                 record_momentum=False)  # fmt: skip
        m = flight_metrics(fl, p)
        rows.append(SensitivityRow(
            label=label, overrides=ov, held=m.held, hold_window_range_deg=m.hold_window_range_deg,
            final_mean_pitch_deg=m.final_mean_pitch_deg, transient_s=m.transient_s,
            final_change=m.final_change, swing_deg=m.swing_deg, sink_rate_m_s=m.sink_rate,
            forward_speed_m_s=m.forward_speed, diverged=m.diverged,
        ))  # fmt: skip
    return rows
