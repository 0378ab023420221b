#!/usr/bin/env python3
"""Hyperparameter searches and seed repeats of PPO on Optuna: ``python sweep.py --help``.

The command is :mod:`agents.commands.sweep` (its docstring has the examples), so that the
installed package runs the same one as ``aerobat-sweep``.
"""

from agents.commands.sweep import main

if __name__ == "__main__":
    raise SystemExit(main())
