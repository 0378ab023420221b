#!/usr/bin/env python3
"""Train PPO on a registered Aerobat task: ``python train.py --help``.

The command is :mod:`agents.commands.train` (its docstring has the examples), so that the
installed package runs the same one as ``aerobat-train``.
"""

from agents.commands.train import main

if __name__ == "__main__":
    raise SystemExit(main())
