"""aerobat_gym: a simulator of Northeastern's Aerobat bat robot (Sihite et al., SPIE 2021).

Layers (each imports only those above it): ``params`` -> ``physics`` -> ``control`` -> ``envs``.
"""

__version__ = "0.1.0"
