"""Settings of the Aerobat tasks: reward weights, sensor noise, domain randomization, gusts.

Everything is a frozen dataclass in SI units and radians (degrees only in the env constructors'
``_deg`` arguments), checked in ``__post_init__`` with :func:`number` (a bool or a string is
not a number). :class:`TaskConfig` gathers one task; :mod:`aerobat_gym.envs.tasks` holds the
registered ones and applies the env constructors' arguments to them.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aerobat_gym.params import PitchControlParams
from aerobat_gym.physics.simulator import InitialStateNoise

DEG = math.pi / 180.0

#: The shipped pitch controller's values (``AerobatParams().pitch_control``), from which the
#: tasks take their reference, reference range and reward scales: the paper's task, the same
#: on both models (``AerobatParams.paper_2021()`` differs only in the zero path and gains).
_SHIPPED = PitchControlParams()

#: Scales of the eq. (9) terms at which each weighted term equals 1 per second: those of the
#: reproduction (``PitchControlParams.eq9_scales``: |Pi| = 2 mN m s, |v_B| = 10 m/s, 1 deg of
#: pitch error; docs/envs.md says why the pitch term dominates).
EQ9_SCALES: tuple[float, float, float] = _SHIPPED.eq9_scales


def _interval(lo: float, hi: float, low_open: bool = False) -> str:
    left = "(" if low_open or lo == -math.inf else "["
    return f"{left}{lo:.6g}, {hi:.6g}{')' if hi == math.inf else ']'}"


def number(
    value: Any,
    name: str,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    low_open: bool = False,
    unit: str = "",
) -> float:
    """``value`` as a float if it is a real number in [lo, hi] (or (lo, hi] with ``low_open``).

    A bool is not a number (Python's True is 1) and a string is not one either (``"50"`` is
    text, not 50 Hz); infinities and NaN are outside every range.

    Raises:
        ValueError: naming ``name``, the value and the valid range.
    """
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    if not (math.isfinite(v) and (lo < v if low_open else lo <= v) and v <= hi):
        raise ValueError(
            f"{name} = {value!r} is invalid; valid: a finite number in "
            f"{_interval(lo, hi, low_open)}" + (f" {unit}" if unit else "")
        )
    return v


def number_pair(
    value: Any, name: str, lo: float = -math.inf, hi: float = math.inf, *, unit: str = ""
) -> tuple[float, float]:
    """``value`` as a (lo, hi) pair of floats with lo <= hi, each inside [lo, hi].

    Raises:
        ValueError: naming ``name``, the value and the valid range.
    """
    if not _sequence(value) or len(value) != 2:
        raise ValueError(
            f"{name} = {value!r} is invalid; valid: a pair (low, high) of numbers in "
            f"{_interval(lo, hi)} {unit}".rstrip()
        )
    a = number(value[0], f"{name}[0]", lo, hi, unit=unit)
    b = number(value[1], f"{name}[1]", lo, hi, unit=unit)
    if a > b:
        raise ValueError(f"{name} = {value!r} is invalid; valid: low <= high")
    return a, b


def flag(value: Any, name: str) -> bool:
    """``value`` if it is a bool (``"no"`` and 0 are not).

    Raises:
        ValueError: naming ``name`` and the value.
    """
    if not isinstance(value, bool):
        raise ValueError(f"{name} = {value!r} is invalid; valid: true or false")
    return value


def _sequence(value: Any) -> bool:
    """A list, tuple or array (not a string or a 0-d array)."""
    if isinstance(value, np.ndarray):
        return value.ndim >= 1
    return isinstance(value, Sequence) and not isinstance(value, (str, bytes))


def _set(obj: Any, name: str, value: Any) -> None:
    """Store a checked (and converted) value on a frozen dataclass in ``__post_init__``."""
    object.__setattr__(obj, name, value)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the per-step reward (minus the paper's eq. 9 integrand, times dt_control).

    Attributes:
        angular_momentum: w1, per (kg m^2/s)^2 per s (default (2e-3)^-2).
        velocity: w2, per (m/s)^2 per s (default 10^-2).
        attitude: w3, per rad^2 per s, on the pitch error (and the roll error in AttitudeHold;
            default (1 deg)^-2).
        action_rate: weight of mean((a_t - a_{t-1})^2) per s, a in [-1, 1] units [ours: fast
            FDC switching whips the linkage and spins the body up].
        termination: if True, a terminated episode is charged the attitude cost at the
            termination limit for the time it had left, so that failing early never pays.
    """

    angular_momentum: float = 1.0 / EQ9_SCALES[0] ** 2
    velocity: float = 1.0 / EQ9_SCALES[1] ** 2
    attitude: float = 1.0 / EQ9_SCALES[2] ** 2
    action_rate: float = 0.1
    termination: bool = True

    def __post_init__(self) -> None:
        for f in ("angular_momentum", "velocity", "attitude", "action_rate"):
            _set(self, f, number(getattr(self, f), f"RewardWeights.{f}", 0.0))
        flag(self.termination, "RewardWeights.termination")  # "no" is a truthy string


@dataclass(frozen=True)
class SensorNoise:
    """Gaussian measurement noise on the observation (standard deviations; 0 = none).

    Attributes:
        attitude: rad, per axis of a small body-frame rotation applied to R_world_body.
        omega: rad/s, per body rate.
        velocity: m/s, per body-frame velocity component.
        crank: rad, on the crank angle.
        fdc: m, per FDC length.
    """

    attitude: float = 1.0 * DEG
    omega: float = 0.05
    velocity: float = 0.05
    crank: float = 1.0 * DEG
    fdc: float = 0.02e-3

    def __post_init__(self) -> None:
        for f, unit in (
            ("attitude", "rad"),
            ("omega", "rad/s"),
            ("velocity", "m/s"),
            ("crank", "rad"),
            ("fdc", "m"),
        ):
            _set(self, f, number(getattr(self, f), f"SensorNoise.{f}", 0.0, unit=unit))


@dataclass(frozen=True)
class DomainRandomization:
    """Per-episode parameter draws, uniform in each (lo, hi), from the env's ``np_random``.

    Attributes:
        mass_scale: multiplies each of the body, humerus and radius masses (three independent
            draws); their inertias scale with them (same shapes).
        spring_scale: multiplies both coupling stiffnesses (one draw).
        damper_scale: multiplies both coupling dampers (one draw).
        aero_scale: ``AeroParams.coefficient_scale`` (C_L and C_D).
        fdc_bandwidth_scale: multiplies the FDC loop's natural frequency (kp by s^2, kd by s, so
            it stays critically damped): below 1 is more actuator lag. Above 1 is not offered
            by default: with faster FDCs, bang-bang commands spin the body past the divergence
            rate in about a third of 2 s runs.
        wind_speed: m/s, a constant horizontal wind with a uniform direction (it replaces
            ``params.world.wind_world``).
    """

    mass_scale: tuple[float, float] = (0.9, 1.1)
    spring_scale: tuple[float, float] = (0.9, 1.1)
    damper_scale: tuple[float, float] = (0.8, 1.2)
    aero_scale: tuple[float, float] = (0.9, 1.1)
    fdc_bandwidth_scale: tuple[float, float] = (0.7, 1.0)
    wind_speed: tuple[float, float] = (0.0, 0.5)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            name = f"DomainRandomization.{f.name}"
            lo, hi = number_pair(getattr(self, f.name), name, 0.0)
            # scales multiply masses, stiffnesses and gains: zero would remove them
            if f.name in ("mass_scale", "spring_scale", "aero_scale", "fdc_bandwidth_scale"):
                number(lo, f"{name}[0]", 0.0, low_open=True)
            _set(self, f.name, (lo, hi))


@dataclass(frozen=True)
class GustModel:
    """Discrete "1-cosine" gusts, one after another, on top of the mean wind.

    A gust that starts at t0 with duration T and peak vector V (world, m/s) adds
    ``V (1 - cos(2 pi (t - t0) / T)) / 2`` for t0 <= t <= t0 + T. The first gust starts after a
    gap, and each next one a gap after the previous one ended. Gap, T, |V| are uniform in
    their ranges; V's direction has a uniform azimuth and an elevation uniform in
    +-``max_elevation`` (so both horizontal gusts and up/down drafts). The wind is set with
    ``Simulator.set_wind`` each control step, evaluated at the middle of the step, so a task
    refuses durations shorter than its control period (such a gust could fall between two
    samples and never blow).

    Attributes:
        speed: (lo, hi) peak speed |V|, m/s.
        duration: (lo, hi) T, s.
        gap: (lo, hi) quiet time before each gust, s.
        max_elevation: rad.
        lateral: gusts from any azimuth; False: head and tail gusts only (azimuth 0 or pi, the
            same draws folded), in the plane of symmetry, for a task whose actions move both
            wings alike and so cannot act on the lateral mode.
    """

    speed: tuple[float, float] = (1.0, 3.0)
    duration: tuple[float, float] = (0.2, 1.0)
    gap: tuple[float, float] = (0.5, 2.0)
    max_elevation: float = 30.0 * DEG
    lateral: bool = True

    def __post_init__(self) -> None:
        _set(self, "speed", number_pair(self.speed, "GustModel.speed", 0.0, unit="m/s"))
        _set(self, "duration", number_pair(self.duration, "GustModel.duration", 1e-3, unit="s"))
        _set(self, "gap", number_pair(self.gap, "GustModel.gap", 0.0, unit="s"))
        elevation = number(
            self.max_elevation, "GustModel.max_elevation", 0.0, math.pi / 2, unit="rad"
        )
        _set(self, "max_elevation", elevation)
        if not isinstance(self.lateral, bool):
            raise ValueError(f"GustModel.lateral = {self.lateral!r} must be true or false")


@dataclass(frozen=True)
class ReferenceSteps:
    """Pitch-reference steps: each hold time is uniform in ``hold``, s; each new reference is
    uniform in the task's pitch-reference range."""

    hold: tuple[float, float] = (1.0, 3.0)

    def __post_init__(self) -> None:
        _set(self, "hold", number_pair(self.hold, "ReferenceSteps.hold", 0.02, unit="s"))


def _default_initial() -> InitialStateNoise:
    return InitialStateNoise(
        pitch=10.0 * DEG, roll=5.0 * DEG, yaw=math.pi, omega=0.5, velocity=0.2, crank_phase=True
    )


#: Where an episode starts (:attr:`TaskConfig.start`): ``"flight"``, a hand launch from a row of
#: the launch table (the eq. (8) closed loop's limit cycle, :mod:`aerobat_gym.envs.launch`),
#: or ``"rest"``, the robot at rest at the reference.
START_MODES = ("flight", "rest")

#: Longest episode, s: one day (at 50 Hz, 4.3 million steps).
MAX_EPISODE_SECONDS = 86400.0
#: Fastest control rate, Hz (the physics step must still divide its period).
MAX_CONTROL_HZ = 1e4


@dataclass(frozen=True)
class TaskConfig:
    """One task, in radians and SI units.

    Attributes:
        name: task name (for messages).
        control_hz: control rate, (0, 1e4] Hz; 1 / control_hz must be a multiple of the physics
            dt.
        episode_seconds: episode length, (0, 86400] s; sets the termination charge (and the
            registered ``max_episode_steps = round(episode_seconds * control_hz)``).
        per_wing: 8 FDC references (left wing then right) instead of 4 shared ones.
        longitudinal: fly in the plane of symmetry: the start's and the gusts' lateral parts
            and the randomized wind's crosswind are not drawn (the same draws, masked or
            folded to head and tail wind), and after every control step the state is put
            back on the plane (``Simulator.project_longitudinal``), which removes the
            round-off an unstable lateral mode grows; for tasks whose actions move both wings
            alike and hold no roll (the v2 pitch tasks: docs/envs.md).
        hold_roll: roll reference and error in the observation, reward and termination.
        pitch_ref: fixed pitch reference, rad, in [-pi, pi] (the pitch is unfolded); default
            the paper's 33 deg (``PitchControlParams.pitch_ref``).
        pitch_ref_range: (lo, hi) for random references, rad, inside [-pi, pi]; default the
            references the shipped controller holds, 30-60 deg
            (``PitchControlParams.pitch_ref_range``).
        roll_ref: roll (bank) reference, rad, in [-pi/2, pi/2] (AttitudeHold).
        reference_steps: if set, the pitch reference starts uniform in the range and steps.
        gusts: if set, the gust model; its shortest duration is at least the control period.
        start: ``"rest"`` (the v1 tasks): the robot at rest at (pitch_ref, roll_ref), FDCs at
            the zero path, spread by ``initial``; ``"flight"`` (the v2 tasks): a launch row of
            the trimmed flight nearest the reference (:mod:`aerobat_gym.envs.launch`), spread
            by ``initial`` times :data:`~aerobat_gym.envs.launch.FLIGHT_NOISE_SCALE`.
        initial: spread of the initial state around (pitch_ref, roll_ref, yaw 0, at rest),
            uniform in +- each value; crank phase uniform if ``crank_phase``. In flight it
            spreads the launch row (its yaw and crank-phase parts unused: a launch starts
            heading along +x at its row's crank phase).
        reward: reward weights.
        pitch_error_limit: terminate when |pitch_ref - pitch| exceeds it, rad, in (0, pi].
        roll_limit: terminate when |bank| (|roll_ref - bank| with ``hold_roll``) exceeds it,
            rad, in (0, pi]; bank = asin(R[2, 1]) is the wing axis' elevation (continuous when
            the body pitches through the vertical, where the Euler roll jumps by pi).
        position_box: ((x, y, z) low, (x, y, z) high) world box, m; leaving it terminates.
        sensor_noise: observation noise, or None.
        domain_randomization: per-episode parameter draws, or None.
    """

    name: str = "PitchHold"
    control_hz: float = 50.0
    episode_seconds: float = 5.0
    per_wing: bool = False
    longitudinal: bool = False
    hold_roll: bool = False
    pitch_ref: float = _SHIPPED.pitch_ref
    pitch_ref_range: tuple[float, float] = _SHIPPED.pitch_ref_range
    roll_ref: float = 0.0
    reference_steps: ReferenceSteps | None = None
    gusts: GustModel | None = None
    start: str = "rest"
    initial: InitialStateNoise = field(default_factory=_default_initial)
    reward: RewardWeights = field(default_factory=RewardWeights)
    pitch_error_limit: float = 90.0 * DEG
    roll_limit: float = 60.0 * DEG
    position_box: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (-300.0, -300.0, -300.0),
        (300.0, 300.0, 300.0),
    )
    sensor_noise: SensorNoise | None = None
    domain_randomization: DomainRandomization | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"TaskConfig.name = {self.name!r} is invalid; valid: a task name")
        hz = number(self.control_hz, "control_hz", 0.0, MAX_CONTROL_HZ, low_open=True, unit="Hz")
        _set(self, "control_hz", hz)
        seconds = number(
            self.episode_seconds, "episode_seconds", 0.0, MAX_EPISODE_SECONDS, low_open=True,
            unit="s",
        )  # fmt: skip
        _set(self, "episode_seconds", seconds)
        flag(self.per_wing, "TaskConfig.per_wing")
        if not (isinstance(self.start, str) and self.start in START_MODES):
            raise ValueError(
                f"start = {self.start!r} is invalid; valid: one of {list(START_MODES)}"
            )
        flag(self.hold_roll, "TaskConfig.hold_roll")
        flag(self.longitudinal, "TaskConfig.longitudinal")
        if self.longitudinal and (self.per_wing or self.hold_roll):
            raise ValueError(
                f"longitudinal = True is invalid with per_wing = {self.per_wing} and "
                f"hold_roll = {self.hold_roll}; valid: both False (a longitudinal task moves "
                "both wings alike and holds no roll)"
            )
        # the pitch is unfolded (so3.pitch_of): references up to +-pi
        _set(self, "pitch_ref", number(self.pitch_ref, "pitch_ref", -math.pi, math.pi, unit="rad"))
        ref_range = number_pair(
            self.pitch_ref_range, "pitch_ref_range", -math.pi, math.pi, unit="rad"
        )
        _set(self, "pitch_ref_range", ref_range)
        # the bank, asin(R[2, 1]), reaches +-pi/2
        roll_ref = number(self.roll_ref, "roll_ref", -math.pi / 2, math.pi / 2, unit="rad")
        _set(self, "roll_ref", roll_ref)
        for f in ("pitch_error_limit", "roll_limit"):
            _set(self, f, number(getattr(self, f), f, 0.0, math.pi, low_open=True, unit="rad"))
        _set(self, "position_box", _box(self.position_box))
        for f, cls in (
            ("reference_steps", ReferenceSteps),
            ("gusts", GustModel),
            ("initial", InitialStateNoise),
            ("reward", RewardWeights),
            ("sensor_noise", SensorNoise),
            ("domain_randomization", DomainRandomization),
        ):
            v = getattr(self, f)
            optional = f not in ("initial", "reward")
            if not (isinstance(v, cls) or (optional and v is None)):
                raise TypeError(
                    f"TaskConfig.{f} = {v!r} is invalid; valid: a {cls.__name__}"
                    + (" or None" if optional else "")
                )
        if self.gusts is not None and self.gusts.duration[0] < self.control_dt:
            raise ValueError(
                f"GustModel.duration = {self.gusts.duration!r} s is invalid at control_hz = "
                f"{self.control_hz:g}: the wind is sampled once per control step, so a gust "
                f"shorter than it may never blow; valid: durations >= {self.control_dt:.6g} s"
            )

    @property
    def control_dt(self) -> float:
        """Control period, s."""
        return 1.0 / self.control_hz

    @property
    def max_episode_steps(self) -> int:
        """Control steps in an episode."""
        return max(1, round(self.episode_seconds * self.control_hz))


def _box(value: Any) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """``position_box`` as ((x, y, z) low, (x, y, z) high) floats, low < high on each axis.

    Raises:
        ValueError: naming the value and what is valid.
    """
    valid = "((x, y, z) low, (x, y, z) high) in m, low < high on each axis"
    if not (
        _sequence(value) and len(value) == 2 and all(_sequence(c) and len(c) == 3 for c in value)
    ):
        raise ValueError(f"position_box = {value!r} is invalid; valid: {valid}")
    lo, hi = (
        tuple(number(x, f"position_box[{i}][{j}]", unit="m") for j, x in enumerate(c))
        for i, c in enumerate(value)
    )
    if not all(a < b for a, b in zip(lo, hi, strict=True)):
        raise ValueError(f"position_box = {value!r} is invalid; valid: {valid}")
    return lo, hi  # type: ignore[return-value]
