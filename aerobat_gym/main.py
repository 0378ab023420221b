"""The project's main job: ``python -m aerobat_gym.main`` (what ``tools/dev.py run`` executes).

For now it runs the FDC sensitivity study (the paper's Fig. 2D,
:mod:`aerobat_gym.studies.sensitivity`) with its defaults and prints where the results went.
Arguments pass through to the study (``--out DIR`` chooses the output folder; see ``--help``).
Later issues will change what this job runs; keep it a thin wrapper.
"""

from __future__ import annotations

import sys

from aerobat_gym.studies import sensitivity


def main(argv: list[str] | None = None) -> int:
    """Run the current main job; returns the process exit code."""
    return sensitivity.main(argv, prog="python -m aerobat_gym.main")


if __name__ == "__main__":
    sys.exit(main())
