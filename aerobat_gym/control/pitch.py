"""The paper's pitch-stabilizing controller, eq. (8):

    l_ref = l_ref,zp + K_c (theta_y,ref - theta_y),   saturated to the verified FDC box,

on top of the crank and FDC PD loops, with theta_y the unfolded pitch
(:func:`aerobat_gym.physics.so3.pitch_of`, reaching +-180 deg) and the error wrapped to
(-pi, pi], so a body hanging past vertical reads as such and a pitch through +-180 deg does not
flip the error's sign by a full turn. ``l_ref,zp`` are the open-loop "zero-path" FDC lengths and
``K_c`` (4,) the gain vector in metres per radian. The shipped values are parameters,
``AerobatParams.pitch_control`` (:class:`~aerobat_gym.params.PitchControlParams`), from the
reproduction (``python -m aerobat_gym.reproduce``); see docs/reproduction.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from aerobat_gym.params import FDC_NAMES, AerobatParams
from aerobat_gym.physics.so3 import wrap_angle


def pitch_law(pitch, pitch_ref, l_ref_zp, K_c, fdc_min, fdc_max) -> np.ndarray:
    """Eq. (8) for a batch, every robot with its own zero path, gains and reference.

    Args:
        pitch: (N,) unfolded pitch, rad.
        pitch_ref: (N,) or scalar reference, rad.
        l_ref_zp: (N, 4) or (4,) zero-path lengths, m.
        K_c: (N, 4) or (4,) gains, m/rad.
        fdc_min: (4,) lower corner of the saturation box, m.
        fdc_max: (4,) its upper corner, m.

    Returns:
        (N, 4) FDC references, m.
    """
    th = np.atleast_1d(np.asarray(pitch, dtype=float))
    err = wrap_angle(np.broadcast_to(np.asarray(pitch_ref, dtype=float), th.shape) - th)
    l_ref = np.asarray(l_ref_zp, dtype=float) + err[:, None] * np.asarray(K_c, dtype=float)
    return np.clip(l_ref, fdc_min, fdc_max)


def _vec4(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (4,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 4 finite values in order {FDC_NAMES}, got {v!r}")
    return a


@dataclass(frozen=True)
class PitchController:
    """Eq. (8) for a batch of robots.

    Attributes:
        l_ref_zp: (4,) zero-path FDC lengths, m.
        K_c: (4,) gains, m/rad.
        pitch_ref: theta_y,ref, rad.
        fdc_min, fdc_max: (4,) saturation box, m.
    """

    l_ref_zp: np.ndarray
    K_c: np.ndarray
    pitch_ref: float
    fdc_min: np.ndarray = field(default_factory=lambda: np.array(AerobatParams().fdc_min))
    fdc_max: np.ndarray = field(default_factory=lambda: np.array(AerobatParams().fdc_max))

    def __post_init__(self) -> None:
        object.__setattr__(self, "l_ref_zp", _vec4(self.l_ref_zp, "l_ref_zp"))
        object.__setattr__(self, "K_c", _vec4(self.K_c, "K_c"))
        object.__setattr__(self, "fdc_min", _vec4(self.fdc_min, "fdc_min"))
        object.__setattr__(self, "fdc_max", _vec4(self.fdc_max, "fdc_max"))
        if not math.isfinite(self.pitch_ref) or abs(self.pitch_ref) > math.pi:
            raise ValueError(f"pitch_ref = {self.pitch_ref!r} rad must be finite, |.| <= pi")
        if np.any(self.fdc_min >= self.fdc_max):
            raise ValueError(f"fdc_min {self.fdc_min} must be below fdc_max {self.fdc_max}")
        outside = (self.l_ref_zp < self.fdc_min) | (self.l_ref_zp > self.fdc_max)
        if np.any(outside):
            i = int(np.argmax(outside))
            raise ValueError(
                f"l_ref_zp[{i}] ({FDC_NAMES[i]}) = {self.l_ref_zp[i] * 1e3:.4f} mm is outside "
                f"[{self.fdc_min[i] * 1e3:.4f}, {self.fdc_max[i] * 1e3:.4f}] mm"
            )

    def __call__(self, pitch, pitch_ref=None) -> np.ndarray:
        """FDC references (N, 4), m, for pitch angle(s) theta_y (N,) or scalar, rad."""
        ref = self.pitch_ref if pitch_ref is None else pitch_ref
        return pitch_law(pitch, ref, self.l_ref_zp, self.K_c, self.fdc_min, self.fdc_max)

    def saturated(self, pitch, pitch_ref=None) -> np.ndarray:
        """(N, 4) bool: which references sit on the box."""
        l_ref = self(pitch, pitch_ref)
        return (l_ref <= self.fdc_min) | (l_ref >= self.fdc_max)


def shipped_pitch_controller(params: AerobatParams | None = None) -> PitchController:
    """The eq. (8) controller with ``params.pitch_control``'s values (default: the shipped
    ones), saturated to ``params``' (4,) FDC box."""
    p = params or AerobatParams()
    c = p.pitch_control
    return PitchController(
        l_ref_zp=np.array(c.l_ref_zp),
        K_c=np.array(c.K_c),
        pitch_ref=c.pitch_ref,
        fdc_min=np.array(p.fdc_min),
        fdc_max=np.array(p.fdc_max),
    )
