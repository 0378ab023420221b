"""docs/agents_v2.md's tables are the ones tools/agents_v2_tables.py prints from the stored
evaluations and the shipped run files: a number on the page that the data do not hold fails."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

from tests.scripts import load_script

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "agents_v2.md"


def _tool_output() -> str:
    module = load_script("tools/agents_v2_tables.py")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert (
            module.main(
                [
                    "--data", str(ROOT / "docs/data/agents/v2"),
                    "--clean", str(ROOT / "docs/data/agents/v2-clean"),
                    "--agents", str(ROOT / "agents/trained"),
                    "--winds", str(ROOT / "docs/data/agents/v2-wind05"),
                    str(ROOT / "docs/data/agents/v2-wind08"),
                ]
            )
            == 0
        )  # fmt: skip
    return buf.getvalue()


def test_every_table_of_the_page_is_the_tools() -> None:
    out = _tool_output()
    tables = [t.strip() for t in out.split("\n\n") if t.lstrip().startswith("|")]
    # training, held-out seeds, held-out physics, clean against noisy sensors, training winds
    assert len(tables) == 5, out
    page = PAGE.read_text(encoding="utf-8")
    for table in tables:
        assert table in page, f"docs/agents_v2.md lacks this table, as the tool prints it:\n{table}"
    # every v2 task is in the held-out tables
    for task in ("PitchHold", "PitchTrack", "GustRejection", "AttitudeHold"):
        assert f"| {task}-v2 | baseline" in tables[1] and f"{task}-v2: baseline / PPO" in tables[2]
