#!/usr/bin/env python3
"""Evaluate the baseline and trained PPO runs on held-out episodes: ``python evaluate.py -h``.

The command is :mod:`agents.commands.evaluate` (its docstring has the examples), so that the
installed package runs the same one as ``aerobat-evaluate``.
"""

from agents.commands.evaluate import main

if __name__ == "__main__":
    raise SystemExit(main())
