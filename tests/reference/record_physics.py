"""Record one physics step of the simulator from random states, for the kernel-equality test.

The recording was made once, by the kernels before their speed optimizations, and is committed
as ``tests/data/physics_reference.npz``; ``tests/test_physics_reference.py`` checks that the
kernels reproduce it. Running this script again with changed kernels records the changed
kernels, which defeats the test: do that only when a kernel's physics changes on purpose, and
say so in the commit. The script refuses to overwrite an existing file unless given
``--force``.

Usage::

    python tests/reference/record_physics.py [--force] [OUT]

Per case (coupling model, FDC mode, planform, a domain-randomized robot), 16 states are made by
flying robots from randomized starts under random FDC references for random times, then
perturbing body rates, velocity and the references; each is stepped once (one ``dt``) and for
one 50 Hz control period, and its momenta and energies are read. Resets (seeded, with FDC
lengths and attitudes off the defaults) are recorded too.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator

N = 16
CASES = {
    "rigid": {},
    "spring": {"coupling.model": "spring"},
    "rigid_per_wing": {"fdc.per_wing": True},
    "rigid_lab": {
        "aero.planform": "lab",
        "linkage.offset_x": -42e-3,
        "mass.balance": None,
    },
}


def _params(overrides: dict) -> AerobatParams:
    """The case's overrides on the v1 robot (the defaults when the cases were recorded)."""
    return AerobatParams.paper_2021().replace(overrides)


def _randomized_robot(base: AerobatParams) -> AerobatParams:
    """A domain-randomized robot that keeps the base KS plane (masses scaled)."""
    m = base.mass
    return base.replace(
        {
            "linkage.offset_x": base.ks_plane_x,
            "mass.balance": None,
            "mass.body_mass": m.body_mass * 1.07,
            "mass.humerus_mass": m.humerus_mass * 0.93,
            "mass.radius_mass": m.radius_mass * 1.04,
            "aero.coefficient_scale": 1.05,
            "fdc.kp": base.fdc.kp * 0.8**2,
            "fdc.kd": base.fdc.kd * 0.8,
        }
    )


def random_refs(sim: Simulator, rng: np.random.Generator) -> np.ndarray:
    k = sim.num_fdc_refs
    lo = np.tile(sim.fdc_min, k // 4)
    hi = np.tile(sim.fdc_max, k // 4)
    return lo + (hi - lo) * rng.uniform(size=(sim.num_robots, k))


def record_case(name: str, overrides: dict, seed: int, dr: bool = False) -> dict:
    p = _params(overrides)
    rng = np.random.default_rng(seed)
    sim = Simulator(p, num_robots=N, parallel=False)
    robot = None
    if dr:
        robot = _randomized_robot(p)
        for i in range(N):
            sim.set_robot_params(i, robot)
    # fly to random states
    sim.reset(seed=seed, pitch=rng.uniform(-1.0, 1.0, N))
    for _ in range(int(rng.integers(5, 15))):
        sim.step(random_refs(sim, rng), 0.02)
    # the last references stay held for a few physics steps: FDC rates nonzero
    sim.step(random_refs(sim, rng), 4 * sim.dt)
    assert not sim.diverged().any(), name
    state = sim.get_state()
    from aerobat_gym.physics import integrate as it

    state[:, it.S.omega_body : it.S.omega_body + 3] += rng.normal(scale=3.0, size=(N, 3))
    state[:, it.S.velocity : it.S.velocity + 3] += rng.normal(scale=1.0, size=(N, 3))
    state[:, it.S.position : it.S.position + 3] = rng.normal(scale=2.0, size=(N, 3))
    refs = random_refs(sim, rng)
    winds = rng.normal(scale=1.0, size=(N, 3))
    sim.set_state(state)
    energetics = np.column_stack(
        [sim.linear_momentum(), sim.angular_momentum(), sim.kinetic_energy(),
         sim.potential_energy()]
    )  # fmt: skip
    sim.set_wind(winds)
    sim.step(refs, sim.dt)
    out1 = sim.get_state()
    status1 = sim.status()
    sim.set_state(state)
    sim.step(refs, 0.02)
    out_control = sim.get_state()
    status_control = sim.status()
    # resets
    resets, reset_kwargs = [], []
    for k in range(4):
        kw = {
            "seed": seed + k,
            "pitch": rng.uniform(-3.0, 3.0, N),
            "roll": rng.uniform(-0.5, 0.5, N),
            "crank_angle": rng.uniform(-3.0, 3.0, N),
            "fdc_lengths": random_refs(sim, rng),
        }
        if k == 3:
            kw = {}  # the documented default start
        sim.reset(**kw)
        resets.append(sim.get_state())
        reset_kwargs.append({key: np.asarray(v).tolist() for key, v in kw.items()})
    return {
        f"{name}/params": json.dumps(p.to_dict()),
        f"{name}/robot_params": json.dumps(robot.to_dict() if robot else None),
        f"{name}/state": state,
        f"{name}/refs": refs,
        f"{name}/winds": winds,
        f"{name}/energetics": energetics,
        f"{name}/out_step": out1,
        f"{name}/status_step": status1,
        f"{name}/out_control": out_control,
        f"{name}/status_control": status_control,
        f"{name}/resets": np.stack(resets),
        f"{name}/reset_kwargs": json.dumps(reset_kwargs),
    }


def main(argv: list[str]) -> int:
    args = argv[1:]
    force = "--force" in args
    args = [a for a in args if a != "--force"]
    if len(args) > 1 or any(a.startswith("-") for a in args):
        print(f"usage: {Path(argv[0]).name} [--force] [OUT]; got {argv[1:]}", file=sys.stderr)
        return 2
    out = Path(args[0]) if args else Path(__file__).resolve().parent.parent / "data"
    if out.is_dir():
        out = out / "physics_reference.npz"
    if out.exists() and not force:
        print(
            f"{out} exists: it is the committed reference. Re-record only when a kernel's "
            "physics changes on purpose, with --force.",
            file=sys.stderr,
        )
        return 1
    data: dict = {}
    for k, (name, overrides) in enumerate(CASES.items()):
        data.update(record_case(name, overrides, seed=100 + k))
    data.update(record_case("rigid_randomized", {}, seed=200, dr=True))
    np.savez_compressed(out, **data)
    print(f"wrote {out} ({out.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
