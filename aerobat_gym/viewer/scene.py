"""The browser view of a recorded flight, on viser (a three.js client served by the process).

The scene is :class:`~aerobat_gym.envs.browser.RobotScene`, the one ``render_mode="human"``
draws live (the body, KS links, membranes, ground grid, drop line, trail, pitch reference and
wind), here over the whole path (grey); this module adds the playback: a panel with
play/pause, a time slider, the playback speed, a camera that follows the CoM, and the time,
pitch, reference, roll, speed, climb rate, height and feathering angles.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from aerobat_gym.envs.browser import RobotScene, pose_label
from aerobat_gym.envs.rendering import TRAIL_SECONDS
from aerobat_gym.viewer.flight import Flight


class FlightView:
    """A viser server playing one :class:`Flight`.

    Args:
        flight: the flight shown.
        host, port: where the server listens (``127.0.0.1``: this machine only).
        playing: start playing (else paused).
        start: the playback time shown first, s from the first step.

    The server runs in its own threads; :meth:`play_forever` advances the playback until
    :meth:`stop` (or Ctrl-C).
    """

    def __init__(
        self,
        flight: Flight,
        host: str = "127.0.0.1",
        port: int = 8080,
        playing: bool = True,
        start: float = 0.0,
    ) -> None:
        import viser

        self.flight = flight
        self.params = flight.params
        self._stop = threading.Event()
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.port = self.server.get_port()
        first = self.index(start)
        self.scene = RobotScene(self.server, self.params, flight.pose(first), flight.position)
        self._build_gui()
        # viser's handles declare .value read-only in its type stubs and set it at run time
        self.step = -1
        self.slider.value = first / flight.control_hz  # type: ignore[misc]
        self.show(first)
        self.playing.value = playing  # type: ignore[misc]

    # the panel
    def _build_gui(self) -> None:
        f, gui = self.flight, self.server.gui
        gui.add_markdown(
            f"**{f.env_id}**, {f.policy}, seed {f.seed}, model `{f.preset}`  \n"
            f"{len(f)} steps at {f.control_hz:g} Hz, ended: {f.ended}"
        )
        self.playing = gui.add_checkbox("Play", initial_value=False)
        dt = 1.0 / f.control_hz
        self.slider = gui.add_slider("Time (s)", 0.0, float(f.time[-1] - f.time[0]), dt, 0.0)
        self.speed = gui.add_slider("Speed (x real time)", 0.05, 2.0, 0.05, 1.0)
        self.follow = gui.add_checkbox("Camera follows the CoM", initial_value=True)
        self.label = gui.add_markdown("")
        self.slider.on_update(lambda _: self.show(self.index(self.slider.value)))

    def index(self, t: float) -> int:
        """The recorded step shown at playback time t (s from the first step)."""
        k = round(float(t) * self.flight.control_hz)
        return int(min(max(k, 0), len(self.flight) - 1))

    # one step
    def show(self, k: int) -> None:
        """Draw recorded step k."""
        if k == self.step:
            return
        f = self.flight
        pose = f.pose(k)
        first = int(np.searchsorted(f.time, f.time[k] - TRAIL_SECONDS))
        self.scene.draw(pose, f.position[first : k + 1], bool(self.follow.value))
        self.step = k
        self.label.content = pose_label(pose)

    # playback
    def play_forever(self) -> None:
        """Advance the time slider in real time (times the speed) while Play is ticked, until
        :meth:`stop`; at the end the flight starts over."""
        last = time.monotonic()
        end = float(self.slider.max)
        while not self._stop.is_set():
            time.sleep(0.5 / self.flight.control_hz)
            now = time.monotonic()
            if self.playing.value:
                t = float(self.slider.value) + (now - last) * float(self.speed.value)
                self.slider.value = 0.0 if t > end + 1e-9 else min(t, end)  # type: ignore[misc]
            last = now

    def stop(self) -> None:
        """End the playback loop and the server."""
        self._stop.set()
        self.server.stop()


__all__ = ["FlightView"]
