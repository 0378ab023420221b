"""Every physical and numerical parameter of the Aerobat model, in one place.

All values are SI (metres, kilograms, seconds, radians) unless a name ends in ``_deg``.
Each number carries its source in a comment:

* ``[docs/model.md §n]`` -- section *n* of the model the code implements, which in turn
  cites the lab's public Aerobat linkage and its 2020 simplified model.
* ``[paper eq. n]`` -- Sihite et al., SPIE 2021 (the MIMIC paper).
* ``[ours]``        -- a choice of this project; the reason is given next to it and the
  evidence lives in ``docs/``.

Parameters are frozen dataclasses. Change them with :meth:`AerobatParams.replace` (dotted
keyword overrides such as ``{"crank.freq_hz": 8.0}``) or :meth:`AerobatParams.from_yaml`.
Every construction is validated; an impossible value raises :class:`ParameterError`
naming the field, the value and the valid range. Values are typed: a field takes only values of
its default's type (a bool is never a number, a string never a bool; ints pass for floats).

Example:
    >>> p = AerobatParams()
    >>> round(p.mass.total_mass, 3)
    0.02
    >>> p2 = p.replace({"crank.freq_hz": 8.0})
    >>> p2.crank.omega_ref  # doctest: +ELLIPSIS
    50.26...
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

MM = 1e-3  # metres per millimetre
DEG = math.pi / 180.0  # radians per degree

#: Order of the four FDC lengths everywhere in the code base.
FDC_NAMES: tuple[str, str, str, str] = ("L3b", "L3c", "L5a", "L5b")


class ParameterError(ValueError):
    """A parameter value is impossible or outside its valid range."""


def _require(cond: bool, name: str, value: Any, valid: str) -> None:
    if not cond:
        raise ParameterError(f"{name} = {value!r} is invalid; valid: {valid}")


def _is_number(v: Any) -> bool:
    """A real number and not a bool (Python's bool is an int: ``true`` must not read as 1.0)."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _positive(obj: Any, *names: str) -> None:
    for n in names:
        v = getattr(obj, n)
        _require(
            _is_number(v) and math.isfinite(v) and v > 0,
            f"{type(obj).__name__}.{n}",
            v,
            "a finite number > 0",
        )


def _typed(name: str, default: Any, value: Any) -> Any:
    """``value`` checked against the type of the field's default and converted to it (YAML
    gives lists for tuples and ints for floats). A bool is only a bool, a number is never a
    bool or a string, an integer field takes only integers.

    Raises:
        ParameterError: naming ``name``, the value and the type expected.
    """
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        want = "true or false"
    elif isinstance(default, int):
        if isinstance(value, numbers.Integral) and not isinstance(value, bool):
            return int(value)
        want = "an integer"
    elif isinstance(default, float):
        if _is_number(value):
            return float(value)
        want = "a number"
    elif isinstance(default, tuple):
        if isinstance(value, (list, tuple)):
            if not default:
                return tuple(value)
            return tuple(
                _typed(f"{name}[{i}]", default[min(i, len(default) - 1)], v)
                for i, v in enumerate(value)
            )
        want = "a list"
    elif isinstance(default, str):
        if isinstance(value, str):
            return value
        want = "a string"
    else:
        return value
    raise ParameterError(f"{name} = {value!r} is invalid; valid: {want}")


def _field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _check_field(name: str, f: dataclasses.Field, value: Any) -> Any:
    """:func:`_typed` for one dataclass field; a field annotated ``float | None`` also takes
    None, and a number when its default is None."""
    optional = "None" in str(f.type)
    if value is None and optional:
        return None
    default = _field_default(f)
    if default is None and optional and "float" in str(f.type):
        default = 0.0
    return _typed(name, default, value)


def _finite(obj: Any, *names: str) -> None:
    for n in names:
        v = getattr(obj, n)
        vals = v if isinstance(v, tuple) else (v,)
        _require(
            all(_is_number(x) and math.isfinite(x) for x in vals),
            f"{type(obj).__name__}.{n}",
            v,
            "finite number(s)",
        )


# ---------------------------------------------------------------------------------------------
# The as-built robot's calibrated values: the chosen point of the as-built calibration
# (``python -m aerobat_gym.studies.calibration --model as_built --budget full --seed 0``,
# recorded in docs/calibration_as_built.md and docs/data/calibration/as-built/). They are the
# defaults of MassParams.balance, the FeatheringParams stiffnesses and PitchControlParams' zero
# path and gains, so the default robot (AerobatParams(), the v2 tasks) changes with them; the
# v1 robot (AerobatParams.paper_2021()) writes out its own values and does not.

#: System CoM ahead of the wing line, m [docs/calibration_as_built.md].
AS_BUILT_BALANCE = 0.0
#: Radius plate's feathering stiffness, N m/rad [docs/calibration_as_built.md].
AS_BUILT_STIFFNESS_RADIUS = 0.06
#: Humerus plate's stiffness, N m/rad: 1/20 of the radius plate's, the same Cauchy number at
#: its speed and span (docs/feathering.md), as the calibration grid ties them.
AS_BUILT_STIFFNESS_HUMERUS = (1.0 / 20.0) * AS_BUILT_STIFFNESS_RADIUS
#: Zero-path FDC lengths l_ref,zp (L3b, L3c, L5a, L5b), m [docs/calibration_as_built.md].
AS_BUILT_L_REF_ZP: tuple[float, float, float, float] = (
    0.01078491484638191,
    0.006719843275942371,
    0.011665319923107553,
    0.010210931023380622,
)
#: Eq. (8) gains K_c (L3b, L3c, L5a, L5b), m/rad, at 33 deg [docs/calibration_as_built.md].
AS_BUILT_K_C: tuple[float, float, float, float] = (
    0.01674497642634219,
    0.009004963180348931,
    -0.010763930114212415,
    0.00028900731681371966,
)
# ---------------------------------------------------------------------------------------------


# Kinetic sculpture (left wing; right wing is the mirror image y -> -y)   [docs/model.md §2]


@dataclass(frozen=True)
class LinkageParams:
    """Geometry of the kinetic-sculpture linkage in the KS plane (p1, p2) = (body y, body z).

    Lengths in metres, angles in radians. The four FDC lengths (L3b, L3c, L5a, L5b) here are
    the *nominal* values; the live values are inputs of the linkage solver.
    """

    L1: float = 7.5 * MM  # crank [docs/model.md §2]
    L2a: float = 35.0 * MM  # coupler, crank pin -> joint 4 [docs/model.md §2]
    L2b: float = 5.0 * math.cos(35 * DEG) * MM  # coupler ternary offset [docs/model.md §2]
    L2c: float = 5.0 * math.sin(35 * DEG) * MM  # coupler ternary offset [docs/model.md §2]
    L3a: float = 50.0 * MM  # humerus length [docs/model.md §2]
    L3b: float = 6.71 * MM  # humerus, FDC 1 nominal [docs/model.md §2]
    L3c: float = 6.0 * MM  # humerus, FDC 2 nominal [docs/model.md §2]
    alpha3: float = -15.0 * DEG  # humerus bend angle [docs/model.md §2]
    L4: float = 36.0 * MM  # coupler -> rocker link [docs/model.md §2]
    L5a: float = 11.18 * MM  # rocker, FDC 3 nominal [docs/model.md §2]
    L5b: float = 10.0 * MM  # rocker, FDC 4 nominal [docs/model.md §2]
    L5c: float = 78.78 * MM  # rocker long arm [docs/model.md §2]
    L5d: float = -3.89 * MM  # rocker long-arm offset (signed) [docs/model.md §2]
    L6: float = 36.0 * MM  # rocker -> radius link [docs/model.md §2]
    L7a: float = 90.0 * MM  # radius length, elbow -> tip [docs/model.md §2]
    L7b: float = 35.0 * MM  # radius, elbow -> joint 10 along the radius [docs/model.md §2]
    L7c: float = 15.0 * MM  # radius, joint 10 offset normal to the radius [docs/model.md §2]
    P1: tuple[float, float] = (-10.0 * MM, -9.8 * MM)  # crank pivot on the body [docs/model.md §2]
    P5: tuple[float, float] = (
        22.0 * MM * math.cos(20 * DEG),
        22.0 * MM * math.sin(20 * DEG),
    )  # shoulder pivot [docs/model.md §2]
    P8: tuple[float, float] = (
        22.0 * MM * math.sin(25 * DEG),
        22.0 * MM * math.cos(25 * DEG),
    )  # rocker pivot [docs/model.md §2]
    # body-x position of the KS plane (the wing line) relative to the body CoM, m. None: placed
    # by MassParams.balance (see AerobatParams.ks_plane_x); the lab's later 60-80 g robot with a
    # tail has -42 mm [docs/model.md §2], which with this model's 20 g is not a balance anyone chose
    offset_x: float | None = None
    newton_tol: float = 1e-12  # closure residual target of the Newton solve, m [ours]
    newton_max_iter: int = 30  # [ours]

    def __post_init__(self) -> None:
        _positive(
            self, "L1", "L2a", "L2b", "L2c", "L3a", "L3b", "L3c", "L4", "L5a", "L5b", "L5c",
            "L6", "L7a", "L7b", "newton_tol",
        )  # fmt: skip
        _finite(self, "alpha3", "L5d", "L7c", "P1", "P5", "P8")
        if self.offset_x is not None:
            _finite(self, "offset_x")
        _require(
            isinstance(self.newton_max_iter, int) and self.newton_max_iter >= 1,
            "LinkageParams.newton_max_iter",
            self.newton_max_iter,
            "an integer >= 1",
        )

    @property
    def fdc_nominal(self) -> tuple[float, float, float, float]:
        """(4,) nominal FDC lengths (L3b, L3c, L5a, L5b), m."""
        return (self.L3b, self.L3c, self.L5a, self.L5b)


# The verified FDC box, as multiples of the nominal lengths (L3b, L3c, L5a, L5b).
# The lab's ranges [docs/model.md §3] were L3b [0.876, 3.0], L5a [0.876, 1.648], L5b [0.876, 1.166];
# L3c had none (docs/model.md §3 took [0.876, 1.5] as a start). Two tests shrank them [ours]:
# 1. closure: with the lab's lower bounds the corner (L3b, L3c, L5a, L5b) = (lo, lo, hi, hi)
#    cannot assemble; raising the lower bounds of L3b to 0.95 and of L3c to 0.975 fixes it;
# 2. flight: where L5a and L5b are both short (worst with L3c long) the KS whips (joint
#    rates up to 5.8x the crank rate, 4x nominal), the massed wings miss it by up to 90 deg
#    RMS and the body spins up past 200 rad/s; raising L5a and L5b to 0.975 keeps every corner
#    flying (tracking <= 7.6 deg RMS, no divergence in 0.5 s) and keeps L3c's range, which
#    carries most of the nose-down pitch authority.
# The record is docs/fdc_box.md; the evidence tests/test_linkage.py::test_fdc_box_closes and
# tests/test_dynamics.py::test_fdc_box_corners_fly.
VERIFIED_FDC_BOX_SCALE: tuple[tuple[float, float], ...] = (
    (0.95, 3.0),  # L3b: lab [0.876, 3.0], lower bound raised [ours]
    (0.975, 1.5),  # L3c: no published range; [0.876, 1.5] to start, lower bound raised [ours]
    (0.975, 1.648),  # L5a: lab [0.876, 1.648], lower bound raised [ours]
    (0.975, 1.166),  # L5b: lab [0.876, 1.166], lower bound raised [ours]
)


#: Micro linear servo class of the FDC actuator (docs/as_built_wing_sources.md §5,
#: docs/fdc_actuator.md): -3 dB small-signal bandwidth, Hz, and top speed, m/s.
MICRO_SERVO_BANDWIDTH_HZ = 5.0  # range 2-10 Hz [docs/as_built_wing_sources.md §5]
MICRO_SERVO_V_MAX = 0.05  # ~1.5 g servo, 7-8.5 mm stroke in ~0.1-0.15 s; range 0.02-0.1 m/s [ibid.]
#: -3 dB frequency of a critically damped second-order loop over its natural frequency,
#: sqrt(sqrt(2) - 1).
CRITICAL_BANDWIDTH_RATIO = math.sqrt(math.sqrt(2.0) - 1.0)


def _servo_gains(bandwidth_hz: float) -> tuple[float, float]:
    """(kp 1/s^2, kd 1/s) of a critically damped loop of -3 dB bandwidth ``bandwidth_hz``:
    omega_n = 2 pi f_b / sqrt(sqrt(2) - 1), kp = omega_n^2, kd = 2 omega_n."""
    wn = 2.0 * math.pi * bandwidth_hz / CRITICAL_BANDWIDTH_RATIO
    return wn * wn, 2.0 * wn


#: The micro servo's gains at MICRO_SERVO_BANDWIDTH_HZ, the default FDC loop.
_MICRO_SERVO_KP, _MICRO_SERVO_KD = _servo_gains(MICRO_SERVO_BANDWIDTH_HZ)


@dataclass(frozen=True)
class FDCParams:
    """FDC length actuators: range (as multiples of nominal), PD gains [paper eq. 7] and rate
    limit.

    Defaults: the micro linear servo class of the robot as built (about 1.5 g, 7-8.5 mm stroke,
    about 50 mm/s; docs/as_built_wing_sources.md §5), a critically damped loop of 5 Hz
    small-signal bandwidth (2-10 Hz) and top speed ``v_max`` 0.05 m/s (0.02-0.1), |l'| <= v_max;
    :meth:`micro_servo` gives other servos as overrides, docs/fdc_actuator.md has the model and
    its tests. The v1 robot (:meth:`AerobatParams.paper_2021`) has the fast loop of the first
    model: omega_n = sqrt(kp) = 200 rad/s, critically damped (a step settles to 2 % in about
    5.8 / omega_n = 29 ms, inside docs/model.md §3's 20-50 ms), and no rate limit (inf).
    """

    scale_min: tuple[float, float, float, float] = tuple(  # type: ignore[assignment]
        s[0] for s in VERIFIED_FDC_BOX_SCALE
    )
    scale_max: tuple[float, float, float, float] = tuple(  # type: ignore[assignment]
        s[1] for s in VERIFIED_FDC_BOX_SCALE
    )
    # Kp2, 1/s^2, and Kd2, 1/s (zeta = 1): the micro servo's 5 Hz loop (micro_servo)
    # [docs/as_built_wing_sources.md §5]
    kp: float = _MICRO_SERVO_KP
    kd: float = _MICRO_SERVO_KD
    # False: both wings share 4 references (paper); True: 8 [docs/model.md §3]
    per_wing: bool = False
    # rate limit |l'| <= v_max, m/s, the micro servo's; inf: none (docs/fdc_actuator.md)
    # [docs/as_built_wing_sources.md §5]
    v_max: float = MICRO_SERVO_V_MAX

    def __post_init__(self) -> None:
        _positive(self, "kp", "kd")
        _require(
            _is_number(self.v_max) and self.v_max > 0 and not math.isnan(self.v_max),
            "FDCParams.v_max",
            self.v_max,
            "a speed > 0 m/s, or inf for no rate limit (micro servo class: 0.02-0.1 m/s)",
        )
        for name in ("scale_min", "scale_max"):
            v = getattr(self, name)
            _require(len(v) == 4, f"FDCParams.{name}", v, "4 values (L3b, L3c, L5a, L5b)")
        for i, fdc in enumerate(FDC_NAMES):
            lo, hi = self.scale_min[i], self.scale_max[i]
            vlo, vhi = VERIFIED_FDC_BOX_SCALE[i]
            _require(
                math.isfinite(lo) and math.isfinite(hi) and 0 < lo < 1.0 < hi,
                f"FDC range of {fdc} (multiples of nominal)",
                (lo, hi),
                "0 < min < 1 < max (the nominal length must lie inside)",
            )
            _require(
                vlo - 1e-12 <= lo and hi <= vhi + 1e-12,
                f"FDC range of {fdc} (multiples of nominal)",
                (lo, hi),
                f"within the verified box [{vlo}, {vhi}] where the linkage closes "
                "(see docs/fdc_box.md)",
            )

    @property
    def natural_frequency(self) -> float:
        """omega_n = sqrt(kp) of the linear loop, rad/s."""
        return math.sqrt(self.kp)

    @property
    def damping_ratio(self) -> float:
        """zeta = kd / (2 sqrt(kp)) of the linear loop."""
        return self.kd / (2.0 * math.sqrt(self.kp))

    @property
    def bandwidth_hz(self) -> float:
        """-3 dB small-signal bandwidth of the linear loop l / l_ref, Hz (below the rate limit):
        omega_b^2 = omega_n^2 (1 - 2 zeta^2 + sqrt((1 - 2 zeta^2)^2 + 1))."""
        z2 = self.damping_ratio**2
        a = 1.0 - 2.0 * z2
        return self.natural_frequency * math.sqrt(a + math.sqrt(a * a + 1.0)) / (2.0 * math.pi)

    @staticmethod
    def micro_servo(
        bandwidth_hz: float = MICRO_SERVO_BANDWIDTH_HZ, v_max: float = MICRO_SERVO_V_MAX
    ) -> dict[str, float]:
        """``AerobatParams.replace`` overrides for a micro linear servo: a critically damped
        loop of -3 dB bandwidth ``bandwidth_hz`` (omega_n = 2 pi f_b / sqrt(sqrt(2) - 1)) and
        top speed ``v_max`` (m/s); defaults 5 Hz and 0.05 m/s (docs/as_built_wing_sources.md
        §5). A full-range L3b move (13.75 mm) then takes about 0.28 s."""
        _require(
            _is_number(bandwidth_hz) and 0 < bandwidth_hz <= 100,
            "FDCParams.micro_servo bandwidth_hz", bandwidth_hz, "(0, 100] Hz",
        )  # fmt: skip
        kp, kd = _servo_gains(bandwidth_hz)
        return {"fdc.kp": kp, "fdc.kd": kd, "fdc.v_max": float(v_max)}


@dataclass(frozen=True)
class CrankParams:
    """Crank speed loop u_g = Kd1 (omega_ref - theta1') [paper eq. 7, docs/model.md §4]."""

    freq_hz: float = 10.0  # flapping frequency [paper §3.2]
    kd: float = 400.0  # Kd1, 1/s, the lab's crank gain [docs/model.md §4]

    def __post_init__(self) -> None:
        _positive(self, "freq_hz", "kd")
        _require(self.freq_hz <= 30.0, "CrankParams.freq_hz", self.freq_hz, "(0, 30] Hz")

    @property
    def omega_ref(self) -> float:
        """Crank speed reference, rad/s."""
        return 2.0 * math.pi * self.freq_hz


@dataclass(frozen=True)
class MassParams:
    """Massed subsystem: body, and per wing a humerus and a radius [docs/model.md §5].

    From the lab's 2020 simplified Aerobat model (total 20 g). Wing plates are thin plates in
    the KS plane, the wing line (their CoM at body x = ``AerobatParams.ks_plane_x``) [ours:
    the sources give no chordwise CoM; the aerodynamic plates may be registered off the link line,
    ``AeroParams.plate_chord_ahead``, but their mass stays on it].

    ``balance`` is the chordwise position of the robot's centre of mass relative to the wing
    line, body x, positive toward the nose (negative: CoM behind the wing line). The wing masses
    lie in the KS plane whatever the wings do, so the system CoM has a fixed body-x position and
    ``balance`` is exact at every instant. It is realized by where the body (or a ballast) sits:
    the body CoM, the body-frame origin, lies ``-balance * total_mass / body_mass`` behind the
    wing line. The paper publishes no balance; pitch authority in hover is the balance times the
    change of lift, so it is calibrated: on the robot as built (the default,
    :data:`AS_BUILT_BALANCE`, docs/calibration_as_built.md) and on the paper's v1 robot against
    the paper's flight (-22 mm, :meth:`AerobatParams.paper_2021`, docs/calibration.md).
    ``None`` leaves the KS plane where ``LinkageParams.offset_x`` puts it.
    """

    body_mass: float = 10e-3  # kg [docs/model.md §5]
    body_radius: float = 25.0 * MM  # solid cylinder along body x [docs/model.md §5]
    # the body's length sets its pitch inertia: the lab's 100 mm [docs/model.md §5], calibrated to
    # 200 mm (docs/calibration.md), which shrinks the within-wingbeat swing
    body_length: float = 200.0 * MM
    humerus_mass: float = 1e-3  # kg [docs/model.md §5]
    humerus_chord: float = 70.0 * MM  # plate extent along body x [docs/model.md §5]
    humerus_span: float = 50.0 * MM  # plate extent along the humerus [docs/model.md §5]
    humerus_com: float = 25.0 * MM  # CoM along the humerus from its root [docs/model.md §5]
    radius_mass: float = 4e-3  # kg [docs/model.md §5]
    radius_chord: float = 70.0 * MM  # [docs/model.md §5]
    radius_span: float = 130.0 * MM  # [docs/model.md §5]
    radius_com: float = 65.0 * MM  # CoM distance along the radius from the elbow [docs/model.md §5]
    plate_thickness: float = 0.5 * MM  # [docs/model.md §5]
    # system CoM ahead of the wing line, m: the as-built calibration [docs/calibration_as_built.md]
    # (the v1 robot's: 22 mm behind it, docs/calibration.md)
    balance: float | None = AS_BUILT_BALANCE

    def __post_init__(self) -> None:
        _positive(self, *[f.name for f in dataclasses.fields(self) if f.name != "balance"])
        if self.balance is not None:
            _require(
                isinstance(self.balance, (int, float)) and -0.1 <= self.balance <= 0.1,
                "MassParams.balance",
                self.balance,
                "None or a distance in [-0.1, 0.1] m (system CoM ahead of the wing line)",
            )

    @property
    def total_mass(self) -> float:
        """Mass of body and both wings, kg."""
        return self.body_mass + 2.0 * (self.humerus_mass + self.radius_mass)


@dataclass(frozen=True)
class CouplingParams:
    """How the massed wing links follow the KS [docs/model.md §6, ours].

    ``model``:

    * ``"rigid"`` (default): the massed links follow the KS exactly, as holonomic constraints
      (the stiff-spring limit of the paper's coupling, as in the lab's later model). The body is
      6 DOF with prescribed wing motion; the wings keep their mass and inertia. It allows a
      step 7.5 times longer (docs/coupling.md has the agreement with the spring model).
    * ``"spring"``: the paper's coupling: spring-dampers between KS joints 4/10 and the same
      points on the massed links, F = k (p_KS - p_m) + c (v_KS - v_m) at each joint. k and c are
      chosen [ours] so the massed wings track the KS within about 2 deg RMS at 10 Hz, well
      damped, and stable at its default time step; the tuning study is docs/coupling.md.
    """

    model: str = "rigid"  # "rigid" or "spring" [ours: docs/coupling.md]
    k_joint4: float = 2.0e4  # N/m [ours]
    c_joint4: float = 4.0  # N s/m [ours]
    k_joint10: float = 6.0e3  # N/m [ours]
    c_joint10: float = 1.2  # N s/m [ours]
    dampers: bool = True  # switch for property tests (energy conservation)

    def stiffened(self, scale: float) -> dict[str, float]:
        """``AerobatParams.replace`` overrides for springs ``scale`` times stiffer at the same
        damping ratio (dampers times sqrt(scale)): the road to the rigid limit."""
        root = math.sqrt(scale)
        return {
            "coupling.k_joint4": self.k_joint4 * scale,
            "coupling.k_joint10": self.k_joint10 * scale,
            "coupling.c_joint4": self.c_joint4 * root,
            "coupling.c_joint10": self.c_joint10 * root,
        }

    def __post_init__(self) -> None:
        _require(
            self.model in COUPLING_MODELS, "CouplingParams.model", self.model,
            f"one of {COUPLING_MODELS}",
        )  # fmt: skip
        _positive(self, "k_joint4", "k_joint10")
        for n in ("c_joint4", "c_joint10"):
            v = getattr(self, n)
            _require(math.isfinite(v) and v >= 0, f"CouplingParams.{n}", v, ">= 0")


#: Coupling models of :class:`CouplingParams`.
COUPLING_MODELS = ("rigid", "spring")


#: The plates as built, the defaults of :class:`AeroParams`; :meth:`AeroParams.as_built_overrides`
#: returns them and gives their sources.
_AS_BUILT_PLATES: dict[str, Any] = {
    "aero.plate_chord_ahead": 0.0,
    "aero.reverse_flow": "spar_led",
    "aero.reverse_flow_loaded_fraction": 0.5,
    "aero.profile_drag_coefficient": 0.037,
}


@dataclass(frozen=True)
class AeroParams:
    """Quasi-steady blade-element aerodynamics [paper eq. 5, docs/model.md §7, §10].

    Two planforms, each a segment on the humerus (proximal) and one on the radius (distal):

    * ``"paper"`` (default): "each segment is modeled as a simple rectangular wing" [paper
      §3.1]: rectangular plates along the bones with the lab's 2020 plate spans (humerus plate
      0.05 m, radius plate 0.12 m) [docs/model.md §10] and a chord calibrated to 0.12 m (the lab's
      plates: 0.10 m; docs/calibration.md), ``plate_chord_ahead`` of the chord ahead of the
      link line.
    * ``"lab"``: the lab's later, forward-swept 41 cm planform [docs/model.md §7], as leading
      edge x_f and trailing edge x_r (body x measured from the KS plane) against distance y
      along the segment's span, linearly interpolated (the ``proximal_*``/``distal_*`` tables).

    Each strip is cut into ``n_chordwise`` elements with their own velocity and centre of
    pressure (docs/aerodynamics.md has the convergence study behind the default).

    The plates as built (docs/wing_geometry.md): the membrane is attached along the bone at its
    leading edge and runs backward, free at the trailing edge [docs/as_built_wing_sources.md
    §0, §1]. Three parameters describe it, each as built by default (the v1 robot,
    :meth:`AerobatParams.paper_2021`, has the centred, symmetric plate without profile drag):

    * ``plate_chord_ahead``: where the bone sits along the chord, as the fraction of the chord
      from the leading edge (body +x, the nose) to the bone. 0.0: the bone at the leading edge,
      the plate running backward over the chord (as built, the default); 0.5: centred on the
      bone (v1); 1.0: the bone at the trailing edge.
    * ``reverse_flow``: the plate's load when the chordwise flow comes from behind (meets the
      trailing edge first). ``"symmetric"`` (v1): a flat plate, the same both ways, with
      Rayleigh's centre of pressure from the edge that meets the flow. ``"spar_led"`` (the
      default): a
      membrane held by a spar at its leading edge, whose free edge leads in flow from behind
      and luffs, so that only the part next to the spar is loaded: the fraction
      eta = 1 - (1 - ``reverse_flow_loaded_fraction``) 4 cos(alpha) / (4 + pi sin(alpha))
      of the chord, from the leading edge, carries the plate's normal force scaled by eta with
      Rayleigh's centre of pressure on that part (eta = 1 at alpha = 90 deg, where the flow
      reverses, so the force and its point are continuous).
    * ``profile_drag_coefficient``: the profile drag of membrane and spars beyond the laminar
      skin friction ``friction_coefficient``, C_D0 along the chord on the plate area (it adds
      to C_F: 1/2 rho (C_F + C_D0) |u| u_c c_e ds).

    :meth:`as_built_overrides` gives their plausible values (the defaults), with sources.
    """

    rho: float = 1.225  # air density, kg/m^3 [docs/model.md §7]
    planform: str = "paper"  # "paper" or "lab" (see the class docstring) [docs/model.md §10]
    # chord of the paper planform's plates, m: the lab's 2020 plates have 0.10 m
    # [docs/model.md §10]; calibrated to 0.12 m (docs/calibration.md)
    plate_chord: float = 0.12
    humerus_plate_span: float = 50.0 * MM  # humerus plate along the bone, m [docs/model.md §5, §10]
    radius_plate_span: float = 0.12  # radius plate from the elbow, m [docs/model.md §10, lab 2020]
    # fraction of the plate chord ahead of the bone (the link line): 0 the bone at the leading
    # edge (as built [docs/as_built_wing_sources.md §0]), 0.5 centred [ours, the lab's 2020 plates,
    # v1]
    plate_chord_ahead: float = _AS_BUILT_PLATES["aero.plate_chord_ahead"]
    n_strips_proximal: int = 2  # humerus strips per wing [docs/model.md §7]
    n_strips_distal: int = 6  # radius strips per wing [docs/model.md §7]
    n_chordwise: int = 4  # elements per strip [ours: docs/aerodynamics.md]
    proximal_y: tuple[float, ...] = (0.0, 50.0 * MM)  # [docs/model.md §7]
    proximal_x_front: tuple[float, ...] = (63.5 * MM, 76.5 * MM)  # [docs/model.md §7]
    proximal_x_rear: tuple[float, ...] = (-95.6 * MM, -111.0 * MM)  # [docs/model.md §7]
    distal_y: tuple[float, ...] = (0.0, 8.5 * MM, 84.0 * MM, 132.0 * MM)  # [docs/model.md §7]
    distal_x_front: tuple[float, ...] = (76.5 * MM, 80.7 * MM, 118.0 * MM, 101.0 * MM)
    distal_x_rear: tuple[float, ...] = (-111.0 * MM, -115.0 * MM, 17.05 * MM, 101.0 * MM)
    # chordwise skin friction C_F [ours]: Blasius' laminar plate, both faces, 2 x 1.328 / sqrt(Re)
    # at Re = 2.7e4 (4 m/s mean section speed, 0.1 m chord)
    friction_coefficient: float = 0.016
    coefficient_scale: float = 1.0  # multiplies C_N (domain randomization) [ours]
    # load in chordwise flow from behind: "symmetric" flat plate (v1) or "spar_led" membrane
    # (see the class docstring) [docs/as_built_wing_sources.md §1]
    reverse_flow: str = _AS_BUILT_PLATES["aero.reverse_flow"]
    # spar_led only: loaded fraction of the chord at alpha -> 0 in flow from behind (1: none
    # luffs, the symmetric plate) [ours: 0.3-1, docs/as_built_wing_sources.md §1]
    reverse_flow_loaded_fraction: float = _AS_BUILT_PLATES["aero.reverse_flow_loaded_fraction"]
    # profile drag of membrane and spars beyond C_F, along the chord [docs/as_built_wing_sources.md
    # §3: C_D0 0.04-0.06 at Re ~ 3e4 in all]; 0: off (v1)
    profile_drag_coefficient: float = _AS_BUILT_PLATES["aero.profile_drag_coefficient"]
    enabled: bool = True  # switch for property tests

    @staticmethod
    def as_built_overrides() -> dict[str, Any]:
        """Overrides (for :meth:`AerobatParams.replace`) of the plates as built, with their
        plausible values [docs/wing_geometry.md, docs/as_built_wing_sources.md]:

        * ``plate_chord_ahead`` 0.0: the membrane is attached along the humerus and radius at
          its leading edge (the paper's aerodynamic centre "a quarter chord distance
          away from the leading edge") [§0, §1].
        * ``reverse_flow`` ``"spar_led"`` with ``reverse_flow_loaded_fraction`` 0.5 (range
          0.3-1): a luffing free edge in flow from behind carries little load [ours, §1: the
          inverted-flag literature, Kim et al. 2013, Tavallaeinejad et al. 2018].
        * ``profile_drag_coefficient`` 0.037 (range 0.005-0.085, so C_F + C_D0 = 0.02-0.1):
          the spar's pressure drag, C_d d / c = 1.1 x 4 mm / 0.12 m [§3], so that
          C_F + C_D0 = 0.053, inside the 0.04-0.06 at Re ~ 3e4 of §3 (wings at Re 1-5e4:
          0.03-0.13, Withers 1981).
        """
        return dict(_AS_BUILT_PLATES)

    def __post_init__(self) -> None:
        _positive(
            self, "rho", "coefficient_scale", "plate_chord", "humerus_plate_span",
            "radius_plate_span",
        )  # fmt: skip
        _require(
            self.planform in PLANFORMS, "AeroParams.planform", self.planform, f"one of {PLANFORMS}"
        )
        _require(
            isinstance(self.plate_chord_ahead, (int, float))
            and 0.0 <= self.plate_chord_ahead <= 1.0,
            "AeroParams.plate_chord_ahead",
            self.plate_chord_ahead,
            "a fraction in [0, 1] (0: the bone at the leading edge, 1: at the trailing edge)",
        )
        _require(
            self.reverse_flow in REVERSE_FLOW_MODELS,
            "AeroParams.reverse_flow",
            self.reverse_flow,
            f"one of {REVERSE_FLOW_MODELS}",
        )
        for name, hi in (("reverse_flow_loaded_fraction", 1.0), ("profile_drag_coefficient", 0.5)):
            v = getattr(self, name)
            _require(_is_number(v) and 0.0 <= v <= hi, f"AeroParams.{name}", v, f"[0, {hi:g}]")
        _require(
            isinstance(self.friction_coefficient, (int, float))
            and 0.0 <= self.friction_coefficient <= 0.5,
            "AeroParams.friction_coefficient",
            self.friction_coefficient,
            "[0, 0.5]",
        )
        for n, hi in (("n_strips_proximal", 64), ("n_strips_distal", 64), ("n_chordwise", 32)):
            v = getattr(self, n)
            _require(isinstance(v, int) and 1 <= v <= hi, f"AeroParams.{n}", v, f"integer 1..{hi}")
        for seg in ("proximal", "distal"):
            ys = getattr(self, f"{seg}_y")
            xf = getattr(self, f"{seg}_x_front")
            xr = getattr(self, f"{seg}_x_rear")
            _require(
                len(ys) >= 2 and len(xf) == len(ys) and len(xr) == len(ys),
                f"AeroParams.{seg} planform",
                (ys, xf, xr),
                "y, x_front, x_rear of equal length >= 2",
            )
            _require(
                all(b > a for a, b in itertools.pairwise(ys)) and ys[0] == 0.0,
                f"AeroParams.{seg}_y",
                ys,
                "strictly increasing, starting at 0",
            )
            _require(
                all(f >= r for f, r in zip(xf, xr, strict=True)),
                f"AeroParams.{seg} chord",
                (xf, xr),
                "x_front >= x_rear at every station (non-negative chord)",
            )


#: Planforms of :class:`AeroParams`.
PLANFORMS = ("paper", "lab")
#: Reverse-flow models of :class:`AeroParams` (``reverse_flow``).
REVERSE_FLOW_MODELS = ("symmetric", "spar_led")


@dataclass(frozen=True)
class WorldParams:
    """Gravity and the constant part of the wind [docs/model.md §1, §7]."""

    gravity: float = 9.81  # m/s^2, along -z inertial [docs/model.md §1]
    wind_world: tuple[float, float, float] = (0.0, 0.0, 0.0)  # constant wind, m/s, inertial

    def __post_init__(self) -> None:
        _finite(self, "wind_world")
        _require(
            math.isfinite(self.gravity) and self.gravity >= 0,
            "WorldParams.gravity",
            self.gravity,
            ">= 0 (set 0 to switch gravity off)",
        )
        _require(len(self.wind_world) == 3, "WorldParams.wind_world", self.wind_world, "3 values")


#: Drag coefficients of the body presets of :meth:`BodyDragParams.preset`: (axial C_D on the
#: frontal disc pi a^2, side C_D on the side profile; its area is the rectangle 2 a L for the
#: blunt cylinder and the ellipse pi a L / 2 for the streamlined body)
#: [docs/as_built_wing_sources.md §3, docs/body_drag.md].
BODY_DRAG_PRESETS: dict[str, tuple[float, float]] = {
    # flat ends at L/D = 4: C_D 0.8-0.9 axial (Hoerner ch. 3); 1.1-1.2 broadside for the
    # infinite cylinder, x 0.6-0.7 for L/D = 4 (Hoerner's aspect-ratio correction) [ours: mid-range]
    "blunt": (0.85, 0.75),
    # ellipsoid or ogive ends, fineness 4: C_D 0.05-0.2 axial at Re_L 1e4-1e5 (laminar friction
    # dominates; Hoerner), 0.6-0.8 broadside on the ellipse [ours: the page's 3e-4 and 5e-3 m^2]
    "streamlined": (0.15, 0.64),
}


def _body_drag_areas(name: str, mass: MassParams, scale: float) -> dict[str, float]:
    """The drag areas of :meth:`BodyDragParams.preset` (checked there), m^2."""
    a, L = mass.body_radius, mass.body_length
    cd_axial, cd_side = BODY_DRAG_PRESETS[name]
    side_area = 2.0 * a * L if name == "blunt" else math.pi * a * L / 2.0
    side = scale * cd_side * side_area
    return {
        "body_drag.cda_axial": scale * cd_axial * math.pi * a * a,
        "body_drag.cda_y": side,
        "body_drag.cda_z": side,
    }


#: The streamlined body of the default MassParams, the default body drag.
_STREAMLINED_BODY = _body_drag_areas("streamlined", MassParams(), 1.0)


@dataclass(frozen=True)
class BodyDragParams:
    """Parasitic drag of the body, a cylinder of ``MassParams.body_radius`` and ``body_length``
    along body x centred on the body CoM (docs/body_drag.md).

    With u the airflow relative to a point of the body (wind minus the point's velocity, body
    axes), the axial drag acts on the axis and the side drag is shared equally by
    ``n_stations`` points at the midpoints of equal slices of the length, each with its own
    crossflow, so the body's rotation damps pitch and yaw:

        F_x   = 1/2 rho CdA_x |u_x| u_x                       (on the axis, no moment)
        F_y,k = 1/2 rho (CdA_y / n) |u_perp,k| u_y,k,   F_z,k = 1/2 rho (CdA_z / n) |u_perp,k| u_z,k

    with u_perp,k = (u_y,k, u_z,k) at station k (the crossflow principle: axial and normal
    components act independently; equal y and z values make the drag axisymmetric). rho is
    ``AeroParams.rho``. The drag acts whatever ``AeroParams.enabled`` says (that switch is the
    wings'). The default is the streamlined preset of the default body (as built); all CdA zero
    (the v1 robot, :meth:`AerobatParams.paper_2021`) is the model without body drag, bit for bit.

    Plausible values (docs/as_built_wing_sources.md §3), for the 50 mm x 200 mm body:

    * blunt ends: CdA_x 1.6-1.8e-3 m^2, side 7-8e-3 m^2;
    * streamlined ends: CdA_x 1-4e-4 m^2, side 4.5-6e-3 m^2.

    :meth:`preset` sizes either from the body's dimensions:
    ``p.replace(BodyDragParams.preset("blunt", p.mass))``.
    """

    # drag areas along body x and of the side, flow along body y and z, m^2: the streamlined
    # preset of the 50 mm x 200 mm body [docs/as_built_wing_sources.md §3, docs/body_drag.md]
    cda_axial: float = _STREAMLINED_BODY["body_drag.cda_axial"]
    cda_y: float = _STREAMLINED_BODY["body_drag.cda_y"]
    cda_z: float = _STREAMLINED_BODY["body_drag.cda_z"]
    # side-drag stations along the body: the pitch-damping derivative is (1 - 1/n^2) of the
    # continuous body's, 98.4 % at 8 (docs/body_drag.md has the convergence) [ours]
    n_stations: int = 8

    def __post_init__(self) -> None:
        for n in ("cda_axial", "cda_y", "cda_z"):
            v = getattr(self, n)
            _require(
                _is_number(v) and math.isfinite(v) and 0.0 <= v <= 1.0,
                f"BodyDragParams.{n}",
                v,
                "a drag area in [0, 1] m^2 (0: off)",
            )
        _require(
            isinstance(self.n_stations, int)
            and not isinstance(self.n_stations, bool)
            and 1 <= self.n_stations <= 64,
            "BodyDragParams.n_stations",
            self.n_stations,
            "an integer in [1, 64]",
        )

    @property
    def enabled(self) -> bool:
        """True when any drag area is non-zero."""
        return self.cda_axial > 0.0 or self.cda_y > 0.0 or self.cda_z > 0.0

    @staticmethod
    def preset(name: str, mass: MassParams | None = None, scale: float = 1.0) -> dict[str, float]:
        """:meth:`AerobatParams.replace` overrides for a preset body sized from ``mass``.

        Args:
            name: a key of :data:`BODY_DRAG_PRESETS` (``"blunt"`` or ``"streamlined"``).
            mass: the body's dimensions (``body_radius`` a, ``body_length`` L); default
                :class:`MassParams` (50 mm x 200 mm).
            scale: multiplies every drag area (the robustness study's x0.5 and x2).

        Returns:
            ``{"body_drag.cda_axial": C_Dx pi a^2, "body_drag.cda_y": ..., "body_drag.cda_z":
            ...}``, m^2, with the side area 2 a L (blunt) or pi a L / 2 (streamlined).

        Raises:
            ParameterError: an unknown name or a scale outside (0, 10].
        """
        _require(
            name in BODY_DRAG_PRESETS,
            "body drag preset",
            name,
            f"one of {sorted(BODY_DRAG_PRESETS)}",
        )
        _require(
            _is_number(scale) and math.isfinite(scale) and 0.0 < scale <= 10.0,
            "body drag preset scale",
            scale,
            "a number in (0, 10]",
        )
        return _body_drag_areas(name, mass or MassParams(), scale)


@dataclass(frozen=True)
class InflowParams:
    """Momentum-theory inflow of the wings' actuator disk (docs/inflow.md) [ours].

    The wings' aerodynamic force F averaged over each crank revolution gives T = |F| and
    n = F / T; Glauert's form T = 2 rho A v |V - v n| gives v and the target -k v n; the
    induced velocity follows the target through a first-order lag of ``time_constant`` (the
    disk's apparent-mass lag, Pitt-Peters) and the wings' elements see it on top of the wind
    (the body does not). On by default (as built); off in the v1 robot
    (:meth:`AerobatParams.paper_2021`).
    Numbers from docs/as_built_wing_sources.md §4:

    * ``span``: the disk is the wake cross-section normal to the mean force, pi b^2 / 4 of the
      full span (Pennycuick's choice for flapping vertebrates): the stroke sweeps the body y-z
      plane, which contains the hover force, so Ellington's stroke disk projects to nothing.
      b = 2 x (21 + 50 + 120) mm = 0.382 m, A = 0.115 m^2: v = 0.84 m/s in hover at 20 g.
    * ``induced_power_factor`` k = 1.2 (range 1.0-1.3; Ellington 1984, Pennycuick 2008): the
      non-uniform, pulsed disk; 1.0 m/s in hover at 20 g.
    * ``time_constant`` = 2 R / (3 pi v_h) = 0.045 s for R = 0.19 m, v_h = 0.9 m/s (range
      0.02-0.1 s; Pitt & Peters 1981). The revolution average, not a low-pass filter, removes
      the flapping: the lift's first harmonic is 3.2 times its mean in hover, which a lag of
      0.045 s would pass at a third.
    """

    enabled: bool = True  # as built [docs/inflow.md]; v1: off
    span: float = 0.382  # full span of the disk, m [docs/as_built_wing_sources.md §4]
    induced_power_factor: float = 1.2  # k [docs/as_built_wing_sources.md §4]
    time_constant: float = 0.045  # s [docs/as_built_wing_sources.md §4]

    def __post_init__(self) -> None:
        _positive(self, "span", "time_constant")
        _require(
            _is_number(self.span) and self.span <= 2.0, "InflowParams.span", self.span,
            "(0, 2] m",
        )  # fmt: skip
        k = self.induced_power_factor
        _require(
            _is_number(k) and math.isfinite(k) and 0.5 <= k <= 2.0,
            "InflowParams.induced_power_factor",
            k,
            "[0.5, 2] (1.0: ideal momentum theory; flapping wings 1.1-1.3)",
        )
        _require(
            self.time_constant <= 1.0, "InflowParams.time_constant", self.time_constant,
            "(0, 1] s",
        )  # fmt: skip

    @property
    def disk_area(self) -> float:
        """Actuator-disk area pi b^2 / 4, m^2."""
        return math.pi * self.span**2 / 4.0


@dataclass(frozen=True)
class FeatheringParams:
    """Passive feathering: each plate (membrane) turns about its bone by theta against a
    torsional spring and damper (the membrane's tension), driven by the aerodynamic moment of
    its chordwise elements about the bone (docs/feathering.md) [ours; numbers from
    docs/as_built_wing_sources.md §2].

        I theta'' + c theta' + k theta = M_aero(theta, theta', flow)

    One angle per plate (humerus and radius plate of each wing), each a state. theta > 0 turns
    the trailing edge up (the leading edge down) on either wing, as the load of a downstroke
    does. The membrane is massless (its inertial twist at stroke reversal is left out, as the
    quasi-steady aerodynamics leaves out added-mass forces); I is the apparent inertia of the
    air, pi rho (c/2)^4 (1/8 + a^2) per unit span for a plate pitching about the point a
    semichords behind its mid-chord (Theodorsen), 9 pi rho c^4 / 128 about the leading edge.
    The aerodynamic damping comes from the elements themselves (the turning plate's velocity).
    On by default (as built); off in the v1 robot (:meth:`AerobatParams.paper_2021`, rigid
    plates). As the stiffness grows the twist falls as 1/k, to the rigid plate.

    * ``stiffness_radius``: the as-built calibration's :data:`AS_BUILT_STIFFNESS_RADIUS`
      (docs/calibration_as_built.md). The sources' estimate is 0.04 N m/rad (range 0.02-0.09):
      a mid-stroke twist of about 30 deg at 4 m/s on the radius plate (Cauchy number 0.4),
      inside the 0.01-0.2 N m/rad of a 50 um skin at 30-100 kPa pretension [§2].
    * ``stiffness_humerus``: 1/20 of the radius plate's (:data:`AS_BUILT_STIFFNESS_HUMERUS`;
      the estimate 0.002 N m/rad, range 0.001-0.005): the same Cauchy number at the humerus
      plate's speed and span [§2].
    * ``damping_ratio`` 0.05 (range 0.02-0.1): structural damping of polymer membranes, on
      top of the aerodynamic damping [§2].
    """

    enabled: bool = True  # as built [docs/feathering.md]; v1: rigid plates
    stiffness_humerus: float = AS_BUILT_STIFFNESS_HUMERUS  # N m/rad [docs/calibration_as_built.md]
    stiffness_radius: float = AS_BUILT_STIFFNESS_RADIUS  # N m/rad [docs/calibration_as_built.md]
    damping_ratio: float = 0.05  # 1 [docs/as_built_wing_sources.md §2]

    def __post_init__(self) -> None:
        _require(
            isinstance(self.enabled, bool), "FeatheringParams.enabled", self.enabled,
            "true or false",
        )  # fmt: skip
        for n in ("stiffness_humerus", "stiffness_radius"):
            v = getattr(self, n)
            _require(
                _is_number(v) and 1e-5 <= v <= 10.0, f"FeatheringParams.{n}", v,
                "[1e-5, 10] N m/rad (the radius plate: 0.02-0.09)",
            )  # fmt: skip
        z = self.damping_ratio
        _require(
            _is_number(z) and math.isfinite(z) and 0.0 <= z <= 2.0,
            "FeatheringParams.damping_ratio", z, "[0, 2] (membranes: 0.02-0.1)",
        )  # fmt: skip

    def spring_and_damper(
        self, inertia: tuple[float, float]
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """((k_humerus, k_radius) N m/rad, (c_humerus, c_radius) N m s/rad): the plates'
        springs and their dampers c = 2 zeta sqrt(k I), for their inertias ``inertia``
        (humerus, radius plate, kg m^2)."""
        k = (self.stiffness_humerus, self.stiffness_radius)
        c = tuple(2.0 * self.damping_ratio * math.sqrt(kk * ii)
                  for kk, ii in zip(k, inertia, strict=True))  # fmt: skip
        return k, c  # type: ignore[return-value]


#: Default physics step by coupling model, s [ours; the time-step studies are docs/timestep.md].
#: Both divide the wingbeat (0.1 s) and the 50 and 100 Hz control periods.
DEFAULT_DT = {
    "rigid": 1.0 / 400.0,  # 40 per wingbeat
    "spring": 1.0 / 3000.0,  # 300 per wingbeat: stable over the box with margin (stiff wing modes)
}


@dataclass(frozen=True)
class SimParams:
    """Numerical settings of the integrator [ours; the time-step study is docs/timestep.md]."""

    dt: float | None = None  # physics step, s; None: DEFAULT_DT of the coupling model
    max_speed: float = 50.0  # a body faster than this (m/s) is declared diverged
    max_rate: float = 200.0  # a body rate above this (rad/s) is declared diverged

    def __post_init__(self) -> None:
        _positive(self, "max_speed", "max_rate")
        if self.dt is not None:
            _positive(self, "dt")
            _require(self.dt <= 5e-3, "SimParams.dt", self.dt, "(0, 5e-3] s, or None")


@dataclass(frozen=True)
class PitchControlParams:
    """Shipped values of the paper's pitch controller (eq. 8) on this project's calibrated model.

    The defaults are the robot as built's: its zero path and gains come from the as-built
    calibration (:data:`AS_BUILT_L_REF_ZP`, :data:`AS_BUILT_K_C`,
    docs/calibration_as_built.md); the reference, its range, the eq. (9) scales and the control
    period are the paper's task, shared by both robots. The v1 robot's values
    (:data:`PAPER_2021_PITCH_CONTROL`, set by :meth:`AerobatParams.paper_2021`) come from
    ``python -m aerobat_gym.studies.reproduction --budget full --seed 0`` (about 2.5 min on 2
    cores; its ``reproduction.json`` holds the full-precision numbers and the search histories),
    on that robot, whose balance, body length and plate chord are calibrated by
    ``python -m aerobat_gym.studies.calibration`` (docs/calibration.md); docs/reproduction.md
    reports what they do against the paper's targets. Changing the model does not retune
    them: rerun the calibration or the reproduction.

    FDC order is (L3b, L3c, L5a, L5b); the paper's (l3b, l3c, l8b, l10b) map onto them
    [docs/model.md §3], but the paper's numbers do not transfer because its linkage differs.

    Attributes:
        l_ref_zp: (4,) zero-path FDC lengths l_ref,zp, m.
        K_c: (4,) gains, m/rad.
        pitch_ref: theta_y,ref, rad.
        pitch_ref_range: (lo, hi) references the controller holds, rad.
        eq9_scales: (3,) scales of eq. (9)'s terms: |Pi| kg m^2/s, |v_B| m/s, pitch error rad.
        control_dt: sample time of the controller, s.
    """

    # the as-built calibration's zero path [docs/calibration_as_built.md]
    l_ref_zp: tuple[float, float, float, float] = AS_BUILT_L_REF_ZP
    # the as-built calibration's gains [docs/calibration_as_built.md]
    K_c: tuple[float, float, float, float] = AS_BUILT_K_C
    # the paper's target pitch, 33 deg [paper §3.2]; v1 holds it at a wingbeat mean of
    # 32.0-32.1 deg over the last 2 s of a 5 s flight
    pitch_ref: float = math.radians(33.0)
    # the references the v1 gains hold (within 3 deg over the last 2 s, limit cycle) in a 3 deg
    # sweep from 0 to 60 deg: every reference from 30 to 60 deg (wingbeat means 0.1-1.8 deg
    # below the reference: a proportional law leaves an offset, and these gains are searched at
    # 33 deg). 27 deg settles too late (3.2 s, at 26.1 deg); below it the robot falls to a
    # 10-20 deg state that oscillates from wingbeat to wingbeat (15 deg passes the hold window
    # by chance) [ours]. The tasks of both versions draw their references from it.
    pitch_ref_range: tuple[float, float] = (math.radians(30.0), math.radians(60.0))
    # each term of eq. (9) costs 1 per second at its scale, w_i = 1 / scale_i^2 [ours; the paper
    # gives no weights]. The pitch scale is small (1 deg) because the paper's result is the
    # pitch held at 33 deg: in this model holding a nose-up attitude means flying backwards and
    # sinking (docs/flight_physics.md), so a velocity term as strong as the pitch term would
    # trade the reference away; momentum and velocity break ties between controllers that hold
    # it. The reproduction's gain search and the envs' rewards use these same weights.
    eq9_scales: tuple[float, float, float] = (2e-3, 10.0, math.radians(1.0))
    # 50 Hz, the envs' control rate; K_c is tuned with the controller sampled at this rate
    # (studies.reproduction.fly, control_dt). Five samples per wingbeat, phase-locked to the
    # 10 Hz crank [ours]
    control_dt: float = 0.02

    def __post_init__(self) -> None:
        for n, size in (("l_ref_zp", 4), ("K_c", 4), ("pitch_ref_range", 2), ("eq9_scales", 3)):
            v = getattr(self, n)
            _require(
                isinstance(v, tuple) and len(v) == size,
                f"PitchControlParams.{n}",
                v,
                f"a tuple of {size} numbers" + (f" in order {FDC_NAMES}" if size == 4 else ""),
            )
        _finite(self, "l_ref_zp", "K_c", "pitch_ref", "pitch_ref_range")
        for n in ("l_ref_zp", "eq9_scales"):
            v = getattr(self, n)
            _require(
                all(_is_number(x) and math.isfinite(x) and x > 0 for x in v),
                f"PitchControlParams.{n}",
                v,
                "finite numbers > 0",
            )
        # the pitch is unfolded (physics.so3.pitch_of): references reach +-pi
        _require(
            abs(self.pitch_ref) <= math.pi,
            "PitchControlParams.pitch_ref",
            self.pitch_ref,
            "[-pi, pi] rad",
        )
        lo, hi = self.pitch_ref_range
        _require(
            -math.pi <= lo <= hi <= math.pi,
            "PitchControlParams.pitch_ref_range",
            self.pitch_ref_range,
            "(lo, hi) with -pi <= lo <= hi <= pi rad",
        )
        _positive(self, "control_dt")
        _require(
            self.control_dt <= 1.0, "PitchControlParams.control_dt", self.control_dt, "(0, 1] s"
        )


#: The v1 robot's pitch controller, ``AerobatParams.paper_2021().pitch_control``: the shipped
#: values of the reproduction (docs/reproduction.md) [ours].
PAPER_2021_PITCH_CONTROL: dict[str, Any] = {
    # differential evolution over the verified box on the open-loop cost from the documented
    # start, hover lift held within 15 % of the weight (reproduction "optimizations.zero_path";
    # hover lift 0.853 of the weight)
    "pitch_control.l_ref_zp": (
        0.006386958844709299,
        0.006616955466631515,
        0.01284635585928433,
        0.010964098028160278,
    ),
    # eq. (9) minimized at 33 deg over 5 s flights (reproduction "optimizations.gains"; bounds
    # +-0.5 m/rad, studies.reproduction.K_C_MAX). With them the FDC references sit on the box
    # 85 % of the time in the limit cycle (docs/reproduction.md)
    "pitch_control.K_c": (
        0.21622568296429834,
        -0.24457292428659455,
        0.44893266047877556,
        0.46822978542448535,
    ),
    # the task's, as the defaults (PitchControlParams)
    "pitch_control.pitch_ref": math.radians(33.0),
    "pitch_control.pitch_ref_range": (math.radians(30.0), math.radians(60.0)),
    "pitch_control.eq9_scales": (2e-3, 10.0, math.radians(1.0)),
    "pitch_control.control_dt": 0.02,
}


@dataclass(frozen=True)
class AerobatParams:
    """All parameters of the Aerobat model. See the module docstring for conventions.

    The defaults are the robot as built (:meth:`as_built`, the model of the v2 tasks), with
    the values docs/calibration_as_built.md calibrates; the paper's robot of the v1 tasks is
    :meth:`paper_2021`. :data:`MODELS` names both.
    """

    linkage: LinkageParams = field(default_factory=LinkageParams)
    fdc: FDCParams = field(default_factory=FDCParams)
    crank: CrankParams = field(default_factory=CrankParams)
    mass: MassParams = field(default_factory=MassParams)
    coupling: CouplingParams = field(default_factory=CouplingParams)
    aero: AeroParams = field(default_factory=AeroParams)
    inflow: InflowParams = field(default_factory=InflowParams)
    feathering: FeatheringParams = field(default_factory=FeatheringParams)
    world: WorldParams = field(default_factory=WorldParams)
    body_drag: BodyDragParams = field(default_factory=BodyDragParams)
    sim: SimParams = field(default_factory=SimParams)
    pitch_control: PitchControlParams = field(default_factory=PitchControlParams)

    def __post_init__(self) -> None:
        # Every field of every section has the type of its default (the sections' own checks
        # cover ranges); new fields are covered without listing them.
        for sec, cls in _SECTIONS.items():
            obj = getattr(self, sec)
            if not isinstance(obj, cls):
                raise ParameterError(
                    f"AerobatParams.{sec} = {obj!r} is invalid; valid: a {cls.__name__}"
                )
            for f in dataclasses.fields(cls):
                value = getattr(obj, f.name)
                _check_field(f"{cls.__name__}.{f.name}", f, value)
        _require(
            (self.linkage.offset_x is None) != (self.mass.balance is None),
            "(linkage.offset_x, mass.balance)",
            (self.linkage.offset_x, self.mass.balance),
            "exactly one of the two set: the balance places the KS plane, or the KS plane sets "
            "the balance (set the other to None)",
        )

    @classmethod
    def lab_configuration(cls) -> AerobatParams:
        """The lab's later robot as docs/model.md §2 and §7 give it, on the v1 robot
        (:meth:`paper_2021`), where docs/model_choices.md studied it: the forward-swept planform
        and the KS plane 42 mm behind the body CoM (balance derived: +21 mm, CoM ahead of the
        wings). No FDC setting trims it (docs/model_choices.md); kept for comparison."""
        return cls.paper_2021().replace(
            {"aero.planform": "lab", "linkage.offset_x": -42.0 * MM, "mass.balance": None}
        )

    @classmethod
    def paper_2021(cls) -> AerobatParams:
        """The paper's robot as docs/reproduction.md reproduces it, the model of the v1 tasks:
        flat plates centred on their bones and the same in flow from either edge, no profile
        drag, rigid plates (no feathering), no inflow, no body drag, and the FDC loops of
        eq. (7) at 200 rad/s with no rate limit, at a 2.5 ms step, the balance of
        docs/calibration.md (system CoM 22 mm behind the wing line) and the reproduction's
        controller (:data:`PAPER_2021_PITCH_CONTROL`). Every value in which it differs from the
        robot as built (the defaults) is written out here, the feathering stiffnesses too
        (unused with rigid plates), so this preset stays what it is whatever the defaults
        become (tests/data/paper_2021_params.json holds its values)."""
        return cls().replace(
            {
                "aero.plate_chord_ahead": 0.5,
                "aero.reverse_flow": "symmetric",
                "aero.reverse_flow_loaded_fraction": 0.5,
                "aero.profile_drag_coefficient": 0.0,
                "feathering.enabled": False,
                "feathering.stiffness_humerus": 0.002,
                "feathering.stiffness_radius": 0.04,
                "inflow.enabled": False,
                "body_drag.cda_axial": 0.0,
                "body_drag.cda_y": 0.0,
                "body_drag.cda_z": 0.0,
                "fdc.kp": 200.0**2,
                "fdc.kd": 2.0 * 200.0,
                "fdc.v_max": math.inf,
                "mass.balance": -22.0 * MM,
                "linkage.offset_x": None,
                "sim.dt": 1.0 / 400.0,
                **PAPER_2021_PITCH_CONTROL,
            }
        )

    @classmethod
    def as_built(cls, **overrides: Any) -> AerobatParams:
        """The robot as built, the defaults: every mechanism of docs/model_choices.md on: the
        plates behind their bones with spar-led reverse flow and profile drag
        (:meth:`AeroParams.as_built_overrides`), passive feathering (:class:`FeatheringParams`),
        momentum-theory inflow (:class:`InflowParams`), a streamlined body's drag
        (:meth:`BodyDragParams.preset`) and micro-servo FDCs (:meth:`FDCParams.micro_servo`),
        with the as-built calibration's balance, feathering stiffness, zero path and gains
        (the ``AS_BUILT_*`` constants, docs/calibration_as_built.md).
        ``overrides`` (dotted keys, as :meth:`replace`) are applied to it."""
        return cls().replace(dict(overrides))

    # derived values
    @property
    def dt(self) -> float:
        """Physics step, s: ``sim.dt``, or the coupling model's :data:`DEFAULT_DT`."""
        return DEFAULT_DT[self.coupling.model] if self.sim.dt is None else float(self.sim.dt)

    @property
    def ks_plane_x(self) -> float:
        """Body-x position of the KS plane (the wing line) relative to the body CoM, m.

        ``linkage.offset_x`` if given, else placed so that the system CoM sits ``mass.balance``
        ahead of it: m_body * 0 + m_wings * x = m_total * (x + balance).
        """
        if self.linkage.offset_x is not None:
            return float(self.linkage.offset_x)
        m = self.mass
        assert m.balance is not None  # __post_init__ guarantees one of the two
        return -m.total_mass * m.balance / m.body_mass

    @property
    def balance(self) -> float:
        """System CoM ahead of the wing line, body x, m (``mass.balance`` or derived)."""
        m = self.mass
        return -m.body_mass * self.ks_plane_x / m.total_mass

    @property
    def com_x_body(self) -> float:
        """Body-x position of the system CoM, m. Fixed: the wing masses stay in the KS plane
        (its height and, with asymmetric wings, its lateral position move with the wings)."""
        return self.ks_plane_x + self.balance

    @property
    def fdc_min(self) -> tuple[float, float, float, float]:
        """(4,) lower FDC lengths of the box, m."""
        nom = self.linkage.fdc_nominal
        return tuple(n * s for n, s in zip(nom, self.fdc.scale_min, strict=True))  # type: ignore[return-value]

    @property
    def fdc_max(self) -> tuple[float, float, float, float]:
        """(4,) upper FDC lengths of the box, m."""
        nom = self.linkage.fdc_nominal
        return tuple(n * s for n, s in zip(nom, self.fdc.scale_max, strict=True))  # type: ignore[return-value]

    @property
    def num_fdc_refs(self) -> int:
        """4 in symmetric mode, 8 in per-wing mode (left L3b..L5b, then right)."""
        return 8 if self.fdc.per_wing else 4

    # construction
    def replace(self, overrides: Mapping[str, Any] | None = None, **kwargs: Any) -> AerobatParams:
        """Return a copy with overrides applied.

        Args:
            overrides: mapping of dotted keys (``"aero.rho"``) or nested mappings
                (``{"aero": {"rho": 1.0}}``) to values.
            **kwargs: more overrides; ``section__field=value`` is read as ``section.field``.

        Raises:
            ParameterError: unknown section or field, or an invalid value.
        """
        flat: dict[str, Any] = {}
        for src in (overrides or {}), {k.replace("__", "."): v for k, v in kwargs.items()}:
            for key, value in src.items():
                if isinstance(value, Mapping):
                    for sub, subval in value.items():
                        flat[f"{key}.{sub}"] = subval
                else:
                    flat[key] = value
        sections: dict[str, dict[str, Any]] = {}
        for key, value in flat.items():
            parts = key.split(".")
            if len(parts) != 2:
                raise ParameterError(f"override key {key!r} must be 'section.field'")
            sec, fld = parts
            if sec not in _SECTIONS:
                raise ParameterError(
                    f"unknown parameter section {sec!r}; valid: {sorted(_SECTIONS)}"
                )
            if fld not in _FIELDS[sec]:
                raise ParameterError(
                    f"unknown parameter {key!r}; valid in {sec}: {sorted(_FIELDS[sec])}"
                )
            sections.setdefault(sec, {})[fld] = _check_field(key, _FIELDS[sec][fld], value)
        new = {sec: dataclasses.replace(getattr(self, sec), **kv) for sec, kv in sections.items()}
        return dataclasses.replace(self, **new)

    @classmethod
    def from_yaml(cls, path: str | Path) -> AerobatParams:
        """Defaults overridden by a YAML file of ``section: {field: value}`` mappings.

        Raises:
            ParameterError: the file is missing, not valid YAML, not a mapping, or holds
                unknown or invalid parameters.
        """
        from aerobat_gym._files import load_yaml

        data = load_yaml(path, what="parameter file", error=ParameterError)
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ParameterError(
                f"parameter file {path} must hold a mapping of sections, got {type(data).__name__}"
            )
        return cls().replace(data)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain-Python dict (YAML/JSON friendly)."""
        return dataclasses.asdict(self)


#: The named models: the v1 tasks' robot (the paper's, :meth:`AerobatParams.paper_2021`) and
#: the v2 tasks' (the robot as built, :meth:`AerobatParams.as_built`, the defaults).
MODELS: dict[str, Callable[[], AerobatParams]] = {
    "paper_2021": AerobatParams.paper_2021,
    "as_built": AerobatParams.as_built,
}


#: The name of parameters that equal none of :data:`MODELS`.
CUSTOM_MODEL = "custom"


def model_name(params: AerobatParams) -> str:
    """The key of :data:`MODELS` whose parameters equal ``params``, else :data:`CUSTOM_MODEL`."""
    return next((n for n, make in MODELS.items() if make() == params), CUSTOM_MODEL)


def model_params(name: str) -> AerobatParams:
    """The parameters of the named model (a key of :data:`MODELS`).

    Raises:
        ParameterError: an unknown name (the message names it and the valid ones).
    """
    _require(isinstance(name, str) and name in MODELS, "model", name, f"one of {sorted(MODELS)}")
    return MODELS[name]()


_SECTIONS: dict[str, type] = {
    f.name: f.default_factory  # type: ignore[misc]
    for f in dataclasses.fields(AerobatParams)
}
_FIELDS: dict[str, dict[str, dataclasses.Field]] = {
    sec: {f.name: f for f in dataclasses.fields(cls)} for sec, cls in _SECTIONS.items()
}
