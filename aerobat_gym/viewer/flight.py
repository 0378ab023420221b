"""A flight recorded for the viewer: the renderer's pose at every control step of an episode.

A :class:`Flight` holds the same quantities the ``rgb_array`` frames draw
(:meth:`~aerobat_gym.envs.core.AerobatBatch.pose`), stacked over time, so the viewer can play
it back at any speed and seek anywhere; it saves to and loads from one ``.npz`` file of plain
arrays (no pickle).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from aerobat_gym.params import AerobatParams

#: The per-step arrays of a flight and the trailing shape of each (T leading).
POSE_SHAPES: dict[str, tuple[int, ...]] = {
    "time": (),
    "R": (3, 3),
    "position": (3,),
    "velocity": (3,),
    "crank": (),
    "fdc": (8,),
    "wing_angles": (4,),
    "feather_angles": (4,),
    "pitch": (),
    "pitch_ref": (),
    "roll": (),
    "wind": (3,),
}
_PRESETS = ("paper_2021", "as_built")


@dataclass(frozen=True)
class Flight:
    """One robot's episode, a pose per control step.

    Attributes:
        env_id: the task flown.
        policy: what flew it (a label).
        seed: the episode's reset seed.
        preset: the model's :class:`~aerobat_gym.params.AerobatParams` preset, "paper_2021"
            or "as_built".
        control_hz: the control rate, Hz (the recorded steps are 1 / control_hz apart).
        ended: why the episode ended ("time limit", or the env's termination reason).
        time: (T,) s. R: (T, 3, 3) body to world. position, velocity: (T, 3) world, m, m/s.
        crank: (T,) rad. fdc: (T, 8) m. wing_angles, feather_angles: (T, 4) rad.
        pitch, pitch_ref, roll: (T,) rad. wind: (T, 3) world, m/s.
    """

    env_id: str
    policy: str
    seed: int
    preset: str
    control_hz: float
    ended: str
    time: np.ndarray
    R: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    crank: np.ndarray
    fdc: np.ndarray
    wing_angles: np.ndarray
    feather_angles: np.ndarray
    pitch: np.ndarray
    pitch_ref: np.ndarray
    roll: np.ndarray
    wind: np.ndarray

    def __post_init__(self) -> None:
        if self.preset not in _PRESETS:
            raise ValueError(f"preset = {self.preset!r}; valid: {', '.join(_PRESETS)}")
        n = len(self.time)
        if n < 1:
            raise ValueError("a flight needs at least one recorded step, got 0")
        for name, shape in POSE_SHAPES.items():
            a = getattr(self, name)
            if a.shape != (n, *shape):
                raise ValueError(f"{name} has shape {a.shape}; valid: {(n, *shape)}")

    def __len__(self) -> int:
        return len(self.time)

    @property
    def params(self) -> AerobatParams:
        """The model flown (its preset)."""
        return getattr(AerobatParams, self.preset)()

    def pose(self, k: int) -> dict[str, Any]:
        """Step k's pose, the dict :meth:`AerobatRenderer.draw` takes."""
        if not -len(self) <= k < len(self):
            raise IndexError(f"step {k} out of range; valid: 0 to {len(self) - 1}")
        out: dict[str, Any] = {}
        for name, shape in POSE_SHAPES.items():
            v = getattr(self, name)[k]
            out[name] = float(v) if shape == () else np.array(v)
        return out

    def save(self, path: str | Path) -> Path:
        """Write the flight to ``path`` (.npz of plain arrays); returns the path."""
        path = Path(path)
        meta = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in POSE_SHAPES}
        arrays: dict[str, Any] = {name: getattr(self, name) for name in POSE_SHAPES}
        arrays.update({k: np.asarray(v) for k, v in meta.items()})
        np.savez_compressed(path, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Flight:
        """A flight written by :meth:`save` (read without pickle)."""
        with np.load(Path(path), allow_pickle=False) as z:
            missing = [f.name for f in fields(cls) if f.name not in z.files]
            if missing:
                raise ValueError(f"{path} is not a recorded flight: it lacks {missing}")
            kw: dict[str, Any] = {name: np.asarray(z[name], dtype=float) for name in POSE_SHAPES}
            for name, kind in (("env_id", str), ("policy", str), ("preset", str),
                               ("ended", str), ("seed", int), ("control_hz", float)):  # fmt: skip
                kw[name] = kind(z[name][()])
        return cls(**kw)


def record_flight(env, policy, seed: int, policy_label: str, preset: str) -> Flight:
    """Fly one episode of ``env`` with ``policy`` and record its pose at every control step.

    Args:
        env: a (possibly wrapped) single Aerobat env made with the model of ``preset``; it is
            reset with ``seed`` and stepped until it terminates or truncates.
        policy: an object with SB3's ``predict(obs, state, deterministic=True)`` signature
            (:class:`agents.baseline.BaselinePolicy`, a trained run).
        seed: the reset seed, an integer >= 0.
        policy_label, preset: recorded as they are (see :class:`Flight`).
    """
    base = env.unwrapped
    obs, _ = env.reset(seed=seed)
    poses = [base._batch.pose(0)]
    ended = "time limit"
    state = None  # a policy's memory of the episode (a trained run's frame stack)
    while True:
        action, state = policy.predict(obs, state=state, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        poses.append(base._batch.pose(0))
        if terminated or truncated:
            if terminated:
                ended = str(info.get("termination_reason") or "terminated")
            break
    arrays = {
        name: np.array([np.asarray(p[name], dtype=float) for p in poses]) for name in POSE_SHAPES
    }
    return Flight(
        env_id=str(env.spec.id if env.spec is not None else type(base).__name__),
        policy=policy_label,
        seed=int(seed),
        preset=preset,
        control_hz=float(base.task.control_hz),
        ended=ended,
        **arrays,
    )
