"""Studies built on the simulator: parameter sweeps whose results land in ``results/``."""
