"""``python -m aerobat_gym.viewer``: :func:`aerobat_gym.viewer.cli.main`."""

import sys

from aerobat_gym.viewer.cli import main

sys.exit(main())
