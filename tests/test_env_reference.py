"""The compiled env step reproduces the recorded trajectories to round-off.

``tests/data/env_reference.npz`` was recorded by ``tests/reference/record_env.py`` through the
public API (``gym.make``, ``gym.make_vec``, ``reset``, ``step``): seeded episodes of every
registered id, with sensor noise, domain randomization, the per-wing eight references, reset
options, another control rate, each termination reason a short run reaches, truncation, and two
vector envs with autoresets. This test replays the same inputs (``record_env.run_case``).

What must hold exactly: the rows (resets and steps), terminated, truncated, the termination
reasons and statuses, the integer and bool info values (clipped-action counts), which info keys
each row has, and each info value's type.

The float values are compared relative to a per-element scale (``measure_roundoff.scale``:
|value|, floored at 1e-3 of the component's largest |value| over the run, so that a component
passing through zero is judged against its own size):

- the reset and the first control step within 1e-9, per info value (pitch, roll, errors,
  reference, time, wind, every reward term, the randomized parameters) and for the reward;
- the whole run (50 control steps, 1 s at 50 Hz) within 1e-8;
- the float32 observations everywhere within one float32 ulp (plus 1e-9 or 1e-8 of the scale):
  a value that moves by round-off may round to the neighbouring float32.

Why these bounds (``python -m tests.reference.measure_roundoff``): scaling the physics state
after the first reset by 1 + 1e-15 u per component (a few ulps, what a refactor that associates
sums differently does in one step) moves the first step's values by at most 5e-13 and the whole
run's by at most 1.5e-11 (GustRejection; most cases stay below 1e-12), linearly in the
perturbation (1e-13 gives at most 1.3e-10, 1e-9 gives 1e-8 to 8e-6), and never moves an
observation by more than one float32 ulp. So the flight amplifies a state error at most about
1.5e4-fold over the run: round-off of up to 1e-14 injected at every step stays below 1e-9, and
1e-8 leaves a margin of ten. A real change of the model cannot hide under these bounds: a 1e-9
relative change of the state alone already moves the first step by 6e-9 to 7e-8 and the run by
up to 8e-6. The run is short enough that the flight's chaos does not take over (the deviation
grows by two orders in 50 steps, not exponentially to O(1)), and resets redraw the state from
the seeded generator exactly.

The reward is also checked against the sum of its info terms (to the rounding of a sum in any
order) on every replayed step, with noise and randomization and in vector envs.
"""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest

from tests.reference import record_env
from tests.reference.measure_roundoff import obs_excess, per_row, rel_dev

DATA = np.load(record_env.OUT)
CASES = sorted({k.split("/")[0] for k in DATA.files})
FIRST_STEP_RTOL = 1e-9
RUN_RTOL = 1e-8


def _recorded(case: str) -> dict[str, np.ndarray]:
    prefix = f"{case}/"
    return {k[len(prefix) :]: DATA[k] for k in DATA.files if k.startswith(prefix)}


@functools.cache
def _replayed(case: str) -> dict[str, np.ndarray]:
    return record_env.run_case(case)


def test_the_recording_covers_every_case_and_every_registered_id() -> None:
    import aerobat_gym

    assert CASES == sorted(record_env.CASES)
    ids = {json.loads(str(DATA[f"{c}/spec"]))["id"] for c in CASES}
    # every v1 id: the v2 ids (the as-built robot, docs/calibration_as_built.md) have no
    # recorded trajectories
    v1 = {i for i, (_, _, model) in aerobat_gym.ENV_IDS.items() if model == "paper_2021"}
    assert ids == v1 and all(i.endswith("-v1") for i in v1)
    reasons = set()
    for c in CASES:
        r, has = DATA[f"{c}/info/termination_reason"], DATA[f"{c}/has/termination_reason"]
        reasons |= set(r[has].ravel().tolist())
    assert {"pitch_error", "flipped", "roll_error", "position_box"} <= reasons
    assert any(DATA[f"{c}/truncated"].any() for c in CASES if DATA[f"{c}/obs"].ndim == 3)
    assert record_env.OUT.stat().st_size < 1_000_000


@pytest.mark.parametrize("case", CASES)
def test_inputs_are_the_recorded_ones(case: str) -> None:
    assert json.loads(str(DATA[f"{case}/spec"])) == json.loads(
        json.dumps(record_env.spec(case), sort_keys=True)
    )


@pytest.mark.parametrize("case", CASES)
def test_events_and_discrete_values_are_exact(case: str) -> None:
    want, got = _recorded(case), _replayed(case)
    assert set(got) == set(want) - {"spec"}, "info keys differ"
    np.testing.assert_array_equal(got["kind"], want["kind"], err_msg="resets and steps")
    for key in ("terminated", "truncated"):
        np.testing.assert_array_equal(got[key], want[key], err_msg=key)
    for key in want:
        if key.startswith("has/"):
            np.testing.assert_array_equal(got[key], want[key], err_msg=key)
        elif key.startswith("info/"):
            assert got[key].dtype.kind == want[key].dtype.kind, key
            if want[key].dtype.kind in "ibU":
                np.testing.assert_array_equal(got[key], want[key], err_msg=key)


def _assert_close(got: dict, want: dict, rows: slice, rtol: float, what: str) -> None:
    worst = []
    for key in want:
        if key == "reward" or (key.startswith("info/") and want[key].dtype.kind == "f"):
            d = per_row(rel_dev(got[key], want[key]))[rows]
            worst.append((float(d.max()) if d.size else 0.0, key))
    d = per_row(obs_excess(got["obs"], want["obs"]))[rows]
    worst.append((float(d.max()), "obs (beyond one float32 ulp)"))
    err, key = max(worst)
    assert err <= rtol, f"{what}: {key} off by {err:.2e} relative > {rtol:g}"


@pytest.mark.parametrize("case", CASES)
def test_first_step_within_1e_9(case: str) -> None:
    want, got = _recorded(case), _replayed(case)
    np.testing.assert_array_equal(got["kind"][:2], want["kind"][:2])
    _assert_close(got, want, slice(0, 2), FIRST_STEP_RTOL, "reset and first step")


@pytest.mark.parametrize("case", CASES)
def test_whole_run_within_the_round_off_bound(case: str) -> None:
    want, got = _recorded(case), _replayed(case)
    np.testing.assert_array_equal(got["kind"], want["kind"])
    _assert_close(got, want, slice(None), RUN_RTOL, "run")


@pytest.mark.parametrize("case", CASES)
def test_reward_is_the_sum_of_its_terms(case: str) -> None:
    got = _replayed(case)
    terms = [k for k in got if k.startswith("info/reward_")]
    assert {"info/reward_pitch", "info/reward_termination"} <= set(terms)
    step = got["kind"] == 1
    parts = np.stack([got[k] for k in terms])[:, step]  # (terms, steps[, rows])
    has = np.stack([got[f"has/{k[5:]}"] for k in terms])[:, step]
    reward = got["reward"][step]
    stepped = has.all(axis=0)
    assert (has.any(axis=0) == stepped).all(), "a row has some reward terms but not all"
    assert stepped.any()
    # a row reset by autoreset has no terms and reward 0
    np.testing.assert_array_equal(reward[~stepped], 0.0)
    total = np.where(stepped, parts, 0.0).sum(axis=0)
    bound = len(terms) * np.finfo(np.float64).eps * np.abs(np.where(stepped, parts, 0.0)).sum(0)
    assert (np.abs(reward - total) <= bound).all()
    assert (np.where(stepped, parts, 0.0) <= 0.0).all()


@pytest.mark.parametrize("case", [c for c in CASES if not c.startswith("vector")])
def test_single_env_info_values_are_plain_python(case: str) -> None:
    """A single env's info holds Python floats, ints, bools and strings, or numpy arrays (not
    numpy scalars), and its reset info the same keys at every reset."""
    import gymnasium as gym

    spec = record_env.spec(case)
    env = gym.make(spec["id"], **spec["kwargs"])
    resets = [env.reset(seed=spec["seed"], options=spec["options"])[1]]
    steps = []
    rng = np.random.default_rng(0)
    for _ in range(10):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        _, _, terminated, truncated, info = env.step(a)
        steps.append(info)
        if terminated or truncated:
            resets.append(env.reset()[1])
    assert len({frozenset(i) for i in resets}) == 1, "reset infos with different keys"
    assert len({frozenset(i) for i in steps}) == 1, "step infos with different keys"
    for info in resets + steps:
        for key, value in info.items():
            assert type(value) in (float, int, bool, str, np.ndarray), (key, type(value))
            if type(value) is float:
                assert math.isfinite(value), key
