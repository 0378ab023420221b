"""Floquet multipliers of the closed-loop limit cycle: is the paper's cycle stable?

The paper shows the cycle by simulation only. Here the period map over one wingbeat is
linearized by central finite differences of the state: the closed loop (eq. 8 sampled at
``CONTROL_DT``, five samples per wingbeat, phase-locked to the crank) first flies into its
limit cycle; then 2n perturbed copies of that state fly one wingbeat in one batch, and the
columns of the monodromy matrix are (x_plus - x_minus) / (2 eps). The cycle is orbitally
stable when every multiplier (eigenvalue) lies inside the unit circle, except those that
belong to a symmetry of the dynamics.

State x (:func:`reduced_state`): body velocity (world, 3), attitude as a body-frame rotation
vector (3), body rates (3), the four FDC lengths and their rates (applied to both wings, 8):
17 values, the whole state of the paper's model (``AerobatParams.paper_2021()``). Position is
left out (the dynamics do not depend on it), and so is the crank (the period's clock). The
opt-in mechanisms of the as-built model add their state when they are on:

* feathering (``params.feathering.enabled``), 8: the plates' angles and rates as the mean and
  the half difference of each left/right pair, ``feather_<plate>_sym = (left + right) / 2`` and
  ``feather_<plate>_anti = (left - right) / 2`` for the humerus and radius plates. A plate's
  angle is measured the same way on either wing (> 0: trailing edge up), and the mirror
  (y -> -y) swaps the wings without a sign (tests/test_feathering.py), so the mean is even
  under the mirror and the difference odd.
* inflow (``params.inflow.enabled``), 9: the induced velocity (body, 3), the mean wing force of
  the last crank revolution (body, 3) that drives it until the next revolution closes, and the
  force integral over the current revolution so far (body, 3). The revolution closes when the
  crank passes pi, and the linearization samples at the crank angle the flight started at
  (-pi/2 from ``Simulator.reset``): the integral then holds a quarter revolution of force that
  enters the next mean, so it is state. The time into the revolution (``inflow_time``) is not:
  the crank runs at its own exact loop, untouched by the body, so it is the clock's, the same at
  every sample (a quarter period) and the same for every perturbed copy.

Body vectors mirror as polar vectors: their x and z components are even and y odd.

The flight is mirror-symmetric, so the map splits into a longitudinal block (v_x, v_z, pitch
rotation, omega_y, FDCs, the feathering means, the inflow's x and z) and a lateral one (v_y,
the body x and z rotations, omega_x, omega_z, the feathering differences, the inflow's y). In
exact arithmetic the central differences give off-diagonal blocks of exactly zero, whatever
eps: a symmetric perturbation keeps the flight symmetric, and an antisymmetric one of +eps and
-eps gives mirror-image flights whose even components agree. What is left there is round-off.
The lateral block has one multiplier 1 exactly (a turn about the world vertical, heading,
changes nothing) and no controller acts on it (eq. 8 commands both wings alike).

Left out: the left/right differences of the FDC lengths and rates. The FDC loops follow their
references alone (the body does not act on them), and eq. (8) commands both wings alike, so a
difference decays by the FDC loop's own dynamics: the lateral map is block-triangular in it
and the body's lateral multipliers are those of this block. The wings follow the KS exactly
(rigid coupling) and have no state of their own; with the spring coupling their angles and
rates would be state too, and :func:`floquet_multipliers` refuses it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from aerobat_gym.control import pitch_law
from aerobat_gym.metrics import samples_per
from aerobat_gym.params import AerobatParams, PitchControlParams
from aerobat_gym.physics import Simulator

from .flights import wingbeat_period

#: Names of the perturbed state components of the paper's model, in order (the leading block
#: of every :func:`reduced_state`).
STATE_NAMES = (
    "v_x", "v_y", "v_z", "rot_x", "rot_y", "rot_z", "omega_x", "omega_y", "omega_z",
    "L3b", "L3c", "L5a", "L5b", "L3b_rate", "L3c_rate", "L5a_rate", "L5b_rate",
)  # fmt: skip
#: Finite-difference step of each component (m/s, rad, rad/s, m, m/s).
EPS = np.array([1e-5] * 3 + [1e-6] * 3 + [1e-5] * 3 + [1e-7] * 4 + [1e-5] * 4)
LONGITUDINAL = (0, 2, 4, 7, 9, 10, 11, 12, 13, 14, 15, 16)
LATERAL = (1, 3, 5, 6, 8)

#: The feathering components (rad, rad/s): the mean and half difference of each plate pair.
FEATHER_NAMES = (
    "feather_humerus_sym", "feather_radius_sym", "feather_humerus_anti", "feather_radius_anti",
    "feather_humerus_sym_rate", "feather_radius_sym_rate", "feather_humerus_anti_rate",
    "feather_radius_anti_rate",
)  # fmt: skip
#: Their steps: angles as the attitude's, rates as the body rates' (the plates turn at up to
#: ~20 rad/s within a wingbeat).
FEATHER_EPS = np.array([1e-6] * 4 + [1e-5] * 4)
#: The inflow components: induced velocity (m/s), last revolution's mean force (N), the
#: current revolution's force integral (N s), body coordinates.
INFLOW_NAMES = (
    "inflow_v_x", "inflow_v_y", "inflow_v_z", "inflow_force_x", "inflow_force_y",
    "inflow_force_z", "inflow_sum_x", "inflow_sum_y", "inflow_sum_z",
)  # fmt: skip
#: Their steps: the velocity's as the body's; the force's about 1e-5 of the weight (~0.2 N);
#: the integral's the force's step over a wingbeat (0.1 s), the same change of the next mean.
INFLOW_EPS = np.array([1e-5] * 3 + [1e-6] * 3 + [1e-7] * 3)
#: Plate rows of the pairs (integrate.PLATES: humerus_left, radius_left, humerus_right,
#: radius_right): left humerus, left radius and their right twins.
_LEFT = np.array([0, 1])
_RIGHT = np.array([2, 3])


@dataclass(frozen=True)
class ReducedState:
    """The coordinates of the period map for one model (see the module docstring).

    Attributes:
        names: (n,) component names, the paper's 17 (:data:`STATE_NAMES`) first.
        eps: (n,) finite-difference step of each, in its unit.
        longitudinal: indices of the components even under the mirror.
        lateral: indices of the components odd under it.
        feathering: whether the feathering components are in.
        inflow: whether the inflow components are in.
    """

    names: tuple[str, ...]
    eps: np.ndarray
    longitudinal: tuple[int, ...]
    lateral: tuple[int, ...]
    feathering: bool
    inflow: bool

    @property
    def size(self) -> int:
        return len(self.names)


def reduced_state(params: AerobatParams) -> ReducedState:
    """The reduced state of ``params``' closed loop: the paper's 17 components, then the
    feathering's 8 if ``params.feathering.enabled``, then the inflow's 9 if
    ``params.inflow.enabled`` (the module docstring has their mirror parities)."""
    names = list(STATE_NAMES)
    eps = [EPS]
    lon = list(LONGITUDINAL)
    lat = list(LATERAL)
    fon = bool(params.feathering.enabled)
    ion = bool(params.inflow.enabled)
    if fon:
        k = len(names)
        names += FEATHER_NAMES
        eps.append(FEATHER_EPS)
        lon += [k + 0, k + 1, k + 4, k + 5]  # the means and their rates
        lat += [k + 2, k + 3, k + 6, k + 7]  # the differences and their rates
    if ion:
        k = len(names)
        names += INFLOW_NAMES
        eps.append(INFLOW_EPS)
        lon += [k + 0, k + 2, k + 3, k + 5, k + 6, k + 8]  # x and z
        lat += [k + 1, k + 4, k + 7]  # y
    return ReducedState(tuple(names), np.concatenate(eps), tuple(lon), tuple(lat), fon, ion)


@dataclass(frozen=True)
class FloquetResult:
    """Multipliers of the period map of the closed-loop limit cycle.

    Attributes:
        monodromy: (n, n) the linearized map over one wingbeat (``state_names``; n = 17 for
            the paper's model, 34 with the feathering and the inflow on).
        longitudinal: (n_lon,) multipliers of the longitudinal block, largest modulus first.
        lateral: (n_lat,) multipliers of the lateral block, largest modulus first.
        settle_s: how long the closed loop flew before the linearization, s.
        cycle_change: relative change of the state over the base wingbeat (how close the base
            is to the cycle).
        saturated_fraction: share of the base wingbeat's FDC references on the box.
        state_names: (n,) the components of ``monodromy``'s rows and columns.
        longitudinal_index, lateral_index: the blocks' components (indices into
            ``state_names``), in the order of the eigenvectors' rows.
        longitudinal_vectors: (n_lon, n_lon) eigenvectors of the longitudinal block, one
            column per multiplier of ``longitudinal``, unit norm in the components' units.
        lateral_vectors: (n_lat, n_lat) likewise for the lateral block.
        base_state: (STATE_SIZE,) the packed state the map is linearized at (a sample of the
            cycle at the controller's phase).
    """

    monodromy: np.ndarray
    longitudinal: np.ndarray
    lateral: np.ndarray
    settle_s: float
    cycle_change: float
    saturated_fraction: float
    state_names: tuple[str, ...]
    longitudinal_index: tuple[int, ...]
    lateral_index: tuple[int, ...]
    longitudinal_vectors: np.ndarray
    lateral_vectors: np.ndarray
    base_state: np.ndarray

    @property
    def longitudinal_stable(self) -> bool:
        """Every longitudinal multiplier inside the unit circle."""
        return bool(np.max(np.abs(self.longitudinal)) < 1.0)

    def off_diagonal(self) -> tuple[np.ndarray, np.ndarray]:
        """The monodromy's blocks that the mirror symmetry makes zero: (lateral rows,
        longitudinal columns) and (longitudinal rows, lateral columns)."""
        lon, lat = list(self.longitudinal_index), list(self.lateral_index)
        return self.monodromy[np.ix_(lat, lon)], self.monodromy[np.ix_(lon, lat)]

    def to_dict(self) -> dict[str, Any]:
        def cplx(v: np.ndarray) -> list[list[float]]:
            return [[float(z.real), float(z.imag), float(abs(z))] for z in v]

        return {
            "longitudinal_re_im_abs": cplx(self.longitudinal),
            "lateral_re_im_abs": cplx(self.lateral),
            "longitudinal_stable": self.longitudinal_stable,
            "settle_s": self.settle_s,
            "cycle_change": self.cycle_change,
            "saturated_fraction": self.saturated_fraction,
            "state_names": list(self.state_names),
            "monodromy": self.monodromy.tolist(),
        }


def _log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of a rotation matrix near the identity."""
    c = max(-1.0, min(1.0, 0.5 * (np.trace(R) - 1.0)))
    th = math.acos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return 0.5 * w if th < 1e-9 else th / (2.0 * math.sin(th)) * w


def _exp_so3(w: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if th < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + math.sin(th) / th * K + (1.0 - math.cos(th)) / th**2 * (K @ K)


def _fly_ticks(sim: Simulator, zp, kc, ref, ticks: int, control_dt: float) -> np.ndarray:
    """Closed loop for ``ticks`` control samples; returns the share of saturated references."""
    sat = 0.0
    for _ in range(ticks):
        raw = pitch_law(sim.pitch(), ref, zp, kc, -np.inf, np.inf)
        refs = np.clip(raw, sim.fdc_min, sim.fdc_max)
        sat += float(np.mean(raw != refs))
        sim.step(refs, control_dt)
    return np.array(sat / max(ticks, 1))


def _reduced(sim: Simulator, R_ref: np.ndarray, layout: ReducedState) -> np.ndarray:
    """(N, n) the state of every robot in the coordinates of ``layout``."""
    R = sim.rotation()
    rot = np.array([_log_so3(R_ref.T @ Ri) for Ri in R])
    cols = [
        sim.body_velocity(), rot, sim.omega_body(), sim.fdc_lengths()[:, :4],
        sim.fdc_rates()[:, :4],
    ]  # fmt: skip
    st = sim.named.state
    if layout.feathering:
        for f in (st.feather_angles, st.feather_rates):
            left, right = f[:, _LEFT], f[:, _RIGHT]
            cols += [0.5 * (left + right), 0.5 * (left - right)]
    if layout.inflow:
        cols += [st.inflow_velocity, st.inflow_mean_force, st.inflow_sum]
    return np.column_stack(cols)


#: The mechanisms' state fields that :meth:`Simulator.set_mechanisms` sets.
_MECH_FIELDS = ("feather_angles", "feather_rates", "inflow_velocity", "inflow_mean_force",
                "inflow_sum")  # fmt: skip


def _perturb(
    batch: Simulator, k: int, x0: np.ndarray, R0: np.ndarray, mech0: dict[str, np.ndarray],
    layout: ReducedState, dx: np.ndarray,
) -> None:  # fmt: skip
    """Robot k of the batch at the base state (x0 reduced, R0 attitude, mech0 the mechanisms'
    fields) moved by dx (n,) in the reduced coordinates."""
    batch.set_motion(
        k,
        velocity_world=x0[0:3] + dx[0:3],
        rotation=R0 @ _exp_so3(dx[3:6]),
        omega_body=x0[6:9] + dx[6:9],
        fdc_lengths=np.tile(x0[9:13] + dx[9:13], 2),
        fdc_rates=np.tile(x0[13:17] + dx[13:17], 2),
    )
    extra = dx[17:]
    if not np.any(extra):
        return  # the mechanisms' state stays the base's, bit for bit
    mech: dict[str, np.ndarray] = {}
    if layout.feathering:
        d, extra = extra[:8], extra[8:]
        for field, sym, anti in (("feather_angles", d[0:2], d[2:4]),
                                 ("feather_rates", d[4:6], d[6:8])):  # fmt: skip
            f = mech0[field].copy()
            f[_LEFT] += sym + anti
            f[_RIGHT] += sym - anti
            mech[field] = f
    if layout.inflow:
        for field, d in zip(("inflow_velocity", "inflow_mean_force", "inflow_sum"),
                            (extra[0:3], extra[3:6], extra[6:9]), strict=True):  # fmt: skip
            mech[field] = mech0[field] + d
    batch.set_mechanisms(k, **mech)


def floquet_multipliers(
    l_ref_zp,
    K_c,
    pitch_ref: float,
    *,
    params: AerobatParams | None = None,
    settle_s: float = 5.0,
    control_dt: float = PitchControlParams().control_dt,
) -> FloquetResult:
    """Linearize the closed loop's period map at its limit cycle (see the module docstring).

    Args:
        l_ref_zp, K_c: (4,) zero path (m) and gains (m/rad) of eq. (8); pitch_ref: rad.
        params: model parameters; the reduced state is :func:`reduced_state` of them.
        settle_s: flight before the linearization, s (a multiple of the wingbeat).
        control_dt: controller sample time, s (divides the wingbeat).

    Raises:
        ValueError: spring coupling (the wings' own state is not in the reduced state), or a
            settle or control period that is not a whole number of wingbeats or steps.
        RuntimeError: a perturbed copy diverged within the wingbeat.
    """
    p = params or AerobatParams()
    if p.coupling.model != "rigid":
        raise ValueError(
            f"params.coupling.model = {p.coupling.model!r}: the Floquet analysis needs 'rigid' "
            "(with the spring coupling the wing links' angles and rates are state, and the "
            "reduced state leaves them out)"
        )
    layout = reduced_state(p)
    eps = layout.eps
    zp = np.asarray(l_ref_zp, dtype=float)
    kc = np.asarray(K_c, dtype=float)
    period = wingbeat_period(p)
    per_beat = samples_per(period, control_dt, "wingbeat period")
    n_settle = samples_per(settle_s, period, "settle_s") * per_beat
    base = Simulator(p, num_robots=1, parallel=False)
    base.reset(fdc_lengths=zp)
    _fly_ticks(base, zp, kc, pitch_ref, n_settle, control_dt)
    state0 = base.get_state()
    R0 = base.rotation()[0]
    x0 = _reduced(base, R0, layout)[0]
    mech0 = {f: np.array(getattr(base.named.state, f)[0], dtype=float) for f in _MECH_FIELDS}
    n = layout.size
    batch = Simulator(p, num_robots=2 * n + 1, parallel=True)
    batch.set_state(np.repeat(state0, 2 * n + 1, axis=0))
    for j in range(n):
        for k, sign in ((1 + 2 * j, 1.0), (2 + 2 * j, -1.0)):
            dx = np.zeros(n)
            dx[j] = sign * eps[j]
            _perturb(batch, k, x0, R0, mech0, layout, dx)
    sat = _fly_ticks(batch, zp, kc, pitch_ref, per_beat, control_dt)
    if np.any(batch.diverged()):
        raise RuntimeError("a perturbed copy diverged within one wingbeat")
    R_end = batch.rotation()[0]
    x = _reduced(batch, R_end, layout)
    M = np.column_stack([(x[1 + 2 * j] - x[2 + 2 * j]) / (2.0 * eps[j]) for j in range(n)])
    x_end0 = _reduced(batch, R0, layout)[0]
    change = float(np.linalg.norm(x_end0 - x0) / max(np.linalg.norm(x0), 1e-12))

    def block_eigs(idx) -> tuple[np.ndarray, np.ndarray]:
        # the multipliers from eigvals (as they always were, bit for bit); each eigenvector
        # from eig, matched to its multiplier (eig's own eigenvalues may differ in round-off)
        B = M[np.ix_(idx, idx)]
        ev = np.linalg.eigvals(B)
        ev = ev[np.argsort(-np.abs(ev))]
        ev2, vec = np.linalg.eig(B)
        free = list(range(len(ev2)))
        pick = []
        for z in ev:
            best = min(free, key=lambda m: abs(ev2[m] - z))
            free.remove(best)
            pick.append(best)
        return ev, vec[:, pick]

    lon, lon_vec = block_eigs(layout.longitudinal)
    lat, lat_vec = block_eigs(layout.lateral)
    return FloquetResult(
        monodromy=M,
        longitudinal=lon,
        lateral=lat,
        settle_s=float(settle_s),
        cycle_change=change,
        saturated_fraction=float(sat),
        state_names=layout.names,
        longitudinal_index=layout.longitudinal,
        lateral_index=layout.lateral,
        longitudinal_vectors=lon_vec,
        lateral_vectors=lat_vec,
        base_state=state0[0].copy(),
    )
