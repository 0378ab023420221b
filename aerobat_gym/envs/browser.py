"""The 3-D browser scene of one Aerobat, on viser (a three.js client served by the process).

Two users draw it: ``render_mode="human"`` (:class:`LiveView`, the env's robot as it flies)
and the playback viewer (:class:`aerobat_gym.viewer.scene.FlightView`, a recorded flight).
It lives with the envs because human mode needs it and the envs sit below the viewer package.
viser is imported only when a server starts: importing this module needs no ``viewer`` extra.

What :class:`RobotScene` shows, in world axes with z up (the same scene as the ``rgb_array``
frames, :mod:`aerobat_gym.envs.rendering`, in 3-D):

* the body (the cylinder of :class:`~aerobat_gym.params.MassParams`, a red nose), both wings'
  KS links (left blue, right green) and the four membrane plates, each turned about its bone
  by its feathering angle (:func:`~aerobat_gym.envs.rendering.wing_geometry`);
* a ground grid :data:`~aerobat_gym.envs.rendering.FLOOR_DEPTH` below the CoM (the model has
  no ground: the grid is world-fixed in x and y, so it scrolls with the horizontal speed, and
  sinks with the robot), the CoM's drop line to it;
* the CoM trail of the last :data:`~aerobat_gym.envs.rendering.TRAIL_SECONDS` s (red), over
  the whole path (grey) when it is known beforehand; the pitch reference as a dashed line from
  the CoM; the wind as an arrow above the robot when there is wind.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

import numpy as np

from aerobat_gym.envs.rendering import (
    FLOOR_DEPTH,
    WIND_SHOWN_ABOVE,
    CoMTrail,
    wing_geometry,
)
from aerobat_gym.params import AerobatParams

BODY = (70, 75, 85)
NOSE = (200, 20, 60)
LEFT, RIGHT = (30, 60, 150), (20, 120, 60)
MEMBRANE = (176, 112, 64)  # the screenshot tests find the robot by this colour
TRAIL, PATH = (200, 40, 40), (150, 150, 150)
REFERENCE = (230, 140, 0)
WIND = (20, 110, 200)
#: camera offset from the CoM, m: the frames' view (azimuth -60 deg, 20 deg up)
CAMERA_OFFSET = 0.6 * np.array(
    [math.cos(math.radians(20)) * math.cos(math.radians(-60)),
     math.cos(math.radians(20)) * math.sin(math.radians(-60)), math.sin(math.radians(20))]
)  # fmt: skip
#: the environment variable of the human-mode server's port (the ``viewer_port`` argument wins)
PORT_VARIABLE = "AEROBAT_VIEWER_PORT"
LOOPBACK = "127.0.0.1"  # human mode serves this machine only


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


def reference_dashes(R: np.ndarray, pitch_ref: float, pos: np.ndarray) -> np.ndarray:
    """(8, 2, 3) dashes along the reference attitude of body x (the heading's vertical plane at
    pitch_ref, rad), 0.16 m from the CoM ``pos`` (m)."""
    heading = R[:2, 0]
    norm = float(np.hypot(*heading))
    h = heading / norm if norm > 1e-6 else np.array([1.0, 0.0])
    d = np.array([h[0] * math.cos(pitch_ref), h[1] * math.cos(pitch_ref), math.sin(pitch_ref)])
    s = np.linspace(0.0, 0.16, 16)[:, None] * d[None, :] + pos
    return s.reshape(8, 2, 3).astype(np.float32)


def pose_label(pose: dict[str, Any]) -> str:
    """The panel's markdown of a pose: time, pitch, reference, roll, speed, climb rate, height
    and the four feathering angles."""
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


def _finite(pose: dict[str, Any]) -> bool:
    return bool(np.isfinite(pose["R"]).all() and np.isfinite(pose["position"]).all())


class RobotScene:
    """The robot and its surroundings on a viser server's scene.

    Args:
        server: the ``viser.ViserServer`` drawn on.
        params: the model (body size, geometry, planform).
        pose: the pose shown first (keys of :meth:`~aerobat_gym.envs.core.AerobatBatch.pose`);
            the initial camera looks at its CoM.
        path: (T, 3) world CoM positions of the whole flight (m), drawn grey, when known.
    """

    def __init__(
        self,
        server: Any,
        params: AerobatParams,
        pose: dict[str, Any],
        path: np.ndarray | None = None,
    ) -> None:
        self.server = server
        self.params = params
        s = server.scene
        s.set_up_direction("+z")
        s.world_axes.visible = False
        at = np.asarray(pose["position"], float) if _finite(pose) else np.zeros(3)
        server.initial_camera.position = tuple(at + CAMERA_OFFSET)
        server.initial_camera.look_at = tuple(at)
        server.initial_camera.up = (0.0, 0.0, 1.0)
        self.grid = s.add_grid(
            "/ground", 6.0, 6.0, plane="xy", cell_size=0.25, section_size=1.0,
            cell_color=(190, 195, 185), section_color=(120, 125, 115), plane_color=(222, 227, 216),
            plane_opacity=0.6, position=(0.0, 0.0, at[2] - FLOOR_DEPTH),
        )  # fmt: skip
        if path is not None and len(path) > 1:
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
        m = params.mass
        verts, faces = body_mesh(m.body_radius, m.body_length)
        s.add_mesh_simple("/robot/body", verts, faces, color=BODY, flat_shading=False)
        s.add_icosphere("/robot/nose", radius=0.006, color=NOSE,
                        position=(0.5 * m.body_length, 0.0, 0.0))  # fmt: skip
        links, membranes = self._wings(pose)
        segs, colors = link_segments(links)
        self.links = s.add_line_segments(
            "/robot/links", segs, colors, thickness=3.0, thickness_units="screen"
        )
        mv, mf = membrane_mesh(membranes)
        self.membranes = s.add_mesh_simple(
            "/robot/membranes", mv, mf, color=MEMBRANE, opacity=0.85, side="double"
        )

    def _wings(self, pose: dict[str, Any]):
        return wing_geometry(self.params, pose["crank"], pose["fdc"], pose["wing_angles"],
                             pose["feather_angles"])  # fmt: skip

    def draw(self, pose: dict[str, Any], trail: np.ndarray, follow: bool) -> bool:
        """Move the scene to ``pose``; ``trail``: (K, 3) world CoM positions (m) of the last
        TRAIL_SECONDS, oldest first; ``follow``: the browsers' cameras keep their offset from
        the CoM. A state that is not finite (a diverged simulation) has no pose to draw: the
        scene stays as it was and this returns False."""
        if not _finite(pose):
            return False
        pos, R = np.asarray(pose["position"], float), np.asarray(pose["R"], float)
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
            if len(trail) < 2:
                trail = np.stack([pos, pos])
            self.trail.points = np.stack([trail[:-1], trail[1:]], 1).astype(np.float32)
            floor = pos - np.array([0.0, 0.0, FLOOR_DEPTH])
            self.drop.points = np.array([[pos, floor]], np.float32)
            self.reference.points = reference_dashes(R, pose["pitch_ref"], pos)
            wind = np.asarray(pose["wind"], float)
            speed = float(np.linalg.norm(wind))
            self.wind.visible = speed >= WIND_SHOWN_ABOVE
            if self.wind.visible:
                tail = pos + np.array([0.0, 0.0, 0.12])
                tip = tail + 0.1 * min(speed, 3.0) / 3.0 * wind / speed
                self.wind.points = np.array([[tail, tip]], np.float32)
            if follow:
                for client in self.server.get_clients().values():
                    cam = client.camera
                    offset = np.asarray(cam.position) - np.asarray(cam.look_at)
                    cam.look_at = tuple(pos)
                    cam.position = tuple(pos + offset)
        return True


def check_port(value: Any, name: str = "viewer_port") -> int:
    """A human-mode server port: an integer in [0, 65535], 0 for any free port. ``value`` may
    be the text of :data:`PORT_VARIABLE`; ``name`` says where it came from in the error."""
    if isinstance(value, str):
        try:
            port = int(value.strip())
        except ValueError:
            port = -1
    elif isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(
            f"{name} = {value!r} is not an integer; valid: 0 to 65535 (0: any free port)"
        )
    else:
        port = int(value)
    if not 0 <= port <= 65535:
        raise ValueError(f"{name} = {value!r} is invalid; valid: 0 to 65535 (0: any free port)")
    return port


def default_port() -> int:
    """The port of :data:`PORT_VARIABLE` (checked), else 0 (any free port)."""
    text = os.environ.get(PORT_VARIABLE)
    return 0 if text is None or not text.strip() else check_port(text, PORT_VARIABLE)


class LiveView:
    """``render_mode="human"``: a viser server on loopback that shows one env's robot as it
    flies. Needs the ``viewer`` extra (viser); no display (it is a web server).

    Args:
        params: the model flown.
        pose: the first pose drawn.
        port: the port, 0 for any free one (a busy port moves to the next free one: viser's
            rule; :attr:`port` is the one bound).
        fps: the env's control rate, Hz: :meth:`draw` paces the flight to real time.
        title: the panel's heading (the task id).

    The server starts here and prints the URL to open once; :meth:`close` stops it.
    """

    def __init__(
        self,
        params: AerobatParams,
        pose: dict[str, Any],
        port: int = 0,
        fps: float = 50.0,
        title: str = "Aerobat",
    ) -> None:
        import viser

        self.fps = float(fps)
        self.server = viser.ViserServer(host=LOOPBACK, port=port, verbose=False)
        self.port = int(self.server.get_port())
        self.url = f"http://{LOOPBACK}:{self.port}"
        self.scene = RobotScene(self.server, params, pose)
        gui = self.server.gui
        gui.add_markdown(f"**{title}**, live (render_mode='human')")
        self.follow = gui.add_checkbox("Camera follows the CoM", initial_value=True)
        self.label = gui.add_markdown("")
        self._trail = CoMTrail()
        self._last = -math.inf  # monotonic time of the last draw, s
        print(f"aerobat_gym: the flight is live at {self.url} (open it in a browser)", flush=True)

    def draw(self, pose: dict[str, Any]) -> None:
        """Push ``pose`` to the browsers, at most ``fps`` times a second of wall time (the
        call sleeps out the rest of the control period, as the pyplot window does)."""
        if _finite(pose):
            trail = self._trail.add(float(pose["time"]), np.asarray(pose["position"], float))
            self.scene.draw(pose, trail, bool(self.follow.value))
            self.label.content = pose_label(pose)
        else:
            self.label.content = f"t **{pose['time']:.2f} s**: state not finite (diverged)"
        wait = self._last + 1.0 / self.fps - time.monotonic()
        if wait > 0.0:
            time.sleep(wait)
        self._last = time.monotonic()

    def close(self) -> None:
        """Stop the server (its port is free afterwards)."""
        self.server.stop()


__all__ = [
    "PORT_VARIABLE",
    "LiveView",
    "RobotScene",
    "body_mesh",
    "check_port",
    "default_port",
    "link_segments",
    "membrane_mesh",
    "pose_label",
]
