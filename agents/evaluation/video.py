"""Episodes recorded as videos that play in real time: MP4 where an encoder is installed, GIF
otherwise.

A frame is drawn every k-th control step, k the smallest stride that brings the frame rate
``control_hz / k`` down to at most :data:`MAX_FPS` with a frame period a whole number of
centiseconds (GIF stores its delays in 1/100 s, and browsers slow delays under 20 ms to
100 ms): at the tasks' 50 Hz control that is every second step, 25 frames/s, 40 ms a frame.
Each frame is shown for k control periods, so a video of N steps lasts between N and N + k
control periods: the simulated time, within one frame.

MP4 (H.264) needs ``imageio-ffmpeg`` (which brings its own ffmpeg binary): it is in the
``dev`` extra (through moviepy) and the ``video`` extra. Without it :func:`write_video` writes
a GIF with the same frame timing and says so on stderr.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

#: Highest frame rate a video is recorded at, frames/s.
MAX_FPS = 25.0
#: The encoders :func:`write_video` knows, in the order it tries them.
FORMATS = ("mp4", "gif")


def frame_stride(control_hz: float, max_fps: float = MAX_FPS) -> tuple[int, float]:
    """Control steps per video frame, and the frame rate that makes the video real time.

    Args:
        control_hz: the env's control rate, Hz (> 0).
        max_fps: the highest frame rate wanted, frames/s (> 0).

    Returns:
        (k, fps): a frame every k-th control step, ``fps = control_hz / k`` frames/s; k is
        the smallest stride with ``fps <= max_fps`` whose period is a whole number of
        centiseconds, or, if none of the next hundred is, the smallest with ``fps <= max_fps``
        (a GIF then rounds its delays to 10 ms).

    Raises:
        ValueError: a rate that is not a finite number > 0.
    """
    for name, value in (("control_hz", control_hz), ("max_fps", max_fps)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} = {value!r}; valid: a finite number > 0 (Hz)")
    k0 = max(1, math.ceil(control_hz / max_fps - 1e-9))
    for k in range(k0, k0 + 100):
        centiseconds = 100.0 * k / control_hz
        if abs(centiseconds - round(centiseconds)) < 1e-6:
            return k, control_hz / k
    return k0, control_hz / k0


def mp4_available() -> bool:
    """Whether ``imageio-ffmpeg`` (and its ffmpeg binary) is installed."""
    try:
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return False
    return True


def write_video(
    frames: Sequence[np.ndarray], path: Path, fps: float, fmt: str | None = None
) -> Path:
    """Write frames as a video shown at ``fps`` frames/s.

    Args:
        frames: (H, W, 3) uint8 frames, all one size (at least one).
        path: the file to write; its suffix is replaced by the format's (".mp4", ".gif").
        fps: frames per second (> 0).
        fmt: "mp4", "gif", or None: MP4 if :func:`mp4_available`, else GIF (with a note on
            stderr naming what to install).

    Returns:
        The path written.

    Raises:
        ValueError: no frames, frames of different shapes or not (H, W, 3) uint8, a bad fps
            or format.
        RuntimeError: "mp4" asked for without imageio-ffmpeg.
    """
    if fmt is not None and fmt not in FORMATS:
        raise ValueError(f"video format = {fmt!r}; valid: {FORMATS} or None (the best installed)")
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps = {fps!r}; valid: a finite number > 0")
    if not frames:
        raise ValueError("no frames to write (at least one)")
    shape = frames[0].shape
    for i, f in enumerate(frames):
        if f.shape != shape or f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3:
            raise ValueError(
                f"frame {i} is {f.shape} {f.dtype}; valid: (H, W, 3) uint8, all as frame 0 {shape}"
            )
    if fmt is None:
        fmt = "mp4" if mp4_available() else "gif"
        if fmt == "gif":
            print(
                "aerobat_gym: no MP4 encoder (pip install imageio-ffmpeg, or aerobat_gym[video]);"
                f" writing a GIF at {fps:g} frames/s instead",
                file=sys.stderr,
            )
    path = Path(path).with_suffix("." + fmt)
    if fmt == "mp4":
        _write_mp4(frames, path, fps)
    else:
        _write_gif(frames, path, fps)
    return path


def _write_mp4(frames: Sequence[np.ndarray], path: Path, fps: float) -> None:
    if not mp4_available():
        raise RuntimeError("MP4 needs imageio-ffmpeg: pip install imageio-ffmpeg")
    import imageio_ffmpeg

    h, w = frames[0].shape[:2]
    H, W = h + h % 2, w + w % 2  # H.264's yuv420p needs even sides: pad with the edge
    writer = imageio_ffmpeg.write_frames(
        str(path),
        (W, H),
        fps=fps,
        codec="libx264",
        pix_fmt_out="yuv420p",  # what every player decodes
        macro_block_size=1,
        quality=None,
        output_params=["-crf", "23", "-preset", "medium", "-movflags", "+faststart"],
        ffmpeg_log_level="error",
    )
    writer.send(None)  # start the encoder
    try:
        for f in frames:
            if (H, W) != (h, w):
                f = np.pad(f, ((0, H - h), (0, W - w), (0, 0)), mode="edge")
            writer.send(np.ascontiguousarray(f))
    finally:
        writer.close()


def _write_gif(frames: Sequence[np.ndarray], path: Path, fps: float) -> None:
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    # one palette for the flight keeps the file small and the colours steady
    palette = images[len(images) // 2].quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    quantized = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    quantized[0].save(
        path,
        save_all=True,
        append_images=quantized[1:],
        duration=round(1000.0 / fps),  # ms, stored in centiseconds
        loop=0,
        optimize=False,
        disposal=1,
    )


def video_duration(path: Path) -> float:
    """Play time of a written video, s (from the file: ffmpeg's count for MP4, the sum of the
    frame delays for GIF)."""
    path = Path(path)
    if path.suffix == ".mp4":
        import imageio_ffmpeg

        return float(imageio_ffmpeg.count_frames_and_secs(str(path))[1])
    from PIL import Image

    with Image.open(path) as im:
        total = 0
        for i in range(im.n_frames):
            im.seek(i)
            total += int(im.info["duration"])
    return total / 1000.0


def record_episode(env, policy, seed: int, max_fps: float = MAX_FPS):
    """Fly one episode with ``policy`` and keep a frame every k-th control step.

    Args:
        env: an env made with ``render_mode="rgb_array"`` (its ``unwrapped.control_dt`` s).
        policy: anything with SB3's ``predict(obs, state, deterministic=True)`` (the state it
            returns is passed back at the next step, None at the reset).
        seed: the reset seed.
        max_fps: see :func:`frame_stride`.

    Returns:
        (frames, fps, seconds): the frames (the reset's, then one after every k-th step),
        their rate in frames/s, and the simulated duration of the episode, s.
    """
    dt = float(env.unwrapped.control_dt)
    k, fps = frame_stride(1.0 / dt, max_fps)
    obs, _ = env.reset(seed=seed)
    frames = [env.render()]
    steps, done, state = 0, False, None
    while not done:
        action, state = policy.predict(obs, state=state, deterministic=True)
        obs, _, terminated, truncated, _ = env.step(action)
        steps += 1
        done = bool(terminated or truncated)
        if steps % k == 0:
            frames.append(env.render())
    return frames, fps, steps * dt
