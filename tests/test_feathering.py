"""Passive feathering of the plates (docs/feathering.md): each plate turns about its bone
against a torsional spring and damper, driven by its elements' aerodynamic moment."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams, AeroParams, ParameterError
from aerobat_gym.physics import integrate as it
from aerobat_gym.physics.aero import evaluate_aero, feather_inertia
from aerobat_gym.physics.loads import held_body_loads, wing_cycle
from aerobat_gym.physics.simulator import Simulator

#: The plates as built, rigid, on the v1 robot (no inflow, no body drag, the fast FDC loop):
#: the feathering alone, as docs/feathering.md measures it; :func:`_feathered` frees them. The
#: default robot (as built, feathering on) has its own checks at the end.
AS_BUILT = AerobatParams.paper_2021().replace(AeroParams.as_built_overrides())


def _feathered(k_radius=0.04, **extra):
    return AS_BUILT.replace(
        {
            "feathering.enabled": True,
            "feathering.stiffness_radius": k_radius,
            "feathering.stiffness_humerus": k_radius / 20.0,
            **extra,
        }
    )


def _flow_case(rng):
    """A random instant: wing angles and rates, body velocity and rates, feathering."""
    return dict(
        wing_angles=rng.uniform(-0.8, 0.8, 4),
        wing_rates=rng.uniform(-30.0, 30.0, 4),
        v_world=rng.uniform(-3.0, 3.0, 3),
        omega_body=rng.uniform(-2.0, 2.0, 3),
        feather_angles=rng.uniform(-0.6, 0.6, 4),
        feather_rates=rng.uniform(-20.0, 20.0, 4),
    )


def test_feather_moment_is_the_moment_of_the_element_forces_about_the_bone():
    """The kernel's generalized force on each feathering angle equals, computed here from the
    element forces and their points alone, the moment about the bone line along the axis of a
    positive (trailing edge up) turn: +e_s (outward) on the left wing, -e_s on the right."""
    p = AS_BUILT
    rng = np.random.default_rng(3)
    nh = p.aero.n_strips_proximal * p.aero.n_chordwise
    for _ in range(5):
        case = _flow_case(rng)
        a = evaluate_aero(params=p, **case)
        rigid = evaluate_aero(params=p, **{**case, "feather_angles": np.zeros(4)})
        for w, side in enumerate((1.0, -1.0)):
            for plate, rows in enumerate((slice(0, nh), slice(nh, None))):
                # unfeathered, every point of action lies on its strip's bone in (y, z)
                bone_yz = rigid.element_points_body[w, rows, 1:]
                axis = np.array([0.0, *(bone_yz[-1] - bone_yz[0])])
                axis *= side / np.linalg.norm(axis)
                r = a.element_points_body[w, rows].copy()
                r[:, 0] -= p.ks_plane_x
                r[:, 1:] -= bone_yz
                moment = np.cross(r, a.element_forces_body[w, rows]) @ axis
                assert a.feather_moments[2 * w + plate] == pytest.approx(
                    moment.sum(), rel=1e-9, abs=1e-12
                )


def test_zero_feathering_is_the_rigid_plate_bit_for_bit():
    rng = np.random.default_rng(4)
    case = _flow_case(rng)
    del case["feather_angles"], case["feather_rates"]
    a = evaluate_aero(params=AS_BUILT, **case)
    b = evaluate_aero(params=AS_BUILT, feather_angles=np.zeros(4), feather_rates=np.zeros(4),
                      **case)  # fmt: skip
    for f in ("force_body", "moment_body", "joint_torques", "element_forces_body"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_feathering_mirror_symmetry():
    """Mirroring the flight (y -> -y) swaps the wings: each plate's moment on its own
    feathering angle (trailing edge up on either wing) goes to its mirror image's."""
    rng = np.random.default_rng(5)
    swap = [2, 3, 0, 1]
    for _ in range(4):
        c = _flow_case(rng)
        m = {
            "wing_angles": c["wing_angles"][swap],
            "wing_rates": c["wing_rates"][swap],
            "v_world": c["v_world"] * [1, -1, 1],
            "omega_body": c["omega_body"] * [-1, 1, -1],
            "feather_angles": c["feather_angles"][swap],
            "feather_rates": c["feather_rates"][swap],
        }
        a = evaluate_aero(params=AS_BUILT, **c)
        b = evaluate_aero(params=AS_BUILT, **m)
        np.testing.assert_allclose(b.feather_moments, a.feather_moments[swap], rtol=1e-12,
                                   atol=1e-15)  # fmt: skip
        np.testing.assert_allclose(b.force_body, a.force_body * [1, -1, 1], atol=1e-14)


@pytest.fixture(scope="module")
def hover():
    """Held-body loads at pitch 0 and nominal FDCs: rigid, and feathered at k x 1, 10, 100."""
    out = {}
    for k in (None, 0.04, 0.4, 4.0):
        p = AS_BUILT if k is None else _feathered(k)
        out[k] = held_body_loads(wing_cycle(p.linkage.fdc_nominal, p, 72), params=p)
    return out


def test_no_load_no_twist():
    """The wings still in still air: the plates stay at zero feathering (and flapping, they
    twist)."""
    p = _feathered()
    sim = Simulator(p)
    sim.reset()
    sim.step(np.array(p.linkage.fdc_nominal), 0.05)
    assert np.abs(sim.named.state.feather_angles).max() > 1e-3  # loaded: it twists
    cyc = wing_cycle(p.linkage.fdc_nominal, p, 36)
    still = type(cyc)(cyc.fdc_lengths, cyc.crank, cyc.wing_angles, np.zeros_like(cyc.wing_rates))
    np.testing.assert_array_equal(held_body_loads(still, params=p).feather_angles, 0.0)


def test_twist_is_mirror_symmetric_in_symmetric_flight(hover):
    f = hover[0.04].feather_angles
    np.testing.assert_allclose(f[:, :2], f[:, 2:], atol=1e-12)


def test_trailing_edge_lags_the_stroke_and_makes_thrust(hover):
    """The radius plate's trailing edge rises on the downstroke and falls on the upstroke,
    so the normal force tilts forward on both: the held body feels a forward (body x) force
    that the rigid plates, which make their force along the stroke, do not."""
    f = hover[0.04].feather_angles[:, 1]
    assert f.max() > math.radians(10.0) and f.min() < -math.radians(10.0)
    assert hover[None].mean_force_world[0] == pytest.approx(0.0, abs=1e-4)
    assert hover[0.04].mean_force_world[0] > 0.2 * hover[0.04].weight


def test_stiff_plates_tend_to_the_rigid_plate_as_one_over_k(hover):
    rigid = hover[None].mean_force_world
    d10 = np.linalg.norm(hover[0.4].mean_force_world - rigid)
    d100 = np.linalg.norm(hover[4.0].mean_force_world - rigid)
    assert d100 < d10
    # the difference falls as 1/k: x10 stiffer, about /10
    assert 5.0 < d10 / d100 < 20.0
    twist = [np.abs(hover[k].feather_angles).max() for k in (0.04, 0.4, 4.0)]
    assert twist[0] > twist[1] > twist[2]
    assert twist[2] < math.radians(2.0)


def test_simulator_feathering_matches_off_at_stiff_limit():
    """In free flight the stiff-plate trajectory approaches the rigid one as k grows."""
    dt = 1.0 / 2000.0
    rates = []
    for p in (
        AS_BUILT.replace({"sim.dt": dt}),
        _feathered(0.4, **{"sim.dt": dt}),
        _feathered(4.0, **{"sim.dt": dt}),
    ):
        sim = Simulator(p)
        sim.reset()
        sim.step(np.array(p.linkage.fdc_nominal), 0.2)
        assert not sim.diverged().any()
        rates.append(sim.named.state.omega_body.copy())
    d10 = np.linalg.norm(rates[1] - rates[0])
    d100 = np.linalg.norm(rates[2] - rates[0])
    assert d100 < 0.25 * d10


def test_stiffness_too_stiff_for_the_step_is_refused():
    # omega_n = sqrt(4 / 6.7e-6) = 770 rad/s: omega_n dt = 1.9 at 2.5 ms
    p = AS_BUILT.replace({"feathering.enabled": True, "feathering.stiffness_radius": 4.0})
    with pytest.raises(ValueError, match=r"stiffness_radius = 4.0 is too stiff for dt"):
        Simulator(p)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("feathering.stiffness_radius", 0.0),
        ("feathering.stiffness_radius", math.nan),
        ("feathering.stiffness_humerus", 100.0),
        ("feathering.damping_ratio", -0.1),
        ("feathering.enabled", 1),
    ],
)
def test_bad_feathering_parameters_are_refused(key, value):
    with pytest.raises(ParameterError, match=key.split(".")[1]):
        AS_BUILT.replace({key: value})


def test_apparent_inertia_about_the_leading_edge():
    """9 pi rho c^4 b / 128 for a plate hinged at its leading edge (Theodorsen, a = -1)."""
    ap = AS_BUILT.aero
    ih, ir = feather_inertia(ap)
    c = ap.plate_chord
    assert ir == pytest.approx(9.0 * math.pi * ap.rho * c**4 * ap.radius_plate_span / 128.0,
                               rel=1e-12)  # fmt: skip
    assert ih == pytest.approx(9.0 * math.pi * ap.rho * c**4 * ap.humerus_plate_span / 128.0,
                               rel=1e-12)  # fmt: skip


def test_feathering_state_is_off_and_zero_on_the_v1_robot_and_on_by_default():
    v1 = AerobatParams.paper_2021()
    sim = Simulator(v1)
    sim.reset()
    sim.step(np.array(v1.linkage.fdc_nominal), 0.05)
    np.testing.assert_array_equal(sim.named.state.feather_angles, 0.0)
    assert sim.arrays.kin[0, it.KIN.feather_on] == 0.0
    sim = Simulator(AerobatParams())
    sim.reset()
    sim.step(np.array(v1.linkage.fdc_nominal), 0.05)
    assert sim.arrays.kin[0, it.KIN.feather_on] == 1.0
    assert np.all(np.isfinite(sim.named.state.feather_angles))
    assert np.any(sim.named.state.feather_angles != 0.0)  # the flapping load twists the plates


def test_paper_2021_preset_is_the_v1_model():
    """The v1 tasks' model: every mechanism of the as-built wing off (its values are frozen by
    tests/test_params.py::test_paper_2021_is_frozen), and the v1 envs run on it."""
    import gymnasium as gym

    import aerobat_gym  # noqa: F401  (registers the ids)

    v1 = AerobatParams.paper_2021()
    assert not v1.feathering.enabled and not v1.inflow.enabled and not v1.body_drag.enabled
    assert v1.aero.plate_chord_ahead == 0.5 and v1.fdc.v_max == math.inf
    assert v1.aero.reverse_flow == "symmetric" and v1.aero.profile_drag_coefficient == 0.0
    env = gym.make("Aerobat/PitchHold-v1")
    assert env.unwrapped.sim.params == v1
    env.close()


def test_as_built_preset_turns_every_mechanism_on():
    p = AerobatParams.as_built()
    assert p == AerobatParams()  # the defaults
    assert p.feathering.enabled and p.inflow.enabled
    assert p.aero.plate_chord_ahead == 0.0 and p.aero.reverse_flow == "spar_led"
    assert p.body_drag.cda_axial > 0.0 and p.fdc.v_max < math.inf
    assert AerobatParams.as_built(**{"mass.balance": -0.01}).mass.balance == -0.01


def test_first_stage_ignores_the_previous_robots_rates():
    """The stage scratch is shared by a batch's robots: at the first stage the rates left by
    the robot before (NaN if it diverged) must not enter the stage inputs."""
    zs = np.zeros((12, 3))
    fs = np.zeros((7, 8))
    zs[0] = (0.1, 0.2, 0.3)
    fs[0] = np.arange(8.0)
    zs[2] = np.nan
    fs[2] = np.nan
    it._mech_stage(True, True, 0.0, 0.0025, zs, fs, zs[2], fs[2])
    np.testing.assert_array_equal(zs[1], zs[0])
    np.testing.assert_array_equal(fs[1], fs[0])
    zs[2], fs[2] = 1.0, 2.0
    it._mech_stage(True, True, 0.5, 0.0025, zs, fs, zs[2], fs[2])
    np.testing.assert_allclose(zs[1], zs[0] + 0.5 * 0.0025)
    np.testing.assert_allclose(fs[1], fs[0] + 0.5 * 0.0025 * 2.0)


def test_on_the_default_robot_no_load_no_twist_and_the_twist_is_mirror_symmetric():
    """The robot as built, its feathering on: the still wings in still air keep the plates
    flat, and in level hover with symmetric FDCs the left and right twists are equal."""
    p = AerobatParams()
    assert p.feathering.enabled
    cyc = wing_cycle(p.linkage.fdc_nominal, p, 36)
    still = type(cyc)(cyc.fdc_lengths, cyc.crank, cyc.wing_angles, np.zeros_like(cyc.wing_rates))
    np.testing.assert_array_equal(held_body_loads(still, params=p).feather_angles, 0.0)
    f = held_body_loads(cyc, params=p).feather_angles
    assert np.abs(f).max() > 1e-3  # flapping, it twists
    np.testing.assert_allclose(f[:, :2], f[:, 2:], atol=1e-12)
