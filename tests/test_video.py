"""Videos of episodes: real-time frame timing, MP4 where an encoder is installed, GIF beside."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import aerobat_gym  # noqa: F401  (registers the tasks)
from agents.evaluation import video
from agents.evaluation.video import frame_stride, record_episode, video_duration, write_video

STEPS = 37  # an odd episode length: the last frame is not on a step the stride lands on


@pytest.mark.parametrize(
    ("control_hz", "stride", "fps"),
    [(50.0, 2, 25.0), (100.0, 4, 25.0), (25.0, 1, 25.0), (60.0, 3, 20.0), (30.0, 3, 10.0)],
)
def test_frame_stride_plays_in_real_time_in_whole_centiseconds(control_hz, stride, fps):
    k, got = frame_stride(control_hz)
    assert (k, got) == (stride, pytest.approx(fps))
    assert got <= video.MAX_FPS
    period_cs = 100.0 * k / control_hz
    assert period_cs == pytest.approx(round(period_cs))


@pytest.mark.parametrize("bad", [0.0, -50.0, float("nan"), float("inf"), "50"])
def test_frame_stride_refuses_a_bad_rate(bad):
    with pytest.raises(ValueError, match=r"control_hz = .*valid: a finite number > 0"):
        frame_stride(bad)


@pytest.fixture(scope="module")
def episode():
    from agents.baseline import BaselinePolicy

    env = gym.make(
        "Aerobat/PitchHold-v1",
        render_mode="rgb_array",
        render_size=(97, 81),  # odd sides: the MP4 writer pads them
        max_episode_steps=STEPS,
    )
    frames, fps, seconds = record_episode(env, BaselinePolicy.for_env(env), seed=3)
    env.close()
    return frames, fps, seconds


def test_recorded_episode_has_a_frame_per_stride(episode):
    frames, fps, seconds = episode
    assert fps == 25.0
    assert seconds == pytest.approx(STEPS * 0.02)
    assert len(frames) == 1 + STEPS // 2  # the reset's frame, then every second step
    assert all(f.shape == (81, 97, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[-1])


def test_mp4_lasts_the_simulated_time(episode, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    frames, fps, seconds = episode
    path = write_video(frames, tmp_path / "flight", fps, fmt="mp4")
    assert path.suffix == ".mp4" and path.stat().st_size > 1000
    assert abs(video_duration(path) - seconds) <= 1.0 / fps + 1e-9


def test_gif_lasts_the_simulated_time(episode, tmp_path):
    from PIL import Image

    frames, fps, seconds = episode
    path = write_video(frames, tmp_path / "flight.mp4", fps, fmt="gif")
    assert path.name == "flight.gif"
    with Image.open(path) as im:
        assert im.n_frames == len(frames) and im.info["duration"] == 40  # ms
    assert abs(video_duration(path) - seconds) <= 1.0 / fps + 1e-9


def test_without_an_encoder_a_gif_is_written_and_said(episode, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(video, "mp4_available", lambda: False)
    path = write_video(episode[0][:3], tmp_path / "flight", 25.0)
    assert path.suffix == ".gif" and path.exists()
    assert "no MP4 encoder (pip install imageio-ffmpeg" in capsys.readouterr().err
    with pytest.raises(RuntimeError, match="MP4 needs imageio-ffmpeg"):
        write_video(episode[0][:3], tmp_path / "flight", 25.0, fmt="mp4")


def test_write_video_refuses_bad_frames_and_formats(tmp_path):
    ok = np.zeros((8, 8, 3), np.uint8)
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "x", 25.0)
    with pytest.raises(ValueError, match=r"frame 1 is \(8, 9, 3\) uint8; valid: \(H, W, 3\)"):
        write_video([ok, np.zeros((8, 9, 3), np.uint8)], tmp_path / "x", 25.0)
    with pytest.raises(ValueError, match=r"video format = 'avi'; valid"):
        write_video([ok], tmp_path / "x", 25.0, fmt="avi")
    with pytest.raises(ValueError, match=r"fps = 0.0; valid"):
        write_video([ok], tmp_path / "x", 0.0)
