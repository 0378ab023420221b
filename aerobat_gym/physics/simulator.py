"""Batched Aerobat simulator: N robots stepped in one compiled call.

The simulator owns the packed per-robot state and exposes named quantities; callers never
index raw state. Example:

    >>> import numpy as np
    >>> from aerobat_gym.physics import Simulator
    >>> sim = Simulator(num_robots=2)
    >>> sim.reset()
    >>> sim.step(np.tile(sim.fdc_nominal, (2, 1)), 0.01)
    >>> sim.pitch().shape
    (2,)
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from aerobat_gym.layout import NamedView
from aerobat_gym.params import FDC_NAMES, AerobatParams
from aerobat_gym.physics import initial
from aerobat_gym.physics import integrate as it
from aerobat_gym.physics.aero import element_table, feather_inertia, pack_elements
from aerobat_gym.physics.dynamics import MASS_PROPERTIES, pack_mass_properties
from aerobat_gym.physics.linkage import GEOMETRY, LinkageError, ks_residual, pack_geometry
from aerobat_gym.physics.readout import batch_energetics
from aerobat_gym.physics.so3 import pitch_of, roll_of, yaw_of
from aerobat_gym.physics.symmetry import project_longitudinal

#: Longest simulated time one :meth:`Simulator.step` call accepts, s (a typo such as 1e9 s
#: would otherwise run for days).
MAX_STEP_DURATION = 600.0
#: Robot-steps per compiled call within one :meth:`Simulator.step`: about 0.4 s of wall time
#: on one core, so that Ctrl-C takes effect within a second.
CHUNK_ROBOT_STEPS = 20_000
#: Largest |R^T R - I| entry :meth:`Simulator.set_robot_states` accepts in a state's attitude
#: (the integrator keeps R orthonormal to round-off, about 1e-15).
ROTATION_TOL = 1e-9
#: Largest KS closure residual, m, :meth:`Simulator.set_robot_states` accepts: what a step
#: accepts from its Newton solve at the default tolerance (1e3 x ``newton_tol`` = 1e-12 m).
KS_TOL = 1e-9


class KernelArrays(NamedTuple):
    """The simulator's arrays, for compiled callers that step robots inside their own kernel
    (the env's task step): they pass rows to the physics kernels
    (:func:`~aerobat_gym.physics.integrate.advance`,
    :func:`~aerobat_gym.physics.readout.read_state`) and never index the state themselves."""

    state: np.ndarray  # (N, STATE_SIZE)
    refs: np.ndarray  # (N, 8) FDC references held, m
    wind: np.ndarray  # (N, 3) world wind, m/s
    kin: np.ndarray  # (N, KIN_SIZE) step constants
    lo: np.ndarray  # (8,) FDC box, m
    hi: np.ndarray  # (8,)
    g: np.ndarray  # (GEOM_SIZE,) geometry
    mp: np.ndarray  # (N, MP_SIZE) mass properties
    elements: np.ndarray  # (EL_ROWS, n) aerodynamic elements
    status: np.ndarray  # (N,) int64 status codes


class NamedArrays(NamedTuple):
    """Named views of the simulator's packed arrays (:attr:`Simulator.named`)."""

    state: NamedView  # layout integrate.STATE, (N, ...) per field
    step_constants: NamedView  # integrate.STEP_CONSTANTS
    mass_properties: NamedView  # dynamics.MASS_PROPERTIES
    geometry: NamedView  # linkage.GEOMETRY (shared by the batch)


@dataclass(frozen=True)
class InitialStateNoise:
    """Spread of the randomized initial state (uniform in +- the value), used by
    :meth:`Simulator.reset` when a seed is given.

    Attributes:
        pitch, roll, yaw: attitude spread, rad.
        omega: body-rate spread per axis, rad/s.
        velocity: body-velocity spread per axis, m/s.
        crank_phase: whether the initial crank angle is uniform on [-pi, pi).
        lateral: spread the lateral components too (roll, yaw, the body x and z rates, the
            sideways velocity); False keeps the start mirror symmetric, for a task whose
            actions move both wings alike and so cannot act on the lateral mode.
    """

    pitch: float = math.radians(10.0)
    roll: float = math.radians(5.0)
    yaw: float = 0.0
    omega: float = 0.5
    velocity: float = 0.2
    crank_phase: bool = True
    lateral: bool = True

    def lateral_mask(self) -> np.ndarray:
        """(9,) factors of the nine uniform draws of a start (pitch, roll, yaw, body rates x y
        z, velocity x y z): 1, or 0 for the lateral ones when ``lateral`` is False."""
        m = np.ones(9)
        if not self.lateral:
            m[[1, 2, 3, 5, 7]] = 0.0
        return m

    def __post_init__(self) -> None:
        # Attitude up to a quarter turn in pitch (where asin(R[2, 0]) folds) and a half turn in
        # roll and yaw; rates and speeds per axis up to half the default divergence limits
        # (SimParams.max_rate = 200 rad/s, max_speed = 50 m/s), so that even the largest draw
        # on all three axes (sqrt(3) x) starts below them.
        for name, hi, unit in (
            ("pitch", math.pi / 2, "rad"),
            ("roll", math.pi, "rad"),
            ("yaw", math.pi, "rad"),
            ("omega", 100.0, "rad/s"),
            ("velocity", 25.0, "m/s"),
        ):
            v = getattr(self, name)
            number = isinstance(v, (int, float)) and not isinstance(v, bool)
            if not (number and 0.0 <= v <= hi):
                raise ValueError(
                    f"InitialStateNoise.{name} = {v!r} is invalid; valid: a number in "
                    f"[0, {hi:.4g}] {unit}"
                )
        for flag in ("crank_phase", "lateral"):
            if not isinstance(getattr(self, flag), bool):
                raise ValueError(
                    f"InitialStateNoise.{flag} = {getattr(self, flag)!r} must be true or false"
                )


class Simulator:
    """N Aerobat robots integrated with a fixed step (see :mod:`.integrate`).

    Args:
        params: model parameters (default :class:`~aerobat_gym.params.AerobatParams`).
        num_robots: batch size N >= 1.
        parallel: spread robots over threads (default: when N >= 8).

    Documented initial state (:meth:`reset` without a seed): body CoM at the origin at rest,
    level (pitch = roll = yaw = 0), crank at -90 deg already turning at omega_ref, FDCs at
    their nominal lengths and at rest, massed wings on the KS with the KS rates.
    """

    def __init__(
        self, params: AerobatParams | None = None, num_robots: int = 1, parallel: bool | None = None
    ) -> None:
        if not isinstance(num_robots, (int, np.integer)) or num_robots < 1:
            raise ValueError(f"num_robots must be an integer >= 1, got {num_robots!r}")
        self.params = params or AerobatParams()
        p = self.params
        self.num_robots = int(num_robots)
        self.parallel = (self.num_robots >= 8) if parallel is None else bool(parallel)
        self.dt = p.dt
        self._g = pack_geometry(p)
        self._elements = element_table(p.aero)
        self._aero_el = pack_elements(p.aero)
        self._mp = np.tile(pack_mass_properties(p), (self.num_robots, 1))
        self._kin = np.tile(self._pack_kin(p), (self.num_robots, 1))
        self.fdc_min = np.array(p.fdc_min)
        self.fdc_max = np.array(p.fdc_max)
        self.fdc_nominal = np.array(p.linkage.fdc_nominal)
        self._lo8 = np.tile(self.fdc_min, 2)
        self._hi8 = np.tile(self.fdc_max, 2)
        self._state = np.zeros((self.num_robots, it.STATE_SIZE))
        self._all_rows = np.arange(self.num_robots, dtype=np.int64)
        self._refs = np.tile(np.tile(self.fdc_nominal, 2), (self.num_robots, 1))
        self._wind = np.tile(np.array(p.world.wind_world, dtype=float), (self.num_robots, 1))
        self._status = np.zeros(self.num_robots, dtype=np.int64)
        self._ks_cache = initial.make_cache()
        # the arrays above are allocated once and only ever written in place
        self._arrays = KernelArrays(
            self._state, self._refs, self._wind, self._kin, self._lo8, self._hi8, self._g,
            self._mp, self._aero_el, self._status,
        )  # fmt: skip
        self.time = 0.0
        self._steps = 0
        self.reset()

    @property
    def named(self) -> NamedArrays:
        """Named views of the packed arrays, as dm_control's ``physics.named.data`` reads:
        ``sim.named.state.omega_body`` is the (N, 3) body rates. Views, not copies: writes land
        in the arrays the kernels step (for studies and tests; the methods below copy)."""
        return NamedArrays(
            state=it.STATE.named(self._state),
            step_constants=it.STEP_CONSTANTS.named(self._kin),
            mass_properties=MASS_PROPERTIES.named(self._mp),
            geometry=GEOMETRY.named(self._g),
        )

    @property
    def _state_view(self) -> NamedView:
        """The state's named view alone (the accessors below: one view, not :attr:`named`'s
        four)."""
        return it.STATE.named(self._state)

    @property
    def arrays(self) -> KernelArrays:
        """The arrays of the batch, for compiled callers (see :class:`KernelArrays`)."""
        return self._arrays

    # setup
    @staticmethod
    def _pack_kin(p: AerobatParams) -> np.ndarray:
        return it.pack_constants(
            p.dt, p.crank.kd, p.crank.omega_ref, p.fdc.kp, p.fdc.kd, p.linkage.newton_tol,
            p.linkage.newton_max_iter, p.sim.max_speed, p.sim.max_rate,
            p.coupling.model == "rigid", fdc_vmax=p.fdc.v_max, inflow=p.inflow,
            feathering=p.feathering, feather_inertia=feather_inertia(p.aero),
        )  # fmt: skip

    def set_robot_params(self, index: int, params: AerobatParams) -> None:
        """Give robot ``index`` its own physical parameters (domain randomization).

        Masses, inertias, springs and dampers, gravity, air density and coefficient scale, crank
        and FDC loop gains may differ per robot; they take effect from the next step (and the
        crank speed from the next reset). Geometry, strip layout, FDC box and time step are shared
        by the batch and must equal the simulator's.

        Raises:
            ValueError: index out of range, or a shared setting differs.
        """
        if not 0 <= index < self.num_robots:
            raise ValueError(f"index = {index} is outside [0, {self.num_robots})")
        base = self.params
        if params.sim != base.sim:
            raise ValueError("params.sim must equal the simulator's (shared by the batch)")
        # the KS plane may be given as linkage.offset_x or placed by mass.balance: compared
        # below as the packed geometry (ks_plane_x included)
        if dataclasses.replace(params.linkage, offset_x=None) != dataclasses.replace(
            base.linkage, offset_x=None
        ):
            raise ValueError("params.linkage must equal the simulator's (shared by the batch)")
        if params.coupling.model != base.coupling.model:
            raise ValueError("params.coupling.model is shared by the batch")
        if params.fdc_min != base.fdc_min or params.fdc_max != base.fdc_max:
            raise ValueError("the FDC box is shared by the batch and must equal the simulator's")
        if not np.array_equal(pack_geometry(params), self._g):
            raise ValueError(
                "the linkage geometry and the KS-plane position (ks_plane_x, set by the balance "
                "and the masses) are shared by the batch and must equal the simulator's"
            )
        if not np.array_equal(element_table(params.aero), self._elements):
            raise ValueError("the element layout and planform are shared by the batch")
        self._mp[index] = pack_mass_properties(params)
        self._kin[index] = self._pack_kin(params)

    @property
    def num_fdc_refs(self) -> int:
        """4 (symmetric mode) or 8 (per-wing mode)."""
        return self.params.num_fdc_refs

    def reset(
        self,
        seed: int | None = None,
        *,
        pitch=None,
        roll=None,
        yaw=None,
        velocity_world=None,
        omega_body=None,
        crank_angle=None,
        fdc_lengths=None,
        noise: InitialStateNoise | None = None,
        momentum_free: bool = True,
    ) -> None:
        """Reset every robot and the clock.

        Args:
            seed: if given, the initial state is randomized (uniform, spreads ``noise``) around
                the values below, reproducibly.
            pitch: (N,) or scalar pitch, rad (default 0).
            roll: (N,) or scalar roll, rad (default 0).
            yaw: (N,) or scalar yaw, rad (default 0).
            velocity_world: (N, 3) or (3,) body velocity, m/s (default 0).
            omega_body: (N, 3) or (3,) body rates, rad/s (default 0).
            crank_angle: (N,) or scalar theta1, rad (default -pi/2).
            fdc_lengths: (N, 4|8) or (4|8,) initial FDC lengths inside the box, m (default
                nominal); they also become the held references.
            momentum_free: True (default): the body's velocity and rate are corrected so that
                the flapping wings carry no net momentum: the total linear momentum and the
                angular momentum about the system CoM are those of the robot moving rigidly
                at ``velocity_world`` and ``omega_body`` (zero for the defaults). False: the
                body itself at ``velocity_world`` and ``omega_body``, which gives the flapping
                wings' momentum to the whole robot (docs/flight_physics.md measures it).
        """
        n = self.num_robots
        noise = noise or InitialStateNoise()

        def per_robot(v, default, width, name):
            a = np.asarray(default if v is None else v, dtype=float)
            shape = (n,) if width == 0 else (n, width)
            try:
                a = np.broadcast_to(a, shape).copy()
            except ValueError:
                raise ValueError(f"{name} must broadcast to {shape}, got shape {a.shape}") from None
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite, got {a.tolist()}")
            return a

        pitch_a = per_robot(pitch, 0.0, 0, "pitch")
        roll_a = per_robot(roll, 0.0, 0, "roll")
        yaw_a = per_robot(yaw, 0.0, 0, "yaw")
        vel = per_robot(velocity_world, np.zeros(3), 3, "velocity_world")
        om = per_robot(omega_body, np.zeros(3), 3, "omega_body")
        crank = per_robot(crank_angle, -0.5 * math.pi, 0, "crank_angle")
        if fdc_lengths is None:  # nominal on every wing (4 or 8 values by the FDC mode)
            fdc_lengths = np.tile(self.fdc_nominal, self.num_fdc_refs // 4)
        fdc = self._check_refs(fdc_lengths, "fdc_lengths")
        if seed is not None:
            rng = np.random.default_rng(seed)
            u = lambda *s: rng.uniform(-1.0, 1.0, size=s)  # noqa: E731
            pitch_a += noise.pitch * u(n)
            roll_a += noise.roll * u(n)
            yaw_a += noise.yaw * u(n)
            om += noise.omega * u(n, 3)
            vel += noise.velocity * u(n, 3)
            if noise.crank_phase:
                crank = rng.uniform(-math.pi, math.pi, size=n)
        self._reset_rows(np.arange(n), roll_a, pitch_a, yaw_a, vel, om, crank, fdc, momentum_free)
        self.time = 0.0
        self._steps = 0

    def reset_robots(
        self, rows, *, roll, pitch, yaw, velocity_world, omega_body, crank_angle, fdc_lengths,
        momentum_free: bool = True, validate: bool = True,
    ) -> None:  # fmt: skip
        """Reset only robots ``rows`` (M,) to the given initial states (the others and the clock
        are untouched): as :meth:`reset` without a seed, every value given per robot.

        Args:
            rows: (M,) robot indices.
            roll: (M,) rad.
            pitch: (M,) rad.
            yaw: (M,) rad.
            crank_angle: (M,) rad.
            velocity_world: (M, 3) m/s.
            omega_body: (M, 3) rad/s.
            fdc_lengths: (M, 4|8) m, inside the box (also the held references).
            momentum_free: as in :meth:`reset`.
            validate: False skips the checks of the rows, shapes, finiteness and the box, for a
                caller whose values are right by construction (the envs' resets: their draws
                are bounded by validated task settings, their lengths clipped to the box). A
                wrong value is then a wrong state, not an error.

        Raises:
            ValueError: a shape, a non-finite value or a length outside the box.
            LinkageError: the linkage cannot close at some robot's initial state.
        """
        if not validate:
            c = np.ascontiguousarray
            self._reset_rows(
                c(rows, dtype=np.int64), c(roll, dtype=float), c(pitch, dtype=float),
                c(yaw, dtype=float), c(velocity_world, dtype=float), c(omega_body, dtype=float),
                c(crank_angle, dtype=float), self._refs8(fdc_lengths, len(rows)), momentum_free,
            )  # fmt: skip
            return
        rows = np.asarray(rows, dtype=np.int64)
        m = rows.shape[0]
        if rows.ndim != 1 or (m and (rows.min() < 0 or rows.max() >= self.num_robots)):
            raise ValueError(f"rows must be robot indices in [0, {self.num_robots})")
        vals = []
        for name, v, shape in (
            ("roll", roll, (m,)), ("pitch", pitch, (m,)), ("yaw", yaw, (m,)),
            ("velocity_world", velocity_world, (m, 3)), ("omega_body", omega_body, (m, 3)),
            ("crank_angle", crank_angle, (m,)),
        ):  # fmt: skip
            a = np.ascontiguousarray(v, dtype=float)
            if a.shape != shape or not np.isfinite(a).all():
                raise ValueError(f"{name} must be finite with shape {shape}, got {a.shape}")
            vals.append(a)
        fdc = np.asarray(fdc_lengths, dtype=float)
        if fdc.shape != (m, self.num_fdc_refs):
            raise ValueError(
                f"fdc_lengths must have shape ({m}, {self.num_fdc_refs}), got {fdc.shape}"
            )
        refs = self._check_refs(fdc, "fdc_lengths", rows=m)
        roll_a, pitch_a, yaw_a, vel, om, crank = vals
        self._reset_rows(rows, roll_a, pitch_a, yaw_a, vel, om, crank, refs, momentum_free)

    def _reset_rows(self, rows, roll, pitch, yaw, vel, om, crank, fdc, momentum_free) -> None:
        """The compiled reset (:func:`~aerobat_gym.physics.initial.reset_rows`) of robots rows;
        fdc (M, 8) checked."""
        bad = initial.reset_rows(
            self._state, rows, self._kin, self._mp, self._g, self.fdc_nominal, roll, pitch, yaw,
            vel, om, crank, fdc, bool(momentum_free), self._ks_cache,
        )  # fmt: skip
        if bad >= 0:
            th1 = (crank[bad] + math.pi) % (2 * math.pi) - math.pi
            raise LinkageError(
                f"the KS linkage cannot close at the initial state of robot {int(rows[bad])}: "
                f"crank angle {math.degrees(th1):.2f} deg, lengths {fdc[bad].tolist()} m"
            )
        self._refs[rows] = fdc
        self._status[rows] = it.ST.ok

    def _check_refs(self, fdc_ref, name: str = "fdc_ref", rows: int | None = None) -> np.ndarray:
        """Validate references and return them as (N, 8) (symmetric refs duplicated); for
        ``rows`` robots (default all)."""
        k = self.num_fdc_refs
        n = self.num_robots if rows is None else rows
        a = np.asarray(fdc_ref, dtype=float)
        if not (a.shape == (k,) or a.shape == (n, k)):
            raise ValueError(
                f"{name} must have shape ({n}, {k}) (or ({k},)), got "
                f"{np.shape(fdc_ref)}; order {FDC_NAMES}" + (" per wing, left then right"
                                                              if k == 8 else "")
            )  # fmt: skip
        lo = self.fdc_min if k == 4 else self._lo8
        hi = self.fdc_max if k == 4 else self._hi8
        tol = 1e-12
        inside = (a >= lo - tol) & (a <= hi + tol)  # False for NaN too: one test for both
        if not inside.all():
            a2 = np.broadcast_to(a, (n, k))
            if not np.all(np.isfinite(a2)):
                bad = np.argwhere(~np.isfinite(a2))[0]
                raise ValueError(f"{name}[{bad[0]}, {bad[1]}] = {a2[tuple(bad)]} is not finite")
            r, c = np.argwhere(~np.broadcast_to(inside, (n, k)))[0]
            nm = FDC_NAMES[c % 4]
            raise ValueError(
                f"{name}[{r}, {c}] ({nm}) = {a2[r, c] * 1e3:.4f} mm is outside the verified FDC "
                f"box [{lo[c] * 1e3:.4f}, {hi[c] * 1e3:.4f}] mm"
            )
        return self._refs8(np.minimum(np.maximum(a, lo), hi), n)

    def _refs8(self, refs, n: int) -> np.ndarray:
        """(n, 8) references, both wings, from (n, k) or (k,) ones (k = :attr:`num_fdc_refs`;
        symmetric ones duplicated for the right wing)."""
        k = self.num_fdc_refs
        out = np.empty((n, 8))
        out[:, :k] = refs
        if k == 4:
            out[:, 4:] = out[:, :4]
        return out

    def set_wind(self, wind_world) -> None:
        """Set the wind, world coordinates, m/s: (3,) for all robots or (N, 3)."""
        w = np.asarray(wind_world, dtype=float)
        try:
            w = np.broadcast_to(w, (self.num_robots, 3))
        except ValueError:
            raise ValueError(
                f"wind_world must be (3,) or ({self.num_robots}, 3), got {w.shape}"
            ) from None
        if not np.all(np.isfinite(w)):
            raise ValueError(f"wind_world must be finite, got {w.tolist()}")
        self._wind[:] = w

    # stepping
    def step(self, fdc_ref, duration: float) -> None:
        """Advance every robot by ``duration`` seconds holding the FDC references.

        Args:
            fdc_ref: (N, 4) references in metres, order (L3b, L3c, L5a, L5b) for both wings, or
                (N, 8) in per-wing mode (left wing then right wing); (4,) or (8,) is applied to
                every robot. Must lie in the verified box (``fdc_min``, ``fdc_max``).
            duration: seconds (a real number, numpy scalars included, not a bool), a positive
                multiple of ``dt`` and at most :data:`MAX_STEP_DURATION` (600 s).

        Robots that diverge are frozen at their last healthy state; see :meth:`status`. A long
        call runs in compiled chunks of about :data:`CHUNK_ROBOT_STEPS` robot-steps, so Ctrl-C
        (KeyboardInterrupt) takes effect within a second; the state and :attr:`time` are then
        those at the end of the last whole chunk.
        """
        refs = self._check_refs(fdc_ref)
        if not (
            isinstance(duration, numbers.Real)
            and not isinstance(duration, (bool, np.bool_))
            and math.isfinite(duration)
            and 0 < duration <= MAX_STEP_DURATION
        ):
            raise ValueError(
                f"duration must be a number of seconds in (0, {MAX_STEP_DURATION:g}], got "
                f"{duration!r}"
            )
        duration = float(duration)
        n_steps = round(duration / self.dt)
        if n_steps < 1 or abs(n_steps * self.dt - duration) > 1e-9 * max(1.0, duration):
            raise ValueError(
                f"duration = {duration} s must be a positive multiple of dt = {self.dt} s"
            )
        self._refs[:] = refs
        chunk = max(1, CHUNK_ROBOT_STEPS // self.num_robots)
        args = (self._state, self._refs, self._wind)
        consts = (self._kin, self._lo8, self._hi8, self._g, self._mp, self._aero_el, self._status)
        done = 0
        while done < n_steps:
            k = min(chunk, n_steps - done)
            if self.parallel:
                it.run_parallel(*args, k, *consts, numba.get_num_threads())
            else:
                it.run_serial(*args, k, *consts)
            done += k
            self._steps += k
            self.time = self._steps * self.dt

    # health
    def status(self) -> np.ndarray:
        """(N,) int status codes (0 healthy; see :data:`STATUS_REASONS`)."""
        return self._status.copy()

    def diverged(self) -> np.ndarray:
        """(N,) bool: the robot left the valid state and is frozen."""
        return self._status != it.ST.ok

    def status_reason(self, i: int = 0) -> str:
        """Human-readable status of robot i."""
        return it.STATUS_REASONS[int(self._status[i])]

    # named quantities
    def rotation(self) -> np.ndarray:
        """(N, 3, 3) R_world_body."""
        return self._state_view.R_world_body.reshape(-1, 3, 3).copy()

    def pitch(self) -> np.ndarray:
        """(N,) unfolded pitch angle, rad in (-pi, pi], positive nose up (:func:`.so3.pitch_of`;
        atan2(R[2, 0], R[0, 0]) in planar flight)."""
        return pitch_of(self.rotation())

    def roll(self) -> np.ndarray:
        """(N,) roll angle, rad in [-pi/2, pi/2], positive left wing up (:func:`.so3.roll_of`)."""
        return roll_of(self.rotation())

    def yaw(self) -> np.ndarray:
        """(N,) yaw angle, rad, positive nose left."""
        return yaw_of(self.rotation())

    def position(self) -> np.ndarray:
        """(N, 3) body CoM position, world, m."""
        return self._state_view.position.copy()

    def body_velocity(self) -> np.ndarray:
        """(N, 3) body CoM velocity, world coordinates, m/s."""
        return self._state_view.velocity.copy()

    def omega_body(self) -> np.ndarray:
        """(N, 3) body angular velocity, body coordinates, rad/s."""
        return self._state_view.omega_body.copy()

    def wing_angles(self) -> np.ndarray:
        """(N, 4) massed wing angles th_hL, th_rL, th_hR, th_rR (KS-plane angles), rad."""
        return self._state_view.wing_angles.copy()

    def wing_rates(self) -> np.ndarray:
        """(N, 4) their rates, rad/s."""
        return self._state_view.wing_rates.copy()

    def ks_wing_angles(self) -> np.ndarray:
        """(N, 4) KS targets th5, th6 of the left then the right wing, rad."""
        q = self._state_view.ks_angles
        return q[:, [2, 3, 8, 9]].copy()

    def crank_angle(self) -> np.ndarray:
        """(N,) theta1 wrapped to [-pi, pi), rad."""
        return self._state_view.crank_angle.copy()

    def crank_rate(self) -> np.ndarray:
        """(N,) theta1', rad/s."""
        return self._state_view.crank_rate.copy()

    def fdc_lengths(self) -> np.ndarray:
        """(N, 8) FDC lengths of the left then the right wing (L3b, L3c, L5a, L5b), m."""
        return self._state_view.fdc_lengths.copy()

    def fdc_rates(self) -> np.ndarray:
        """(N, 8) FDC length rates, m/s."""
        return self._state_view.fdc_rates.copy()

    def fdc_references(self) -> np.ndarray:
        """(N, 8) FDC references held during the last step, m."""
        return self._refs.copy()

    def _energetics(self) -> np.ndarray:
        out = np.empty((self.num_robots, 8))
        batch_energetics(self._state, self._g, self._mp, out)
        return out

    def linear_momentum(self) -> np.ndarray:
        """(N, 3) total linear momentum of body and wings, world, kg m/s."""
        return self._energetics()[:, 0:3]

    def angular_momentum(self) -> np.ndarray:
        """(N, 3) total angular momentum about the robot's CoM, world, kg m^2/s."""
        return self._energetics()[:, 3:6]

    def kinetic_energy(self) -> np.ndarray:
        """(N,) kinetic energy of the massed subsystem, J."""
        return self._energetics()[:, 6]

    def potential_energy(self) -> np.ndarray:
        """(N,) gravity plus spring potential energy, J."""
        return self._energetics()[:, 7]

    def total_energy(self) -> np.ndarray:
        """(N,) kinetic plus potential energy, J."""
        e = self._energetics()
        return e[:, 6] + e[:, 7]

    # state snapshots
    def get_state(self) -> np.ndarray:
        """(N, STATE_SIZE) copy of the packed state (for saving and restoring only)."""
        return self._state.copy()

    def set_state(self, state, time: float | None = None) -> None:
        """Restore a state from :meth:`get_state` (statuses are cleared). A state of width
        ``integrate.CORE_STATE_SIZE`` (without the opt-in mechanisms' fields) restores with
        those fields at zero."""
        s = np.asarray(state, dtype=float)
        n = self.num_robots
        if s.shape not in ((n, it.STATE_SIZE), (n, it.CORE_STATE_SIZE)) or not np.all(
            np.isfinite(s)
        ):
            raise ValueError(
                f"state must be finite with shape {self._state.shape} (or ({n}, "
                f"{it.CORE_STATE_SIZE}) without the opt-in fields), got {s.shape}"
            )
        self._state[:] = 0.0
        self._state[:, : s.shape[1]] = s
        self._status[:] = it.ST.ok
        if time is not None:
            self._steps = round(time / self.dt)
            self.time = self._steps * self.dt

    def set_robot_states(self, rows, states, *, fdc_references=None) -> None:
        """Write full states into robots ``rows`` (the others and the clock are untouched),
        each checked to be a state the step can continue from: the way to start robots in
        flight from recorded states (the envs' launch table).

        Args:
            rows: (M,) robot indices, distinct.
            states: (M, STATE_SIZE) packed states (rows of :meth:`get_state`).
            fdc_references: (M, 4|8) FDC references held until the next step, m, inside the
                box (default: each state's FDC lengths, the left wing's in symmetric mode).

        Raises:
            ValueError: naming the robot and the check it fails: a shape or a non-finite
                value; R_world_body not a rotation (orthonormality error over
                :data:`ROTATION_TOL`, or a reflection); a crank angle outside [-pi, pi); an
                FDC length outside the verified box; a KS closure residual over
                :data:`KS_TOL` m at the state's crank angle and lengths (the stored linkage
                pose must belong to them); a state of an opt-in mechanism (feathering,
                inflow) that is off for that robot but nonzero.
        """
        rows = np.asarray(rows, dtype=np.int64)
        m = rows.shape[0] if rows.ndim == 1 else -1
        if m < 0 or (m and (rows.min() < 0 or rows.max() >= self.num_robots)):
            raise ValueError(f"rows must be robot indices in [0, {self.num_robots})")
        if np.unique(rows).size != m:
            raise ValueError(f"rows must be distinct, got {rows.tolist()}")
        s = np.asarray(states, dtype=float)
        if s.shape != (m, it.STATE_SIZE) or not np.isfinite(s).all():
            raise ValueError(
                f"states must be finite with shape ({m}, {it.STATE_SIZE}), got {s.shape}"
                + ("" if s.shape != (m, it.STATE_SIZE) else " with non-finite values")
            )
        view = it.STATE.named(s)
        R = view.R_world_body.reshape(m, 3, 3)
        ortho = np.abs(np.einsum("mji,mjk->mik", R, R) - np.eye(3)).max(axis=(1, 2), initial=0.0)
        for j in np.flatnonzero((ortho > ROTATION_TOL) | (np.linalg.det(R) <= 0.0)):
            raise ValueError(
                f"states[{j}] (robot {rows[j]}): R_world_body is not a rotation "
                f"(|R^T R - I| = {ortho[j]:.3g}, det {np.linalg.det(R[j]):.6g}; valid: "
                f"orthonormal within {ROTATION_TOL:g}, det +1)"
            )
        crank = view.crank_angle
        for j in np.flatnonzero((crank < -math.pi) | (crank >= math.pi)):
            raise ValueError(
                f"states[{j}] (robot {rows[j]}): crank_angle = {crank[j]!r} rad is outside "
                "[-pi, pi)"
            )
        lens = view.fdc_lengths
        outside = (lens < self._lo8 - 1e-12) | (lens > self._hi8 + 1e-12)
        for j, c in np.argwhere(outside)[:1]:
            raise ValueError(
                f"states[{j}] (robot {rows[j]}): fdc_lengths[{c}] ({it.FDC8[c]}) = "
                f"{lens[j, c] * 1e3:.4f} mm is outside the verified FDC box "
                f"[{self._lo8[c] * 1e3:.4f}, {self._hi8[c] * 1e3:.4f}] mm"
            )
        mechanisms = (
            ("feathering", it.KIN.feather_on, ("feather_angles", "feather_rates")),
            ("inflow", it.KIN.inflow_on,
             ("inflow_velocity", "inflow_mean_force", "inflow_sum", "inflow_time")),
        )  # fmt: skip
        for name, slot, fields in mechanisms:
            off = self._kin[rows, slot] == 0.0
            for f in fields:
                values = np.asarray(getattr(view, f)).reshape(m, -1)
                for j in np.flatnonzero(off & np.any(values != 0.0, axis=1)):
                    raise ValueError(
                        f"states[{j}] (robot {rows[j]}): {f} is nonzero but the robot's {name} "
                        f"is off (params.{name}.enabled = False); valid: zeros"
                    )
        out = np.empty(6)
        q = view.ks_angles
        for k in range(m):
            for w in range(2):
                ks_residual(float(crank[k]), q[k, 6 * w : 6 * w + 6], lens[k, 4 * w : 4 * w + 4],
                            self._g, out)  # fmt: skip
                res = float(np.linalg.norm(out))
                if not res <= KS_TOL:
                    raise ValueError(
                        f"states[{k}] (robot {rows[k]}): the {('left', 'right')[w]} wing's KS "
                        f"angles do not close at its crank angle and FDC lengths (residual "
                        f"{res:.3g} m; valid: <= {KS_TOL:g} m)"
                    )
        refs = lens if fdc_references is None else fdc_references
        if fdc_references is None and self.num_fdc_refs == 4:
            refs = lens[:, :4]
        held = self._check_refs(refs, "fdc_references", rows=m)
        self._state[rows] = s
        self._refs[rows] = held
        self._status[rows] = it.ST.ok

    def project_longitudinal(self, rows=None) -> float:
        """Put robots ``rows`` (default all) back on the plane of symmetry: the symmetric part
        of each state under the mirror about the world x-z plane (y -> -y, left wing <-> right).

        With symmetric FDC references, no crosswind and a symmetric start, the exact flight
        stays on that plane; in floating point the left and right wings' arithmetic differ in
        the last bit, and an unstable lateral mode grows that round-off (the robot as built:
        about x60 a second, from 1e-12 deg of roll at 1 s to a flip at 9 s, docs/envs.md). A
        task that flies the longitudinal dynamics alone calls this after each control step.
        It sets y, the y velocity, roll, yaw, the body x and z rates and the y components of
        the inflow to zero, R to the pure pitch rotation of its pitch, and each wing's states
        (angles, rates, FDC lengths and rates, linkage pose, feathering) to the mean of the
        left and the right's.

        The projection is compiled (:func:`.symmetry.project_longitudinal`).

        Args:
            rows: (M,) robot indices in [0, N), or an (N,) bool mask; None: every robot.

        Returns:
            the largest change made to any state entry (in its own unit): round-off when the
            flight was symmetric, the lateral motion removed otherwise.
        """
        if rows is None:
            index = self._all_rows
        else:
            index = np.asarray(rows)
            if index.dtype == np.bool_:
                if index.shape != (self.num_robots,):
                    raise ValueError(
                        f"a rows mask must have shape ({self.num_robots},), got {index.shape}"
                    )
                index = np.flatnonzero(index)
            elif index.ndim != 1 or (index.size and index.dtype.kind not in "iu"):
                raise ValueError(
                    f"rows must be a (M,) array of robot indices or a ({self.num_robots},) "
                    f"bool mask, got {rows!r}"
                )
            index = np.ascontiguousarray(index, dtype=np.int64)
            if index.size and (index.min() < 0 or index.max() >= self.num_robots):
                raise ValueError(
                    f"rows must be robot indices in [0, {self.num_robots}), got {index.tolist()}"
                )
        return float(project_longitudinal(self._state, index))

    def set_motion(
        self, i: int, *, velocity_world=None, rotation=None, omega_body=None, fdc_lengths=None,
        fdc_rates=None,
    ) -> None:  # fmt: skip
        """Overwrite named parts of robot i's state (perturbation studies such as the Floquet
        analysis); None leaves a part as it is.

        Args:
            velocity_world: (3,) body-CoM velocity, m/s.
            rotation: (3, 3) R_world_body (made orthonormal).
            omega_body: (3,) rad/s.
            fdc_lengths: (8,) per wing (left then right), m; they must lie in the verified
                box. The KS follows from the next step on.
            fdc_rates: (8,) per wing (left then right), m/s.
        """
        if not 0 <= i < self.num_robots:
            raise ValueError(f"i = {i} is outside [0, {self.num_robots})")
        st = self._state[i]
        named = it.STATE.named(st)
        for value, field, name in (
            (velocity_world, "velocity", "velocity_world"),
            (omega_body, "omega_body", "omega_body"),
            (fdc_rates, "fdc_rates", "fdc_rates"),
        ):
            if value is not None:
                a = np.asarray(value, dtype=float)
                size = it.STATE.field(field).size
                if a.shape != (size,) or not np.all(np.isfinite(a)):
                    raise ValueError(f"{name} must be {size} finite values, got {value!r}")
                setattr(named, field, a)
        if fdc_lengths is not None:
            a = np.asarray(fdc_lengths, dtype=float)
            if a.shape != (8,) or not np.all(np.isfinite(a)):
                raise ValueError(f"fdc_lengths must be 8 finite values, got {fdc_lengths!r}")
            if np.any((a < self._lo8 - 1e-12) | (a > self._hi8 + 1e-12)):
                raise ValueError(f"fdc_lengths {a.tolist()} m leave the verified FDC box")
            it.STATE.named(st).fdc_lengths = a
        if rotation is not None:
            R = np.asarray(rotation, dtype=float)
            if R.shape != (3, 3) or not np.all(np.isfinite(R)):
                raise ValueError("rotation must be a finite (3, 3) matrix")
            u, _, vt = np.linalg.svd(R)
            it.STATE.named(st).R_world_body = (u @ vt).ravel()

    def set_mechanisms(
        self, i: int, *, feather_angles=None, feather_rates=None, inflow_velocity=None,
        inflow_mean_force=None, inflow_sum=None,
    ) -> None:  # fmt: skip
        """Overwrite the state of robot i's opt-in mechanisms (perturbation studies such as the
        Floquet analysis, alongside :meth:`set_motion`); None leaves a part as it is.

        Args:
            feather_angles: (4,) the plates' feathering angles, rad (> 0: trailing edge up),
                order humerus_left, radius_left, humerus_right, radius_right
                (``integrate.PLATES``).
            feather_rates: (4,) their rates, rad/s.
            inflow_velocity: (3,) the induced velocity the wings see, body coordinates, m/s.
            inflow_mean_force: (3,) the wings' aerodynamic force averaged over the last crank
                revolution, body coordinates, N (momentum theory's input until the next
                revolution closes).
            inflow_sum: (3,) the integral of that force over the current revolution so far,
                body coordinates, N s. The time into the revolution is not settable: it follows
                the crank.

        Raises:
            ValueError: i out of range, a value of the wrong shape or not finite, or a
                mechanism that is off for robot i (its state stays zero).
        """
        if not 0 <= i < self.num_robots:
            raise ValueError(f"i = {i} is outside [0, {self.num_robots})")
        kin = self._kin[i]
        on = {
            "feathering": kin[it.KIN.feather_on] != 0.0,
            "inflow": kin[it.KIN.inflow_on] != 0.0,
        }
        named = it.STATE.named(self._state[i])
        for value, field, mechanism in (
            (feather_angles, "feather_angles", "feathering"),
            (feather_rates, "feather_rates", "feathering"),
            (inflow_velocity, "inflow_velocity", "inflow"),
            (inflow_mean_force, "inflow_mean_force", "inflow"),
            (inflow_sum, "inflow_sum", "inflow"),
        ):
            if value is None:
                continue
            if not on[mechanism]:
                raise ValueError(
                    f"{field} given for robot {i}, whose {mechanism} is off "
                    f"(params.{mechanism}.enabled = False): its state stays zero"
                )
            a = np.asarray(value, dtype=float)
            size = it.STATE.field(field).size
            if a.shape != (size,) or not np.all(np.isfinite(a)):
                raise ValueError(f"{field} must be {size} finite values, got {value!r}")
            setattr(named, field, a)
