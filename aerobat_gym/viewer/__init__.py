"""A browser viewer of Aerobat flights (viser): ``python -m aerobat_gym.viewer``.

It sits on top of the envs (and, for trained agents, of ``agents``); nothing below imports it.

- :mod:`~aerobat_gym.viewer.flight`: :class:`Flight`, an episode recorded as a pose per
  control step (saved to and loaded from ``.npz``), and :func:`record_flight`.
- :mod:`~aerobat_gym.viewer.scene`: :class:`~aerobat_gym.viewer.scene.FlightView`, the viser
  server that plays a flight (needs the ``viewer`` extra).
- :mod:`~aerobat_gym.viewer.cli`: the command line.
"""

from aerobat_gym.viewer.flight import Flight, record_flight

__all__ = ["Flight", "record_flight"]
