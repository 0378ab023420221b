"""benchmarks/bench.py's physics model: the default, a preset, and the fallback that lets
benchmarks/compare.py time trees older than the presets on the same (paper) model."""

from __future__ import annotations

import pytest

from aerobat_gym.params import AerobatParams
from tests.scripts import load_script


def _bench():
    return load_script("benchmarks/bench.py", "bench_under_test")


def test_the_physics_bench_flies_the_model_it_is_asked_for() -> None:
    bench = _bench()
    assert bench.physics_params(AerobatParams, "default") == AerobatParams()
    assert bench.physics_params(AerobatParams, "paper_2021") == AerobatParams.paper_2021()
    assert bench.physics_params(AerobatParams, "paper_2021") != AerobatParams()
    with pytest.raises(SystemExit, match="--physics-model 'nope'"):
        bench.physics_params(AerobatParams, "nope")

    class OldTree:  # a tree before the presets: its default is the paper's model
        pass

    assert isinstance(bench.physics_params(OldTree, "paper_2021"), OldTree)
    with pytest.raises(SystemExit, match="no such preset"):
        bench.physics_params(OldTree, "as_built")
