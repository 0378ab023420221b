"""Frame stacking: a policy that sees its last N observations, as rl-zoo3 stacks them.

A hyperparameter block's ``frame_stack: N`` (an integer in [1, :data:`MAX_FRAME_STACK`]; absent
or 1: no stacking) wraps the training and the evaluation VecEnvs in SB3's
``VecFrameStack(venv, N)`` *outside* ``VecNormalize``, the order of rl-zoo3's
``ExperimentManager.create_envs``. So each observation is normalized on its own, with the
statistics of one observation (``vecnormalize.npz`` holds (obs_dim,) arrays, as the zoo's
``vecnormalize.pkl`` does), and the last N normalized observations are then concatenated,
oldest first, into the policy's (N * obs_dim,) input. After a reset the N - 1 older frames are
zeros (in normalized units), as ``VecFrameStack`` fills them.

:func:`push_frame` does the same for one episode stepped outside a VecEnv (``evaluate.py``, the
viewer): the stack travels as the policy's ``state`` of SB3's
``predict(obs, state, episode_start, deterministic)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

#: most frames in a stack: at 50 Hz control and 10 Hz flapping, 2 s or 20 wingbeats (the
#: policy's input layer grows with it)
MAX_FRAME_STACK = 100


def frame_stack(hp: Mapping[str, Any]) -> int:
    """N of a (validated) hyperparameter block: its ``frame_stack``, 1 when absent."""
    return int(hp.get("frame_stack", 1))


def stack_frames(venv: Any, n: int) -> Any:
    """``VecFrameStack(venv, n)``, or ``venv`` itself for n = 1 (nothing to stack)."""
    if n == 1:
        return venv
    from stable_baselines3.common.vec_env import VecFrameStack

    return VecFrameStack(venv, n)


def stacked_space(space: Any, n: int) -> Any:
    """The observation space of ``VecFrameStack(venv, n)`` over a VecEnv of ``space``: a Box
    of shape (obs_dim,) becomes one of (n * obs_dim,), its bounds as SB3 repeats them
    (``np.repeat``, element by element, so they do not line up with the frames, which are
    concatenated whole; an MLP policy never reads them, and SB3 checks only the shape when a
    model is loaded); ``space`` itself for n = 1."""
    if n == 1:
        return space
    from stable_baselines3.common.vec_env.stacked_observations import StackedObservations

    return StackedObservations(1, n, space).stacked_observation_space


def push_frame(
    stack: np.ndarray | None, frame: np.ndarray, n: int, episode_start: Any = None
) -> np.ndarray:
    """The stack after ``frame``: the oldest frame dropped, ``frame`` appended last, exactly as
    ``VecFrameStack`` updates its stack.

    Args:
        stack: (..., n * obs_dim) the previous stack, or None at an episode's first step
            (all zeros, as after ``VecFrameStack.reset``).
        frame: (..., obs_dim) the observation now, already normalized.
        n: frames in the stack.
        episode_start: optional (...,) booleans: rows whose episode starts with ``frame``
            (their old frames are zeroed first).

    Returns:
        (..., n * obs_dim) a new array of ``frame``'s dtype (``stack`` is left as it was).

    Raises:
        ValueError: ``stack`` does not hold n frames of ``frame``'s shape.
    """
    frame = np.asarray(frame)
    dim = frame.shape[-1]
    shape = (*frame.shape[:-1], n * dim)
    if stack is None:
        old = np.zeros(shape, dtype=frame.dtype)
    else:
        old = np.array(stack, dtype=frame.dtype)
        if old.shape != shape:
            raise ValueError(
                f"a stack of shape {old.shape} cannot take observations of shape "
                f"{frame.shape}; valid: {shape} ({n} frames)"
            )
    if episode_start is not None:
        old[np.asarray(episode_start, dtype=bool)] = 0
    return np.concatenate([old[..., dim:], frame], axis=-1)
