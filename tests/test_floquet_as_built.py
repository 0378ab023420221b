"""The Floquet analysis with the as-built model's whole state (``studies.reproduction.floquet``):
the feathering and the inflow in the reduced state, perturbed through
``Simulator.set_mechanisms``, split by the mirror into a longitudinal and a lateral block; the
paper's 17-state map unchanged."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator
from aerobat_gym.studies.reproduction import floquet as fq
from aerobat_gym.studies.reproduction.flights import wingbeat_period

ROOT = Path(__file__).resolve().parent.parent
REF = math.radians(33.0)
#: An as-built point beside the calibrated one: the first bounded point of the grid search
#: (docs/as_built_flight.md, "Stability", quotes its multipliers).
OVERRIDES = {
    "mass.balance": 0.0,
    "feathering.stiffness_radius": 0.09,
    "feathering.stiffness_humerus": 0.0045,
}
ZP = np.array([8.52, 7.25, 10.9005, 10.58]) * 1e-3
KC = np.array([0.0129, 0.0022, -0.0075, -0.0033])
#: A short settle (20 wingbeats): the structure of the map, not the cycle's figures.
SETTLE = 2.0


@pytest.fixture(scope="module")
def params() -> AerobatParams:
    return AerobatParams.as_built(**OVERRIDES)


@pytest.fixture(scope="module")
def result(params):
    return fq.floquet_multipliers(ZP, KC, REF, params=params, settle_s=SETTLE)


def _scaled(result, params) -> np.ndarray:
    """The monodromy in finite-difference steps, D^-1 M D with D = diag(eps): entry (i, j) is
    component i's change, in its own steps, after one wingbeat from a step of component j."""
    e = fq.reduced_state(params).eps
    return result.monodromy * e[None, :] / e[:, None]


def test_paper_model_keeps_its_17_components() -> None:
    layout = fq.reduced_state(AerobatParams.paper_2021())
    assert layout.names == fq.STATE_NAMES
    np.testing.assert_array_equal(layout.eps, fq.EPS)
    assert layout.longitudinal == fq.LONGITUDINAL and layout.lateral == fq.LATERAL


def test_paper_model_multipliers_are_the_documented_ones() -> None:
    """The paper's model at the shipped eq. (8) values gives the multipliers that
    docs/data/reproduction/reproduction-seed0.json records."""
    doc = json.loads((ROOT / "docs/data/reproduction/reproduction-seed0.json").read_text())
    p = AerobatParams.paper_2021()
    s = p.pitch_control
    np.testing.assert_allclose(np.array(doc["ours"]["l_ref_zp_mm"]) * 1e-3, s.l_ref_zp, rtol=1e-12)
    np.testing.assert_allclose(doc["ours"]["K_c_m_per_rad"], s.K_c, rtol=1e-12)
    r = fq.floquet_multipliers(s.l_ref_zp, s.K_c, s.pitch_ref, params=p)
    assert r.monodromy.shape == (17, 17)
    for block in ("longitudinal", "lateral"):
        want = np.array(doc["floquet"][f"{block}_re_im_abs"])
        got = getattr(r, block)
        np.testing.assert_allclose(got.real, want[:, 0], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(got.imag, want[:, 1], rtol=1e-9, atol=1e-12)


def test_as_built_blocks(result, params) -> None:
    layout = fq.reduced_state(params)
    assert layout.size == 34 and result.monodromy.shape == (34, 34)
    assert len(result.longitudinal) == 22 and len(result.lateral) == 12
    assert sorted(layout.longitudinal + layout.lateral) == list(range(34))
    assert np.all(np.isfinite(result.longitudinal)) and np.all(np.isfinite(result.lateral))
    assert result.lateral_vectors.shape == (12, 12)
    # every odd quantity is lateral: v_y, the x and z rotations and rates, the plates' left/right
    # differences, the inflow's y components
    lateral = {layout.names[i] for i in layout.lateral}
    assert lateral == {
        "v_y", "rot_x", "rot_z", "omega_x", "omega_z", "feather_humerus_anti",
        "feather_radius_anti", "feather_humerus_anti_rate", "feather_radius_anti_rate",
        "inflow_v_y", "inflow_force_y", "inflow_sum_y",
    }  # fmt: skip


def test_as_built_heading_is_a_neutral_direction(result) -> None:
    # a turn about the world vertical changes nothing, with the mechanisms too
    assert np.min(np.abs(result.lateral - 1.0)) < max(1e-3, result.cycle_change)


def test_mirror_splits_the_map(result, params) -> None:
    """The off-diagonal blocks vanish in exact arithmetic for any eps (a symmetric perturbation
    keeps the flight symmetric; +eps and -eps of an odd one fly mirror images, whose even
    components agree), so what is there is round-off: the copies' odd components are at most
    ~1e-13 in their units after 20 wingbeats from a symmetric start, and the smallest step is
    1e-7, so an entry is below 1e-6 of a step. Coordinates with a wrong parity (the plates'
    means taken as odd) would couple the blocks at the size of the map's entries."""
    S = _scaled(result, params)
    layout = fq.reduced_state(params)
    lon, lat = list(layout.longitudinal), list(layout.lateral)
    assert np.abs(S[np.ix_(lat, lon)]).max() < 1e-6
    assert np.abs(S[np.ix_(lon, lat)]).max() < 1e-6
    # the blocks themselves are of order one
    assert np.abs(S[np.ix_(lon, lon)]).max() > 0.1 and np.abs(S[np.ix_(lat, lat)]).max() > 0.1
    # the negative control: the feathering means put with the odd components
    means = [layout.names.index(n) for n in fq.FEATHER_NAMES if "_sym" in n]
    wrong_lat = lat + means
    wrong_lon = [i for i in lon if i not in means]
    assert np.abs(S[np.ix_(wrong_lat, wrong_lon)]).max() > 1e-3


def test_mechanism_perturbations_move_the_state(result, params) -> None:
    """Each feathering and inflow component's column is not zero: a step of it changes the
    state after one wingbeat (the mean force's and the revolution integral's too, so both are
    memory at the sample)."""
    S = _scaled(result, params)
    names = fq.reduced_state(params).names
    for name in fq.FEATHER_NAMES + fq.INFLOW_NAMES:
        j = names.index(name)
        assert np.linalg.norm(S[:, j]) > 1e-2, name


def test_a_feathering_angle_changes_the_next_wingbeat(result, params) -> None:
    """Directly: one plate's angle moved by 1 mrad at the sample, the body's state and the
    plates' after one wingbeat differ from the unperturbed copy's."""
    sim = Simulator(params, num_robots=2, parallel=False)
    sim.set_state(np.repeat(result.base_state[None], 2, axis=0))
    f = np.array(sim.named.state.feather_angles[1])
    f[1] += 1e-3  # the left radius plate
    sim.set_mechanisms(1, feather_angles=f)
    ticks = round(wingbeat_period(params) / params.pitch_control.control_dt)
    fq._fly_ticks(sim, ZP, KC, REF, ticks, params.pitch_control.control_dt)
    assert np.abs(sim.omega_body()[1] - sim.omega_body()[0]).max() > 1e-6
    assert np.abs(np.diff(sim.named.state.feather_angles, axis=0)).max() > 1e-6


def test_the_revolution_time_is_the_clock_at_the_sample(result, params) -> None:
    """The docstring's claim: at the sample the crank is where the flight started (-pi/2), a
    quarter revolution past the wrap at pi, so the time into the revolution is a quarter
    period (not state) and the force integral holds a quarter revolution (state)."""
    sim = Simulator(params)
    sim.set_state(result.base_state[None])
    assert sim.crank_angle()[0] == pytest.approx(-0.5 * math.pi, abs=1e-9)
    assert sim.named.state.inflow_time[0] == pytest.approx(wingbeat_period(params) / 4, rel=1e-9)
    assert abs(sim.named.state.inflow_sum[0, 2]) > 0.0


def test_set_mechanisms_writes_and_validates(params) -> None:
    sim = Simulator(params, num_robots=2)
    sim.set_mechanisms(1, feather_angles=[0.1, 0.2, 0.3, 0.4], inflow_sum=[1e-3, 0.0, 2e-3])
    np.testing.assert_array_equal(sim.named.state.feather_angles[1], [0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(sim.named.state.inflow_sum[1], [1e-3, 0.0, 2e-3])
    assert np.all(sim.named.state.feather_angles[0] == 0.0)
    with pytest.raises(ValueError, match=r"feather_rates must be 4 finite values"):
        sim.set_mechanisms(0, feather_rates=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"inflow_velocity must be 3 finite values"):
        sim.set_mechanisms(0, inflow_velocity=[0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match=r"i = 2 is outside \[0, 2\)"):
        sim.set_mechanisms(2, feather_angles=np.zeros(4))
    rigid = Simulator(AerobatParams.paper_2021())
    with pytest.raises(ValueError, match=r"feather_angles given for robot 0, whose feathering"):
        rigid.set_mechanisms(0, feather_angles=np.zeros(4))
    with pytest.raises(ValueError, match=r"inflow_mean_force given for robot 0, whose inflow"):
        rigid.set_mechanisms(0, inflow_mean_force=np.zeros(3))


def test_spring_coupling_is_refused() -> None:
    p = AerobatParams.paper_2021().replace({"coupling.model": "spring", "sim.dt": 1.0 / 3000.0})
    s = p.pitch_control
    with pytest.raises(ValueError, match=r"coupling.model = 'spring'"):
        fq.floquet_multipliers(s.l_ref_zp, s.K_c, s.pitch_ref, params=p)
