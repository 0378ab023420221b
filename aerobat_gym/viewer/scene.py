"""The browser view of a recorded flight, on viser (a three.js client served by the process).

What it shows, in world axes with z up (the same scene as the ``rgb_array`` frames,
:mod:`aerobat_gym.envs.rendering`, in 3-D):

* the body (the cylinder of :class:`~aerobat_gym.params.MassParams`, a red nose), both wings'
  KS links (left blue, right green) and the four membrane plates, each turned about its bone
  by its feathering angle (:func:`~aerobat_gym.envs.rendering.wing_geometry`);
* a ground grid :data:`~aerobat_gym.envs.rendering.FLOOR_DEPTH` below the CoM (the model has
  no ground: the grid is world-fixed in x and y, so it scrolls with the horizontal speed, and
  sinks with the robot), the CoM's drop line to it;
* the CoM trail of the last :data:`~aerobat_gym.envs.rendering.TRAIL_SECONDS` s (red) over the
  whole path (grey); the pitch reference as a dashed line from the CoM; the wind as an arrow
  above the robot when there is wind;
* a panel with play/pause, a time slider, the playback speed, a camera that follows the CoM,
  and the time, pitch, reference, roll, speed, climb rate, height and feathering angles.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from aerobat_gym.envs.rendering import (
    FLOOR_DEPTH,
    TRAIL_SECONDS,
    WIND_SHOWN_ABOVE,
    wing_geometry,
)
from aerobat_gym.viewer.flight import Flight

BODY = (70, 75, 85)
NOSE = (200, 20, 60)
LEFT, RIGHT = (30, 60, 150), (20, 120, 60)
MEMBRANE = (176, 112, 64)  # the test finds the robot by this colour
TRAIL, PATH = (200, 40, 40), (150, 150, 150)
REFERENCE = (230, 140, 0)
WIND = (20, 110, 200)
#: camera offset from the CoM, m: the frames' view (azimuth -60 deg, 20 deg up)
CAMERA_OFFSET = 0.6 * np.array(
    [math.cos(math.radians(20)) * math.cos(math.radians(-60)),
     math.cos(math.radians(20)) * math.sin(math.radians(-60)), math.sin(math.radians(20))]
)  # fmt: skip


def _quaternion(R: np.ndarray) -> np.ndarray:
    """(4,) wxyz unit quaternion of a (3, 3) rotation matrix (Shepperd's method)."""
    m = np.asarray(R, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    out = np.array(q)
    return out / np.linalg.norm(out)


def body_mesh(radius: float, length: float, sides: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """The body cylinder along body x, centred on the CoM: (V, 3) vertices (m) and (F, 3)
    triangles."""
    th = np.linspace(0.0, 2.0 * math.pi, sides, endpoint=False)
    ring = np.stack([np.zeros(sides), radius * np.cos(th), radius * np.sin(th)], axis=1)
    end = np.array([0.5 * length, 0.0, 0.0])
    verts = np.concatenate([ring + end, ring - end, [end, -end]])
    faces = []
    for a in range(sides):
        b = (a + 1) % sides
        faces += [[a, sides + a, b], [b, sides + a, sides + b]]  # the side
        faces += [[2 * sides, a, b], [2 * sides + 1, sides + b, sides + a]]  # the ends
    return verts, np.array(faces, dtype=np.int32)


def link_segments(links: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The two wings' NaN-separated link polylines as (N, 2, 3) segments (m) and (N, 2, 3)
    uint8 colours (both ends of a segment)."""
    segs, colors = [], []
    for polyline, color in zip(links, (LEFT, RIGHT), strict=True):
        ok = ~np.isnan(polyline[:, 1])
        joined = ok[:-1] & ok[1:]
        pairs = np.stack([polyline[:-1][joined], polyline[1:][joined]], axis=1)
        segs.append(pairs)
        colors.append(np.tile(np.array(color, np.uint8), (len(pairs), 2, 1)))
    return np.concatenate(segs), np.concatenate(colors)


def membrane_mesh(membranes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The four plates as one triangle mesh: each polygon is its span stations along the front
    edge, then back along the rear edge; each span interval is a quad of two triangles."""
    verts, faces, base = [], [], 0
    for poly in membranes:
        n = len(poly) // 2  # front stations 0..n-1, rear stations reversed n..2n-1
        for i in range(n - 1):
            f0, f1, r1, r0 = i, i + 1, 2 * n - 2 - i, 2 * n - 1 - i
            faces += [[base + f0, base + f1, base + r1], [base + f0, base + r1, base + r0]]
        verts.append(poly)
        base += len(poly)
    return np.concatenate(verts).astype(np.float32), np.array(faces, dtype=np.int32)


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
        s = self.server.scene
        s.set_up_direction("+z")
        s.world_axes.visible = False
        first = self.index(start)
        at = flight.position[first]
        self.server.initial_camera.position = tuple(at + CAMERA_OFFSET)
        self.server.initial_camera.look_at = tuple(at)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)
        self.grid = s.add_grid(
            "/ground", 6.0, 6.0, plane="xy", cell_size=0.25, section_size=1.0,
            cell_color=(190, 195, 185), section_color=(120, 125, 115), plane_color=(222, 227, 216),
            plane_opacity=0.6, position=(0.0, 0.0, at[2] - FLOOR_DEPTH),
        )  # fmt: skip
        path = flight.position
        if len(path) > 1:
            s.add_line_segments("/path", np.stack([path[:-1], path[1:]], 1), PATH,
                                thickness=2.0, thickness_units="screen")  # fmt: skip
        self.trail = s.add_line_segments(
            "/trail", np.zeros((1, 2, 3)), TRAIL, thickness=4.0, thickness_units="screen"
        )
        self.drop = s.add_line_segments(
            "/drop", np.zeros((1, 2, 3)), (120, 120, 120), thickness=1.5, thickness_units="screen"
        )
        self.reference = s.add_line_segments(
            "/reference", np.zeros((8, 2, 3)), REFERENCE, thickness=3.0, thickness_units="screen"
        )
        self.wind = s.add_arrows(
            "/wind", np.zeros((1, 2, 3)), WIND, shaft_radius=0.006, head_radius=0.015,
            head_length=0.04, visible=False,
        )  # fmt: skip
        self.robot = s.add_frame("/robot", show_axes=False)
        m = self.params.mass
        verts, faces = body_mesh(m.body_radius, m.body_length)
        s.add_mesh_simple("/robot/body", verts, faces, color=BODY, flat_shading=False)
        s.add_icosphere("/robot/nose", radius=0.006, color=NOSE,
                        position=(0.5 * m.body_length, 0.0, 0.0))  # fmt: skip
        pose = flight.pose(first)
        links, membranes = self._wings(pose)
        segs, colors = link_segments(links)
        self.links = s.add_line_segments(
            "/robot/links", segs, colors, thickness=3.0, thickness_units="screen"
        )
        mv, mf = membrane_mesh(membranes)
        self.membranes = s.add_mesh_simple(
            "/robot/membranes", mv, mf, color=MEMBRANE, opacity=0.85, side="double"
        )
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

    def _wings(self, pose: dict[str, Any]):
        return wing_geometry(self.params, pose["crank"], pose["fdc"], pose["wing_angles"],
                             pose["feather_angles"])  # fmt: skip

    # one step
    def show(self, k: int) -> None:
        """Draw recorded step k."""
        if k == self.step:
            return
        f = self.flight
        pose = f.pose(k)
        pos, R = pose["position"], pose["R"]
        links, membranes = self._wings(pose)
        with self.server.atomic():
            self.robot.position = pos
            self.robot.wxyz = _quaternion(R)
            segs, colors = link_segments(links)
            self.links.points, self.links.colors = segs.astype(np.float32), colors
            self.membranes.vertices = membrane_mesh(membranes)[0]
            # world-fixed in x and y (the section lines stay put), FLOOR_DEPTH below the CoM
            self.grid.position = (0.0, 0.0, pos[2] - FLOOR_DEPTH)
            self.grid.width = self.grid.height = 2.0 * (
                math.ceil(max(abs(pos[0]), abs(pos[1]))) + 3.0
            )
            first = int(np.searchsorted(f.time, f.time[k] - TRAIL_SECONDS))
            trail = f.position[first : k + 1]
            if len(trail) < 2:
                trail = np.stack([pos, pos])
            self.trail.points = np.stack([trail[:-1], trail[1:]], 1).astype(np.float32)
            floor = pos - np.array([0.0, 0.0, FLOOR_DEPTH])
            self.drop.points = np.array([[pos, floor]], np.float32)
            self.reference.points = self._reference(R, pose["pitch_ref"], pos)
            wind = pose["wind"]
            speed = float(np.linalg.norm(wind))
            self.wind.visible = speed >= WIND_SHOWN_ABOVE
            if self.wind.visible:
                tail = pos + np.array([0.0, 0.0, 0.12])
                tip = tail + 0.1 * min(speed, 3.0) / 3.0 * wind / speed
                self.wind.points = np.array([[tail, tip]], np.float32)
            if self.follow.value:
                for client in self.server.get_clients().values():
                    cam = client.camera
                    offset = np.asarray(cam.position) - np.asarray(cam.look_at)
                    cam.look_at = tuple(pos)
                    cam.position = tuple(pos + offset)
        self.step = k
        self.label.content = self._label(pose)

    @staticmethod
    def _reference(R: np.ndarray, pitch_ref: float, pos: np.ndarray) -> np.ndarray:
        """(8, 2, 3) dashes along the reference attitude of body x (the heading's vertical
        plane at pitch_ref), 0.16 m from the CoM."""
        heading = R[:2, 0]
        norm = float(np.hypot(*heading))
        h = heading / norm if norm > 1e-6 else np.array([1.0, 0.0])
        d = np.array([h[0] * math.cos(pitch_ref), h[1] * math.cos(pitch_ref), math.sin(pitch_ref)])
        s = np.linspace(0.0, 0.16, 16)[:, None] * d[None, :] + pos
        return s.reshape(8, 2, 3).astype(np.float32)

    @staticmethod
    def _label(pose: dict[str, Any]) -> str:
        deg = math.degrees
        v = pose["velocity"]
        fa = np.degrees(pose["feather_angles"])
        return (
            f"t **{pose['time']:.2f} s**, pitch {deg(pose['pitch']):.1f}°, "
            f"ref {deg(pose['pitch_ref']):.1f}°, roll {deg(pose['roll']):.1f}°  \n"
            f"speed {np.linalg.norm(v):.2f} m/s, climb {v[2]:.2f} m/s, "
            f"z {pose['position'][2]:.2f} m  \n"
            f"feathering (humerus, radius; deg): left {fa[0]:.1f}, {fa[1]:.1f}; "
            f"right {fa[2]:.1f}, {fa[3]:.1f}"
        )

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
