"""Video files of frames: .mp4 (H.264 through imageio-ffmpeg's own ffmpeg) or .gif (Pillow)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mocha_torch.files import writing
from mocha_torch.render import RenderSetupError

VIDEO_SUFFIXES = (".mp4", ".gif")
MAX_FRAME_SIZE = 16384
"""Largest frame width or height: the offscreen buffers of common OpenGL drivers (Mesa's too) stop there."""
FPS_RANGE = (0.01, 1000.0)
"""Frame rates of a video: a GIF frame lasts at most 655 s, and a faster rate only repeats states."""


def check_video_options(width: int, height: int, fps: float, path: str | Path | None = None) -> None:
    """Refuse a frame size, frame rate or video file that cannot be written, before any work."""
    if not (1 <= width <= MAX_FRAME_SIZE and 1 <= height <= MAX_FRAME_SIZE):
        raise ValueError(f"--width and --height must be 1 to {MAX_FRAME_SIZE} pixels; got {width}x{height}")
    if not FPS_RANGE[0] <= fps <= FPS_RANGE[1]:
        raise ValueError(f"--fps must be {FPS_RANGE[0]:g} to {FPS_RANGE[1]:g} frames per second; got {fps}")
    if path is None:
        return
    suffix = Path(path).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"cannot write a video to {path}: name it .mp4 or .gif")
    if suffix == ".mp4":
        if width % 2 or height % 2:
            raise ValueError(f"an .mp4 (H.264, yuv420p) needs an even frame size; got {width}x{height}")
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise RenderSetupError('writing .mp4 needs imageio-ffmpeg: pip install -e ".[render]" '
                                   "(or write a .gif)") from None


def write_video(frames: np.ndarray, path: str | Path, fps: float = 30.0) -> None:
    """Write `frames [F, H, W, 3]` (uint8) as .mp4 or .gif, by the file's suffix."""
    check_video_options(frames.shape[2], frames.shape[1], fps, path)
    with writing(path):
        if Path(path).suffix.lower() == ".gif":
            from PIL import Image

            images = [Image.fromarray(frame) for frame in frames]
            images[0].save(path, save_all=True, append_images=images[1:], duration=1000.0 / fps, loop=0)
            return
        import imageio_ffmpeg

        writer = imageio_ffmpeg.write_frames(str(path), (frames.shape[2], frames.shape[1]), fps=fps,
                                             codec="libx264", pix_fmt_out="yuv420p", macro_block_size=1)
        writer.send(None)  # starts ffmpeg
        for frame in frames:
            writer.send(np.ascontiguousarray(frame))
        writer.close()
