"""The browser viewer (aerobat_gym.viewer): recorded flights, its meshes, and the page itself
drawn by a real headless Chromium (slow; skipped without viser or chromium)."""

from __future__ import annotations

import importlib
import importlib.util
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import aerobat_gym  # noqa: F401  (registers the tasks)
from aerobat_gym.envs.browser import MEMBRANE, _quaternion, link_segments, membrane_mesh
from aerobat_gym.params import AerobatParams
from aerobat_gym.viewer.flight import POSE_SHAPES, Flight, record_flight

ROOT = Path(__file__).resolve().parent.parent


def _as_built_flight() -> Flight:
    from agents.baseline import BaselinePolicy

    env = gym.make("Aerobat/PitchHold-v1", params=AerobatParams.as_built())
    flight = record_flight(env, BaselinePolicy.for_env(env), 1000, "eq. (8)", "as_built")
    env.close()
    return flight


def test_a_recorded_flight_is_the_episode_and_survives_a_round_trip(tmp_path) -> None:
    from agents.baseline import BaselinePolicy

    env = gym.make("Aerobat/PitchHold-v1", params=AerobatParams.as_built())
    flight = record_flight(env, BaselinePolicy.for_env(env), 1000, "eq. (8)", "as_built")
    # the same episode flown again, step by step: the recorded poses are its states
    obs, _ = env.reset(seed=1000)
    policy = BaselinePolicy.for_env(env)
    for k in range(1, len(flight)):
        obs, *_ = env.step(policy.predict(obs)[0])
        if k == len(flight) // 2:
            pose = env.unwrapped._batch.pose(0)
            for name in POSE_SHAPES:
                np.testing.assert_array_equal(flight.pose(k)[name], pose[name], err_msg=name)
    env.close()
    assert np.any(flight.feather_angles != 0.0)  # the as-built plates feather
    np.testing.assert_allclose(np.diff(flight.time), 1.0 / flight.control_hz)
    back = Flight.load(flight.save(tmp_path / "flight.npz"))
    assert (back.env_id, back.preset, back.seed, back.ended) == (
        "Aerobat/PitchHold-v1", "as_built", 1000, flight.ended,
    )  # fmt: skip
    for name in POSE_SHAPES:
        np.testing.assert_array_equal(getattr(back, name), getattr(flight, name))
    with pytest.raises(IndexError, match=r"step 99999 out of range; valid: 0 to \d+"):
        flight.pose(99999)


def test_a_file_that_is_not_a_flight_is_refused(tmp_path) -> None:
    np.savez(tmp_path / "x.npz", time=np.zeros(3))
    with pytest.raises(ValueError, match="not a recorded flight: it lacks"):
        Flight.load(tmp_path / "x.npz")


def test_meshes_cover_the_plates_and_links() -> None:
    from aerobat_gym.envs.rendering import wing_geometry

    flight = _as_built_flight()
    k = len(flight) - 1
    pose = flight.pose(k)
    args = (pose["crank"], pose["fdc"], pose["wing_angles"], pose["feather_angles"])
    links, membranes = wing_geometry(flight.params, *args)
    verts, faces = membrane_mesh(membranes)
    tri = verts[faces].astype(float)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    # each plate is planar: its polygon's area (the vector area) is its triangles' sum
    plates = sum(
        0.5 * np.linalg.norm(np.sum(np.cross(p, np.roll(p, -1, axis=0)), axis=0)) for p in membranes
    )
    assert area.sum() == pytest.approx(plates, rel=1e-5) and plates > 0.01  # m^2
    segs, colors = link_segments(links)
    assert segs.shape[1:] == (2, 3) and colors.shape == segs.shape and np.isfinite(segs).all()
    # every link segment is one of the polylines' consecutive joint pairs
    n_pairs = sum(int((~np.isnan(p[:-1, 1]) & ~np.isnan(p[1:, 1])).sum()) for p in links)
    assert len(segs) == n_pairs


@pytest.mark.parametrize("angle", [0.0, 0.3, 1.5, 3.0, -2.0])
def test_quaternion_reproduces_the_rotation(angle: float) -> None:
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    w, x, y, z = _quaternion(R)
    back = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip
    np.testing.assert_allclose(back, R, atol=1e-12)


def test_the_cli_refuses_bad_arguments_by_name(tmp_path) -> None:
    from aerobat_gym.viewer.cli import main

    with pytest.raises(SystemExit):
        main(["--port", "70000"])
    with pytest.raises(SystemExit, match="--policy 'nowhere' is invalid"):
        main(["--policy", "nowhere", "--no-serve"])
    flight = _as_built_flight()
    path = flight.save(tmp_path / "f.npz")
    assert main(["--flight", str(path), "--start", "99", "--no-serve"]) == 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
MEMBRANE_RATIOS = (MEMBRANE[1] / MEMBRANE[0], MEMBRANE[2] / MEMBRANE[0])


def membrane_pixels(image: np.ndarray) -> int:
    """Pixels of the membranes' colour under any shading: its G/R and B/R ratios within 0.08
    (the panel's orange, the trail's red and the grid's greys are far from them)."""
    rgb = image[..., :3].astype(float)
    r = np.maximum(rgb[..., 0], 1.0)
    g_r, b_r = rgb[..., 1] / r, rgb[..., 2] / r
    return int(
        (
            (rgb[..., 0] > 60)
            & (np.abs(g_r - MEMBRANE_RATIOS[0]) < 0.08)
            & (np.abs(b_r - MEMBRANE_RATIOS[1]) < 0.08)
        ).sum()
    )


def _chromium_screenshot(url: str, shot: Path) -> np.ndarray:
    """(700, 1000, 3) uint8 screenshot of ``url`` by headless Chromium (software WebGL)."""
    from PIL import Image

    subprocess.run(
        [CHROMIUM or "chromium", "--headless", "--no-sandbox", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--window-size=1000,700",
         "--virtual-time-budget=15000", f"--screenshot={shot}", url],
        check=True, capture_output=True, timeout=180,
        env={**os.environ, "HOME": str(shot.parent)},
    )  # fmt: skip
    return np.asarray(Image.open(shot).convert("RGB"))


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("viser") is None, reason="viser is not installed "
                    "(pip install 'aerobat_gym[viewer]')")  # fmt: skip
@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (apt-get install chromium)")
def test_the_page_draws_the_robot_in_headless_chromium(tmp_path) -> None:
    flight = _as_built_flight()
    path = flight.save(tmp_path / "flight.npz")
    start = flight.time[-1] - flight.time[0]  # its last step: the plates feathered
    port = _free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "aerobat_gym.viewer", "--flight", str(path), "--port", str(port),
         "--paused", "--start", f"{start:.4f}"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        assert server.stdout is not None
        lines = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            line = server.stdout.readline()
            lines.append(line)
            if "viewer at http://" in line or not line:
                break
        assert any("viewer at http://" in li for li in lines), "".join(lines)
        shot = tmp_path / "shot.png"
        # Chromium's virtual time runs ahead while the page waits on the server's websocket, so
        # on a loaded machine a screenshot can beat the scene's arrival (a blank canvas): up to
        # three tries, each a fresh page load
        for _ in range(3):
            image = _chromium_screenshot(f"http://127.0.0.1:{port}/", shot)
            if membrane_pixels(image) > 300:
                break
    finally:
        server.terminate()
        server.wait(timeout=30)
    if os.environ.get("AEROBAT_VIEWER_SHOT"):  # keep the screenshot (docs/figures/viewer.png)
        shutil.copy(shot, os.environ["AEROBAT_VIEWER_SHOT"])
    assert image.shape == (700, 1000, 3)
    assert image.std() > 20  # not a blank page: a scene and a panel
    # the robot is drawn: its membranes' colour covers part of the canvas
    assert membrane_pixels(image) > 300


def test_aerobat_view_is_the_module_main_and_the_viewer_extra_has_viser() -> None:
    import tomllib

    from aerobat_gym.viewer import cli

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    module, func = project["scripts"]["aerobat-view"].split(":")
    assert importlib.import_module(module) is cli and getattr(cli, func) is cli.main
    assert any(r.startswith("viser") for r in project["optional-dependencies"]["viewer"])


# render_mode="human": the same scene, live
NO_VISER = importlib.util.find_spec("viser") is None
NEEDS_VISER = pytest.mark.skipif(
    NO_VISER, reason="viser is not installed (pip install 'aerobat_gym[viewer]')"
)


def _refused(port: int) -> bool:
    """Nothing listens on the loopback port."""
    with socket.socket() as s:
        s.settimeout(2.0)
        return s.connect_ex(("127.0.0.1", port)) != 0


@NEEDS_VISER
def test_human_mode_serves_the_flight_live_and_close_frees_the_port(capsys, monkeypatch) -> None:
    import urllib.request

    monkeypatch.delenv("DISPLAY", raising=False)  # a web server: no display needed
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    port = _free_port()
    env = gym.make("Aerobat/PitchHold-v1", render_mode="human", viewer_port=port)
    base = env.unwrapped
    assert base._renderer is None and _refused(port)  # started lazily, not at make
    env.reset(seed=0)
    view = base._renderer
    assert view is not None and view.port == port
    for _ in range(5):
        env.step(env.action_space.sample())
        assert env.render() is None
    pose = base._batch.pose(0)
    # the browsers' scene holds the current pose
    np.testing.assert_allclose(view.scene.robot.position, pose["position"], rtol=1e-6)
    np.testing.assert_allclose(view.scene.robot.wxyz, _quaternion(pose["R"]), rtol=1e-6)
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30) as page:
        assert page.status == 200 and b"<html" in page.read().lower()
    out = capsys.readouterr().out
    # the URL to open, said once (viser's own banner names it too)
    assert out.count(f"live at http://127.0.0.1:{port} (open it in a browser)") == 1
    env.close()
    assert base._renderer is None and _refused(port)
    # the port is free again: a new human-mode env (its port from the environment) binds it
    monkeypatch.setenv("AEROBAT_VIEWER_PORT", str(port))
    again = gym.make("Aerobat/PitchHold-v1", render_mode="human")
    again.reset(seed=1)
    assert again.unwrapped._renderer.port == port
    again.close()
    assert _refused(port)


@pytest.mark.slow
@NEEDS_VISER
@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (apt-get install chromium)")
def test_the_live_page_draws_the_robot_in_headless_chromium(tmp_path) -> None:
    port = _free_port()
    env = gym.make("Aerobat/PitchHold-v1", render_mode="human", viewer_port=port)
    try:
        env.reset(seed=0)
        for _ in range(10):
            env.step(env.action_space.sample())
        # the server answers from its own threads while this one waits for the browser
        url = f"http://127.0.0.1:{port}/"
        image = _chromium_screenshot(url, tmp_path / "live.png")
        env.unwrapped._renderer.scene.robot.visible = False
        bare = _chromium_screenshot(url, tmp_path / "bare.png")
    finally:
        env.close()
    assert image.shape == (700, 1000, 3) and image.std() > 20  # a scene and a panel
    # the robot is drawn: hiding it (body, links, plates) changes part of the canvas (the
    # plates' colour test above does not apply: from this view they blend with the grid)
    changed = np.abs(image.astype(int) - bare.astype(int)).sum(axis=-1) > 60
    assert changed.sum() > 2000


def test_human_mode_picks_the_browser_with_viser_else_the_window(monkeypatch) -> None:
    from aerobat_gym.envs import rendering

    monkeypatch.setitem(sys.modules, "viser", None)  # `import viser` fails: not installed
    monkeypatch.setattr(rendering, "display_problem", lambda: None)
    assert rendering.human_backend() == "window"
    monkeypatch.setattr(rendering, "display_problem", lambda: "no display (a test)")
    with pytest.raises(RuntimeError, match=r"pip install aerobat_gym\[viewer\].*no display"):
        rendering.human_backend()
    if not NO_VISER:
        monkeypatch.delitem(sys.modules, "viser")
        assert rendering.human_backend() == "browser"  # with no display too


def test_bad_viewer_ports_are_refused_by_name(monkeypatch) -> None:
    make = gym.make
    with pytest.raises(ValueError, match=r"viewer_port = 70000 is invalid; valid: 0 to 65535"):
        make("Aerobat/PitchHold-v1", render_mode="human", viewer_port=70000)
    with pytest.raises(TypeError, match=r"viewer_port = True is not an integer; valid: 0 to"):
        make("Aerobat/PitchHold-v1", viewer_port=True)
    monkeypatch.setenv("AEROBAT_VIEWER_PORT", "http")
    with pytest.raises(ValueError, match=r"AEROBAT_VIEWER_PORT = 'http' is invalid; valid: 0"):
        make("Aerobat/PitchHold-v1", render_mode="human")
    env = make("Aerobat/PitchHold-v1", render_mode="rgb_array")  # read only by human mode
    env.close()
