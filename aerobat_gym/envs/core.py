"""The batched task engine behind every Aerobat env: N episodes on ONE batched Simulator.

:class:`AerobatBatch` holds a :class:`~aerobat_gym.physics.Simulator` of N robots and the task
state of N independent episodes (references, gust schedules, previous actions). One control step
of the whole batch is one compiled call (:func:`~aerobat_gym.envs.kernels.control_step`: action
map, wind, physics, observation, reward terms, termination, info values); this class validates
the actions, draws the random events and the observation noise that the step needs, and packs
``info``. The single env (:class:`~aerobat_gym.envs.base.AerobatEnv`) is a batch of one; the
vector envs are batches of N. Gymnasium conventions (seeding, autoreset, time limits) live in
those adapters, not here.

Every random draw of episode i comes from the generator handed in for row i, in a fixed order
(reset: domain randomization, reference and gust schedules, initial state, observation noise;
step: gust and reference events, then observation noise), so row i of a batch reproduces a
single env seeded alike bit for bit: rows of the Simulator evolve independently.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from collections.abc import Callable
from typing import Any, NamedTuple

import numba
import numpy as np

from aerobat_gym._dispatch import bind
from aerobat_gym.envs import kernels as K
from aerobat_gym.envs import launch
from aerobat_gym.envs.config import TaskConfig, number
from aerobat_gym.layout import NamedView
from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator
from aerobat_gym.physics.integrate import STATUS, STATUS_REASONS

#: Observation scale of the body rates, rad/s (observation = omega_body / OMEGA_SCALE).
OMEGA_SCALE = 10.0
#: Observation scale of the body-frame velocity, m/s.
VELOCITY_SCALE = 2.0

#: Domain-randomization draws, reported in the reset info as ``dr_<name>``.
DR_KEYS = (
    "mass_scale_body",
    "mass_scale_humerus",
    "mass_scale_radius",
    "spring_scale",
    "damper_scale",
    "aero_scale",
    "fdc_bandwidth_scale",
    "wind_speed",
)
_STATUS = np.array(STATUS.texts, dtype=object)

#: Upper observation bound of each field (the lower is its negative); fields not named: 1.
#: Set from SimParams' divergence limits and the unfolded pitch (:meth:`AerobatBatch.__init__`).
_BOUNDED_BY_PI = ("pitch_ref", "pitch_error", "roll_ref", "roll_error")


class TaskArrays(NamedTuple):
    """Named views of a batch's task arrays (:attr:`AerobatBatch.named`)."""

    task_constants: NamedView  # kernels.TASK_CONSTANTS
    task_state: NamedView  # kernels.TASK_STATE, (N,) or (N, size) per field
    counters: NamedView  # kernels.TASK_COUNTERS
    info_values: NamedView  # kernels.INFO_VALUES of the last step
    reward_terms: NamedView  # kernels.REWARD_TERMS of the last step
    observation: NamedView  # the task's observation_layout, last step


def _picker(slots: tuple[int, ...]) -> operator.itemgetter:
    """f(values) -> the values[slot] of a list for the slots, in order (picklable)."""
    if len(slots) == 1:  # itemgetter of one index returns the value, of a slice a list
        return operator.itemgetter(slice(slots[0], slots[0] + 1))
    return operator.itemgetter(*slots)


class AerobatBatch:
    """N Aerobat episodes of one task on one batched simulator.

    Args:
        task: the task.
        num_robots: batch size N.
        params: model parameters (default :meth:`AerobatParams.paper_2021`; ``fdc.per_wing`` is
            set from the task).
        parallel: spread robots over threads (Simulator default: N >= 8).

    Attributes:
        sim: the batched simulator.
        num_refs: 4 (shared FDC references) or 8 (per wing).
        control_dt: control period, s (an exact multiple of the physics dt).
        obs_names, obs_low, obs_high: observation layout and bounds.
        observation: the task's observation :class:`~aerobat_gym.layout.Layout`.
        reward_terms: names of the reward terms, in summation order.
        named: named views of the task arrays (:class:`TaskArrays`); ``sim.named`` has the
            physics'.
    """

    def __init__(
        self,
        task: TaskConfig,
        num_robots: int = 1,
        params: AerobatParams | None = None,
        parallel: bool | None = None,
    ) -> None:
        p = params or AerobatParams.paper_2021()
        if p.fdc.per_wing != task.per_wing:
            p = p.replace({"fdc.per_wing": task.per_wing})
        self.task = task
        self.params = p
        self.num_robots = int(num_robots)
        self.sim = Simulator(p, num_robots=self.num_robots, parallel=parallel)
        n_sub = round(task.control_dt / p.dt)
        if n_sub < 1 or abs(n_sub * p.dt - task.control_dt) > 1e-9 * task.control_dt:
            raise ValueError(
                f"1 / control_hz = {task.control_dt} s must be a multiple of the physics "
                f"dt = {p.dt} s"
            )
        self.control_dt = n_sub * p.dt
        self.num_refs = p.num_fdc_refs
        reps = self.num_refs // 4
        self.fdc_lo = np.tile(np.array(p.fdc_min), reps)
        self.fdc_hi = np.tile(np.array(p.fdc_max), reps)
        self._half_span = 0.5 * (self.fdc_hi - self.fdc_lo)
        self._mid = 0.5 * (self.fdc_hi + self.fdc_lo)
        l0 = np.clip(
            np.tile(np.array(p.pitch_control.l_ref_zp, dtype=float), reps), self.fdc_lo, self.fdc_hi
        )
        self.initial_fdc = l0
        self.initial_action = (l0 - self._mid) / self._half_span
        self.pitch_ref_default = float(task.pitch_ref)
        rng_lo, rng_hi = task.pitch_ref_range
        self.pitch_ref_range = (float(rng_lo), float(rng_hi))
        #: Names of the task's reward terms, in summation order (kernels.REWARD_TERMS).
        self.reward_terms = tuple(
            t for t in K.REWARD_TERMS.names() if t != "roll" or task.hold_roll
        )
        self.observation = K.observation_layout(self.num_refs, task.hold_roll)
        self.obs_names = self.observation.names()
        self.obs_high = self._observation_bounds()
        self.obs_low = -self.obs_high
        #: The launch table of a flight start (None for a start at rest).
        self.launch_table = launch.shipped_table() if task.start == "flight" else None
        self._pack_task_constants(n_sub)
        self._init_task_state(l0)

    def _observation_bounds(self) -> np.ndarray:
        """(D,) float32 upper bounds of the observation, by field."""
        s = self.params.sim
        bound = {"omega_body": s.max_rate / OMEGA_SCALE, "v_body": s.max_speed / VELOCITY_SCALE}
        bound.update(dict.fromkeys(_BOUNDED_BY_PI, math.pi))  # the unfolded pitch reaches +-pi
        hi = np.ones(self.observation.size)
        for f in self.observation.fields:
            hi[self.observation.slice(f.name)] = bound.get(f.name, 1.0)
        return hi.astype(np.float32)

    def _pack_task_constants(self, n_sub: int) -> None:
        task, k = self.task, self.num_refs
        w = task.reward
        att = task.pitch_error_limit**2 + (task.roll_limit**2 if task.hold_roll else 0.0)
        self._tc = K.TASK_CONSTANTS.zeros()
        c = K.TASK_CONSTANTS.named(self._tc)
        c.dt, c.n_substeps = self.control_dt, n_sub
        c.w_momentum, c.w_velocity = w.angular_momentum, w.velocity
        c.w_attitude, c.w_action = w.attitude, w.action_rate
        c.termination = 1.0 if w.termination else 0.0
        c.pitch_limit, c.roll_limit = task.pitch_error_limit, task.roll_limit
        c.hold_roll = 1.0 if task.hold_roll else 0.0
        c.episode = task.episode_seconds
        c.limit_rate = w.attitude * att  # cost per second at the limit
        c.gusts = 1.0 if task.gusts is not None else 0.0
        noise = task.sensor_noise
        if noise is not None:
            c.noise = 1.0
            c.noise_attitude, c.noise_omega = noise.attitude, noise.omega
            c.noise_velocity, c.noise_crank = noise.velocity, noise.crank
            c.noise_fdc = noise.fdc
        c.num_refs = k
        c.omega_scale, c.velocity_scale = OMEGA_SCALE, VELOCITY_SCALE
        c.box_lo, c.box_hi = task.position_box
        c.action_mid[:k] = self._mid
        c.action_half[:k] = self._half_span
        for name in K.OBSERVATION_FIELDS:
            slot = getattr(self.observation.at, name) if name in self.observation else -1
            setattr(c, f"obs_{name}", slot)
        self._noise_width = K.NZ.fdc + k

    def __getstate__(self) -> dict[str, Any]:
        # the bound kernels are machine code, not data: a copy binds its own at first use
        state = self.__dict__.copy()
        state["_control_step"] = state["_observe_rows"] = None
        return state

    @property
    def named(self) -> TaskArrays:
        """Named views of the task arrays, as dm_control's ``physics.named.data`` reads:
        ``batch.named.task_state.pitch_ref`` is the (N,) references, rad. Views, not copies
        (made on access: stored views would come apart from their arrays in a pickled or
        copied batch); ``sim.named`` gives the physics'."""
        return TaskArrays(
            task_constants=K.TASK_CONSTANTS.named(self._tc),
            task_state=K.TASK_STATE.named(self._ts),
            counters=K.TASK_COUNTERS.named(self._ti),
            info_values=K.INFO_VALUES.named(self._info),
            reward_terms=K.REWARD_TERMS.named(self._terms),
            observation=self.observation.named(self._obs),
        )

    @property
    def steps(self) -> np.ndarray:
        """(N,) control steps taken in each row's episode (a view)."""
        return self._ti[:, K.TI.steps]

    def _init_task_state(self, l0: np.ndarray) -> None:
        n, k = self.num_robots, self.num_refs
        self._ts = K.TASK_STATE.zeros(n)
        self._ti = K.TASK_COUNTERS.zeros(n)
        ts = K.TASK_STATE.named(self._ts)
        ts.pitch_ref = self.pitch_ref_default
        ts.roll_ref = self.task.roll_ref
        ts.next_ref_time = np.inf
        ts.gust_start = np.inf
        ts.gust_duration = 1.0
        ts.mean_wind = np.array(self.params.world.wind_world, dtype=float)
        ts.wind = ts.mean_wind
        ts.prev_action[:, :k] = self.initial_action
        ts.refs[:, :k] = l0
        # outputs of the compiled step, allocated once
        self._obs = np.zeros((n, self.observation.size), dtype=np.float32)
        self._reward = np.zeros(n)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._terms = K.REWARD_TERMS.zeros(n)
        self._info = K.INFO_VALUES.zeros(n)
        self._codes = K.STEP_CODES.zeros(n)
        self._due = np.zeros(n, dtype=np.bool_)
        self._noise = np.zeros((n, self._noise_width))
        self._actions = np.zeros((n, k))
        self._active = np.zeros(n, dtype=np.bool_)
        self._check_events = True  # look for due gust and reference events at the next step
        #: the compiled step and observation bound to these arrays' types (at their first use)
        self._control_step: Callable[..., Any] | None = None
        self._observe_rows: Callable[..., Any] | None = None
        # the factors of a start's nine uniform draws: the lateral ones off on a longitudinal
        # task (it flies in the plane of symmetry)
        ini = self.task.initial
        self._start_mask = (
            dataclasses.replace(ini, lateral=False) if self.task.longitudinal else ini
        ).lateral_mask()
        self._info_keys = tuple(
            f.name for f in K.INFO_VALUES.fields
            if f.size == 1 and (self.task.hold_roll or f.name not in K.ROLL_INFO)
        )  # fmt: skip
        self._info_slots = tuple(getattr(K.IV, key) for key in self._info_keys)
        self._term_slots = tuple(getattr(K.RT, t) for t in self.reward_terms)
        self._term_keys = tuple(f"reward_{t}" for t in self.reward_terms)
        # row_info's pickers of the slots' values
        self._pick_info = _picker(self._info_slots)
        self._pick_terms = _picker(self._term_slots)
        self._status = self.sim.arrays.status  # the simulator's array, never replaced
        texts = list(K.REASONS.texts)
        if self.task.hold_roll:
            texts[K.RC.roll] = "roll_error"
        self._reasons = np.array(texts, dtype=object)

    # reset
    def reset_rows(self, rows, rngs, options=None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Start new episodes in ``rows``; ``rngs[j]`` is the generator of ``rows[j]``.

        Args:
            rows: row indices.
            rngs: one ``np.random.Generator`` per row.
            options: None, or {"pitch_ref": rad} to fix the initial pitch reference
                (|.| <= pi: the pitch is unfolded).

        A start at rest puts each robot at rest at its reference spread by the task's
        ``initial`` noise; a flight start (``task.start == "flight"``) a launch row of the
        trimmed flight nearest the reference (:func:`~aerobat_gym.envs.launch.flight_states`),
        its FDC references held as the previous action, and reports the row
        (``launch_row``) and its trimmed pitch (``launch_pitch_trim``, rad) in the info.

        Returns:
            (len(rows), D) float32 observations and the reset info (arrays over ``rows``).
        """
        rows = np.asarray(rows, dtype=np.int64)
        task = self.task
        fixed_ref = None
        if options:
            unknown = sorted(set(options) - {"pitch_ref"})
            if unknown:
                raise ValueError(f"unknown reset option(s) {unknown}; valid: ['pitch_ref']")
            if "pitch_ref" in options:
                fixed_ref = number(
                    options["pitch_ref"], "options['pitch_ref']", -math.pi, math.pi, unit="rad"
                )
        dr = task.domain_randomization
        m = len(rows)
        dr_info: dict[str, np.ndarray] = {}
        if dr is not None:
            dr_info = {f"dr_{key}": np.empty(m) for key in DR_KEYS}
        ini = task.initial
        mask = self._start_mask
        init = np.empty((m, 12))  # roll, pitch, yaw, crank, omega (3), velocity (3), unused
        picks = np.zeros(m, dtype=np.int64)  # a flight start's launch rows and draws
        launch_u = np.zeros((m, 9))
        TS, TI = K.TS, K.TI
        for j, (i, rng) in enumerate(zip(rows, rngs, strict=True)):
            # robot i's task state, by the offsets of K.TASK_STATE: one view per row (a named
            # field view per write cost half a microsecond each, a tenth of a reset)
            row = self._ts[i]
            # 1. domain randomization
            if dr is not None:
                draws = self._draw_params(rng, dr)
                for key, v in draws.items():
                    dr_info[f"dr_{key}"][j] = v
                heading = rng.uniform(-math.pi, math.pi)
                direction = [math.cos(heading), math.sin(heading), 0.0]
                if task.longitudinal:  # head or tail wind only (the same draw, folded)
                    direction = [1.0 if abs(heading) < 0.5 * math.pi else -1.0, 0.0, 0.0]
                row[TS.mean_wind : TS.mean_wind + 3] = draws["wind_speed"] * np.array(direction)
                self.sim.set_robot_params(int(i), self._params_from(draws))
            # 2. reference and gust schedules
            if fixed_ref is not None:
                row[TS.pitch_ref] = fixed_ref
            elif task.reference_steps is not None:
                row[TS.pitch_ref] = rng.uniform(*self.pitch_ref_range)
            else:
                row[TS.pitch_ref] = self.pitch_ref_default
            row[TS.roll_ref] = task.roll_ref
            if task.reference_steps is not None:
                row[TS.next_ref_time] = rng.uniform(*task.reference_steps.hold)
            if task.gusts is not None:
                row[TS.gust_start] = rng.uniform(*task.gusts.gap)
                self._draw_gust_shape(int(i), rng)
            # 3. initial state
            if self.launch_table is not None:
                picks[j] = launch.draw_row(self.launch_table, row[TS.pitch_ref], rng)
                launch_u[j] = rng.uniform(-1.0, 1.0, size=9) * mask
                continue
            u = rng.uniform(-1.0, 1.0, size=9) * mask
            crank = rng.uniform(-math.pi, math.pi) if ini.crank_phase else -0.5 * math.pi
            init[j, 0] = row[TS.roll_ref] + ini.roll * u[1]
            init[j, 1] = row[TS.pitch_ref] + ini.pitch * u[0]
            init[j, 2] = ini.yaw * u[2]
            init[j, 3] = crank
            init[j, 4:7] = ini.omega * u[3:6]
            init[j, 7:10] = ini.velocity * u[6:9]
        k = self.num_refs
        action = slice(TS.prev_action, TS.prev_action + k)
        refs = slice(TS.refs, TS.refs + k)
        if self.launch_table is not None:
            states, held = launch.flight_states(
                self.launch_table, picks, launch_u, ini, self._ts[rows, TS.roll_ref], self.params
            )
            held = held[:, :k]
            self.sim.set_robot_states(rows, states, fdc_references=held)
            self._ts[rows, action] = np.clip((held - self._mid) / self._half_span, -1.0, 1.0)
            self._ts[rows, refs] = held
        else:
            self.sim.reset_robots(
                rows, roll=init[:, 0], pitch=init[:, 1], yaw=init[:, 2], crank_angle=init[:, 3],
                omega_body=init[:, 4:7], velocity_world=init[:, 7:10],
                fdc_lengths=self.initial_fdc, validate=False,
            )  # fmt: skip
            self._ts[rows, action] = self.initial_action
            self._ts[rows, refs] = self.initial_fdc
        self._ti[rows, TI.steps] = 0
        self._ti[rows, TI.clipped_total] = 0
        self._ts[rows, TS.wind : TS.wind + 3] = self._ts[rows, TS.mean_wind : TS.mean_wind + 3]
        self._check_events = True
        # 4. observation noise
        noisy = task.sensor_noise is not None
        noise = np.zeros((m, self._noise_width))
        if noisy:
            for j in range(m):
                noise[j] = rngs[j].standard_normal(self._noise_width)
        obs = np.empty((m, self.observation.size), dtype=np.float32)
        values = K.INFO_VALUES.zeros(m)
        args = (self.sim.arrays, np.ascontiguousarray(rows), noisy, noise, self._ts, self._ti,
                self._tc, self.obs_low, self.obs_high, obs, values)  # fmt: skip
        observe = self._observe_rows
        if observe is None:
            observe = self._observe_rows = bind(K.observe_rows, args)  # own arrays, fixed types
        observe(*args)
        info = self._state_info(values)
        info.update(dr_info)
        if self.launch_table is not None:
            info["launch_row"] = picks
            info["launch_pitch_trim"] = self.launch_table.pitch_trim[picks]
        return obs, info

    def _draw_params(self, rng: np.random.Generator, dr) -> dict[str, float]:
        m = rng.uniform(dr.mass_scale[0], dr.mass_scale[1], size=3)
        return {
            "mass_scale_body": float(m[0]),
            "mass_scale_humerus": float(m[1]),
            "mass_scale_radius": float(m[2]),
            "spring_scale": float(rng.uniform(*dr.spring_scale)),
            "damper_scale": float(rng.uniform(*dr.damper_scale)),
            "aero_scale": float(rng.uniform(*dr.aero_scale)),
            "fdc_bandwidth_scale": float(rng.uniform(*dr.fdc_bandwidth_scale)),
            "wind_speed": float(rng.uniform(*dr.wind_speed)),
        }

    def _params_from(self, d: dict[str, float]) -> AerobatParams:
        b = self.params
        s = d["fdc_bandwidth_scale"]
        return b.replace(
            {
                # The randomized robot keeps the base robot's KS plane: with mass.balance set,
                # scaled masses would move it (the batch shares its geometry); a mass error
                # shifts the CoM instead, as in a real robot.
                "linkage.offset_x": b.ks_plane_x,
                "mass.balance": None,
                "mass.body_mass": b.mass.body_mass * d["mass_scale_body"],
                "mass.humerus_mass": b.mass.humerus_mass * d["mass_scale_humerus"],
                "mass.radius_mass": b.mass.radius_mass * d["mass_scale_radius"],
                "coupling.k_joint4": b.coupling.k_joint4 * d["spring_scale"],
                "coupling.k_joint10": b.coupling.k_joint10 * d["spring_scale"],
                "coupling.c_joint4": b.coupling.c_joint4 * d["damper_scale"],
                "coupling.c_joint10": b.coupling.c_joint10 * d["damper_scale"],
                "aero.coefficient_scale": b.aero.coefficient_scale * d["aero_scale"],
                "fdc.kp": b.fdc.kp * s * s,
                "fdc.kd": b.fdc.kd * s,
            }
        )

    def _draw_gust_shape(self, i: int, rng: np.random.Generator) -> None:
        g = self.task.gusts
        assert g is not None
        ts = K.TASK_STATE.named(self._ts[i])
        ts.gust_duration = rng.uniform(*g.duration)
        speed = rng.uniform(*g.speed)
        azimuth = rng.uniform(-math.pi, math.pi)
        elevation = rng.uniform(-g.max_elevation, g.max_elevation)
        ce = math.cos(elevation)
        horizontal = [ce * math.cos(azimuth), ce * math.sin(azimuth)]
        if not g.lateral or self.task.longitudinal:  # head or tail wind only (same draws)
            horizontal = [ce if abs(azimuth) < 0.5 * math.pi else -ce, 0.0]
        ts.gust_peak = speed * np.array([*horizontal, math.sin(elevation)])

    # step
    def check_actions(self, actions, active=None) -> np.ndarray:
        """(N, num_refs) float64 actions, validated (only the ``active`` rows for finiteness;
        the others are zeroed). Raises ValueError on a NaN/inf, a wrong shape, or values that
        are not real numbers (complex would lose its imaginary part, bool read as 0/1)."""
        raw = actions if isinstance(actions, np.ndarray) else np.asarray(actions)
        if raw.dtype.kind not in "fiu":
            raise ValueError(
                f"action of dtype {raw.dtype} is invalid; valid: real numbers (float or int)"
            )
        a = self._actions
        shape = a.shape
        if raw.shape == shape:
            a[:] = raw
        elif self.num_robots == 1 and raw.shape == (self.num_refs,):
            a[0] = raw
        else:
            want = (self.num_refs,) if self.num_robots == 1 else shape
            raise ValueError(f"action must have shape {want}, got {np.shape(actions)}")
        if self.num_robots == 1:  # one env: plain Python is faster than numpy's reductions
            if active is not None and not active[0]:
                a[0] = 0.0
            finite = all(map(math.isfinite, a[0].tolist()))
        else:
            if active is not None and not active.all():
                a[~active] = 0.0
            finite = bool(np.isfinite(a).all())
        if not finite:
            r, c = np.argwhere(~np.isfinite(a))[0]
            where = f"action[{c}]" if self.num_robots == 1 else f"actions[{r}, {c}]"
            raise ValueError(f"{where} = {a[r, c]} is not finite (NaN or inf)")
        return a

    def step(self, actions, active, rngs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every row one control period.

        Args:
            actions: (N, num_refs) in [-1, 1] (outside values are clipped and counted).
            active: (N,) bool, rows whose episode steps. Other rows are advanced too (one
                batched call) but keep their references, draw nothing and their outputs are
                meaningless: the caller resets them.
            rngs: one generator per row (used for active rows only).

        Returns:
            obs (N, D) float32, reward (N,), terminated (N,) bool: arrays the next call
            overwrites (copy what you keep); :meth:`info` and :meth:`row_info` give the info.
        """
        active = np.asarray(active, dtype=bool)
        a = self.check_actions(actions, active)
        if self._check_events:
            self._draw_events(active, rngs)
        if self.task.sensor_noise is not None:
            for i in np.flatnonzero(active):
                self._noise[i] = rngs[i].standard_normal(self._noise_width)
        self._active[:] = active
        args: tuple[Any, ...] = (
            self.sim.arrays, a, self._active, self._noise, self._ts, self._ti, self._tc,
            self.obs_low, self.obs_high, self._obs, self._reward, self._terminated, self._terms,
            self._info, self._codes, self._due,
        )  # fmt: skip
        if self.sim.parallel:
            args += (numba.get_num_threads(),)
        step = self._control_step
        if step is None:
            kernel = K.control_step_parallel if self.sim.parallel else K.control_step
            step = self._control_step = bind(kernel, args)  # the batch's own arrays only
        step(*args)
        if self.task.longitudinal:
            self.sim.project_longitudinal()
        due = self._due
        self._check_events = bool(due[0]) if due.shape[0] == 1 else bool(due.any())
        return self._obs, self._reward, self._terminated

    def _draw_events(self, active: np.ndarray, rngs) -> None:
        """The gust and reference events due in this step, drawn from the rows' generators
        (gusts first, as the step meets them: the gust wind is taken at mid-step, the reference
        at the end)."""
        task = self.task
        ts = K.TASK_STATE.named(self._ts)
        t0 = self.steps * self.control_dt
        if task.gusts is not None:
            t_mid = t0 + 0.5 * self.control_dt
            for i in np.flatnonzero(active & (t_mid > ts.gust_start + ts.gust_duration)):
                while t_mid[i] > ts.gust_start[i] + ts.gust_duration[i]:
                    gap = rngs[i].uniform(*task.gusts.gap)
                    ts.gust_start[i] += ts.gust_duration[i] + gap
                    self._draw_gust_shape(int(i), rngs[i])
        if task.reference_steps is not None:
            hold = task.reference_steps.hold
            t = (self.steps + 1) * self.control_dt
            for i in np.flatnonzero(active & (t >= ts.next_ref_time - 1e-12)):
                while t[i] >= ts.next_ref_time[i] - 1e-12:
                    ts.pitch_ref[i] = rngs[i].uniform(*self.pitch_ref_range)
                    ts.next_ref_time[i] += rngs[i].uniform(*hold)

    # info
    def _state_info(self, values: np.ndarray) -> dict[str, np.ndarray]:
        info = {key: values[:, c].copy() for key, c in zip(self._info_keys, self._info_slots,
                                                           strict=True)}  # fmt: skip
        info["wind"] = values[:, K.IV.wind : K.IV.wind + 3].copy()
        return info

    def info(self) -> dict[str, np.ndarray]:
        """The info of the last step as arrays over all rows (fresh arrays)."""
        info = self._state_info(self._info)
        for key, slot in zip(self._term_keys, self._term_slots, strict=True):
            info[key] = self._terms[:, slot].copy()
        reason = self._codes[:, K.SC.reason]
        info["action_clipped"] = self._codes[:, K.SC.action_clipped].copy()
        info["action_clipped_total"] = self._ti[:, K.TI.clipped_total].copy()
        status = self.sim.arrays.status
        info["status"] = _STATUS[status]
        reasons = self._reasons[reason]
        for i in np.flatnonzero(reason == K.RC.diverged):
            reasons[i] = f"diverged: {STATUS_REASONS[int(status[i])]}"
        info["termination_reason"] = reasons
        return info

    def row_info(self, i: int) -> dict:
        """The info of the last step of row i as plain Python values (what a single env
        returns; the same values as :meth:`info`)."""
        values = self._pick_info(self._info[i].tolist())
        info: dict[str, Any] = dict(zip(self._info_keys, values, strict=True))
        info["wind"] = self._info[i, K.IV.wind : K.IV.wind + 3].copy()
        terms = self._pick_terms(self._terms[i].tolist())
        info.update(zip(self._term_keys, terms, strict=True))
        codes = self._codes[i].tolist()
        reason = codes[K.SC.reason]
        info["action_clipped"] = codes[K.SC.action_clipped]
        info["action_clipped_total"] = int(self._ti[i, K.TI.clipped_total])
        status = int(self._status[i])
        info["status"] = STATUS_REASONS[status]
        info["termination_reason"] = (
            f"diverged: {STATUS_REASONS[status]}" if reason == K.RC.diverged else
            self._reasons[reason]
        )  # fmt: skip
        return info

    # rendering support
    def pose(self, i: int) -> dict[str, np.ndarray | float]:
        """What the renderer draws of robot i (named simulator quantities)."""
        s = self.sim
        return {
            "R": s.rotation()[i],
            "position": s.position()[i],
            "velocity": s.body_velocity()[i],
            "crank": float(s.crank_angle()[i]),
            "fdc": s.fdc_lengths()[i],
            "wing_angles": s.wing_angles()[i],
            "feather_angles": s.named.state.feather_angles[i].copy(),
            "time": float(self.steps[i] * self.control_dt),
            "pitch": float(s.pitch()[i]),
            "pitch_ref": float(self._ts[i, K.TS.pitch_ref]),
            "roll": float(s.roll()[i]),
            "wind": self._ts[i, K.TS.wind : K.TS.wind + 3].copy(),
        }
