"""Speed claims in the README travel: each states a ratio to MuJoCo's Hopper-v5 or names the
machine it was measured on.

A figure in steps/s or in x real time from one machine reads as a promise on another (the same
benchmark on another 2-core VM can run several times slower). So every README line with such a
figure must have, in the same clause (sentence, list item or table row, cut at semicolons), a
ratio to Hopper (``0.48x Hopper-v5``, ``0.93x MuJoCo's Hopper``) or the machine (``the 2-core
development VM``). Pure text: no imports beyond the standard library and pytest.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: A speed figure: a number of (env) steps per second, or a real-time factor.
SPEED = re.compile(
    r"\b\d[\d,]*(?:\.\d+)?\s*(?:env\s+)?steps/s\b"
    r"|\b\d+(?:\.\d+)?\s*(?:x|×)\s*real[- ]time\b",
    re.IGNORECASE,
)
#: What makes it travel: a ratio to Hopper, or the machine named.
HOPPER_RATIO = re.compile(r"\b\d+(?:\.\d+)?x\s+(?:MuJoCo(?:'s)?\s+)?Hopper\b")
MACHINE = re.compile(r"\b2-core development VM\b")


def _clauses(text: str) -> list[tuple[int, str]]:
    """(first line number from 1, text) of each clause of ``text``: paragraphs (a blank line
    ends one) split into list items and table rows, their lines joined (so a figure broken
    over two lines is whole), then cut at sentence ends and semicolons."""
    items: list[tuple[int, list[str]]] = []
    for n, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            items.append((n, []))
        elif not items or not items[-1][1] or re.match(r"[-*|]\s|\d+\.\s|#", stripped):
            items.append((n, [stripped]))
        else:
            items[-1][1].append(stripped)
    clauses = []
    for n, lines in items:
        for clause in re.split(r"(?<=\.)\s+|;\s*", " ".join(lines)):
            if clause:
                clauses.append((n, clause))
    return clauses


def bare_speed_claims(text: str) -> list[tuple[int, str]]:
    """(line number from 1 of its paragraph, list item or row; clause) of each clause of
    ``text`` that states a speed figure with neither a Hopper ratio nor the machine in it."""
    return [
        (n, clause)
        for n, clause in _clauses(text)
        if SPEED.search(clause) and not (HOPPER_RATIO.search(clause) or MACHINE.search(clause))
    ]


def test_every_readme_speed_figure_has_a_hopper_ratio_or_a_machine():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    bare = bare_speed_claims(readme)
    assert not bare, "README speed figures with no Hopper ratio and no machine:\n" + "\n".join(
        f"  README.md:{n}: {line}" for n, line in bare
    )
    # the README does state speed (the check is not vacuous)
    assert sum(bool(SPEED.search(clause)) for _, clause in _clauses(readme)) >= 3


def test_the_check_catches_a_bare_figure_and_passes_a_travelling_one():
    assert bare_speed_claims("The env runs at 5,000 steps/s.") == [
        (1, "The env runs at 5,000 steps/s.")
    ]
    # a figure broken over two lines, or beside a ratio that belongs to another clause
    assert bare_speed_claims("Text.\n\nPPO trains at 3,483\nsteps/s.") == [
        (3, "PPO trains at 3,483 steps/s.")
    ]
    assert bare_speed_claims("the env: 0.48x Hopper-v5; PPO at 3,483 steps/s")
    assert bare_speed_claims("One robot runs at 131x real time.")
    assert bare_speed_claims("PPO trains at 3,483 env steps/s with 16 envs.")
    # a ratio to another anchor, or a machine only implied, does not make it travel
    assert bare_speed_claims("5,822 steps/s (1.03x Ant-v5) on this machine")
    assert not bare_speed_claims("5,822 steps/s (0.48x MuJoCo's Hopper-v5)")
    assert not bare_speed_claims("0.93x Hopper-v5 (11,369 steps/s)")
    assert not bare_speed_claims("131x real time on the 2-core development VM")
    # the ratio may sit on the next line of the clause, not across a blank line or list item
    assert not bare_speed_claims("a single env at 5,822 steps/s\n(0.48x Hopper-v5)")
    assert bare_speed_claims("a single env at 5,822 steps/s\n\n(0.48x Hopper-v5)")
    assert bare_speed_claims("- a single env at 5,822 steps/s\n- 0.48x Hopper-v5")
    # words alone are no figure: a real-time video, the steps/s column of a log line
    assert not bare_speed_claims("one real-time video per policy; steps/s per evaluation")
