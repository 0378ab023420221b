"""Frames of one Aerobat in flight, drawn by a small orthographic rasterizer on Pillow.

What a frame shows (a camera that follows the CoM, world axes, z up, seen from azimuth
:data:`VIEW_AZIMUTH_DEG` and elevation :data:`VIEW_ELEVATION_DEG`):

* Body: the solid cylinder of :class:`~aerobat_gym.params.MassParams` along body x (end
  circles and four generators), with a nose mark.
* Linkage: the KS joints of each wing from :func:`~aerobat_gym.physics.linkage.solve_linkage`
  at the current crank angle and that wing's FDC lengths, mirrored into the body frame with
  :func:`~aerobat_gym.physics.linkage.mirror_to_body` (left wing blue, right wing green).
* Membranes: the proximal and distal planforms of :class:`~aerobat_gym.params.AeroParams` laid
  along the *massed* humerus and radius (``Simulator.wing_angles``), each plate turned about
  its bone by its feathering angle (``sim.named.state.feather_angles``, docs/feathering.md):
  the same geometry the aerodynamics uses.
* Motion: a floor of world-fixed :data:`FLOOR_TILE` checker tiles :data:`FLOOR_DEPTH` below
  the CoM (it scrolls with the horizontal speed; the model has no ground, so the floor goes
  down with the robot), the CoM's shadow on it, and the CoM trail of the last
  :data:`TRAIL_SECONDS` s (in the view and its shadow on the floor). An inset map draws the same
  trail zoomed out on a world grid of 1-2-5 m, where the flight's speed and sink read directly.
* The pitch reference as a dashed line from the CoM (the heading's vertical plane, at the
  reference pitch), the wind as an arrow when there is wind, and a label of time, pitch,
  reference, roll, speed, climb rate and height.

A frame is a few dozen Pillow polygons and lines on one reused image (no figure, no GUI
toolkit, so it needs no display); the text is pasted from cached glyphs of DejaVu Sans Mono.
``human`` mode shows the flight live in a browser where viser is installed (the ``viewer``
extra: :class:`~aerobat_gym.envs.browser.LiveView`, a web server, so no display is needed);
without viser it shows these frames in a pyplot window at the control rate (real time).
:func:`human_backend` picks one; :func:`display_problem` says why a machine cannot open a
window (no display, or a non-interactive matplotlib backend), and where neither way works the
env refuses ``render_mode="human"`` at ``make`` time with that reason and what to install.
"""

from __future__ import annotations

import math
import os
import sys
from collections import deque
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from aerobat_gym.params import AerobatParams
from aerobat_gym.physics.aero import planform_segments
from aerobat_gym.physics.linkage import JOINT_NAMES, mirror_to_body, solve_linkage

# KS links as chains of joints (names of JOINT_NAMES); ternary links are closed triangles.
_LINKS = (
    ("crank_pivot", "crank_pin"),
    ("crank_pin", "joint4", "coupler_link4", "crank_pin"),
    ("shoulder", "joint4", "elbow", "shoulder"),
    ("coupler_link4", "joint7"),
    ("rocker_pivot", "joint7", "rocker_tip", "rocker_pivot"),
    ("rocker_tip", "joint10"),
    ("elbow", "joint10", "wingtip", "elbow"),
)
_LINK_INDEX = tuple(tuple(JOINT_NAMES.index(n) for n in chain) for chain in _LINKS)

VIEW_HALF_WIDTH = 0.26  # m, half the shorter side of the view (the half span is about 0.2 m)
VIEW_AZIMUTH_DEG = -60.0  # camera direction about world z, deg (matplotlib's view_init)
VIEW_ELEVATION_DEG = 20.0  # camera above the horizontal, deg
FLOOR_DEPTH = 0.2  # m, the drawn floor below the CoM
# m; the checker's period (2 tiles) must exceed twice the travel between frames or the floor
# seems to stand still or run backwards: 1 m is safe up to 12.5 m/s at 25 frames/s (the
# flights reach about 12 m/s).
FLOOR_TILE = 0.5
FLOOR_HALF_EXTENT = 0.9  # m, the floor square around the CoM (covers the view's corners)
TRAIL_SECONDS = 1.5  # s of CoM trail drawn
WIND_SHOWN_ABOVE = 0.05  # m/s; slower wind draws no arrow
# Frames are drawn this many times larger, then reduced; 2 antialiases the lines at about
# 3x the cost (Pillow's polygons fill in proportion to the pixels), 1 keeps a frame near 3 ms.
SUPERSAMPLE = 1
_NON_INTERACTIVE = ("agg", "pdf", "ps", "svg", "pgf", "cairo", "template", "inline")

_SKY = (236, 241, 247)
_TILE = ((206, 212, 200), (222, 227, 216))
_LEFT, _RIGHT = (30, 60, 150), (20, 120, 60)
_MEMBRANE = (150, 95, 60, 95)
_MEMBRANE_EDGE = (90, 55, 30, 220)
_BODY = (60, 60, 60)
_TRAIL = (200, 40, 40)
_SHADOW = (150, 155, 145)
_REF = (230, 140, 0)
_WIND = (20, 110, 200)
_TEXT = (20, 20, 20)


def display_problem() -> str | None:
    """Why this process cannot open a window, or None if it can.

    On Linux and the other X11/Wayland systems a window needs ``DISPLAY`` or
    ``WAYLAND_DISPLAY``; everywhere it needs an interactive matplotlib backend (``Agg``, the
    files' backends and Jupyter's inline backend draw no window).
    """
    if sys.platform not in ("darwin", "win32") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return "no display: neither DISPLAY nor WAYLAND_DISPLAY is set (a headless machine)"
    import matplotlib

    backend = str(matplotlib.get_backend()).lower()
    if any(backend.endswith(b) for b in _NON_INTERACTIVE):
        return f"matplotlib's backend {backend!r} is non-interactive: it draws no window"
    return None


def human_mode_error(reason: str) -> str:
    """The message of a refused ``render_mode="human"``: why neither the browser viewer nor a
    window can show the flight, and what to install or use instead."""
    return (
        'render_mode="human" cannot show the flight here: viser is not installed (pip install '
        "aerobat_gym[viewer] serves it to a browser, no display needed) and no window can open: "
        f'{reason}. Or use render_mode="rgb_array" for frames as arrays '
        "(gymnasium.wrappers.RecordVideo writes them to MP4), or evaluate.py --video to record "
        "an episode per policy"
    )


def human_backend() -> str:
    """How ``render_mode="human"`` shows the flight here: "browser" where viser imports (the
    ``viewer`` extra; :class:`~aerobat_gym.envs.browser.LiveView`), else "window" (a pyplot
    window) where one can open.

    Raises:
        RuntimeError: neither works (:func:`human_mode_error`: the reason, what to install).
    """
    try:
        import viser  # noqa: F401  (the browser viewer's server)
    except ImportError:
        pass
    else:
        return "browser"
    reason = display_problem()
    if reason is not None:
        raise RuntimeError(human_mode_error(reason))
    return "window"


class CoMTrail:
    """The CoM positions of one robot over the last :data:`TRAIL_SECONDS`, oldest first."""

    def __init__(self) -> None:
        self._points: deque[tuple[float, np.ndarray]] = deque()

    def __len__(self) -> int:
        return len(self._points)

    def add(self, time: float, position: np.ndarray) -> np.ndarray:
        """Add the (3,) world position (m) at ``time`` (s); returns the (K, 3) trail, this
        position last. A time earlier than the last one starts a new trail (a reset)."""
        trail = self._points
        if trail and time < trail[-1][0]:
            trail.clear()
        if not trail or time > trail[-1][0]:
            trail.append((time, np.array(position, dtype=float)))
        while trail[0][0] < time - TRAIL_SECONDS:
            trail.popleft()
        return np.array([p for _, p in trail])


def _rot2(phi: float, v: np.ndarray) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _nice_step(span: float) -> float:
    """The 1-2-5 grid step giving about four cells over ``span`` (m)."""
    raw = max(span, 1e-3) / 4.0
    base = 10.0 ** math.floor(math.log10(raw))
    return next(m * base for m in (1.0, 2.0, 5.0, 10.0) if m * base >= raw)


class _Glyphs:
    """A monospace font's glyph masks, rendered once; a line of text is their concatenation
    pasted once (Pillow lays out a line in about 0.7 ms, this takes a tenth of that)."""

    def __init__(self, size: int) -> None:
        from matplotlib import font_manager  # DejaVu Sans Mono ships with matplotlib

        path = font_manager.findfont("DejaVu Sans Mono")
        self.font = ImageFont.truetype(path, size, layout_engine=ImageFont.Layout.BASIC)
        self.advance = round(self.font.getlength("M"))
        self.height = int(self.font.getbbox("Mg")[3])
        self._masks: dict[str, np.ndarray] = {}

    def mask(self, ch: str) -> np.ndarray:
        """(height, advance) uint8 coverage of one character."""
        m = self._masks.get(ch)
        if m is None:
            im = Image.new("L", (self.advance, self.height), 0)
            ImageDraw.Draw(im).text((0, 0), ch, font=self.font, fill=255)
            m = self._masks[ch] = np.asarray(im)
        return m

    def draw(self, image: Image.Image, xy: tuple[int, int], text: str, color) -> None:
        if text:
            line = np.concatenate([self.mask(ch) for ch in text], axis=1)
            image.paste(color, (int(xy[0]), int(xy[1])), Image.fromarray(line))


def wing_geometry(
    params: AerobatParams,
    crank: float,
    fdc: np.ndarray,
    wing_angles: np.ndarray,
    feather_angles: np.ndarray | None = None,
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Body-frame linkage polylines and membrane polygons of both wings.

    Each plate turns about its bone by its feathering angle theta as the element loop of
    :mod:`aerobat_gym.physics.aero` places its points (docs/feathering.md): a point d along the
    unfeathered chord (body x) sits d along e_c = cos(theta) e_x - side sin(theta) n instead,
    n = e_x x e_s the unfeathered plate normal and e_s the bone's outward direction.

    Args:
        params: model parameters (linkage, planform, wing line).
        crank: theta1, rad.
        fdc: (8,) FDC lengths, left wing then right, m.
        wing_angles: (4,) massed th_hL, th_rL, th_hR, th_rR, rad.
        feather_angles: (4,) feathering angles of the plates (humerus left, radius left,
            humerus right, radius right), rad, > 0 trailing edge up; None for rigid plates.

    Returns:
        (links, membranes): links a list of two (M, 3) NaN-separated polylines (left,
        right); membranes a list of four (K, 3) polygons (left proximal, left distal, right
        proximal, right distal), body coordinates, m.
    """
    p = params
    lp, ap = p.linkage, p.aero
    feather = np.zeros(4) if feather_angles is None else np.asarray(feather_angles, dtype=float)
    if feather.shape != (4,):
        raise ValueError(f"feather_angles must have shape (4,), got {feather.shape}")
    links, membranes = [], []
    s3, c3 = math.sin(lp.alpha3), math.cos(lp.alpha3)
    p5 = np.array(lp.P5)
    x_plane = p.ks_plane_x
    (prox_y, prox_f, prox_r), (dist_y, dist_f, dist_r) = planform_segments(ap)
    for w, side in ((0, 1), (1, -1)):
        lens = np.asarray(fdc[4 * w : 4 * w + 4], dtype=float)
        sol = solve_linkage(float(crank), lens, p)
        pts = []
        for chain in _LINK_INDEX:
            pts.append(sol.joints_ks[list(chain)])
            pts.append(np.full((1, 2), np.nan))
        links.append(mirror_to_body(np.concatenate(pts), x_plane, side))
        th_h, th_r = float(wing_angles[2 * w]), float(wing_angles[2 * w + 1])
        l3c = lens[1]
        root = p5 + _rot2(th_h, np.array([l3c * s3, l3c * c3]))
        elbow = p5 + _rot2(th_h, np.array([lp.L3a + l3c * s3, l3c * c3]))
        for start, th, ys, xf, xr, fa in (
            (root, th_h, prox_y, prox_f, prox_r, feather[2 * w]),
            (elbow, th_r, dist_y, dist_f, dist_r, feather[2 * w + 1]),
        ):
            e = np.array([math.cos(th), math.sin(th)])
            span = start[None, :] + np.asarray(ys)[:, None] * e[None, :]
            ks = np.concatenate([span, span[::-1]])
            body = mirror_to_body(ks, x_plane, side)
            d = np.concatenate([np.asarray(xf), np.asarray(xr)[::-1]])  # chord positions, m
            if fa == 0.0:  # the rigid plate exactly: its chord is body x
                body[:, 0] += d
            else:
                # e_s = (0, side e1, e2), n = (0, -e2, side e1): e_c = (cf, sf e2, -sf side e1)
                # with cf = cos theta, sf = side sin theta
                cf, sf = math.cos(fa), side * math.sin(fa)
                body += d[:, None] * np.array([cf, sf * e[1], -sf * side * e[0]])[None, :]
            membranes.append(body)
    return links, membranes


class AerobatRenderer:
    """Draws robot poses as RGB frames (or into a window).

    Args:
        params: model parameters (geometry, planform, body size).
        mode: "rgb_array" or "human".
        size: (width, height) of the frame, pixels.
        fps: frame rate of the human window, Hz (the env's control rate: real time).
    """

    def __init__(
        self,
        params: AerobatParams,
        mode: str = "rgb_array",
        size: tuple[int, int] = (480, 480),
        fps: float = 50.0,
    ) -> None:
        if mode not in ("rgb_array", "human"):
            raise ValueError(f"render mode must be 'rgb_array' or 'human', got {mode!r}")
        self.params = params
        self.mode = mode
        self.width, self.height = int(size[0]), int(size[1])
        self.fps = float(fps)
        ss = SUPERSAMPLE
        self._big = (self.width * ss, self.height * ss)
        self._image = Image.new("RGB", self._big, _SKY)
        self._draw = ImageDraw.Draw(self._image, "RGBA")
        self._scale = 0.5 * min(self._big) / VIEW_HALF_WIDTH  # pixels per metre
        self._centre = np.array([0.5 * self._big[0], 0.5 * self._big[1]])
        self._lw = max(1, round(ss * min(self.width, self.height) / 240))  # line width, px
        az, el = math.radians(VIEW_AZIMUTH_DEG), math.radians(VIEW_ELEVATION_DEG)
        toward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        right = np.cross(-toward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, -toward)
        # (3, 3): world offsets to (screen u right, screen v up, depth toward the camera)
        self._view = np.stack([right, up, toward], axis=1)
        self._glyphs = _Glyphs(max(6, round(ss * min(self.width, self.height) / 36)))
        self._trails: dict[int, CoMTrail] = {}
        m = params.mass
        th = np.linspace(0.0, 2.0 * math.pi, 17)
        r, half = m.body_radius, 0.5 * m.body_length
        ring = np.stack([np.zeros_like(th), r * np.cos(th), r * np.sin(th)], axis=1)
        ends = np.array([half, 0.0, 0.0])
        self._body_lines = [ring + ends, ring - ends]
        for a in (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi):
            y, z = r * math.cos(a), r * math.sin(a)
            self._body_lines.append(np.array([[-half, y, z], [half, y, z]]))
        self._nose = np.array([half, 0.0, 0.0])
        self.fig: Any = None  # the human window's matplotlib Figure
        if mode == "human":
            import matplotlib.pyplot as plt

            self._plt = plt
            self.fig = plt.figure(figsize=(self.width / 100, self.height / 100), dpi=100)
            ax = self.fig.add_axes((0.0, 0.0, 1.0, 1.0))
            ax.axis("off")
            self._im = ax.imshow(np.zeros((self.height, self.width, 3), np.uint8))
            plt.ion()

    # geometry in the body frame
    def wing_geometry(
        self,
        crank: float,
        fdc: np.ndarray,
        wing_angles: np.ndarray,
        feather_angles: np.ndarray | None = None,
    ):
        """Body-frame linkage polylines and membrane polygons of both wings
        (:func:`wing_geometry` with this renderer's parameters)."""
        return wing_geometry(self.params, crank, fdc, wing_angles, feather_angles)

    # projection
    def _project(self, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) world offsets from the CoM (m) to (N, 2) pixels and (N,) depths (m, larger
        is nearer the camera)."""
        usd = np.asarray(offsets, dtype=float) @ self._view
        px = np.empty((len(usd), 2))
        px[:, 0] = self._centre[0] + self._scale * usd[:, 0]
        px[:, 1] = self._centre[1] - self._scale * usd[:, 1]
        return px, usd[:, 2]

    def _trail(self, row: int, time: float, position: np.ndarray) -> np.ndarray:
        """(K, 3) world CoM positions of robot ``row`` over the last TRAIL_SECONDS, oldest
        first, this one last; a time earlier than the last drawn one starts a new trail (a
        reset)."""
        return self._trails.setdefault(row, CoMTrail()).add(time, position)

    def _line(self, px: np.ndarray, color, width: int) -> None:
        if len(px) > 1:
            self._draw.line([tuple(p) for p in px.tolist()], fill=color, width=width, joint="curve")

    def draw(self, pose: dict, row: int = 0) -> np.ndarray | None:
        """Draw one pose (keys of :meth:`AerobatBatch.pose`); the frame for "rgb_array".

        Args:
            pose: the robot's pose (``R`` (3, 3) body to world, ``position`` and ``velocity``
                (3,) world m and m/s, ``crank`` rad, ``fdc`` (8,) m, ``wing_angles`` (4,) rad,
                ``feather_angles`` (4,) rad (optional: rigid plates without it), ``time`` s,
                ``pitch``, ``pitch_ref``, ``roll`` rad, ``wind`` (3,) world m/s).
            row: which robot of a batch this is (each keeps its own trail).

        Returns:
            (height, width, 3) uint8 frame, or None in "human" mode.
        """
        img = self._image
        img.paste(_SKY, (0, 0, *self._big))
        R = np.asarray(pose["R"], dtype=float)
        pos = np.asarray(pose["position"], dtype=float)
        if np.isfinite(R).all() and np.isfinite(pos).all():
            self._draw_scene(pose, R, pos, row)
        else:  # a diverged state has no pose to draw: say so instead of failing
            g = self._glyphs
            g.draw(img, (4 * SUPERSAMPLE, 4 * SUPERSAMPLE), "state not finite (diverged)", _TEXT)
            text = f"t {pose['time']:6.2f} s"
            g.draw(img, (4 * SUPERSAMPLE, 8 * SUPERSAMPLE + g.height), text, _TEXT)
        # a copy: the image is drawn over for the next frame
        frame = np.array(img.reduce(SUPERSAMPLE) if SUPERSAMPLE > 1 else img)
        if self.mode == "human":
            self._im.set_data(frame)
            self.fig.canvas.draw_idle()
            self._plt.pause(1.0 / self.fps)
            return None
        return frame

    def _draw_scene(self, pose: dict, R: np.ndarray, pos: np.ndarray, row: int) -> None:
        d, lw = self._draw, self._lw
        trail = self._trail(row, float(pose["time"]), pos) - pos
        self._draw_floor(pos)
        floor = np.array([0.0, 0.0, -FLOOR_DEPTH])
        shadow, _ = self._project((trail * [1.0, 1.0, 0.0]) + floor)
        self._line(shadow, _SHADOW, 2 * lw)
        drop, _ = self._project(np.array([[0.0, 0.0, 0.0], floor]))
        cx, cy = drop[1]
        rx, ry = 6 * lw, 2.5 * lw
        d.ellipse((cx - rx, cy - ry, cx + rx, cy + ry), fill=(110, 115, 105, 160))
        d.line([tuple(p) for p in drop.tolist()], fill=(120, 120, 120, 150), width=max(1, lw // 2))
        self._line(self._project(trail)[0], _TRAIL, lw)
        self._draw_robot(pose, R)
        self._draw_reference(R, float(pose["pitch_ref"]))
        self._draw_wind(np.asarray(pose["wind"], dtype=float))
        self._draw_map(trail, pos)
        self._draw_label(pose)

    def _draw_floor(self, pos: np.ndarray) -> None:
        """World-fixed checker tiles in the square FLOOR_HALF_EXTENT around the CoM."""
        t, e = FLOOR_TILE, FLOOR_HALF_EXTENT
        ix = range(math.floor((pos[0] - e) / t), math.floor((pos[0] + e) / t) + 1)
        iy = range(math.floor((pos[1] - e) / t), math.floor((pos[1] + e) / t) + 1)
        quads, colors = [], []
        for i in ix:
            x0, x1 = max(i * t, pos[0] - e), min((i + 1) * t, pos[0] + e)
            for j in iy:
                y0, y1 = max(j * t, pos[1] - e), min((j + 1) * t, pos[1] + e)
                quads.append([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
                colors.append(_TILE[(i + j) % 2])
        q = np.asarray(quads, dtype=float) - pos[:2]
        q3 = np.concatenate([q, np.full((*q.shape[:2], 1), -FLOOR_DEPTH)], axis=2)
        px, _ = self._project(q3.reshape(-1, 3))
        for quad, color in zip(px.reshape(-1, 4, 2).tolist(), colors, strict=True):
            self._draw.polygon([tuple(p) for p in quad], fill=color)

    def _draw_robot(self, pose: dict, R: np.ndarray) -> None:
        """Body, links and membranes, far to near."""
        links, membranes = self.wing_geometry(
            pose["crank"], pose["fdc"], pose["wing_angles"], pose.get("feather_angles")
        )
        items: list[tuple[float, str, np.ndarray, Any]] = []
        for pts in self._body_lines:
            px, depth = self._project(pts @ R.T)
            items.append((float(depth.mean()), "line", px, _BODY))
        for polyline, color in zip(links, (_LEFT, _RIGHT), strict=True):
            # the KS-plane coordinates (body y, z) carry the NaN breaks; body x is the plane's
            breaks = np.flatnonzero(np.isnan(polyline[:, 1]))
            for chain in np.split(polyline, breaks):
                chain = chain[~np.isnan(chain[:, 1])]
                if len(chain) > 1:
                    px, depth = self._project(chain @ R.T)
                    items.append((float(depth.mean()), "line", px, color))
        for poly in membranes:
            px, depth = self._project(poly @ R.T)
            items.append((float(depth.mean()), "poly", px, _MEMBRANE))
        items.sort(key=lambda it: it[0])
        for _, kind, px, color in items:
            if kind == "poly":
                pts = [tuple(p) for p in px.tolist()]
                self._draw.polygon(pts, fill=color, outline=_MEMBRANE_EDGE, width=1)
            else:
                self._line(px, color, self._lw)
        nose, _ = self._project((R @ self._nose)[None, :])
        (nx, ny), r = nose[0], 2.5 * self._lw
        self._draw.ellipse((nx - r, ny - r, nx + r, ny + r), fill=(200, 20, 60))

    def _draw_reference(self, R: np.ndarray, pitch_ref: float) -> None:
        """The reference attitude of body x: the heading's vertical plane at pitch_ref."""
        heading = R[:2, 0]
        norm = float(np.hypot(*heading))
        h = heading / norm if norm > 1e-6 else np.array([1.0, 0.0])
        direction = np.array([h[0] * math.cos(pitch_ref), h[1] * math.cos(pitch_ref),
                              math.sin(pitch_ref)])  # fmt: skip
        n = 8  # dashes
        s = np.linspace(0.0, 0.16, 2 * n)[:, None] * direction[None, :]
        px, _ = self._project(s)
        for k in range(n):
            self._line(px[2 * k : 2 * k + 2], _REF, self._lw)

    def _draw_wind(self, wind: np.ndarray) -> None:
        speed = float(np.linalg.norm(wind))
        if speed < WIND_SHOWN_ABOVE:
            return
        uv = (wind @ self._view)[:2]
        ss = SUPERSAMPLE
        anchor = np.array([self._big[0] - 70.0 * ss, 0.22 * self._big[1]])
        length = min(1.0, speed / 3.0) * 55.0 * ss  # full length at 3 m/s
        flat = float(np.hypot(*uv))
        dirn = np.array([uv[0], -uv[1]]) / flat if flat > 1e-9 else np.array([0.0, 1.0])
        tip = anchor + 0.5 * length * dirn
        tail = anchor - 0.5 * length * dirn
        side = np.array([-dirn[1], dirn[0]])
        head = [tuple(tip), tuple(tip - 9 * ss * dirn + 5 * ss * side),
                tuple(tip - 9 * ss * dirn - 5 * ss * side)]  # fmt: skip
        self._draw.line([tuple(tail), tuple(tip - 6 * ss * dirn)], fill=_WIND, width=2 * self._lw)
        self._draw.polygon(head, fill=_WIND)
        g = self._glyphs
        text = f"wind {speed:.1f} m/s"
        x = int(anchor[0] - 0.5 * len(text) * g.advance)
        g.draw(self._image, (x, int(anchor[1] + 32 * ss)), text, _WIND)

    def _draw_map(self, trail: np.ndarray, pos: np.ndarray) -> None:
        """Inset: the trail zoomed out to fit, on a world-fixed 1-2-5 m grid at its lowest
        point, with the CoM's drop line to it."""
        W, H = self._big
        side = int(0.34 * min(W, H))
        x0, y0 = W - side - 6, H - side - 6
        self._draw.rectangle((x0, y0, x0 + side, y0 + side), fill=(255, 255, 255, 170),
                             outline=(120, 120, 120), width=1)  # fmt: skip
        lo, hi = trail.min(axis=0), trail.max(axis=0)
        mid = 0.5 * (lo + hi)
        half = max(float(np.max(hi - lo)), 1.0) * 0.62  # m; at least a 1.2 m box
        step = _nice_step(2.0 * half)
        scale = 0.5 * side / (half * 1.2)
        centre = np.array([x0 + 0.5 * side, y0 + 0.5 * side])

        def project(p: np.ndarray) -> np.ndarray:
            usd = (np.asarray(p) - mid) @ self._view
            return np.stack([centre[0] + scale * usd[:, 0], centre[1] - scale * usd[:, 1]], 1)

        z = lo[2]
        world_lo, world_hi = pos[:2] + lo[:2] - step, pos[:2] + hi[:2] + step
        gx = np.arange(math.floor(world_lo[0] / step), math.ceil(world_hi[0] / step) + 1) * step
        gy = np.arange(math.floor(world_lo[1] / step), math.ceil(world_hi[1] / step) + 1) * step
        gx, gy = gx - pos[0], gy - pos[1]
        lines = [[[x, gy[0], z], [x, gy[-1], z]] for x in gx]
        lines += [[[gx[0], y, z], [gx[-1], y, z]] for y in gy]
        for a, b in project(np.asarray(lines).reshape(-1, 3)).reshape(-1, 2, 2).tolist():
            self._draw.line([tuple(a), tuple(b)], fill=(170, 175, 165), width=1)
        if len(trail) > 1:
            self._line(project(trail), _TRAIL, self._lw)
        now = project(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, z]]))
        self._draw.line([tuple(p) for p in now.tolist()], fill=(120, 120, 120), width=1)
        r = 2.0 * self._lw
        cx, cy = now[0]
        self._draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=_TRAIL)
        g = self._glyphs
        text = f"{TRAIL_SECONDS:g} s, grid {step:g} m"
        clip = max(1, (side - 8) // g.advance)
        g.draw(self._image, (x0 + 4, y0 + 4), text[:clip], _TEXT)

    def _draw_label(self, pose: dict) -> None:
        g = self._glyphs
        v = np.asarray(pose.get("velocity", np.zeros(3)), dtype=float)
        deg = math.degrees
        lines = (
            f"t {pose['time']:6.2f} s  pitch {deg(pose['pitch']):6.1f}°  "
            f"ref {deg(pose['pitch_ref']):5.1f}°  roll {deg(pose['roll']):6.1f}°",
            f"speed {np.linalg.norm(v):5.2f} m/s  climb {v[2]:6.2f} m/s  "
            f"z {pose['position'][2]:7.2f} m",
        )
        pad = SUPERSAMPLE * 4
        for k, text in enumerate(lines):
            g.draw(self._image, (pad, pad + k * (g.height + pad)), text, _TEXT)

    def close(self) -> None:
        """Release the window (human mode) and the trails."""
        if self.mode == "human" and self.fig is not None:
            self._plt.close(self.fig)
        self.fig = None
        self._trails.clear()
