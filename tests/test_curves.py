"""Learning curves and steps to plateau (agents/evaluation/curves.py) on curves of known shape."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agents.evaluation.curves import curves_report, main, plateau
from agents.runs import EvalState


def _run(folder: Path, steps, returns) -> Path:
    state = EvalState()
    for s, r in zip(steps, returns, strict=True):
        state.add(int(s), [r - 1.0, r + 1.0], [250, 250])
    (folder / "eval").mkdir(parents=True)
    (folder / "eval" / "evaluations.npz").write_bytes(state.npz_bytes())
    return folder


STEPS = np.arange(1, 21) * 50_000


def test_a_curve_that_levels_off_has_its_plateau_where_it_enters_the_band() -> None:
    # -1000 rising linearly to -100 at 500k, flat after: 90 % of the rise (-190) is reached at
    # 455k, so the first evaluation inside the band is the one at 500k
    returns = np.where(STEPS <= 500_000, -1000.0 + 900.0 * (STEPS - 50_000) / 450_000, -100.0)
    p = plateau(STEPS, returns)
    assert p["step"] == 500_000 and p["final"] == pytest.approx(-100.0)
    assert not p["still_rising"]


def test_a_curve_still_climbing_is_flagged_and_a_late_dip_moves_the_plateau() -> None:
    rising = -1000.0 + 45.0 * np.arange(20)
    assert plateau(STEPS, rising)["still_rising"]
    dip = np.full(20, -100.0)
    dip[0], dip[12] = -1000.0, -400.0  # leaves the band at 650k: the plateau starts after it
    assert plateau(STEPS, dip)["step"] == 700_000


def test_the_report_and_the_command_read_run_folders(tmp_path, capsys) -> None:
    a = _run(tmp_path / "t" / "seed0", STEPS, np.full(20, -50.0))
    b = _run(tmp_path / "t" / "seed1", STEPS[:10], np.linspace(-900.0, -50.0, 10))
    report = curves_report([a, b])
    assert list(report["runs"]) == ["seed0", "seed1"]
    assert len(report["mean"]["steps"]) == 10  # the steps both runs have
    assert main([str(tmp_path / "t"), "--out", str(tmp_path / "c.png")]) == 0
    out = capsys.readouterr().out
    assert "seed1: plateau at" in out and "mean of 2: plateau at" in out
    assert (tmp_path / "c.png").stat().st_size > 1000
    assert main([str(tmp_path)]) == 2
    assert "no run folders with eval/evaluations.npz" in capsys.readouterr().err


def test_costs_are_judged_in_decades_so_ten_times_the_final_cost_is_not_a_plateau() -> None:
    # -1000, then -90 for nine evaluations, then -10: by the plain difference the curve would
    # be within 10 % of its improvement (99) from the second evaluation; in decades of the cost
    # (3 to 1, band 0.2: a cost below 15.8) only from the drop to -10 at 550k
    returns = np.array([-1000.0] + [-90.0] * 9 + [-10.0] * 10)
    assert plateau(STEPS, returns)["step"] == 550_000
    mixed = np.array([-50.0] + [10.0] * 19)  # not all costs: the plain difference
    assert plateau(STEPS, mixed)["step"] == 100_000
