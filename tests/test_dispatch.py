"""The bound compiled step and observation (:func:`aerobat_gym._dispatch.bind`) are the
dispatcher's."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aerobat_gym._dispatch import bind
from aerobat_gym.envs import kernels as K
from aerobat_gym.envs.config import SensorNoise
from aerobat_gym.envs.core import AerobatBatch
from aerobat_gym.envs.tasks import preset_of
from aerobat_gym.params import AerobatParams


@pytest.mark.parametrize("parallel", [False, True])
def test_the_bound_step_equals_the_dispatched_step_bit_for_bit(parallel: bool) -> None:
    """Two batches from the same seeds, one stepping through the bound entry point, the other
    through the numba dispatcher: every output array must agree exactly over 30 control steps
    of noisy flight through gusts."""
    task = dataclasses.replace(preset_of("GustRejection", "v2"), sensor_noise=SensorNoise())
    n = 3
    batches = [
        AerobatBatch(task, num_robots=n, params=AerobatParams(), parallel=parallel)
        for _ in range(2)
    ]
    rngs = [[np.random.default_rng(7 + i) for i in range(n)] for _ in range(2)]
    bound, direct = batches
    # the direct batch calls the numba dispatchers themselves, which find the types every call
    direct._control_step = K.control_step_parallel if parallel else K.control_step
    direct._observe_rows = K.observe_rows
    starts = [b.reset_rows(np.arange(n), r) for b, r in zip(batches, rngs, strict=True)]
    np.testing.assert_array_equal(starts[0][0], starts[1][0])  # the reset's observations
    actions = np.random.default_rng(0).uniform(-1, 1, (30, n, bound.num_refs))
    active = np.ones(n, dtype=bool)
    for a in actions:
        bound.step(a, active, rngs[0])
        direct.step(a, active, rngs[1])
        for name in ("_obs", "_reward", "_terminated", "_terms", "_info", "_codes", "_ts"):
            np.testing.assert_array_equal(getattr(bound, name), getattr(direct, name), name)
        np.testing.assert_array_equal(bound.sim.arrays.state, direct.sim.arrays.state)
    assert bound._control_step is not direct._control_step  # the bound paths were taken
    assert bound._observe_rows is not direct._observe_rows


def test_bind_compiles_for_the_arguments_types() -> None:
    from numba import njit

    @njit
    def scaled_sum(x, k):
        return k * x.sum()

    call = bind(scaled_sum, (np.arange(4.0), 2.0))
    assert call(np.arange(4.0), 3.0) == 18.0
    assert len(scaled_sum.signatures) == 1  # bound for (float64[:], float64) only
