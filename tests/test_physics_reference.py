"""The kernels reproduce the physics recorded by the kernels before their speed optimizations.

``tests/data/physics_reference.npz`` was recorded by ``tests/reference/record_physics.py`` with
those kernels: random flight states of five cases (rigid and spring coupling, per-wing FDCs,
the lab planform, a domain-randomized robot), each stepped by one ``dt`` and by one 50 Hz
control period, their momenta and energies, and seeded resets. A faster kernel must give the
same physics to round-off: one step within 1e-12 relative per state block, a control period
within 1e-10 (eight steps of round-off growth), momenta, energies and resets within 1e-12.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator
from aerobat_gym.physics import integrate as it

DATA = np.load(Path(__file__).parent / "data" / "physics_reference.npz")
CASES = sorted({k.split("/")[0] for k in DATA.files})

#: State blocks compared with their own scale (a length in metres and an angle in radians
#: must not share one).
BLOCKS = {
    "position": slice(it.S.position, it.S.position + 3),
    "velocity": slice(it.S.velocity, it.S.velocity + 3),
    "wing_angles": slice(it.S.wing_angles, it.S.wing_angles + 4),
    "wing_rates": slice(it.S.wing_rates, it.S.wing_rates + 4),
    "omega": slice(it.S.omega_body, it.S.omega_body + 3),
    "R": slice(it.S.R_world_body, it.S.R_world_body + 9),
    "crank": slice(it.S.crank_angle, it.S.crank_angle + 1),
    "crank_rate": slice(it.S.crank_rate, it.S.crank_rate + 1),
    "fdc": slice(it.S.fdc_lengths, it.S.fdc_lengths + 8),
    "fdc_rates": slice(it.S.fdc_rates, it.S.fdc_rates + 8),
    "ks": slice(it.S.ks_angles, it.S.ks_angles + 12),
}


def _params(text: str) -> AerobatParams:
    # the recorded overrides are on the v1 robot, the defaults when they were recorded
    return AerobatParams.paper_2021().replace(json.loads(text))


def _sim(case: str) -> Simulator:
    p = _params(str(DATA[f"{case}/params"]))
    n = DATA[f"{case}/state"].shape[0]
    sim = Simulator(p, num_robots=n, parallel=False)
    robot = json.loads(str(DATA[f"{case}/robot_params"]))
    if robot is not None:
        rp = AerobatParams.paper_2021().replace(robot)
        for i in range(n):
            sim.set_robot_params(i, rp)
    return sim


def _assert_state_close(got: np.ndarray, want: np.ndarray, rtol: float) -> None:
    for name, sl in BLOCKS.items():
        scale = np.max(np.abs(want[:, sl]), axis=1)
        err = np.max(np.abs(got[:, sl] - want[:, sl]), axis=1)
        rel = err / np.where(scale > 0.0, scale, 1.0)
        assert rel.max() <= rtol, f"{name}: relative error {rel.max():.2e} > {rtol:g}"


@pytest.mark.parametrize("case", CASES)
def test_one_step_reproduces_the_recorded_kernels(case: str) -> None:
    sim = _sim(case)
    sim.set_state(DATA[f"{case}/state"])
    sim.set_wind(DATA[f"{case}/winds"])
    refs = DATA[f"{case}/refs"]
    sim.step(refs, sim.dt)
    np.testing.assert_array_equal(sim.status(), DATA[f"{case}/status_step"])
    _assert_state_close(sim.get_state(), DATA[f"{case}/out_step"], 1e-12)
    sim.set_state(DATA[f"{case}/state"])
    sim.step(refs, 0.02)
    np.testing.assert_array_equal(sim.status(), DATA[f"{case}/status_control"])
    _assert_state_close(sim.get_state(), DATA[f"{case}/out_control"], 1e-10)


@pytest.mark.parametrize("case", CASES)
def test_momenta_and_energies_reproduce_the_recorded_kernels(case: str) -> None:
    sim = _sim(case)
    sim.set_state(DATA[f"{case}/state"])
    want = DATA[f"{case}/energetics"]
    got = np.column_stack(
        [sim.linear_momentum(), sim.angular_momentum(), sim.kinetic_energy(),
         sim.potential_energy()]
    )  # fmt: skip
    for name, sl in (("P", slice(0, 3)), ("L", slice(3, 6)), ("T", slice(6, 7)),
                     ("V", slice(7, 8))):  # fmt: skip
        scale = np.max(np.abs(want[:, sl]), axis=1)
        rel = np.max(np.abs(got[:, sl] - want[:, sl]), axis=1) / scale
        assert rel.max() <= 1e-12, f"{name}: relative error {rel.max():.2e}"


@pytest.mark.parametrize("case", CASES)
def test_resets_reproduce_the_recorded_kernels(case: str) -> None:
    sim = _sim(case)
    for kw, want in zip(
        json.loads(str(DATA[f"{case}/reset_kwargs"])), DATA[f"{case}/resets"], strict=True
    ):
        sim.reset(**{k: np.asarray(v) if isinstance(v, list) else v for k, v in kw.items()})
        _assert_state_close(sim.get_state(), want, 1e-12)
