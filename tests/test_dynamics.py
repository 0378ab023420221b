"""The massed dynamics and the spring-coupled integrator, checked by physical properties
[docs/model.md §4-6, §9].

These tests run the paper's spring-damper coupling (``coupling.model = "spring"``) unless they
say otherwise; tests/test_rigid.py checks the default rigid coupling and the agreement of the
two.

What each group proves:

* conservation: with gravity and air off, linear and angular momentum are conserved while the
  wings flap (internal spring-damper forces cancel), and the drift shrinks at 4th order in dt
  (the honest proof: a small drift at one dt could be luck); with dampers and air off and the
  crank held, total energy is conserved; R_B stays on SO(3).
* the equations themselves, against independent derivations at random states: the mass matrix
  is SPD and 1/2 u^T M u equals the kinetic energy summed link by link; the static generalized
  forces equal -dV/dq by finite differences; the velocity terms of f equal the Lagrangian
  (Euler-Poincare) form d/dt(M u) - dT/dq by finite differences of M; with air on, the rates of
  total momentum equal the external forces (gravity plus the strip forces).
* closed-form motions: free fall, mirror symmetry.
* the simulator's contract: tracking of the KS, batch = singles, input validation, divergence.

The wing-KS springs are stiff (modes up to about 900 Hz), so the conservation tests run at small
steps; each says why it picked its dt.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import integrate as it
from aerobat_gym.physics.aero import evaluate_aero, pack_elements
from aerobat_gym.physics.dynamics import (
    MP,
    NU,
    assemble,
    assemble_body,
    cholesky_solve,
    energetics,
    pack_mass_properties,
    wing_links,
)
from aerobat_gym.physics.linkage import G as GEOM
from aerobat_gym.physics.linkage import pack_geometry
from aerobat_gym.physics.simulator import Simulator
from tests.physics_settings import AIR_OFF, FREE, NO_RATE_LIMIT

G = 9.81
#: crank.freq_hz must be > 0; 1e-300 Hz gives omega_ref ~ 6e-300 rad/s: the crank (and with it
#: the KS) is still to round-off, with no switch added to the library
CRANK_HELD = {"crank.freq_hz": 1e-300}


SPRING = {"coupling.model": "spring"}
DEFAULT_DT = AerobatParams().replace(SPRING).dt
#: Why the default dt is 1/3000 s (docs/timestep.md): at 5e-4 the ~880-1000 Hz wing-KS modes
#: (lambda ~ -3000 + 4600j 1/s) reach |R_RK4| = 1.27 per step at nominal FDCs and 1.96 at a box
#: corner, and random references inside the box diverge (body rate > 200 rad/s within 10-50 ms);
#: at 2.5e-4 every mode is damped (<= 0.998; 0.997 at 4e-4) and runs agree with 1.25e-4.


def _params(overrides=None) -> AerobatParams:
    """Spring coupling plus overrides."""
    return AerobatParams().replace({**SPRING, **(overrides or {})})


# Helpers: independent rotation maths and direct calls of the kernels
def _hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _expm_so3(w):
    """Rodrigues, written here independently of so3.exp_so3."""
    w = np.asarray(w, dtype=float)
    th = np.linalg.norm(w)
    K = _hat(w)
    if th < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + math.sin(th) / th * K + (1.0 - math.cos(th)) / th**2 * (K @ K)


def _random_rotation(rng):
    return _expm_so3(rng.uniform(-np.pi, np.pi, 3) * 0.9)


class Kernels:
    """Direct calls of dynamics.assemble / energetics for one robot at an arbitrary state."""

    def __init__(self, params: AerobatParams):
        self.p = params
        self.g = pack_geometry(params)
        self.mp = pack_mass_properties(params)
        self.strips = pack_elements(params.aero)
        self.ws = it.make_workspace()
        self.lo = np.array(params.fdc_min)
        self.hi = np.array(params.fdc_max)

    def random_state(self, rng, moving=True):
        lens = rng.uniform(self.lo, self.hi, size=(2, 4))
        th = rng.uniform(-1.2, 1.2, 4)
        s = {
            "p": rng.normal(size=3),
            "v": rng.normal(size=3) if moving else np.zeros(3),
            "th": th,
            "thd": rng.normal(scale=30.0, size=4) if moving else np.zeros(4),
            "R": _random_rotation(rng),
            "omega": rng.normal(scale=5.0, size=3) if moving else np.zeros(3),
            # KS angles a few degrees off the massed links, random rates
            "ks": np.column_stack(
                [th.reshape(2, 2) + rng.uniform(-0.1, 0.1, (2, 2)), rng.normal(size=(2, 2))]
            ),
            "lens": lens,
            "lensd": np.zeros((2, 4)),
            "lensdd": np.zeros((2, 4)),
        }
        return s

    def assemble(self, s, mp=None):
        """(M (10, 10), f (10,), spring energy) at state s."""
        ws = self.ws
        M, f = ws[0], ws[1]
        e = assemble(
            np.ascontiguousarray(s["v"], dtype=float), np.ascontiguousarray(s["th"], dtype=float),
            np.ascontiguousarray(s["thd"], dtype=float), np.ascontiguousarray(s["R"]),
            np.ascontiguousarray(s["omega"], dtype=float), np.ascontiguousarray(s["ks"]),
            np.ascontiguousarray(s["lens"]), np.ascontiguousarray(s["lensd"]),
            np.ascontiguousarray(s["lensdd"]), np.zeros(3), self.g,
            self.mp if mp is None else mp, self.strips, M, f, ws[3], ws[4], ws[5], ws[6], ws[7],
            ws[8], ws[20], ws[28],
        )  # fmt: skip
        return M.copy(), f.copy(), e

    def energetics(self, s):
        """(P (3,), L (3,), T, V) from dynamics.energetics."""
        out = np.empty(8)
        energetics(
            np.ascontiguousarray(s["p"], dtype=float), np.ascontiguousarray(s["v"], dtype=float),
            np.ascontiguousarray(s["th"], dtype=float),
            np.ascontiguousarray(s["thd"], dtype=float), np.ascontiguousarray(s["R"]),
            np.ascontiguousarray(s["omega"], dtype=float), np.ascontiguousarray(s["ks"]),
            np.ascontiguousarray(s["lens"]), np.ascontiguousarray(s["lensd"]), self.g, self.mp,
            out, np.empty((2, 10)), np.empty((3, 3)),
        )  # fmt: skip
        return out[0:3], out[3:6], out[6], out[7]

    def mass_matrix(self, th, R, lens):
        s = {"v": np.zeros(3), "th": th, "thd": np.zeros(4), "R": R, "omega": np.zeros(3),
             "ks": np.zeros((2, 4)), "lens": lens, "lensd": np.zeros((2, 4)),
             "lensdd": np.zeros((2, 4))}  # fmt: skip
        return self.assemble(s)[0]


def _u(s):
    return np.concatenate([s["v"], s["thd"], s["omega"]])


# 1. momentum conservation with the wings flapping
def _momentum_drift(dt, duration=1.0, samples=20):
    """Max relative drift of linear and angular momentum, gravity and air off, dampers on, wings
    flapping at the default crank, with an FDC step halfway (so the rheonomic L3c' terms act)."""
    sim = Simulator(_params({**FREE, **NO_RATE_LIMIT, "sim.dt": dt}))
    sim.reset(velocity_world=(0.3, 0.1, -0.2), omega_body=(1.0, -2.0, 0.5), crank_angle=0.3)
    P0, L0 = sim.linear_momentum()[0], sim.angular_momentum()[0]
    refs_late = sim.fdc_min + np.array([0.7, 0.3, 0.6, 0.4]) * (sim.fdc_max - sim.fdc_min)
    dP = dL = 0.0
    chunk = duration / samples
    for k in range(samples):
        sim.step(sim.fdc_nominal if k < samples // 2 else refs_late, chunk)
        dP = max(dP, np.linalg.norm(sim.linear_momentum()[0] - P0) / np.linalg.norm(P0))
        dL = max(dL, np.linalg.norm(sim.angular_momentum()[0] - L0) / np.linalg.norm(L0))
    assert not sim.diverged()[0]
    # the FDCs really moved (the default micro servo covers most of the way in the half
    # second), the wings really flapped
    nominal = np.asarray(sim.fdc_nominal)
    moved = np.abs(sim.fdc_lengths()[0, :4] - nominal) / np.abs(refs_late - nominal)
    assert np.all(moved > 0.9), moved
    return dP, dL


def test_momentum_conserved_while_flapping():
    # 4th-order drift: 1.5e-6 at dt = 1e-4, 9e-8 at 5e-5 over 1 s; the bound needs dt = 5e-5
    dP, dL = _momentum_drift(5e-5, duration=1.0)
    assert dP < 1e-6, f"linear momentum drift {dP:.3e}"
    assert dL < 1e-6, f"angular momentum drift {dL:.3e}"


def test_momentum_drift_converges_at_fourth_order():
    d1 = np.array(_momentum_drift(2e-4, duration=0.5))
    d2 = np.array(_momentum_drift(1e-4, duration=0.5))
    ratio = d1 / d2
    # RK4: 2^4 = 16; a conservation bug would leave a dt-independent floor (ratio ~ 1)
    assert np.all(ratio > 10.0), f"drift ratios (P, L) {ratio} at dt 2e-4 / 1e-4: {d1}, {d2}"


# 2. energy conservation, crank held
def _energy_drift(dt, gravity, duration=0.5, samples=50):
    """Max |E - E0| / max T: dampers and air off, crank held, wings started off the KS."""
    p = _params({"world.gravity": gravity, **AIR_OFF, "coupling.dampers": False,
                 "sim.dt": dt, **CRANK_HELD})  # fmt: skip
    sim = Simulator(p)
    sim.reset(velocity_world=(0.3, 0.1, -0.2), omega_body=(1.0, -2.0, 0.5), pitch=0.3, roll=0.2,
              crank_angle=0.7)  # fmt: skip
    s = sim.get_state()
    s[0, it.S.wing_angles : it.S.wing_angles + 4] += np.radians([3.0, -4.0, -2.0, 5.0])
    s[0, it.S.wing_rates : it.S.wing_rates + 4] += [5.0, -3.0, 2.0, 1.0]
    sim.set_state(s)
    ks0 = sim.ks_wing_angles()[0]
    E0 = sim.total_energy()[0]
    dE = t_max = 0.0
    v_spring_max = 0.0
    for _ in range(samples):
        sim.step(sim.fdc_nominal, duration / samples)
        dE = max(dE, abs(sim.total_energy()[0] - E0))
        t_max = max(t_max, sim.kinetic_energy()[0])
        v_spring_max = max(v_spring_max, np.max(np.abs(sim.wing_angles()[0] - ks0)))
    assert not sim.diverged()[0]
    # the crank and KS were held still and the springs did oscillate
    assert abs(sim.crank_angle()[0] - 0.7) < 1e-12
    np.testing.assert_allclose(sim.ks_wing_angles()[0], ks0, rtol=0, atol=1e-12)
    assert v_spring_max > math.radians(2.0)
    return dE / t_max


@pytest.mark.parametrize("gravity", [0.0, G])
def test_energy_conserved_with_crank_held(gravity):
    # the undamped spring modes make RK4's energy error fall as dt^5: 1.8e-8 at 1e-5 and
    # 5e-10 at 5e-6 (relative to the peak kinetic energy), so 5e-6 it is (1e5 steps, ~1 s)
    rel = _energy_drift(5e-6, gravity)
    assert rel < 1e-8, f"relative energy drift {rel:.3e}"


def test_energy_drift_converges():
    r1 = _energy_drift(2e-5, 0.0, duration=0.2)
    r2 = _energy_drift(1e-5, 0.0, duration=0.2)
    assert r1 / r2 > 10.0, f"energy drift {r1:.3e} at 2e-5, {r2:.3e} at 1e-5"


# 3. attitude stays on SO(3)
def test_rotation_stays_orthonormal():
    sim = Simulator(_params(FREE))
    sim.reset(omega_body=(1.0, 2.0, 3.0), pitch=0.2, roll=-0.4, yaw=1.0)
    R0 = sim.rotation()[0]
    sim.step(sim.fdc_nominal, 10_000 * sim.dt)
    assert not sim.diverged()[0]
    R = sim.rotation()[0]
    assert np.max(np.abs(R.T @ R - np.eye(3))) < 1e-12
    assert abs(np.linalg.det(R) - 1.0) < 1e-12
    assert np.linalg.norm(R - R0) > 0.5  # it did turn


# 4. mass matrix
def test_mass_matrix_symmetric_positive_definite():
    k = Kernels(_params())
    rng = np.random.default_rng(4)
    m_tot = k.p.mass.total_mass
    for _ in range(50):
        s = k.random_state(rng)
        M, f, _ = k.assemble(s)
        assert M.shape == (NU, NU)
        np.testing.assert_array_equal(M, M.T)
        eig = np.linalg.eigvalsh(M)
        assert eig[0] > 0.0, eig
        # the translational block is the total mass, whatever the configuration
        np.testing.assert_allclose(M[0:3, 0:3], m_tot * np.eye(3), rtol=1e-12, atol=1e-15)
        # the in-kernel Cholesky solve agrees with LAPACK
        x = np.empty(NU)
        assert cholesky_solve(M.copy(), f.copy(), x)
        np.testing.assert_allclose(x, np.linalg.solve(M, f), rtol=1e-9, atol=1e-9 * np.abs(x).max())


# 5. the equations against independent derivations
BODY_ROWS = [0, 1, 2, 7, 8, 9]
WING_ROWS = [3, 4, 5, 6]


@pytest.mark.parametrize(
    "model", ["paper_2021", "as_built", "body_drag"], ids=["paper", "as-built", "drag"]
)
def test_the_body_rows_with_the_wings_prescribed_are_those_of_the_full_system(model):
    """assemble_body (the rigid coupling's derivative) against the full M u' = f: its Mbb is
    M's body block and its fb is f_b - M_bw th'' for random wing accelerations, at random
    moving states with air, wind and moving FDCs. A term left out (a link's bias, the L3c
    acceleration, the wing's angular acceleration, an aerodynamic moment) fails it."""
    p = AerobatParams.paper_2021() if model == "paper_2021" else AerobatParams()
    if model == "body_drag":
        p = p.replace({"body_drag.cda_y": 2e-3, "body_drag.cda_z": 3e-3})
    k = Kernels(p)
    rng = np.random.default_rng(11)
    wind = np.array([1.0, -0.5, 0.3])
    for _ in range(20):
        s = k.random_state(rng)
        s["lensd"] = rng.normal(scale=0.02, size=(2, 4))
        s["lensdd"] = rng.normal(scale=2.0, size=(2, 4))
        thdd = rng.normal(scale=2000.0, size=4)
        ws = k.ws
        args = [np.ascontiguousarray(s[key], dtype=float) for key in ("v", "th", "thd")]
        M = np.empty((NU, NU))
        f = np.empty(NU)
        assemble(*args, np.ascontiguousarray(s["R"]), np.ascontiguousarray(s["omega"]),
                 np.ascontiguousarray(s["ks"]), s["lens"], s["lensd"], s["lensdd"], wind, k.g,
                 k.mp, k.strips, M, f, ws[3], ws[4], ws[5], ws[6], ws[7], ws[8], ws[20],
                 ws[28])  # fmt: skip
        Mbb = np.empty((6, 6))
        fb = np.empty(6)
        assemble_body(*args, thdd, np.ascontiguousarray(s["R"]),
                      np.ascontiguousarray(s["omega"]), s["lens"], s["lensd"], s["lensdd"], wind,
                      k.g, k.mp, k.strips, Mbb, fb, np.empty(NU), ws[3], ws[5], ws[6], ws[7],
                      ws[20], ws[28])  # fmt: skip
        want_M = M[np.ix_(BODY_ROWS, BODY_ROWS)]
        want_f = f[BODY_ROWS] - M[np.ix_(BODY_ROWS, WING_ROWS)] @ thdd
        np.testing.assert_allclose(Mbb, want_M, rtol=1e-12, atol=1e-12 * np.abs(want_M).max())
        np.testing.assert_allclose(fb, want_f, rtol=1e-11, atol=1e-11 * np.abs(want_f).max())


def test_kinetic_energy_is_half_u_M_u():
    """energetics() sums 1/2 m v.v + 1/2 w.I w link by link from positions and rates; the mass
    matrix is built from the Jacobians. A wrong entry of M shows up here (every symmetric M is
    fixed by its quadratic form)."""
    k = Kernels(_params())
    rng = np.random.default_rng(5)
    for _ in range(50):
        s = k.random_state(rng)
        M, _, _ = k.assemble(s)
        u = _u(s)
        _, _, T, _ = k.energetics(s)
        assert abs(0.5 * u @ M @ u - T) <= 1e-12 * T, (0.5 * u @ M @ u, T)


def test_kinetic_energy_matches_finite_differences_of_poses():
    """T and P from finite differences of every link's pose along the motion, as docs/model.md §9
    suggests: CoM velocities from CoM positions, angular velocities from the link frames
    [e_x, e_span, e_normal] (R_i^T R_i' = [w_i]x), with the links' principal inertias."""
    p = _params()
    k = Kernels(p)
    g, mp = k.g, k.mp
    x0 = g[GEOM.ks_plane_x]
    rng = np.random.default_rng(55)
    inertia = {0: np.array([mp[MP.body_ixx], mp[MP.body_iyy], mp[MP.body_izz]]),
               1: np.array([mp[MP.humerus_ix], mp[MP.humerus_is], mp[MP.humerus_in]]),
               2: np.array([mp[MP.radius_ix], mp[MP.radius_is], mp[MP.radius_in]])}  # fmt: skip
    kinds = [0, 1, 2, 1, 2]
    masses = np.array(
        [
            mp[MP.body_mass],
            mp[MP.humerus_mass],
            mp[MP.radius_mass],
            mp[MP.humerus_mass],
            mp[MP.radius_mass],
        ]
    )

    def poses(pos, th, R, lens):
        out = np.empty((2, 10))
        pts, frames = [pos.copy()], [R.copy()]
        for w, side in enumerate((1.0, -1.0)):
            wing_links(side, th[2 * w], th[2 * w + 1], 0.0, 0.0, lens[w, 1], 0.0, 0.0, g, mp, out)
            for link in range(2):
                pts.append(pos + R @ np.array([x0, side * out[link, 0], out[link, 1]]))
                a = th[2 * w + link]
                e_s = [0.0, side * math.cos(a), math.sin(a)]
                e_n = [0.0, -side * math.sin(a), math.cos(a)]
                frames.append(R @ np.column_stack([[1.0, 0.0, 0.0], e_s, e_n]))
        return np.array(pts), frames

    for _ in range(20):
        s = k.random_state(rng)
        h = 1e-6
        xp, Qp = poses(s["p"] + h * s["v"], s["th"] + h * s["thd"],
                       s["R"] @ _expm_so3(h * s["omega"]), s["lens"])  # fmt: skip
        xm, Qm = poses(s["p"] - h * s["v"], s["th"] - h * s["thd"],
                       s["R"] @ _expm_so3(-h * s["omega"]), s["lens"])  # fmt: skip
        _, Q0 = poses(s["p"], s["th"], s["R"], s["lens"])
        vel = (xp - xm) / (2 * h)
        T_fd = 0.5 * np.sum(masses * np.sum(vel * vel, axis=1))
        for i in range(5):
            W = Q0[i].T @ (Qp[i] - Qm[i]) / (2 * h)  # [w_i]x in the link's principal frame
            w_i = np.array([W[2, 1], W[0, 2], W[1, 0]])
            T_fd += 0.5 * w_i @ (inertia[kinds[i]] * w_i)
        P, _, T, _ = k.energetics(s)
        np.testing.assert_allclose(masses @ vel, P, rtol=1e-8, atol=1e-10)
        assert abs(T - T_fd) < 1e-8 * T, (T, T_fd)


def test_static_forces_are_minus_grad_potential():
    """At rest (u = 0) with dampers and air off, f = Q = -dV/dq, V = gravity + springs from
    energetics(); derivatives by central differences, attitude perturbed as R exp([eta]x)."""
    p = _params({**AIR_OFF, "coupling.dampers": False})
    k = Kernels(p)
    rng = np.random.default_rng(6)
    h = 1e-6
    for _ in range(20):
        s = k.random_state(rng, moving=False)
        _, f, e_spring = k.assemble(s)

        def V(s=s, **kw):
            return k.energetics({**s, **kw})[3]

        grad = np.zeros(NU)
        for i in range(3):
            d = np.eye(3)[i] * h
            grad[i] = (V(p=s["p"] + d) - V(p=s["p"] - d)) / (2 * h)
            grad[7 + i] = (V(R=s["R"] @ _expm_so3(d)) - V(R=s["R"] @ _expm_so3(-d))) / (2 * h)
        for j in range(4):
            d = np.eye(4)[j] * h
            grad[3 + j] = (V(th=s["th"] + d) - V(th=s["th"] - d)) / (2 * h)
        scale = np.abs(f).max()
        np.testing.assert_allclose(f, -grad, rtol=0, atol=1e-7 * scale)
        # the spring part is really exercised (KS a few degrees off the links)
        assert e_spring > 1e-5


def test_velocity_terms_match_lagrangian_form():
    """The bias terms of f against the Euler-Lagrange / Euler-Poincare equations written from
    T = 1/2 u^T M(q) u alone (gravity, springs, air off; FDCs at rest so T has no rheonomic
    part). With u = (v_world = p', th', omega_body):

        d/dt(M u)[p]  = 0
        d/dt(M u)[th] = dT/dth                               (at fixed u)
        d/dt(M u)[w] + omega x (M u)[w] = d_R T              (R -> R exp([eta]x), fixed u)

    and M u' = f, so f = -M' u + (0, dT/dth, d_R T - omega x (M u)[w]); M' u and the partial
    derivatives by central differences of M. Any wrong Coriolis, centripetal or gyroscopic
    term fails this."""
    p = _params(AIR_OFF)  # the body's drag is a load of its own (tests/test_body_drag.py)
    k = Kernels(p)
    mp_free = k.mp.copy()
    mp_free[[MP.gravity, MP.k_joint4, MP.k_joint10, MP.c_joint4, MP.c_joint10, MP.aero_on]] = 0.0
    rng = np.random.default_rng(7)
    h = 1e-6
    for _ in range(20):
        s = k.random_state(rng)
        th, R, lens, om = s["th"], s["R"], s["lens"], s["omega"]
        u = _u(s)
        M, f, _ = k.assemble(s, mp=mp_free)

        def T(th_=th, R_=R, u=u, lens=lens):
            return 0.5 * u @ k.mass_matrix(th_, R_, lens) @ u

        Mdot_u = (
            (
                k.mass_matrix(th + h * s["thd"], R @ _expm_so3(h * om), lens)
                - k.mass_matrix(th - h * s["thd"], R @ _expm_so3(-h * om), lens)
            )
            @ u
            / (2 * h)
        )
        expected = -Mdot_u
        for j in range(4):
            d = np.eye(4)[j] * h
            expected[3 + j] += (T(th_=th + d) - T(th_=th - d)) / (2 * h)
        for i in range(3):
            d = np.eye(3)[i] * h
            expected[7 + i] += (T(R_=R @ _expm_so3(d)) - T(R_=R @ _expm_so3(-d))) / (2 * h)
        expected[7:10] -= np.cross(om, (M @ u)[7:10])
        scale = np.abs(f).max()
        assert scale > 1e-3  # the velocity terms are not trivially small here
        np.testing.assert_allclose(f, expected, rtol=0, atol=1e-7 * scale)


def _system_com(sim, kern):
    """(3,) world position of the robot's CoM."""
    s = sim.get_state()[0]
    R = s[it.S.R_world_body : it.S.R_world_body + 9].reshape(3, 3)
    th = s[it.S.wing_angles : it.S.wing_angles + 4]
    lens = s[it.S.fdc_lengths : it.S.fdc_lengths + 8].reshape(2, 4)
    mp = kern.mp
    out = np.empty((2, 10))
    x0 = kern.g[GEOM.ks_plane_x]
    acc = np.zeros(3)
    for w, side in enumerate((1.0, -1.0)):
        wing_links(side, th[2 * w], th[2 * w + 1], 0.0, 0.0, lens[w, 1], 0.0, 0.0, kern.g, mp, out)
        for link, m in ((0, mp[MP.humerus_mass]), (1, mp[MP.radius_mass])):
            acc += m * np.array([x0, side * out[link, 0], out[link, 1]])
    return s[it.S.position : it.S.position + 3] + R @ acc / kern.p.mass.total_mass


def test_momentum_rates_equal_external_loads_with_air():
    """Newton-Euler for the whole robot in flapping flight with air and gravity on:
    dP/dt = m g + sum F_k and dL_c/dt = sum (x_k - x_c) x F_k over the strip forces (from
    aero.evaluate_aero at the simulated state, with its plates' feathering and the inflow the
    wings see on top of the wind). Momentum rates by a 5-point stencil over single steps of the
    simulation. Catches a wrong virtual-work mapping of the air loads. The body's drag is off:
    its loads are tested in tests/test_body_drag.py."""
    dt = 2.5e-5
    p = _params({"sim.dt": dt, **AIR_OFF, "aero.enabled": True})
    kern = Kernels(p)
    sim = Simulator(p)
    sim.reset(pitch=0.4, velocity_world=(1.0, 0.2, 0.3), omega_body=(0.5, -1.0, 2.0))
    sim.set_wind((0.5, -1.0, 0.2))
    for t_check in (0.03, 0.06, 0.09):
        sim.step(sim.fdc_nominal, t_check - sim.time - 2 * dt)
        P, L, loads = [], [], None
        for j in range(5):
            P.append(sim.linear_momentum()[0])
            L.append(sim.angular_momentum()[0])
            if j == 2:
                s = sim.get_state()[0]
                R = s[it.S.R_world_body : it.S.R_world_body + 9].reshape(3, 3)
                lens = s[it.S.fdc_lengths : it.S.fdc_lengths + 8].reshape(2, 4)
                lensd = s[it.S.fdc_rates : it.S.fdc_rates + 8].reshape(2, 4)
                inflow_world = R @ s[it.S.inflow_velocity : it.S.inflow_velocity + 3]
                a = evaluate_aero(
                    s[it.S.wing_angles : it.S.wing_angles + 4],
                    s[it.S.wing_rates : it.S.wing_rates + 4],
                    lens[:, 1],
                    lensd[:, 1],
                    s[it.S.velocity : it.S.velocity + 3],
                    s[it.S.omega_body : it.S.omega_body + 3],
                    R,
                    np.array([0.5, -1.0, 0.2]) + inflow_world,
                    p,
                    feather_angles=s[it.S.feather_angles : it.S.feather_angles + 4],
                    feather_rates=s[it.S.feather_rates : it.S.feather_rates + 4],
                )
                F_world = (R @ a.element_forces_body.reshape(-1, 3).T).T
                x_k = (
                    s[it.S.position : it.S.position + 3]
                    + (R @ a.element_points_body.reshape(-1, 3).T).T
                )
                x_c = _system_com(sim, kern)
                force = F_world.sum(0) + np.array([0.0, 0.0, -G * p.mass.total_mass])
                torque = np.cross(x_k - x_c, F_world).sum(0)
                loads = (force, torque, np.abs(F_world.sum(0)).max())
            if j < 4:
                sim.step(sim.fdc_nominal, dt)

        def rate(x):
            x = np.array(x)
            return (x[0] - 8 * x[1] + 8 * x[3] - x[4]) / (12 * dt)

        force, torque, aero_scale = loads
        assert aero_scale > 0.02  # real air loads (weight is 0.196 N)
        np.testing.assert_allclose(rate(P), force, rtol=0, atol=1e-4 * np.abs(force).max())
        np.testing.assert_allclose(rate(L), torque, rtol=0, atol=1e-4 * np.abs(torque).max())


# 6. free fall
def test_free_fall():
    p = _params({**AIR_OFF, **CRANK_HELD})
    sim = Simulator(p)
    v0 = np.array([0.5, -0.2, 1.0])
    sim.reset(pitch=0.3, roll=-0.5, yaw=0.2, velocity_world=v0, crank_angle=1.0)
    # body acceleration straight from the equations of motion at the initial state
    kern = Kernels(p)
    s = sim.get_state()[0]
    y = s[0 : it.NY].copy()
    R = s[it.S.R_world_body : it.S.R_world_body + 9].reshape(3, 3).copy()
    ks = sim.ks_wing_angles()[0].reshape(2, 2)
    ks = np.column_stack([ks, np.zeros((2, 2))])
    lens = s[it.S.fdc_lengths : it.S.fdc_lengths + 8].reshape(2, 4).copy()
    dy = np.empty(it.NY)
    assert it.derivative(y, R, ks, lens, np.zeros((2, 4)), np.zeros((2, 4)), np.zeros(3),
                         kern.g, kern.mp, kern.strips, kern.ws, dy)  # fmt: skip
    np.testing.assert_allclose(dy[3:6], [0.0, 0.0, -G], rtol=0, atol=1e-9)
    np.testing.assert_allclose(dy[10:17], 0.0, rtol=0, atol=1e-9)  # no wing or body rotation
    th0, R0 = sim.wing_angles()[0], sim.rotation()[0]
    t = 0.3
    sim.step(sim.fdc_nominal, t)
    expected = v0 * t + np.array([0.0, 0.0, -0.5 * G * t * t])
    np.testing.assert_allclose(sim.position()[0], expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        sim.body_velocity()[0], v0 + np.array([0.0, 0.0, -G * t]), rtol=0, atol=1e-9
    )
    np.testing.assert_allclose(sim.wing_angles()[0], th0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sim.rotation()[0], R0, rtol=0, atol=1e-12)


# 7. mirror symmetry
def test_mirror_symmetric_flight_stays_in_plane(dt=DEFAULT_DT):
    # (at dt = 5e-4 the round-off asymmetry (1e-15) grows to 1e-2 in ~30 ms: the unstable RK4
    # step of test_time_step_inside_rk4_stability_region)
    """Symmetric FDCs, level start, no lateral motion: with air and gravity on, the motion stays
    in the body's symmetry plane. (Checked on R's off-plane entries rather than Euler roll and
    yaw, which jump to pi when the open-loop robot pitches over the vertical.)"""
    sim = Simulator(_params({"sim.dt": dt}))
    sim.reset(pitch=0.3, velocity_world=(0.5, 0.0, 0.2), omega_body=(0.0, 1.0, 0.0))
    refs = sim.fdc_min + np.array([0.3, 0.6, 0.2, 0.8]) * (sim.fdc_max - sim.fdc_min)
    worst = 0.0
    upright = 0
    for k in range(50):
        sim.step(sim.fdc_nominal if k < 25 else refs, 0.01)
        R = sim.rotation()[0]
        w = sim.wing_angles()[0]
        lateral = [R[0, 1], R[1, 0], R[1, 2], R[2, 1], R[1, 1] - 1.0,
                   sim.position()[0, 1], sim.body_velocity()[0, 1],
                   sim.omega_body()[0, 0], sim.omega_body()[0, 2],
                   w[0] - w[2], w[1] - w[3]]  # fmt: skip
        worst = max(worst, np.max(np.abs(lateral)))
        if R[0, 0] > 0.0 and R[2, 2] > 0.0:  # not pitched over: the Euler angles agree
            worst = max(worst, abs(sim.roll()[0]), abs(sim.yaw()[0]))
            upright += 1
    assert not sim.diverged()[0]
    assert worst < 1e-12, worst
    assert upright >= 5
    assert np.linalg.norm(sim.position()[0]) > 0.05  # it did fly somewhere


def _stiff_mode_amplification(dt, corner, samples=20):
    """Max over a flap cycle of |R_RK4(dt lambda)| over the eigenvalues lambda of the massed
    subsystem linearized about its configuration (KS held, velocities zero; springs and dampers
    by central differences of f), R_RK4(z) = 1 + z + z^2/2 + z^3/6 + z^4/24. Above 1 the step
    amplifies that mode. ``corner``: None (nominal FDCs) or 0/1 per FDC for the box corner.
    Also returns the largest |lambda| (rad/s)."""
    p = _params({"aero.enabled": False, "world.gravity": 0.0})
    kern = Kernels(p)
    sim = Simulator(p)
    if corner is None:
        refs = sim.fdc_nominal
    else:
        refs = np.where(np.array(corner) == 1, sim.fdc_max, sim.fdc_min)
    sim.reset(fdc_lengths=refs)
    worst, lam_max = 0.0, 0.0
    h = 1e-7
    for _ in range(samples):
        sim.step(refs, 0.1 / samples)
        st = sim.get_state()[0]
        ks = np.column_stack([sim.ks_wing_angles()[0].reshape(2, 2), np.zeros((2, 2))])
        base = {
            "v": np.zeros(3),
            "th": st[it.S.wing_angles : it.S.wing_angles + 4].copy(),
            "thd": np.zeros(4),
            "R": st[it.S.R_world_body : it.S.R_world_body + 9].reshape(3, 3).copy(),
            "omega": np.zeros(3),
            "ks": ks,
            "lens": st[it.S.fdc_lengths : it.S.fdc_lengths + 8].reshape(2, 4).copy(),
            "lensd": np.zeros((2, 4)),
            "lensdd": np.zeros((2, 4)),
        }
        M = kern.assemble(base)[0]
        K = np.zeros((NU, NU))
        C = np.zeros((NU, NU))
        for j in range(4):
            d = np.eye(4)[j] * h
            K[:, 3 + j] = -(
                kern.assemble({**base, "th": base["th"] + d})[1]
                - kern.assemble({**base, "th": base["th"] - d})[1]
            ) / (2 * h)
            C[:, 3 + j] = -(kern.assemble({**base, "thd": d})[1]
                            - kern.assemble({**base, "thd": -d})[1]) / (2 * h)  # fmt: skip
        Minv = np.linalg.inv(M)
        A = np.block([[np.zeros((NU, NU)), np.eye(NU)], [-Minv @ K, -Minv @ C]])
        lam = np.linalg.eigvals(A)
        lam = lam[np.abs(lam) > 1.0]  # the rigid-body modes are zero
        z = dt * lam
        amp = np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)
        worst = max(worst, amp.max())
        lam_max = max(lam_max, np.abs(lam).max())
    return worst, lam_max


@pytest.mark.parametrize("corner", [None, (1, 1, 1, 0)], ids=["nominal", "hi-hi-hi-lo"])
def test_time_step_inside_rk4_stability_region(corner, dt=DEFAULT_DT):
    amp, lam_max = _stiff_mode_amplification(dt, corner)
    assert lam_max > 2 * math.pi * 500  # the stiff coupling modes were found
    assert amp <= 1.0 + 1e-9, f"RK4 amplification {amp:.4f} per step at dt = {dt}"


def test_fdc_box_corners_fly():
    """Evidence of the box's flight criterion (params.VERIFIED_FDC_BOX_SCALE, docs/fdc_box.md):
    from the documented start, every corner of the box flies 0.5 s open loop without divergence
    and the massed wings stay within 8 deg RMS of the KS (nominal: < 2 deg)."""
    base = Simulator(_params())
    corners = np.array(
        [np.where([(c >> j) & 1 for j in range(4)], base.fdc_max, base.fdc_min) for c in range(16)]
    )
    sim = Simulator(_params(), num_robots=16, parallel=True)
    sim.reset(fdc_lengths=corners)
    err = []
    for k in range(250):
        sim.step(corners, 0.002)
        if k >= 50:
            err.append(sim.wing_angles()[:, :2] - sim.ks_wing_angles()[:, :2])
    assert not np.any(sim.diverged()), [sim.status_reason(i) for i in range(16)]
    rms_deg = np.degrees(np.sqrt(np.mean(np.square(err), axis=0)))
    assert np.all(rms_deg < 8.0), rms_deg


# 8. tracking of the KS
def test_massed_wings_track_the_ks():
    sim = Simulator(_params())
    sim.reset()
    sim.step(sim.fdc_nominal, 0.2)
    err = []
    for _ in range(500):  # 1 s sampled every 2 ms
        sim.step(sim.fdc_nominal, 0.002)
        err.append(sim.wing_angles()[0] - sim.ks_wing_angles()[0])
    assert not sim.diverged()[0]
    rms_deg = np.degrees(np.sqrt(np.mean(np.square(err), axis=0)))
    # default coupling: about 0.76 deg (humerus) and 1.6 deg (radius); docs/model.md §6 asks
    # for about 2 deg
    assert np.all(rms_deg < 2.0), rms_deg


# 9. batch = singles
def test_parallel_batch_equals_single_runs():
    seeds = [11, 12, 13, 14]
    singles = []
    for sd in seeds:
        s = Simulator()
        s.reset(seed=sd)
        singles.append(s)
    batch = Simulator(num_robots=4, parallel=True)
    batch.set_state(np.vstack([s.get_state() for s in singles]))
    rng = np.random.default_rng(9)
    refs = batch.fdc_nominal * rng.uniform(0.98, 1.1, size=(4, 4))  # calm references
    for _ in range(3):
        batch.step(refs, 0.05)
        for i, s in enumerate(singles):
            s.step(refs[i], 0.05)
    got = batch.get_state()
    want = np.vstack([s.get_state() for s in singles])
    assert not batch.diverged().any()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.ptp(batch.pitch()) > 1e-3  # the four robots really differ
    # per-robot reset arrays agree with single resets
    pitches = np.array([-0.2, 0.0, 0.3, 0.5])
    batch.reset(pitch=pitches, crank_angle=[0.0, 1.0, 2.0, 3.0])
    batch.step(batch.fdc_nominal, 0.05)
    for i in range(4):
        s = Simulator()
        s.reset(pitch=pitches[i], crank_angle=float(i))
        s.step(s.fdc_nominal, 0.05)
        np.testing.assert_allclose(batch.get_state()[i], s.get_state()[0], rtol=0, atol=1e-12)


# 10. input validation
def test_bad_inputs_raise_clear_errors():
    sim = Simulator(num_robots=2)
    nom = sim.fdc_nominal
    state0 = sim.get_state()
    with pytest.raises(ValueError, match="not finite"):
        sim.step(np.array([nom[0], np.nan, nom[2], nom[3]]), 0.01)
    with pytest.raises(ValueError, match=r"must have shape \(2, 4\)"):
        sim.step(nom[:3], 0.01)
    with pytest.raises(ValueError, match=r"must have shape \(2, 4\)"):
        sim.step(np.tile(nom, (3, 1)), 0.01)
    with pytest.raises(ValueError, match="outside the verified FDC box"):
        sim.step(sim.fdc_max * 1.01, 0.01)
    with pytest.raises(ValueError, match=r"\(L3c\).*outside the verified FDC box"):
        sim.step(np.array([nom[0], sim.fdc_min[1] * 0.9, nom[2], nom[3]]), 0.01)
    with pytest.raises(ValueError, match="multiple of dt"):
        sim.step(nom, 2.5 * sim.dt)
    for bad in (0.0, -0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="duration"):
            sim.step(nom, bad)
    for n in (0, -1, 1.5):
        with pytest.raises(ValueError, match="num_robots"):
            Simulator(num_robots=n)
    with pytest.raises(ValueError, match="pitch"):
        sim.reset(pitch=[0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="omega_body"):
        sim.reset(omega_body=(np.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match="outside the verified FDC box"):
        sim.reset(fdc_lengths=sim.fdc_min * 0.5)
    with pytest.raises(ValueError, match="state"):
        sim.set_state(state0[:, :10])
    # a rejected call changes nothing
    np.testing.assert_array_equal(sim.get_state(), state0)
    assert sim.time == 0.0
    # per-wing mode wants 8 values
    pw = Simulator(_params({"fdc.per_wing": True}))
    with pytest.raises(ValueError, match=r"must have shape \(1, 8\)"):
        pw.step(nom, 0.01)


# 11. divergence
def test_divergence_is_reported_not_propagated():
    sim = Simulator(num_robots=3, parallel=True)
    # robot 1 spins above SimParams.max_rate = 200 rad/s
    sim.reset(omega_body=[[0.0, 0.0, 0.0], [500.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    ref_sim = Simulator()
    ref_sim.reset()
    sim.step(sim.fdc_nominal, 0.01)
    ref_sim.step(ref_sim.fdc_nominal, 0.01)
    assert sim.diverged().tolist() == [False, True, False]
    assert sim.status()[1] != 0 and sim.status()[0] == 0
    # the first limit it passes: on the v1 robot its rate; on the robot as built (the default)
    # its feathering plates, loaded by the spin, throw it past the speed limit within the step
    assert sim.status_reason(1) in (
        "body angular rate above SimParams.max_rate",
        "body speed above SimParams.max_speed",
    )
    assert sim.status_reason(0) == "ok"
    # robot 2: a state whose next step overflows to non-finite numbers
    s = sim.get_state()
    s[2, it.S.velocity] = 1e200
    frozen2 = s[2].copy()
    sim.set_state(s, time=sim.time)
    assert not sim.diverged().any()  # set_state clears statuses: robot 1 must fail again
    frozen1 = sim.get_state()[1]
    sim.step(sim.fdc_nominal, 0.01)
    ref_sim.step(ref_sim.fdc_nominal, 0.01)
    assert sim.diverged().tolist() == [False, True, True]
    assert "non-finite" in sim.status_reason(2) or "speed" in sim.status_reason(2)
    st = sim.get_state()
    assert np.all(np.isfinite(st)), "a diverged robot left NaN/inf in the state"
    # diverged robots are frozen at their last healthy state; the healthy one kept stepping and
    # is bitwise what it would be alone
    sim.step(sim.fdc_nominal, 0.01)
    ref_sim.step(ref_sim.fdc_nominal, 0.01)
    st = sim.get_state()
    np.testing.assert_array_equal(st[1], frozen1)
    np.testing.assert_array_equal(st[2], frozen2)
    np.testing.assert_allclose(st[0], ref_sim.get_state()[0], rtol=0, atol=1e-12)
    assert np.all(np.isfinite(sim.pitch())) and np.all(np.isfinite(sim.kinetic_energy()[:2]))
    sim.set_state(st)  # a batch with diverged robots can be saved and restored


# 12. per-wing mode
def test_per_wing_mode_gives_sign_consistent_roll():
    p = _params({"fdc.per_wing": True})
    sim = Simulator(p)
    nom, hi = sim.fdc_nominal, sim.fdc_max
    left_long = np.concatenate([nom[:3], [hi[3]], nom])
    right_long = np.concatenate([nom, nom[:3], [hi[3]]])
    runs = {}
    for name, refs in (("left", left_long), ("right", right_long), ("same", np.tile(nom, 2))):
        sim.reset()
        sim.step(refs, 0.1)
        assert not sim.diverged()[0]
        runs[name] = (sim.roll()[0], sim.omega_body()[0], sim.rotation()[0], sim.position()[0])
    roll_l, om_l, R_l, x_l = runs["left"]
    roll_r, om_r, R_r, x_r = runs["right"]
    assert abs(roll_l) > 1e-3, roll_l  # a left/right L5b difference rolls the robot
    # swapping the wings mirrors the motion (y -> -y): roll, roll and yaw rates flip sign
    S = np.diag([1.0, -1.0, 1.0])
    np.testing.assert_allclose(roll_r, -roll_l, rtol=1e-9)
    np.testing.assert_allclose(om_r, om_l * [-1.0, 1.0, -1.0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(R_r, S @ R_l @ S, rtol=0, atol=1e-9)
    np.testing.assert_allclose(x_r, S @ x_l, rtol=0, atol=1e-12)
    # equal per-wing references are exactly the symmetric mode
    assert abs(runs["same"][0]) < 1e-12
    sym = Simulator(_params())
    sym.reset()
    sym.step(sym.fdc_nominal, 0.1)
    np.testing.assert_allclose(runs["same"][2], sym.rotation()[0], rtol=0, atol=1e-12)
