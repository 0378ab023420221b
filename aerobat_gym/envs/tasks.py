"""The registered tasks as data: one frozen :class:`TaskConfig` preset per task.

Each preset is the base task, PitchHold, with what differs (dm_control suite style)::

    PITCH_TRACK = replace(
        PITCH_HOLD, name="PitchTrack", episode_seconds=10.0, reference_steps=ReferenceSteps()
    )

The env classes (:mod:`aerobat_gym.envs.base`) take their preset from :data:`TASKS`, and
:func:`configure` applies their constructor arguments to it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import replace
from types import MappingProxyType
from typing import Any

from aerobat_gym.envs.config import (
    DEG,
    DomainRandomization,
    GustModel,
    ReferenceSteps,
    RewardWeights,
    SensorNoise,
    TaskConfig,
    number,
    number_pair,
)
from aerobat_gym.physics.simulator import InitialStateNoise

#: Hold the paper's pitch reference, 33 deg, from randomized initial conditions, 5 s.
PITCH_HOLD = TaskConfig(name="PitchHold", episode_seconds=5.0)

#: Follow a reference that steps within 30-60 deg every 1-3 s, 10 s.
PITCH_TRACK = replace(
    PITCH_HOLD, name="PitchTrack", episode_seconds=10.0, reference_steps=ReferenceSteps()
)

#: Hold the pitch through random 1-cosine gusts of 1-3 m/s, 10 s.
GUST_REJECTION = replace(PITCH_HOLD, name="GustRejection", episode_seconds=10.0, gusts=GustModel())

#: Hold pitch and roll with eight per-wing FDC references, from a roll spread of +-20 deg, 5 s.
ATTITUDE_HOLD = replace(
    PITCH_HOLD,
    name="AttitudeHold",
    per_wing=True,
    hold_roll=True,
    roll_limit=45.0 * DEG,
    initial=replace(PITCH_HOLD.initial, roll=20.0 * DEG),
)

#: Preset of each registered task, by name (the stem of its id ``Aerobat/<name>-v1``).
TASKS: Mapping[str, TaskConfig] = MappingProxyType(
    {t.name: t for t in (PITCH_HOLD, PITCH_TRACK, GUST_REJECTION, ATTITUDE_HOLD)}
)

# The v2 tasks, on the robot as built (docs/envs.md, "Version 2"): each starts in flight
# from the launch table. The pitch tasks fly in the plane of symmetry: their actions move both
# wings alike and cannot act on the as-built robot's unstable lateral mode.

#: PitchHold on the robot as built: the 33 deg reference, from a launch.
PITCH_HOLD_V2 = replace(PITCH_HOLD, start="flight", longitudinal=True)

#: PitchTrack on the robot as built: references within 24-36 deg, those its eq. (8) loop holds
#: (the launch table's trimmed flights, 24-37 deg; from 38 deg it dives or tumbles).
PITCH_TRACK_V2 = replace(
    PITCH_TRACK, start="flight", longitudinal=True, pitch_ref_range=(24.0 * DEG, 36.0 * DEG)
)

#: GustRejection on the robot as built: head, tail and vertical gusts of 0.5-1.5 m/s, a quarter
#: to two thirds of its 2.2 m/s flight speed (v1's 1-3 m/s were a tenth to a third of its 10 m/s).
GUST_REJECTION_V2 = replace(
    GUST_REJECTION,
    start="flight",
    longitudinal=True,
    gusts=replace(GustModel(), speed=(0.5, 1.5)),
)

#: AttitudeHold on the robot as built, from a launch with a roll spread (+-10 deg in flight).
ATTITUDE_HOLD_V2 = replace(ATTITUDE_HOLD, start="flight")

#: The presets of each task version (the suffix of a registered id), by task name.
PRESETS: Mapping[str, Mapping[str, TaskConfig]] = MappingProxyType(
    {
        "v1": TASKS,
        "v2": MappingProxyType(
            {
                t.name: t
                for t in (PITCH_HOLD_V2, PITCH_TRACK_V2, GUST_REJECTION_V2, ATTITUDE_HOLD_V2)
            }
        ),
    }
)


def preset_of(name: str, version: str = "v1") -> TaskConfig:
    """The preset of task ``name`` in ``version`` (a key of :data:`PRESETS`).

    Raises:
        ValueError: an unknown version or task, naming the valid ones.
    """
    if version not in PRESETS:
        raise ValueError(f"version = {version!r} is invalid; valid: one of {sorted(PRESETS)}")
    tasks = PRESETS[version]
    if name not in tasks:
        raise ValueError(f"task {name!r} has no {version} preset; valid: {sorted(tasks)}")
    return tasks[name]


# Constructor arguments -> TaskConfig fields. Each converter takes (value, argument name, the
# preset's value) and returns the field's new value (None: the preset's, but for the optional
# features, where it is off); TaskConfig.__post_init__ checks the rest.
def _degrees(lo: float, hi: float, *, low_open: bool = False) -> Callable[..., float]:
    def convert(value: Any, name: str, preset: float) -> float:
        if value is None:
            return preset
        return number(value, name, lo, hi, low_open=low_open, unit="deg") * DEG

    return convert


def _degree_pair(value: Any, name: str, preset: tuple[float, float]) -> tuple[float, float]:
    if value is None:
        return preset
    lo, hi = number_pair(value, name, -180.0, 180.0, unit="deg")
    return lo * DEG, hi * DEG


def _as_is(value: Any, _name: str, preset: Any) -> Any:
    return preset if value is None else value


def _section(cls: type, optional: bool) -> Callable[..., Any]:
    """A converter for a settings dataclass: an instance is taken as is, a mapping changes
    those fields of the preset's value (of ``cls()`` when the preset has none). Optional
    features also take True (``cls()``), and False or None (off)."""

    def convert(value: Any, name: str, preset: Any) -> Any:
        if value is None:
            return None if optional else preset
        if isinstance(value, cls):
            return value
        if optional and isinstance(value, bool):
            return cls() if value else None
        if isinstance(value, Mapping):
            names = {f.name for f in dataclasses.fields(cls)}
            unknown = sorted(set(value) - names)
            if unknown:
                raise ValueError(f"{name}: unknown field(s) {unknown}; valid: {sorted(names)}")
            return replace(preset if preset is not None else cls(), **value)
        valid = f"a {cls.__name__} or a mapping of its fields"
        raise TypeError(
            f"{name} = {value!r} is invalid; valid: {valid}"
            + (", True or False" if optional else "")
        )

    return convert


#: Constructor argument -> (TaskConfig field, converter).
ARGUMENTS: Mapping[str, tuple[str, Callable[..., Any]]] = MappingProxyType(
    {
        "control_hz": ("control_hz", _as_is),
        "episode_seconds": ("episode_seconds", _as_is),
        "pitch_ref_deg": ("pitch_ref", _degrees(-180.0, 180.0)),
        "pitch_ref_range_deg": ("pitch_ref_range", _degree_pair),
        "roll_ref_deg": ("roll_ref", _degrees(-90.0, 90.0)),
        "pitch_error_limit_deg": ("pitch_error_limit", _degrees(0.0, 180.0, low_open=True)),
        "roll_limit_deg": ("roll_limit", _degrees(0.0, 180.0, low_open=True)),
        "position_box": ("position_box", _as_is),
        "start": ("start", _as_is),
        "longitudinal": ("longitudinal", _as_is),
        "initial_noise": ("initial", _section(InitialStateNoise, optional=False)),
        "reward_weights": ("reward", _section(RewardWeights, optional=False)),
        "sensor_noise": ("sensor_noise", _section(SensorNoise, optional=True)),
        "domain_randomization": (
            "domain_randomization",
            _section(DomainRandomization, optional=True),
        ),
        "reference_steps": ("reference_steps", _section(ReferenceSteps, optional=True)),
        "gusts": ("gusts", _section(GustModel, optional=True)),
    }
)


def configure(preset: TaskConfig, **arguments: Any) -> TaskConfig:
    """``preset`` with the env constructor's task arguments applied (see
    :class:`~aerobat_gym.envs.base.AerobatEnv`, Arguments).

    An argument left out, or given as None, keeps the preset's value, except for the optional
    features (``sensor_noise``, ``domain_randomization``, ``reference_steps``, ``gusts``),
    where None switches the feature off, as False does.

    Raises:
        TypeError: an unknown argument, or a value of the wrong kind.
        ValueError: a value outside its valid range (the message names both).
    """
    unknown = sorted(set(arguments) - set(ARGUMENTS))
    if unknown:
        raise TypeError(f"unknown argument(s) {unknown}; valid: {sorted(ARGUMENTS)}")
    changes: dict[str, Any] = {}
    for name, value in arguments.items():
        field_name, convert = ARGUMENTS[name]
        changes[field_name] = convert(value, name, getattr(preset, field_name))
    return replace(preset, **changes)
