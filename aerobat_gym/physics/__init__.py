"""Physics of the Aerobat: KS linkage, blade-element aerodynamics, massed dynamics, integrator.

This layer knows nothing of Gymnasium or of any learning library (checked by
tests/test_layering.py).
"""

from aerobat_gym.physics.linkage import LinkageError, solve_cycle, solve_linkage
from aerobat_gym.physics.simulator import InitialStateNoise, Simulator

__all__ = ["InitialStateNoise", "LinkageError", "Simulator", "solve_cycle", "solve_linkage"]
