"""The numbers and formats the docs state are the ones the code uses."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

from aerobat_gym.envs.base import AttitudeHoldEnv, PitchHoldEnv
from aerobat_gym.envs.config import TaskConfig
from aerobat_gym.params import PitchControlParams

ROOT = Path(__file__).resolve().parent.parent


def test_envs_page_states_the_termination_limits() -> None:
    text = " ".join((ROOT / "docs" / "envs.md").read_text().split())
    line = re.search(r"\*\*Termination\*\*:(.*?)truncation", text).group(1)
    task = TaskConfig()
    pitch = re.search(r"pitch error over (\d+) deg", line).group(1)
    bank = re.search(r"bank over (\d+) deg", line).group(1)
    bank_error = re.search(r"AttitudeHold: bank error over (\d+) deg", line).group(1)
    assert float(pitch) == round(math.degrees(task.pitch_error_limit))
    assert float(bank) == round(math.degrees(task.roll_limit))
    assert float(bank_error) == round(math.degrees(AttitudeHoldEnv.preset.roll_limit))
    (lo, hi) = task.position_box
    box = re.search(r"position box \(\[(-?[\d.]+), (-?[\d.]+)\] m on each axis\)", line)
    assert box, line
    assert set(lo) == {float(box.group(1))} and set(hi) == {float(box.group(2))}


def test_pitchhold_docstring_states_the_reference() -> None:
    description = PitchHoldEnv.__doc__.split("## Action Space")[0]
    stated = re.search(r"pitch_ref`` \((\d+(?:\.\d+)?) deg", description).group(1)
    assert float(stated) == round(math.degrees(PitchControlParams().pitch_ref), 1)
    assert PitchHoldEnv.preset.pitch_ref == PitchControlParams().pitch_ref


def test_video_option_says_what_it_writes() -> None:
    out = subprocess.run(
        [sys.executable, "evaluate.py", "--help"], cwd=ROOT, capture_output=True, text=True
    ).stdout
    help_text = " ".join(out.split())
    assert "MP4" in help_text and "imageio-ffmpeg" in help_text and "GIF" in help_text
    source = (ROOT / "agents" / "evaluation" / "run.py").read_text()  # evaluate.py's writer
    assert '"video_"' in source and "write_video" in source
    from agents.evaluation.video import FORMATS

    assert FORMATS == ("mp4", "gif")  # what the help and the package docstring name
