"""Loads over one wingbeat with the body held: the flight-dynamics view of trim and authority.

The body is held at a fixed attitude and moves at a constant velocity and angular velocity;
both wings follow the KS exactly (angles and rates, the stiff-coupling limit), and the
blade-element model (:mod:`.aero`) gives the aerodynamic load at uniform crank samples over one
revolution (uniform in time at a constant crank speed). Moments are taken about the robot's
**instantaneous system CoM**, the point about which the rate of angular momentum equals the
external moment: the cycle mean of that moment must vanish in a trimmed limit cycle. Gravity is
included by construction: about the system CoM the weight of body and wings has no moment
(the aerodynamic moment about the body origin, without the wings' weight, is not the same
thing: docs/model.md §10).

Example:
    >>> from aerobat_gym.params import AerobatParams
    >>> p = AerobatParams()
    >>> loads = held_body_loads(wing_cycle(p.linkage.fdc_nominal, p, 36), params=p)
    >>> loads.force_world.shape, loads.moment_com_body.shape
    ((36, 3), (36, 3))
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aerobat_gym.params import FDC_NAMES, AerobatParams
from aerobat_gym.physics.aero import evaluate_aero, feather_inertia, pack_elements
from aerobat_gym.physics.dynamics import pack_mass_properties, system_com_body
from aerobat_gym.physics.integrate import induced_velocity
from aerobat_gym.physics.linkage import pack_geometry, solve_cycle, solve_linkage
from aerobat_gym.physics.so3 import rotation_from_euler

_I_L3C = FDC_NAMES.index("L3c")
#: Crank samples of the warm-started cycle solve behind :func:`wing_cycle` (the box was
#: verified at 360, docs/fdc_box.md).
MIN_CYCLE_POINTS = 360


@dataclass(frozen=True)
class WingCycle:
    """Both wings on the KS over one crank revolution at constant FDC lengths.

    Attributes:
        fdc_lengths: (4,) L3b, L3c, L5a, L5b, m (both wings).
        crank: (M,) crank angles, rad, uniform over [-pi, pi).
        wing_angles: (M, 4) th_hL, th_rL, th_hR, th_rR (KS th5, th6 of each wing), rad.
        wing_rates: (M, 4) their rates at the crank speed ``params.crank.omega_ref``, rad/s.
    """

    fdc_lengths: np.ndarray
    crank: np.ndarray
    wing_angles: np.ndarray
    wing_rates: np.ndarray


def wing_cycle(fdc_lengths, params: AerobatParams | None = None, num_points: int = 72) -> WingCycle:
    """Solve the KS over one crank revolution (see :class:`WingCycle`).

    Raises:
        LinkageError: the linkage does not close somewhere on the cycle.
    """
    p = params or AerobatParams()
    lens = np.asarray(fdc_lengths, dtype=float)
    # warm starts need crank steps of about 1 deg near the box's whipping corners: solve a fine
    # cycle and keep every m-th pose
    m = max(1, math.ceil(MIN_CYCLE_POINTS / num_points))
    cyc = solve_cycle(lens, p, num_points * m)
    om = p.crank.omega_ref
    ang = np.empty((num_points, 4))
    rate = np.empty((num_points, 4))
    for k in range(num_points):
        sol = solve_linkage(cyc.crank[m * k], lens, p, crank_rate=om, guess=cyc.angles[m * k])
        ang[k] = (sol.humerus, sol.radius, sol.humerus, sol.radius)
        rate[k] = (sol.rates[2], sol.rates[3], sol.rates[2], sol.rates[3])
    return WingCycle(lens.copy(), cyc.crank[::m].copy(), ang, rate)


@dataclass(frozen=True)
class CycleLoads:
    """Loads at every crank sample of one wingbeat with the body held.

    Attributes:
        force_world: (M, 3) aerodynamic force, world coordinates, N.
        moment_com_body: (M, 3) moment of all external forces (air and gravity) about the
            instantaneous system CoM, body coordinates, N m. A positive y component is nose
            DOWN (body y points to the left wing).
        com_body: (M, 3) system CoM in body coordinates, m.
        weight: total weight, N.
        feather_angles: (M, 4) the plates' feathering angles in the periodic response, rad
            (> 0: trailing edge up; zeros for rigid plates).
        inflow_world: (3,) the induced velocity the wings see, world, m/s (zeros without
            inflow).
    """

    force_world: np.ndarray
    moment_com_body: np.ndarray
    com_body: np.ndarray
    weight: float
    feather_angles: np.ndarray
    inflow_world: np.ndarray

    @property
    def mean_force_world(self) -> np.ndarray:
        """(3,) cycle-mean force, world, N."""
        return self.force_world.mean(axis=0)

    @property
    def mean_moment_com_body(self) -> np.ndarray:
        """(3,) cycle-mean moment about the system CoM, body coordinates, N m."""
        return self.moment_com_body.mean(axis=0)

    @property
    def lift(self) -> float:
        """Cycle-mean vertical (world z) force, N."""
        return float(self.mean_force_world[2])

    @property
    def lift_to_weight(self) -> float:
        """Cycle-mean lift over weight."""
        return self.lift / self.weight

    @property
    def trim_lift_to_weight(self) -> float:
        """The cycle-mean force in the body's symmetry plane over the weight: the lift of a hover
        at the pitch that makes that force vertical (for a body held still its body-frame
        loads do not depend on the pitch). Equal to :attr:`lift_to_weight` when the force is
        vertical already, as the rigid plates' is at pitch 0."""
        f = self.mean_force_world
        return float(math.hypot(f[0], f[2])) / self.weight

    @property
    def pitch_moment_nose_up(self) -> float:
        """Cycle-mean nose-up pitch moment about the system CoM, N m (-mean body-y moment)."""
        return -float(self.mean_moment_com_body[1])


class InflowConvergenceError(RuntimeError):
    """The held body's inflow iteration found no fixed point (near the plates' feathering
    resonance, or where the flow through the stroke disk turns over): no cycle-mean loads
    exist there for a body held still."""


def held_body_loads(
    cycle: WingCycle,
    *,
    pitch: float = 0.0,
    v_world=(0.0, 0.0, 0.0),
    omega_body=(0.0, 0.0, 0.0),
    wind_world=(0.0, 0.0, 0.0),
    params: AerobatParams | None = None,
) -> CycleLoads:
    """Loads over one wingbeat with the body held (see the module docstring).

    Args:
        cycle: the wings' KS motion, :func:`wing_cycle`.
        pitch: body pitch (nose up, rad; roll and yaw zero).
        v_world: (3,) body-CoM velocity, world, m/s.
        omega_body: (3,) body angular velocity, body coordinates, rad/s (the attitude is held
            at ``pitch``: this is the quasi-steady rate derivative).
        wind_world: (3,) wind, world, m/s.
        params: model parameters (must be those the cycle was solved with).

    With ``params.inflow`` on, the wings also see the induced velocity of momentum theory
    for the cycle-mean force (docs/inflow.md), found by fixed-point iteration to INFLOW_TOL.
    With ``params.feathering`` on, the plates take their periodic feathering response.
    """
    p = params or AerobatParams()
    R = rotation_from_euler(0.0, float(pitch), 0.0)
    g = pack_geometry(p)
    mp = pack_mass_properties(p)
    l3c = np.full(2, cycle.fdc_lengths[_I_L3C])
    n = cycle.crank.size
    packed = (g, pack_elements(p.aero))

    inflow = np.zeros(3)
    wind = np.asarray(wind_world, dtype=float)

    def aero(k, fa=None, fr=None):
        return evaluate_aero(
            cycle.wing_angles[k], cycle.wing_rates[k], fdc_l3c=l3c, v_world=v_world,
            omega_body=omega_body, R_world_body=R, wind_world=wind + inflow, params=p,
            feather_angles=fa, feather_rates=fr, packed=packed,
        )  # fmt: skip

    def cycle_loads():
        feather = _periodic_feathering(cycle, p, aero) if p.feathering.enabled else np.zeros((n, 8))
        force = np.empty((n, 3))
        moment = np.empty((n, 3))
        com = np.empty((n, 3))
        for k in range(n):
            a = aero(k, feather[k, :4], feather[k, 4:])
            com[k] = system_com_body(cycle.wing_angles[k], l3c, g, mp)
            force[k] = a.force_world(R)
            moment[k] = a.moment_about(com[k])
        return force, moment, com, feather

    loads = cycle_loads()
    if p.inflow.enabled:
        air = R.T @ (wind - np.asarray(v_world, dtype=float))
        target = np.zeros(3)
        relax, last_step = 0.5, math.inf
        for _ in range(INFLOW_ITERATIONS):
            induced_velocity(R.T @ loads[0].mean(axis=0), air[0], air[1], air[2], p.aero.rho,
                             p.inflow.disk_area, p.inflow.induced_power_factor, target)  # fmt: skip
            # under-relaxed (the force falls as the inflow grows), and more so whenever a step
            # is not smaller than the last: near the feathering resonance the map oscillates
            residual = R @ target - inflow
            size = float(np.abs(residual).max())
            if size < INFLOW_TOL:
                break
            if size >= last_step:
                relax *= 0.5
            last_step = size
            inflow = inflow + relax * residual
            loads = cycle_loads()
        else:
            raise InflowConvergenceError(
                f"held_body_loads: the inflow did not converge in {INFLOW_ITERATIONS} "
                f"iterations (last {inflow.tolist()} m/s)"
            )
    force, moment, com, feather = loads
    return CycleLoads(force, moment, com, p.mass.total_mass * p.world.gravity, feather[:, :4],
                      inflow.copy())  # fmt: skip


#: Fixed-point iterations of the held body's inflow at most.
INFLOW_ITERATIONS = 100
#: The held body's inflow is converged when momentum theory moves it by less than this, m/s
#: (near the feathering resonance the cycle-mean force varies at the 1e-4 m/s level).
INFLOW_TOL = 1e-3


#: Wingbeats the held body's feathering is integrated before its response is taken as periodic
#: (the slowest feathering mode, k / c_aero ~ 40 1/s, decays by e^-16 in four wingbeats).
FEATHER_CYCLES = 6


def _periodic_feathering(cycle: WingCycle, p: AerobatParams, aero) -> np.ndarray:
    """(M, 8) the plates' feathering angles and rates at the cycle's samples in the periodic
    response of I theta'' + c theta' + k theta = M_aero (docs/feathering.md): RK4 with the
    step of the samples, the stage at the half step taken at the mean of the loads' inputs
    (the aerodynamic moment is evaluated at the neighbouring samples' wing motion), from rest,
    over :data:`FEATHER_CYCLES` wingbeats; the last one is returned."""
    n = cycle.crank.size
    h = 2.0 * math.pi / (p.crank.omega_ref * n)
    plates = feather_inertia(p.aero)
    springs, dampers = p.feathering.spring_and_damper(plates)
    # per plate, left wing then right: humerus, radius, humerus, radius
    inertia, k, c = (np.array(v * 2) for v in (plates, springs, dampers))

    def rates(j, y):
        m = aero(j, y[:4], y[4:]).feather_moments
        return np.concatenate([y[4:], (m - k * y[:4] - c * y[4:]) / inertia])

    def half(j, y):
        # the moment at the half step: the mean of the two samples' moments at this state
        m = 0.5 * (
            aero(j, y[:4], y[4:]).feather_moments + aero((j + 1) % n, y[:4], y[4:]).feather_moments
        )
        return np.concatenate([y[4:], (m - k * y[:4] - c * y[4:]) / inertia])

    y = np.zeros(8)
    out = np.empty((n, 8))
    for _ in range(FEATHER_CYCLES):
        for j in range(n):
            out[j] = y
            k1 = rates(j, y)
            k2 = half(j, y + 0.5 * h * k1)
            k3 = half(j, y + 0.5 * h * k2)
            k4 = rates((j + 1) % n, y + h * k3)
            y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return out
