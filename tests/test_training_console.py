"""train.py's console: a line at every evaluation during training (step, mean return, pitch
RMSE, survival, steps/s), with the progress bar and without it (``--no-progress``), kept in
the run folder's train.log."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.callbacks import evaluation_line

ROOT = Path(__file__).resolve().parent.parent
ENV_ID = "Aerobat/PitchHold-v1"
LINE = re.compile(
    r"^eval step (\d+): return (-?\d+\.\d+) \+/- \d+\.\d+ \(1 episode\), pitch RMSE "
    r"\d+\.\d+ deg \(wingbeat mean; \d+\.\d+ settled\), survival [01]/1, \d+ steps/s"
    r"(  \(new best\))?$"
)


def test_evaluation_line_says_what_it_measured() -> None:
    line = evaluation_line(
        4096, [-10.0, -12.0], [np.radians(2.0), np.radians(4.0)], [True, False], 1234.4, True
    )
    assert line == (
        "eval step 4096: return -11.00 +/- 1.00 (2 episodes), pitch RMSE 3.00 deg (wingbeat "
        "mean), survival 1/2, 1234 steps/s  (new best)"
    )
    settled = evaluation_line(
        4096, [-10.0], [np.radians(2.0)], [True], 1234.4, rmse_settled=[np.radians(0.5)]
    )
    assert settled == (
        "eval step 4096: return -10.00 +/- 0.00 (1 episode), pitch RMSE 2.00 deg (wingbeat "
        "mean; 0.50 settled), survival 1/1, 1234 steps/s"
    )


@pytest.mark.parametrize("progress", [True, False], ids=["progress-bar", "no-progress"])
def test_training_prints_a_line_at_every_evaluation(tmp_path, progress: bool) -> None:
    """Two rollouts of 2 x 64 steps, an evaluation after each: two lines, at steps 128 and 256,
    printed before training ends and kept in train.log."""
    from conftest import TINY_HYPERPARAMS

    hp = tmp_path / "tiny.yml"
    hp.write_text(TINY_HYPERPARAMS)
    cmd = [
        sys.executable, "train.py", "--env", ENV_ID, "--hyperparams", str(hp), "--runs-dir",
        str(tmp_path / "runs"), "--name", "r", "--checkpoint-freq", "0",
    ]  # fmt: skip
    if not progress:
        cmd.append("--no-progress")
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    lines = [ln.strip() for ln in r.stdout.splitlines() if ln.strip().startswith("eval step")]
    assert len(lines) == 2, r.stdout
    matches = [LINE.match(ln) for ln in lines]
    assert all(matches), lines
    assert [int(m.group(1)) for m in matches if m] == [128, 256]
    done = next(i for i, ln in enumerate(r.stdout.splitlines()) if ln.startswith("done:"))
    assert all(
        r.stdout.splitlines().index(ln) < done for ln in r.stdout.splitlines() if ln in lines
    )
    log = (tmp_path / "runs" / "Aerobat_PitchHold-v1" / "r" / "train.log").read_text()
    assert log.splitlines() == lines
    # the best line's return is the best return the run reports at the end
    best = max(float(m.group(2)) for m in matches if m)
    final = re.search(r"best mean eval return (-?\d+\.\d+)", r.stdout)
    assert final is not None and abs(float(final.group(1)) - best) <= 0.005


def test_quiet_training_prints_no_lines_and_keeps_them_in_the_log(tmp_path) -> None:
    """``--quiet``: neither the bar nor the evaluation lines on the console; train.log still
    holds the lines, and the run folder and the ``done:`` line are still said."""
    from conftest import TINY_HYPERPARAMS

    hp = tmp_path / "tiny.yml"
    hp.write_text(TINY_HYPERPARAMS)
    cmd = [
        sys.executable, "train.py", "--env", ENV_ID, "--hyperparams", str(hp), "--runs-dir",
        str(tmp_path / "runs"), "--name", "r", "--checkpoint-freq", "0", "--quiet",
    ]  # fmt: skip
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    assert "eval step" not in r.stdout + r.stderr
    assert "run folder:" in r.stdout and "done:" in r.stdout
    log = (tmp_path / "runs" / "Aerobat_PitchHold-v1" / "r" / "train.log").read_text()
    assert [LINE.match(ln) is not None for ln in log.splitlines()] == [True, True]
