"""Gymnasium envs of the Aerobat: the documented base env and its four registered tasks.

Each env is a batch of one of :class:`~aerobat_gym.envs.core.AerobatBatch`, so a vector env
(:mod:`aerobat_gym.envs.vector`) of N rows reproduces N of these seeded alike.
"""

from __future__ import annotations

import math
import numbers
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from aerobat_gym.envs.config import TaskConfig, number
from aerobat_gym.envs.core import AerobatBatch, TaskArrays
from aerobat_gym.envs.tasks import TASKS, configure, preset_of
from aerobat_gym.params import AerobatParams, model_name, model_params
from aerobat_gym.physics.simulator import NamedArrays

if TYPE_CHECKING:  # matplotlib and viser load only when a frame is drawn
    from aerobat_gym.envs.browser import LiveView
    from aerobat_gym.envs.rendering import AerobatRenderer

#: Largest frame side, pixels.
MAX_RENDER_SIDE = 8192

#: The model (a key of :data:`aerobat_gym.params.MODELS`) of an env built without ``model``
#: or ``params``: the v1 tasks' robot, ``AerobatParams.paper_2021()``. The registered ids name
#: their own (``aerobat_gym.ENV_IDS``: v1 ``"paper_2021"``, v2 ``"as_built"``).
DEFAULT_MODEL = "paper_2021"


def resolve_model(model: Any, params: Any) -> tuple[str, AerobatParams]:
    """(name, parameters) of the model an env runs: ``params`` if given (named after the model
    it equals, else :data:`~aerobat_gym.params.CUSTOM_MODEL`), else the named ``model`` (default
    :data:`DEFAULT_MODEL`).

    Raises:
        TypeError: ``params`` is not an :class:`~aerobat_gym.params.AerobatParams`.
        ValueError: ``model`` is not a key of :data:`~aerobat_gym.params.MODELS` (the
            message names the valid ones).
    """
    named = model_params(DEFAULT_MODEL if model is None else model)
    if params is None:
        return (DEFAULT_MODEL if model is None else model), named
    if not isinstance(params, AerobatParams):
        raise TypeError(f"params must be an AerobatParams, got {type(params).__name__}")
    if params == named:
        return (DEFAULT_MODEL if model is None else model), params
    return model_name(params), params


class NamedData(NamedTuple):
    """Named views of an env's arrays (:attr:`AerobatEnv.named`)."""

    physics: NamedArrays  # the simulator's state, step constants, masses, geometry
    task: TaskArrays  # task constants, task state, counters, last info, terms, observation


def _render_size(value: Any) -> tuple[int, int]:
    """``render_size`` as (width, height) integers in [1, MAX_RENDER_SIDE] pixels.

    Raises:
        ValueError: naming the value and the valid range.
    """
    ok = isinstance(value, (tuple, list, np.ndarray)) and len(value) == 2
    ok = ok and all(isinstance(v, numbers.Integral) and not isinstance(v, bool) for v in value)
    if not (ok and all(1 <= v <= MAX_RENDER_SIDE for v in value)):
        raise ValueError(
            f"render_size = {value!r} is invalid; valid: (width, height), integers in "
            f"[1, {MAX_RENDER_SIDE}] pixels"
        )
    return int(value[0]), int(value[1])


def _seed(seed: Any) -> int | None:
    """A reset seed as a Python int: None, or an integer >= 0 (numpy integers too, as the
    vector env takes them; a bool is not a seed).

    Raises:
        TypeError, ValueError: naming the value and what is valid.
    """
    if seed is None:
        return None
    if not isinstance(seed, numbers.Integral) or isinstance(seed, (bool, np.bool_)):
        raise TypeError(f"seed = {seed!r} is invalid; valid: None or an integer >= 0")
    if seed < 0:
        raise ValueError(f"seed = {seed!r} is invalid; valid: None or an integer >= 0")
    return int(seed)


def _reset_options(options: dict[str, Any] | None) -> dict[str, Any] | None:
    """Reset options with ``pitch_ref`` checked and made a float (the rest the batch checks).

    Raises:
        ValueError: a pitch reference that is not a number in [-pi, pi] rad.
    """
    if not options or "pitch_ref" not in options:
        return options
    ref = number(options["pitch_ref"], "options['pitch_ref']", -math.pi, math.pi, unit="rad")
    return {**options, "pitch_ref": ref}


def _py(v: Any) -> Any:
    """One row of a batched info array as a plain Python value (arrays stay arrays)."""
    if isinstance(v, np.ndarray):
        return v.copy()
    if isinstance(v, np.generic):
        return v.item()
    return v


class AerobatEnv(gym.Env):
    """Aerobat, Northeastern's bat robot, holding a pitch reference with its four FDCs.

    The base env; as is, it is ``Aerobat/PitchHold-v1`` (see :class:`PitchHoldEnv`).

    ## Description
    The simulator of docs/model.md (kinetic-sculpture linkage, body on SO(3) with the massed
    wings on the linkage, blade-element aerodynamics, gravity; calibrated balance,
    docs/calibration.md) flaps
    at 10 Hz in free flight, as in the paper (Sihite et al., SPIE 2021). Every control step
    (default 50 Hz) the agent sets the references of the feedback-driven components (FDCs,
    paper eq. 7), which change the size of the wings' lift and so, with the CoM 22 mm behind
    the wing line, the pitch moment. The goal is the paper's eq. (9): pitch at its reference,
    small angular momentum and body velocity. Holding a nose-up pitch means flying backward and
    sinking in this model (about 10 and 5.5 m/s at 33 deg, docs/flight_physics.md).

    ## Action Space
    ``Box(-1, 1, (4,), float32)`` (``(8,)`` in per-wing mode: left wing then right). Each
    component maps affinely onto its FDC's verified box ``[fdc_min, fdc_max]``
    (``AerobatParams.fdc_min/fdc_max``): l_ref = mid + a * half_range, held for the step.

    | index | FDC | -1 | +1 |
    |---|---|---|---|
    | 0 | L3b (humerus) | 6.37 mm | 20.13 mm |
    | 1 | L3c (humerus) | 5.85 mm | 9.00 mm |
    | 2 | L5a (rocker) | 10.90 mm | 18.42 mm |
    | 3 | L5b (rocker) | 9.75 mm | 11.66 mm |

    Values outside [-1, 1] are clipped and counted (info ``action_clipped``, per episode
    ``action_clipped_total``). NaN or inf raises ``ValueError`` naming the component.

    ## Observation Space
    ``Box(float32)`` of 20 values (26 in AttitudeHold), finite bounds, clipped into them:

    | index | observation | unit / scale | bounds |
    |---|---|---|---|
    | 0-2 | body z axis in world (R_world_body[:, 2]) | 1 | [-1, 1] |
    | 3-5 | body x axis in world (R_world_body[:, 0]) | 1 | [-1, 1] |
    | 6-8 | omega_body | / 10 rad/s | [-20, 20] (divergence at 200 rad/s) |
    | 9-11 | body CoM velocity, body coordinates | / 2 m/s | [-25, 25] |
    | 12-13 | sin, cos of the crank angle theta1 | 1 | [-1, 1] |
    | 14-17 | FDC lengths (left wing; 8 in per-wing mode) | 2 (l - mid) / range | [-1, 1] |
    | 18 | pitch reference | rad | [-pi, pi] |
    | 19 | pitch error theta_ref - theta, wrapped to (-pi, pi] | rad | [-pi, pi] |
    | (+2) | roll reference, roll error (AttitudeHold) | rad | [-pi, pi] |

    With ``sensor_noise`` the attitude (a small body-frame rotation), rates, velocity, crank
    angle and FDC lengths are measured with Gaussian noise (the error uses the noisy pitch);
    reward and termination always use the true state.

    ## Rewards
    Minus the paper's eq. (9) integrand, sampled at the end of each control step and times
    dt_control (``info`` holds each term; they sum to the reward exactly):

    - ``reward_angular_momentum`` = -w1 |Pi|^2 dt, Pi the total angular momentum about the CoM
    - ``reward_velocity`` = -w2 |v_B|^2 dt, v_B the body CoM velocity
    - ``reward_pitch`` = -w3 (theta_ref - theta)^2 dt, the error wrapped to (-pi, pi] (theta is
      the unfolded pitch, :func:`~aerobat_gym.physics.so3.pitch_of`)
    - ``reward_roll`` = -w3 (phi_ref - phi)^2 dt (AttitudeHold only)
    - ``reward_action_rate`` = -w_a mean((a_t - a_{t-1})^2) dt
    - ``reward_termination`` = -w3 limit^2 (T_episode - t) on termination, else 0: the attitude
      cost at the termination limit for the rest of the episode, so failing never pays
      (limit^2 = pitch limit^2, plus roll limit^2 in AttitudeHold)

    Defaults (``RewardWeights``, the reproduction's eq. 9 scales
    ``PitchControlParams.eq9_scales``):
    w1 = 2.5e5 (kg m^2/s)^-2 s^-1, w2 = 0.01 (m/s)^-2 s^-1, w3 = 3283 rad^-2 s^-1,
    w_a = 0.1 s^-1: each eq. (9) term is 1 per second at |Pi| = 2 mN m s, |v_B| = 10 m/s,
    |error| = 1 deg. The pitch term dominates: the speeds that come with a nose-up pitch are
    not the agent's to avoid.

    ## Starting State
    CoM at the origin; pitch = reference +- 10 deg, roll +- 5 deg, yaw +- 180 deg, body rates
    +- 0.5 rad/s and velocity +- 0.2 m/s per axis (uniform), crank phase uniform, crank at
    10 Hz; FDCs at rest at the zero-path lengths ``params.pitch_control.l_ref_zp``; massed
    wings on the linkage. All drawn from ``self.np_random``. With ``domain_randomization`` the
    parameters are drawn first (see :class:`~aerobat_gym.envs.config.DomainRandomization`).

    ## Episode End
    Terminated (``info["termination_reason"]``) when:

    1. the simulator diverges (``"diverged: <Simulator.status_reason>"``: body rate over
       200 rad/s, speed over 50 m/s, linkage failure, non-finite state);
    2. ``"pitch_error"``: |theta_ref - theta| > 90 deg (``pitch_error_limit_deg``): the body
       swings by about 17 deg within every wingbeat in the paper's limit cycle and by more in a
       transient (the wings are half its mass, 22 mm off its CoM), so a tighter limit on the
       instantaneous pitch would end episodes that are going well;
    3. ``"flipped"``: |bank| > 60 deg (``roll_limit_deg``; bank = asin(R[2, 1]), the wing
       axis' elevation, which unlike the Euler roll is continuous through a vertical body): the
       robot rolled over (AttitudeHold: ``"roll_error"``, |phi_ref - phi| > 45 deg, phi the bank);
    4. ``"position_box"``: the CoM leaves [-300, 300] m on any axis (the robot travels up to
       about 12 m/s, so this only catches runaways; there is no ground in the model).

    Truncated only by the registered time limit (``max_episode_steps`` = episode_seconds x
    control_hz: 250 steps = 5 s here). The env itself never truncates: if you change
    ``episode_seconds`` or ``control_hz``, pass ``max_episode_steps=env.max_episode_steps``
    to ``gym.make`` too.

    ## Arguments
    - ``render_mode``: None, "rgb_array" ((480, 480, 3) uint8 frames) or "human" (the flight
      at real time: with viser, the ``viewer`` extra, live in a browser, a server on loopback
      started at the first ``reset`` or ``render`` that prints its URL, no display needed;
      without viser in a pyplot window; refused with the reason, a ``RuntimeError``, where
      neither works: no viser and no ``DISPLAY``/``WAYLAND_DISPLAY`` or a non-interactive
      matplotlib backend).
    - ``viewer_port``: the human-mode server's port, 0 to 65535 (0: any free port; default
      the ``AEROBAT_VIEWER_PORT`` environment variable, else 0).
    - ``render_size``: (width, height) of frames, pixels.
    - ``control_hz`` (50): control rate, (0, 1e4] Hz; 1 / control_hz must be a multiple of
      the physics dt (``AerobatParams.dt``: 2.5 ms with the default rigid coupling).
    - ``episode_seconds``: episode length, (0, 86400] s (sets the termination charge and the
      time limit).
    - ``pitch_ref_deg``: fixed reference in [-180, 180] (default 33, the paper's,
      ``PitchControlParams.pitch_ref``).
    - ``pitch_ref_range_deg``: (lo, hi) range of random references inside [-180, 180]
      (default (30, 60), ``PitchControlParams.pitch_ref_range``).
    - ``roll_ref_deg`` (0): roll (bank) reference in [-90, 90].
    - ``pitch_error_limit_deg`` (90), ``roll_limit_deg`` (60; 45 in AttitudeHold): in (0, 180].
    - ``position_box``: ((x, y, z) low, (x, y, z) high), m.
    - ``initial_noise``: :class:`~aerobat_gym.physics.InitialStateNoise`, or a mapping of
      the fields to change in the task's spread (``{"pitch": 0.0}``; radians, rad/s, m/s).
    - ``sensor_noise``: True, :class:`~aerobat_gym.envs.config.SensorNoise` or mapping.
    - ``domain_randomization``: True, :class:`~aerobat_gym.envs.config.DomainRandomization`
      or mapping.
    - ``reward_weights``: :class:`~aerobat_gym.envs.config.RewardWeights` or mapping.
    - ``reference_steps``, ``gusts``: task features (see the task classes); gusts may not be
      shorter than the control period.
    - ``model``: the named model (:data:`aerobat_gym.params.MODELS`): ``"paper_2021"`` (the
      default of the classes and the v1 ids, :meth:`~aerobat_gym.params.AerobatParams.paper_2021`)
      or ``"as_built"`` (the v2 ids, :meth:`~aerobat_gym.params.AerobatParams.as_built`, the
      parameters' defaults); anything else is a ``ValueError`` naming the valid ones.
    - ``params``: :class:`~aerobat_gym.params.AerobatParams` of the model; given, it replaces
      ``model``'s (``gym.make("Aerobat/PitchHold-v2", params=AerobatParams.paper_2021())`` runs
      the v2 task on the v1 robot). ``env.unwrapped.model`` names the model run: the named
      model's name, or ``"custom"`` for parameters that are none of them.

    Numbers are numbers: a bool or a string is refused, as is a value outside its range
    (``ValueError`` or ``TypeError`` naming the argument, the value and the valid range). An
    argument left out or None takes the task's value (:mod:`aerobat_gym.envs.tasks`); for
    ``sensor_noise``, ``domain_randomization``, ``reference_steps`` and ``gusts`` None and
    False switch the feature off.

    Reset ``seed``: None or an integer >= 0 (numpy integers too). Reset ``options``:
    ``{"pitch_ref": rad}`` fixes the (initial) pitch reference, a number in [-pi, pi].

    ## Version History
    - v2: the robot as built (``model="as_built"``, the parameters' defaults: plates behind
      the bones, passive feathering, inflow, body drag, micro-servo FDCs), with the as-built
      calibration's balance, feathering stiffness, zero path and gains
      (docs/calibration_as_built.md); the v2 presets (``version="v2"``,
      :data:`~aerobat_gym.envs.tasks.PRESETS`): starting in flight, the pitch tasks in the
      plane of symmetry (``longitudinal``), PitchTrack's references 24-36 deg,
      GustRejection's gusts 0.5-1.5 m/s; otherwise as v1 (reference, limits, rewards,
      episode length).
    - v1: the fixed flight physics (normal-force aerodynamics, calibrated balance, rigid
      coupling, unfolded pitch) on the paper's robot (``model="paper_2021"``): reference 33 deg
      (the paper's), eq. (9) scales of the reproduction, position box +-300 m.
    - v0: the first model, which somersaulted open loop (reference 70 deg); removed.
    """

    # Gymnasium declares metadata an instance attribute; each env sets its own render_fps
    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"], "render_fps": 50}  # noqa: RUF012
    #: The task of this class (:mod:`aerobat_gym.envs.tasks`); constructor arguments change it.
    preset: ClassVar[TaskConfig] = TASKS["PitchHold"]

    def __init__(
        self,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 480),
        viewer_port: int | None = None,
        **task_kwargs: Any,
    ) -> None:
        task, params, model = self.build_task(**task_kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode = {render_mode!r}; valid: {self.metadata['render_modes']} or None"
            )
        self.render_size = _render_size(render_size)
        # "browser", "window" or None (not human mode): decided, and refused, now rather than
        # draw nothing at every step
        self._human: str | None = None
        self._viewer_port = 0
        if viewer_port is not None or render_mode == "human":
            from aerobat_gym.envs.browser import check_port, default_port

            if viewer_port is not None:
                self._viewer_port = check_port(viewer_port)
            elif render_mode == "human":
                self._viewer_port = default_port()
        if render_mode == "human":
            from aerobat_gym.envs.rendering import human_backend

            self._human = human_backend()
        self.task = task
        #: The model this env runs (:func:`resolve_model`): ``"paper_2021"``, ``"as_built"`` or
        #: ``"custom"``.
        self.model = model
        self._batch = AerobatBatch(task, num_robots=1, params=params, parallel=False)
        b = self._batch
        self.action_space = spaces.Box(-1.0, 1.0, shape=(b.num_refs,), dtype=np.float32)
        self.observation_space = spaces.Box(b.obs_low, b.obs_high, dtype=np.float32)
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": task.control_hz}
        self._renderer: AerobatRenderer | LiveView | None = None
        self._needs_reset = True
        self._active = np.ones(1, dtype=np.bool_)

    @classmethod
    def build_task(
        cls,
        *,
        model: str | None = None,
        params: AerobatParams | None = None,
        version: str = "v1",
        **task_kwargs: Any,
    ) -> tuple[TaskConfig, AerobatParams, str]:
        """The :class:`TaskConfig` (this class' task in ``version``, its preset in
        :data:`~aerobat_gym.envs.tasks.PRESETS`, with ``task_kwargs`` applied by
        :func:`~aerobat_gym.envs.tasks.configure`), the parameters and the model's name
        (:func:`resolve_model`) for these constructor arguments (see the class docstring's
        Arguments)."""
        name, p = resolve_model(model, params)
        preset = cls.preset if version == "v1" else preset_of(cls.preset.name, version)
        return configure(preset, **task_kwargs), p, name

    # properties
    @property
    def max_episode_steps(self) -> int:
        """Control steps of the episode length (what the registered time limit should be)."""
        return self.task.max_episode_steps

    @property
    def control_dt(self) -> float:
        """Control period, s."""
        return self._batch.control_dt

    @property
    def obs_names(self) -> tuple[str, ...]:
        """Name of each observation component."""
        return self._batch.obs_names

    @property
    def sim(self):
        """The underlying :class:`~aerobat_gym.physics.Simulator` (one robot), for analysis."""
        return self._batch.sim

    # Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=_seed(seed))
        obs, info = self._batch.reset_rows([0], [self.np_random], _reset_options(options))
        self._needs_reset = False
        if self.render_mode == "human":
            self.render()
        return obs[0].copy(), {k: _py(v[0]) for k, v in info.items()}

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise ResetNeeded("call reset() before step() (and after an episode terminated)")
        obs, reward, terminated = self._batch.step(action, self._active, [self.np_random])
        done = bool(terminated[0])
        self._needs_reset = done
        if self.render_mode == "human":
            self.render()
        return obs[0].copy(), float(reward[0]), done, False, self._batch.row_info(0)

    @property
    def named(self) -> NamedData:
        """Named views of the env's arrays, as dm_control's ``physics.named.data`` reads:
        ``env.unwrapped.named.physics.state.omega_body`` (body rates, rad/s),
        ``named.task.task_state.pitch_ref``, ``named.task.observation.pitch_error`` (the last
        observation by field). Views of the arrays the compiled step works on (one row each):
        read them; write only to set up an analysis."""
        return NamedData(physics=self._batch.sim.named, task=self._batch.named)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; make the env with "
                'render_mode="rgb_array" or "human"'
            )
            return None
        pose = self._batch.pose(0)
        if self._renderer is None and self._human == "browser":
            from aerobat_gym.envs.browser import LiveView

            title = self.spec.id if self.spec is not None else type(self).__name__
            self._renderer = LiveView(
                self._batch.params, pose, self._viewer_port, self.task.control_hz, title
            )
        elif self._renderer is None:
            from aerobat_gym.envs.rendering import AerobatRenderer

            self._renderer = AerobatRenderer(
                self._batch.params, self.render_mode, self.render_size, self.task.control_hz
            )
        return self._renderer.draw(pose)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        # images, windows and servers do not pickle; a new one is made on demand
        state["_renderer"] = None
        return state


class PitchHoldEnv(AerobatEnv):
    """``Aerobat/PitchHold-v1`` and ``-v2``: hold the pitch reference from randomized initial
    conditions.

    ## Description
    The base task (:class:`AerobatEnv`): a flapping Aerobat in free flight must bring its pitch
    to ``PitchControlParams.pitch_ref`` (33 deg, the paper's reference, which the paper's
    controller holds on this model, docs/reproduction.md) and keep it there, with small
    angular momentum and body velocity (paper eq. 9), using the four shared FDC references.

    ## Action Space
    ``Box(-1, 1, (4,), float32)``: L3b, L3c, L5a, L5b references over their verified boxes
    (table in :class:`AerobatEnv`).

    ## Observation Space
    ``Box(float32)`` of 20: body z and x axes in world (6), omega_body / 10 rad/s (3), body-frame
    velocity / 2 m/s (3), sin/cos crank (2), normalized FDC lengths (4), pitch reference and
    pitch error, rad (2).

    ## Rewards
    -(w1 |Pi|^2 + w2 |v_B|^2 + w3 (theta_ref - theta)^2) dt - w_a mean(da^2) dt, and the
    termination charge; see :class:`AerobatEnv`.

    ## Starting State
    Pitch = reference +- 10 deg, roll +- 5 deg, yaw +- 180 deg, rates +- 0.5 rad/s, velocity
    +- 0.2 m/s, crank phase uniform; FDCs at ``params.pitch_control.l_ref_zp``.

    ## Episode End
    Terminated on divergence, |pitch error| > 90 deg, |bank| > 60 deg (flipped) or leaving the
    position box; truncated after 250 steps (5 s at 50 Hz).

    ## Arguments
    As :class:`AerobatEnv`.

    ## Version History
    - v2: the robot as built, the task as v1 (see :class:`AerobatEnv`).
    - v1: the fixed flight physics, the paper's 33 deg (see :class:`AerobatEnv`).
    - v0: the first model (70 deg); removed.
    """


class PitchTrackEnv(AerobatEnv):
    """``Aerobat/PitchTrack-v1`` and ``-v2``: follow a pitch reference that steps at random times.

    ## Description
    As PitchHold, but the reference starts uniform in [30, 60] deg and, after hold times
    uniform in [1, 3] s (``reference_steps``), steps to a new value uniform in that range.
    Steps, values and times come from ``self.np_random``. The range is
    ``PitchControlParams.pitch_ref_range``: the references the paper's controller, with its
    33 deg gains, holds within 3 deg (docs/reproduction.md, the reference sweep), with the
    offset of a proportional law (0.1-1.8 deg) that a learned controller can remove.

    ## Action Space
    ``Box(-1, 1, (4,), float32)``, as :class:`AerobatEnv`.

    ## Observation Space
    As PitchHold (20 values); index 18 is the current reference, which changes at each step.

    ## Rewards
    As :class:`AerobatEnv`, the error taken against the reference in force at the end of the
    control step (a step is charged from the step it appears on).

    ## Starting State
    Pitch = initial reference +- 10 deg; otherwise as PitchHold.

    ## Episode End
    As PitchHold (the pitch-error limit is against the current reference); truncated after
    500 steps (10 s at 50 Hz).

    ## Arguments
    As :class:`AerobatEnv`; ``reference_steps``: True,
    :class:`~aerobat_gym.envs.config.ReferenceSteps` or mapping (``{"hold": (lo, hi)}`` s);
    ``pitch_ref_range_deg`` (default (30, 60)).

    ## Version History
    - v2: the robot as built, the task as v1 (see :class:`AerobatEnv`).
    - v1: the fixed flight physics; references in [30, 60] deg.
    - v0: the first model (references 70-72.5 deg); removed.
    """

    preset = TASKS["PitchTrack"]


class GustRejectionEnv(AerobatEnv):
    """``Aerobat/GustRejection-v1`` and ``-v2``: hold pitch through random 1-cosine gusts.

    ## Description
    As PitchHold, with discrete gusts (:class:`~aerobat_gym.envs.config.GustModel`): after
    a quiet gap uniform in [0.5, 2] s a gust of duration T uniform in [0.2, 1] s blows
    V (1 - cos(2 pi (t - t0) / T)) / 2, with peak |V| uniform in [1, 3] m/s (against an
    airspeed of about 11 m/s at 33 deg), uniform azimuth
    and elevation uniform in +-30 deg; then the next gap. The wind (world frame) is set with
    ``Simulator.set_wind`` every control step, evaluated mid-step; the mean wind is zero (or
    the domain-randomized one). All draws come from ``self.np_random``. The wind is not
    observed; ``info["wind"]`` reports it.

    ## Action Space
    ``Box(-1, 1, (4,), float32)``, as :class:`AerobatEnv`.

    ## Observation Space
    As PitchHold (20 values).

    ## Rewards
    As :class:`AerobatEnv` (v_B is the body velocity relative to the ground, not the air).

    ## Starting State
    As PitchHold; the first gust starts after the first gap.

    ## Episode End
    As PitchHold; truncated after 500 steps (10 s at 50 Hz).

    ## Arguments
    As :class:`AerobatEnv`; ``gusts``: True, :class:`~aerobat_gym.envs.config.GustModel` or
    mapping of its fields.

    ## Version History
    - v2: the robot as built, the task as v1 (see :class:`AerobatEnv`).
    - v1: the fixed flight physics; gusts of 1-3 m/s (were 0.5-2).
    - v0: the first model; removed.
    """

    preset = TASKS["GustRejection"]


class AttitudeHoldEnv(AerobatEnv):
    """``Aerobat/AttitudeHold-v1`` and ``-v2``: hold pitch and roll with eight per-wing FDC
    references.

    ## Description
    Per-wing mode (``fdc.per_wing``): each wing gets its own four FDC references, so the
    wings can stroke differently and make a roll moment. From a perturbed roll (+- 20 deg),
    bring pitch to the reference (33 deg) and roll to 0 and hold them.

    ## Action Space
    ``Box(-1, 1, (8,), float32)``: L3b, L3c, L5a, L5b of the left wing, then of the right
    wing, each over its verified box (table in :class:`AerobatEnv`).

    ## Observation Space
    ``Box(float32)`` of 26: as PitchHold but 8 FDC lengths (left then right wing), then pitch
    reference, pitch error, roll reference, roll error (rad).

    ## Rewards
    As :class:`AerobatEnv` plus ``reward_roll`` = -w3 (phi_ref - phi)^2 dt; the termination
    charge uses both limits.

    ## Starting State
    Pitch = reference +- 10 deg, roll +- 20 deg, yaw +- 180 deg, rates +- 0.5 rad/s, velocity
    +- 0.2 m/s, crank phase uniform; FDCs of both wings at ``params.pitch_control.l_ref_zp``.

    ## Episode End
    Terminated on divergence, |pitch error| > 90 deg, |roll error| > 45 deg (roll = bank)
    (``"roll_error"``) or leaving the position box; truncated after 250 steps (5 s at 50 Hz).

    ## Arguments
    As :class:`AerobatEnv` (``roll_ref_deg`` sets the roll reference, default 0).

    ## Version History
    - v2: the robot as built, the task as v1 (see :class:`AerobatEnv`).
    - v1: the fixed flight physics (in the paper's limit cycle an uncontrolled lateral mode
      grows by 5.5 % per wingbeat, docs/reproduction.md: the per-wing FDCs must hold it).
    - v0: the first model; removed.
    """

    preset = TASKS["AttitudeHold"]
