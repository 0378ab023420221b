"""The Simulator's Python API: per-robot parameters, step bounds and interrupts."""

from __future__ import annotations

import numpy as np
import pytest

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator


def test_randomized_robot_keeps_the_ks_plane_given_as_offset() -> None:
    """A domain-randomized robot keeps the base robot's KS plane: with ``mass.balance`` set,
    scaling the masses would move it, so its params name the plane (``linkage.offset_x``) and
    drop the balance; a mass error then shifts the CoM, as in a real robot."""
    # a balance off the wing line (the v1 robot's -22 mm): at a zero balance the wing line sits
    # on the body CoM whatever the masses, and there is nothing to move
    base = AerobatParams.paper_2021()
    sim = Simulator(base, num_robots=2)
    heavy = base.replace(
        {"linkage.offset_x": base.ks_plane_x, "mass.balance": None,
         "mass.body_mass": 1.1 * base.mass.body_mass}
    )  # fmt: skip
    sim.set_robot_params(1, heavy)
    moved = base.replace({"mass.body_mass": 1.1 * base.mass.body_mass})  # balance kept
    assert moved.ks_plane_x != base.ks_plane_x
    with pytest.raises(ValueError, match="KS-plane position"):
        sim.set_robot_params(1, moved)
    with pytest.raises(ValueError, match="linkage"):
        sim.set_robot_params(1, heavy.replace({"linkage.L1": 8e-3}))
    sim.step(np.tile(sim.fdc_nominal, (2, 1)), 0.02)
    assert not sim.diverged().any()


@pytest.mark.parametrize(
    "duration", [0.0, -0.01, float("nan"), float("inf"), 601.0, True, np.bool_(True), "0.02", 1e9]
)
def test_step_refuses_durations_outside_the_documented_range(duration) -> None:
    sim = Simulator()
    with pytest.raises(ValueError, match=r"duration must be a number of seconds in \(0, 600\]"):
        sim.step(sim.fdc_nominal, duration)
    assert sim.time == 0.0


@pytest.mark.parametrize("duration", [np.float64(0.02), np.float32(0.02), np.int64(1), 0.02, 1])
def test_step_accepts_numpy_scalars(duration) -> None:
    sim = Simulator()
    sim.step(sim.fdc_nominal, duration)
    assert sim.time == pytest.approx(float(duration), abs=1e-9)


def test_long_steps_run_in_chunks_that_ctrl_c_interrupts(monkeypatch) -> None:
    """Simulator.step(600 s) on one robot would run for many seconds in one compiled call;
    in chunks, a KeyboardInterrupt (what Ctrl-C raises; here the same signal path, raised as
    the third chunk returns, so no timer races the machine's load) takes effect at the next
    chunk, and the state and clock stay consistent with each other."""
    import _thread
    import signal

    from aerobat_gym.physics import simulator as sim_module
    from aerobat_gym.physics.simulator import CHUNK_ROBOT_STEPS, MAX_STEP_DURATION

    sim = Simulator()
    sim.step(sim.fdc_nominal, 0.01)  # compiled first
    chunks = []
    for name in ("run_serial", "run_parallel"):
        original = getattr(sim_module.it, name)

        def counted(*args, _original=original):
            _original(*args)
            chunks.append(1)
            if len(chunks) == 3:
                _thread.interrupt_main()  # Ctrl-C arriving during the third chunk

        monkeypatch.setattr(sim_module.it, name, counted)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # Python's own
    try:
        with pytest.raises(KeyboardInterrupt):
            sim.step(sim.fdc_nominal, MAX_STEP_DURATION)
    finally:
        signal.signal(signal.SIGINT, previous)
    chunk_seconds = CHUNK_ROBOT_STEPS * sim.dt
    assert len(chunks) == 3  # stopped at once, not after the 600 s
    assert 0.01 < sim.time <= 0.01 + 3 * chunk_seconds + 1e-9 < MAX_STEP_DURATION
    assert round((sim.time - 0.01) / chunk_seconds, 9).is_integer()  # whole chunks
    assert not sim.diverged()[0] and np.isfinite(sim.get_state()).all()


def test_reset_robots_resets_only_those_rows_as_reset_would() -> None:
    sim = Simulator(num_robots=3)
    sim.reset(seed=1)
    sim.step(np.tile(sim.fdc_nominal, (3, 1)), 0.05)
    before = sim.get_state()
    kw = {
        "roll": [0.1], "pitch": [2.5], "yaw": [-1.0], "velocity_world": [[0.1, 0.0, -0.3]],
        "omega_body": [[0.5, -0.2, 0.1]], "crank_angle": [1.3],
        "fdc_lengths": [sim.fdc_min + 0.3 * (sim.fdc_max - sim.fdc_min)],
    }  # fmt: skip
    sim.reset_robots([1], **kw)
    after = sim.get_state()
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    ref = Simulator(num_robots=1)
    ref.reset(**{k: np.asarray(v)[0] for k, v in kw.items()})
    np.testing.assert_array_equal(after[1], ref.get_state()[0])
    np.testing.assert_array_equal(sim.fdc_references()[1, :4], kw["fdc_lengths"][0])
    with pytest.raises(ValueError, match="pitch must be finite"):
        sim.reset_robots([0], **{**kw, "pitch": [float("nan")]})
    with pytest.raises(ValueError, match="outside the verified FDC box"):
        sim.reset_robots([0], **{**kw, "fdc_lengths": [sim.fdc_max * 1.1]})


@pytest.mark.parametrize("per_wing", [False, True])
def test_reset_robots_unvalidated_writes_the_validated_state(per_wing: bool) -> None:
    """``validate=False`` (the envs' resets) skips the checks, not the work: on strided column
    views, as the env passes them, it writes the state and references the checked path does."""
    params = AerobatParams().replace({"fdc.per_wing": per_wing})
    sims = [Simulator(params, num_robots=2) for _ in range(2)]
    k = sims[0].num_fdc_refs
    lo = np.tile(sims[0].fdc_min, k // 4)
    hi = np.tile(sims[0].fdc_max, k // 4)
    init = np.array([[0.1, 2.5, -1.0, 1.3, 0.5, -0.2, 0.1, 0.1, 0.0, -0.3, 0.0, 0.0]])
    fdc = lo + np.linspace(0.2, 0.7, k) * (hi - lo)
    for sim, validate in zip(sims, (True, False), strict=True):
        sim.reset(seed=3)
        sim.reset_robots(
            [1], roll=init[:, 0], pitch=init[:, 1], yaw=init[:, 2], crank_angle=init[:, 3],
            omega_body=init[:, 4:7], velocity_world=init[:, 7:10],
            fdc_lengths=fdc[None, :] if validate else fdc, validate=validate,
        )  # fmt: skip
    np.testing.assert_array_equal(sims[1].get_state(), sims[0].get_state())
    np.testing.assert_array_equal(sims[1].fdc_references(), sims[0].fdc_references())


def test_compiled_attitude_angles_equal_the_numpy_ones() -> None:
    """The compiled readers (the env's task step uses them) give the numpy functions' angles:
    pitch and bank to one unit in the last place (numpy's AVX-512 arctan2 and arcsin may differ
    from libm's there), the wrap and the rotation from Euler angles to the bit."""
    from aerobat_gym.physics import so3

    rng = np.random.default_rng(0)
    for _ in range(2000):
        roll, pitch, yaw = rng.uniform(-1.5, 1.5), rng.uniform(-3.14, 3.14), rng.uniform(-3, 3)
        R = so3.rotation_from_euler(roll, pitch, yaw)
        assert so3.pitch_angle(R) == pytest.approx(float(so3.pitch_of(R)), abs=5e-16)
        assert so3.bank_angle(R) == pytest.approx(float(so3.bank_of(R)), abs=5e-16)
        a = rng.uniform(-20.0, 20.0)
        assert so3.wrap_scalar(a) == float(so3.wrap_angle(a))
    for a in (-np.pi, np.pi, 0.0, 3 * np.pi, -3 * np.pi):
        assert so3.wrap_scalar(a) == float(so3.wrap_angle(a))
    np.testing.assert_allclose(so3.rotation_from_euler(0.2, 0.3, 0.4).T @ so3.rotation_from_euler(
        0.2, 0.3, 0.4), np.eye(3), atol=1e-15)  # fmt: skip


@pytest.mark.parametrize(("preset", "expected"), [(None, "PASSIVE"), ("ACTIVE", "ACTIVE")])
def test_openmp_threads_wait_passively_unless_the_user_says_otherwise(preset, expected) -> None:
    """Importing the package sets OMP_WAIT_POLICY=PASSIVE before any OpenMP runtime loads
    (numba's parallel kernels; torch): spinning waiters took the cores from the working threads
    on a shared machine (docs/benchmarks.md)."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if preset is not None:
        env["OMP_WAIT_POLICY"] = preset
    code = "import os, aerobat_gym; print(os.environ['OMP_WAIT_POLICY'])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == expected, out.stderr
