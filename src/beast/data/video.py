"""MP4 videos (rollouts, LeRobot camera features), encoded and decoded with PyAV (its wheel ships ffmpeg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from beast.errors import require

__all__ = ["read_video", "write_video"]


def read_video(path: str | Path) -> np.ndarray:
    """Every frame of a video file as uint8 RGB (T, H, W, 3); an unreadable file raises ``ValueError`` naming it."""
    av = require("av", "reading videos")
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: video file not found")
    try:
        with av.open(str(path)) as container:
            frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    except (av.error.FFmpegError, OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable video ({' '.join(str(exc).split())})") from None
    if not frames:
        raise ValueError(f"{path}: the video holds no frames")
    return np.stack(frames)


def write_video(path: str | Path, frames: np.ndarray, fps: int = 50) -> Path:
    """Write uint8 RGB frames (T, H, W, 3), H and W even, as an H.264 mp4."""
    av = require("av", "writing videos")

    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"`frames` expected uint8 of shape (T, H, W, 3), got {frames.dtype} {frames.shape}")
    if frames.shape[1] % 2 or frames.shape[2] % 2:
        raise ValueError(f"`frames` expected even height and width (yuv420p), got {frames.shape[1:3]}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.height, stream.width = frames.shape[1:3]
        stream.pix_fmt = "yuv420p"
        for image in frames:
            container.mux(stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")))
        container.mux(stream.encode())
    return path
