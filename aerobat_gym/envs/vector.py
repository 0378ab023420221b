"""Gymnasium vector envs of the Aerobat tasks, backed by ONE batched Simulator.

``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` builds these. Row i
behaves exactly like a single env made with the same arguments (and wrapped in the registered
``TimeLimit``) and seeded with ``seed + i``; the batch advances in one compiled call, threaded
over robots (``Simulator(parallel=...)``).

Semantics follow Gymnasium 1.x's :class:`~gymnasium.vector.SyncVectorEnv`:

* ``reset(seed=int)`` seeds row i with ``seed + i``; a list gives one seed per row; None keeps
  each row's generator (a fresh random one the first time). ``options={"reset_mask": mask}``
  resets only the masked rows.
* Autoreset ``NEXT_STEP`` (default, ``metadata["autoreset_mode"]``): the step after a row
  terminated or truncated, that row is reset instead of stepped; its action is ignored and it
  returns the reset observation, reward 0, terminated = truncated = False and the reset info.
  ``SAME_STEP`` (``autoreset_mode=...``) resets in the same call and puts the last observation
  and info in ``info["final_obs"]`` and ``info["final_info"]``.
* Truncation after ``max_episode_steps`` (``make_vec`` passes the registered one).
* ``info`` is a dict of arrays with ``_key`` masks, built as ``VectorEnv._add_info`` would
  from the single envs' infos.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from aerobat_gym.envs.base import (
    AerobatEnv,
    AttitudeHoldEnv,
    GustRejectionEnv,
    PitchHoldEnv,
    PitchTrackEnv,
    _render_size,
    _reset_options,
    _seed,
)
from aerobat_gym.envs.core import AerobatBatch

if TYPE_CHECKING:
    from aerobat_gym.envs.rendering import AerobatRenderer


def _add(infos: dict[str, Any], part: dict[str, np.ndarray], rows: np.ndarray, n: int) -> None:
    """Merge batched info arrays over ``rows`` into vector infos, as ``_add_info`` does for
    single-env infos of Python floats, ints, bools, strings and arrays."""
    if len(rows) == 0:
        return
    for key, values in part.items():
        if key not in infos:
            if values.dtype == object:
                infos[key] = np.full(n, None, dtype=object)
            else:
                infos[key] = np.zeros((n, *values.shape[1:]), dtype=values.dtype)
            infos[f"_{key}"] = np.zeros(n, dtype=np.bool_)
        infos[key][rows] = values
        infos[f"_{key}"][rows] = True


class AerobatVectorEnv(VectorEnv):
    """N Aerobat episodes of one task on one batched simulator (see the module docstring).

    Args:
        num_envs: N.
        max_episode_steps: time limit in steps (default: the task's episode length).
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP``.
        render_mode: None or "rgb_array" (``render()`` returns one frame per row).
        render_size: (width, height) of frames, pixels.
        parallel: thread the batch (Simulator default: N >= 8).
        **task_kwargs: the single env's arguments (:class:`~aerobat_gym.envs.base.AerobatEnv`).
    """

    single_env_class: ClassVar[type[AerobatEnv]] = AerobatEnv
    metadata: dict[str, Any] = {  # noqa: RUF012 (Gymnasium's instance attribute)
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": 50,
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 480),
        parallel: bool | None = None,
        **task_kwargs: Any,
    ) -> None:
        task, params, model = self.single_env_class.build_task(**task_kwargs)
        self.num_envs = int(num_envs)
        self.task = task
        #: The model the rows run (:func:`~aerobat_gym.envs.base.resolve_model`).
        self.model = model
        self._batch = AerobatBatch(task, num_robots=self.num_envs, params=params, parallel=parallel)
        b = self._batch
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(b.num_refs,), dtype=np.float32)
        self.single_observation_space = spaces.Box(b.obs_low, b.obs_high, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.max_episode_steps = int(max_episode_steps or task.max_episode_steps)
        mode = AutoresetMode(autoreset_mode)
        if mode == AutoresetMode.DISABLED:
            raise ValueError("autoreset_mode DISABLED is not supported; use NEXT_STEP or SAME_STEP")
        self.autoreset_mode = mode
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}; valid: ['rgb_array'] or None")
        self.render_mode = render_mode
        self.render_size = _render_size(render_size)
        self.metadata = {
            **type(self).metadata,
            "autoreset_mode": mode,
            "render_fps": task.control_hz,
        }
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._obs = np.zeros((self.num_envs, len(b.obs_names)), dtype=np.float32)
        self._renderer: AerobatRenderer | None = None
        self._needs_reset = True

    @property
    def control_dt(self) -> float:
        """Control period, s."""
        return self._batch.control_dt

    @property
    def sim(self):
        """The underlying batched :class:`~aerobat_gym.physics.Simulator`, for analysis."""
        return self._batch.sim

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [_seed(s) for s in seed]
            if len(seeds) != n:
                raise ValueError(f"seed list must have length num_envs = {n}, got {len(seeds)}")
        else:
            first = _seed(seed)
            assert first is not None
            seeds = [first + i for i in range(n)]
        options = dict(_reset_options(options) or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            rows = np.arange(n)
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a ({n},) bool array with a True")
            rows = np.flatnonzero(mask)
        for i in rows:
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
        obs, part = self._batch.reset_rows(rows, [self._rngs[i] for i in rows], options)
        self._obs[rows] = obs
        self._autoreset[rows] = False
        self._needs_reset = False
        infos: dict[str, Any] = {}
        _add(infos, part, rows, n)
        return self._obs.copy(), infos

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        next_step = self.autoreset_mode == AutoresetMode.NEXT_STEP
        resetting = self._autoreset.copy() if next_step else np.zeros(n, dtype=np.bool_)
        active = ~resetting
        obs, reward, terminated = self._batch.step(actions, active, self._rngs)
        part = self._batch.info()
        truncated = active & (self._batch.steps >= self.max_episode_steps)
        terminated = terminated & active
        reward = np.where(active, reward, 0.0)
        infos: dict[str, Any] = {}
        stepped = np.flatnonzero(active)
        if next_step:
            _add(infos, {k: v[stepped] for k, v in part.items()}, stepped, n)
            rows = np.flatnonzero(resetting)
        else:
            rows = np.flatnonzero(terminated | truncated)
            keep = np.flatnonzero(~(terminated | truncated))
            _add(infos, {k: v[keep] for k, v in part.items()}, keep, n)
            if len(rows):
                final_obs = np.full(n, None, dtype=object)
                for i in rows:
                    final_obs[i] = obs[i].copy()
                final_info: dict[str, Any] = {}
                _add(final_info, {k: v[rows] for k, v in part.items()}, rows, n)
                done = np.zeros(n, dtype=np.bool_)
                done[rows] = True
                infos.update(
                    {
                        "final_obs": final_obs,
                        "_final_obs": done.copy(),
                        "final_info": final_info,
                        "_final_info": done.copy(),
                    }
                )
        self._obs[:] = obs
        if len(rows):
            robs, rpart = self._batch.reset_rows(rows, [self._rngs[i] for i in rows])
            self._obs[rows] = robs
            _add(infos, rpart, rows, n)
        self._autoreset = (terminated | truncated) if next_step else np.zeros(n, dtype=np.bool_)
        return self._obs.copy(), reward, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from aerobat_gym.envs.rendering import AerobatRenderer

            self._renderer = AerobatRenderer(
                self._batch.params, "rgb_array", self.render_size, self.task.control_hz
            )
        frames = [self._renderer.draw(self._batch.pose(i), row=i) for i in range(self.num_envs)]
        return tuple(f for f in frames if f is not None)  # "rgb_array" draws every one

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state


class PitchHoldVectorEnv(AerobatVectorEnv):
    """Vector ``Aerobat/PitchHold-v1`` (see :class:`~aerobat_gym.envs.base.PitchHoldEnv`)."""

    single_env_class = PitchHoldEnv


class PitchTrackVectorEnv(AerobatVectorEnv):
    """Vector ``Aerobat/PitchTrack-v1`` (see :class:`~aerobat_gym.envs.base.PitchTrackEnv`)."""

    single_env_class = PitchTrackEnv


class GustRejectionVectorEnv(AerobatVectorEnv):
    """Vector ``Aerobat/GustRejection-v1`` (see
    :class:`~aerobat_gym.envs.base.GustRejectionEnv`)."""

    single_env_class = GustRejectionEnv


class AttitudeHoldVectorEnv(AerobatVectorEnv):
    """Vector ``Aerobat/AttitudeHold-v1`` (see
    :class:`~aerobat_gym.envs.base.AttitudeHoldEnv`)."""

    single_env_class = AttitudeHoldEnv
