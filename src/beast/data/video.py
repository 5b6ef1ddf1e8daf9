"""MP4 videos (rollouts, LeRobot camera features), encoded and decoded with PyAV (its wheel ships ffmpeg).

Datasets are written with a keyframe every 2 frames (as LeRobot writes its own), so that one
frame anywhere in a file decodes after at most one other: random single-frame reads at 128x128
run at 2000-3000 frames/s instead of about 200 with ffmpeg's default GOP of 250.
:func:`read_frame` keeps one open decoder per file and process (at most
:data:`MAX_OPEN_VIDEOS`, least recently used closed first) and decodes forward without seeking
when the next frame asked for follows the last one. Frames are converted to RGB on one thread
(``threads=1``): swscale's automatic thread pool does not survive ``fork``, and DataLoader
workers forked after the parent converted a frame would hang.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from beast._io import atomic_path
from beast.errors import require

__all__ = [
    "DATASET_KEYFRAME_INTERVAL",
    "MAX_OPEN_VIDEOS",
    "VideoWriter",
    "check_video",
    "close_videos",
    "read_frame",
    "read_video",
    "write_video",
]

DATASET_KEYFRAME_INTERVAL = 2
MAX_OPEN_VIDEOS = 16
_FORWARD_FRAMES = 8  # decode forward instead of seeking when the frame asked for is at most this far ahead


def _error(path: Path, exc: BaseException) -> ValueError:
    return ValueError(f"{path}: not a readable video ({' '.join(str(exc).split())})")


_ONE_THREAD = {"threads": 1}  # PyAV < 16 has no `threads` (nor a thread pool to avoid)


def _rgb(frame: Any) -> np.ndarray:
    """A decoded frame as (H, W, 3) uint8 RGB, converted on one thread."""
    try:
        return frame.to_ndarray(format="rgb24", **_ONE_THREAD)
    except TypeError:
        if not _ONE_THREAD:
            raise
        _ONE_THREAD.clear()
        return frame.to_ndarray(format="rgb24")


def check_video(path: str | Path, what: str = "video") -> None:
    """Refuse a video file that is missing, does not open, or has no decodable first frame, naming it."""
    av = require("av", "reading videos")
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: {what} file not found")
    try:
        with av.open(str(path)) as container:
            if not container.streams.video:
                raise ValueError("it has no video stream")
            next(iter(container.decode(video=0)))
    except StopIteration:
        raise ValueError(f"{path}: the {what} holds no frames") from None
    except (av.error.FFmpegError, OSError, ValueError) as exc:
        raise _error(path, exc) from None


def read_video(path: str | Path) -> np.ndarray:
    """Every frame of a video file as uint8 RGB (T, H, W, 3); an unreadable file raises ``ValueError`` naming it."""
    av = require("av", "reading videos")
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: video file not found")
    try:
        with av.open(str(path)) as container:
            frames = [_rgb(f) for f in container.decode(video=0)]
    except (av.error.FFmpegError, OSError, ValueError) as exc:
        raise _error(path, exc) from None
    if not frames:
        raise ValueError(f"{path}: the video holds no frames")
    return np.stack(frames)


class VideoWriter:
    """An H.264 mp4 written frame by frame; the file appears (atomically) when the writer closes without error.

    Parameters
    ----------
    path : path
    fps : int
    keyframe_interval : int, optional
        A keyframe every this many frames (no B-frames), for random access: datasets use
        :data:`DATASET_KEYFRAME_INTERVAL`. Default: ffmpeg's (smaller files, for rollouts).
    crf : int
        libx264 quality (0 lossless ... 51; ffmpeg's default 23).
    """

    def __init__(self, path: str | Path, fps: int, *, keyframe_interval: int | None = None, crf: int = 23) -> None:
        self._av = require("av", "writing videos")
        self.path, self.fps, self.frames_written = Path(path), int(fps), 0
        self.keyframe_interval, self.crf = keyframe_interval, crf
        self._atomic = self._container = self._stream = None
        self._bytes = 0

    def _open(self, height: int, width: int) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._atomic = atomic_path(self.path)
        tmp = self._atomic.__enter__()
        self._container = self._av.open(str(tmp), "w", format="mp4")
        options = {"crf": str(self.crf)}
        if self.keyframe_interval is not None:
            options.update(g=str(self.keyframe_interval), bf="0", keyint_min=str(self.keyframe_interval))
        self._stream = self._container.add_stream("libx264", rate=self.fps, options=options)
        self._stream.height, self._stream.width = height, width
        self._stream.pix_fmt = "yuv420p"
        self._stream.codec_context.time_base = Fraction(1, self.fps)

    @property
    def nbytes(self) -> int:
        """Bytes of encoded video so far (the encoder holds back a few frames until :meth:`close`)."""
        return self._bytes

    def _mux(self, packets: Any) -> None:
        for packet in packets:
            self._bytes += packet.size
            self._container.mux(packet)

    def write(self, frames: np.ndarray) -> None:
        """Append uint8 RGB frames (N, H, W, 3), H and W even, the size of the first ones written."""
        frames = np.asarray(frames)
        if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
            raise ValueError(f"`frames` expected uint8 of shape (T, H, W, 3), got {frames.dtype} {frames.shape}")
        if frames.shape[1] % 2 or frames.shape[2] % 2:
            raise ValueError(f"`frames` expected even height and width (yuv420p), got {frames.shape[1:3]}")
        if self._container is None:
            self._open(*frames.shape[1:3])
        elif frames.shape[1:3] != (self._stream.height, self._stream.width):
            size = (self._stream.height, self._stream.width)
            raise ValueError(f"`frames` expected the size {size} of the frames before, got {frames.shape[1:3]}")
        for image in frames:
            frame = self._av.VideoFrame.from_ndarray(image, format="rgb24")
            frame.pts, frame.time_base = self.frames_written, Fraction(1, self.fps)
            self._mux(self._stream.encode(frame))
            self.frames_written += 1

    def close(self) -> Path:
        """Flush and move the file into place (a writer that wrote nothing raises ``ValueError``)."""
        if self._container is None:
            raise ValueError(f"`frames` expected at least one frame for {self.path}, got none")
        self._mux(self._stream.encode())
        self._container.close()
        self._container = None
        self._atomic.__exit__(None, None, None)
        return self.path

    def abort(self) -> None:
        """Discard the file being written."""
        if self._container is not None:
            self._container.close()
            self._container = None
            error = RuntimeError("aborted")
            self._atomic.__exit__(RuntimeError, error, None)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, kind: Any, value: Any, tb: Any) -> None:
        if kind is None:
            self.close()
        else:
            self.abort()


def write_video(path: str | Path, frames: np.ndarray, fps: int = 50, *, keyframe_interval: int | None = None) -> Path:
    """Write uint8 RGB frames (T, H, W, 3), H and W even, as an H.264 mp4 (see :class:`VideoWriter`)."""
    with VideoWriter(path, fps, keyframe_interval=keyframe_interval) as writer:
        writer.write(frames)
    return Path(path)


class _Cursor:
    """An open video file of this process, positioned after the last frame it decoded."""

    def __init__(self, path: Path) -> None:
        av = require("av", "reading videos")
        self.path, self.av = path, av
        try:
            self.container = av.open(str(path))
            self.stream = self.container.streams.video[0]
        except (av.error.FFmpegError, OSError, ValueError, IndexError) as exc:
            raise _error(path, exc) from None
        self.stream.thread_type = "NONE"  # one frame at a time: threads only add latency
        self.frames = None
        self.last: Any = None  # the last decoded frame

    def _decode_from(self, seconds: float) -> None:
        offset = int(max(seconds, 0.0) / self.stream.time_base)
        self.container.seek(offset, stream=self.stream, backward=True, any_frame=False)
        self.frames, self.last = self.container.decode(self.stream), None

    def frame(self, seconds: float, tolerance: float) -> np.ndarray:
        """The frame shown at ``seconds``: the first whose time is at least ``seconds - tolerance``."""
        try:
            ahead = self.last is not None and 0 < seconds - self.last.time <= _FORWARD_FRAMES * 2 * tolerance
            if self.last is not None and abs(self.last.time - seconds) <= tolerance:
                return _rgb(self.last)
            if not ahead:
                self._decode_from(seconds)
            for frame in self.frames:
                self.last = frame
                if frame.time is not None and frame.time >= seconds - tolerance:
                    break
            else:
                self.last = None
        except (self.av.error.FFmpegError, OSError, ValueError) as exc:
            raise _error(self.path, exc) from None
        if self.last is None or abs(self.last.time - seconds) > tolerance:
            found = "the end of the file" if self.last is None else f"a frame at {self.last.time:.4f} s"
            self.last = None
            raise ValueError(f"{self.path}: no frame at {seconds:.4f} s (+-{tolerance:.4f} s); found {found}")
        return _rgb(self.last)

    def close(self) -> None:
        self.container.close()


_open: OrderedDict[str, _Cursor] = OrderedDict()
_owner = os.getpid()


def read_frame(path: str | Path, seconds: float, fps: float) -> np.ndarray:
    """One frame (H, W, 3) uint8 RGB of a video file, the one shown at ``seconds`` (to half a frame at ``fps``)."""
    global _owner
    if os.getpid() != _owner:  # a forked DataLoader worker: the parent's decoders are not ours to use
        _open.clear()
        _owner = os.getpid()
    key = str(path)
    cursor = _open.pop(key, None)
    if cursor is None:
        if not Path(path).is_file():
            raise ValueError(f"{path}: video file not found")
        cursor = _Cursor(Path(path))
        while len(_open) >= MAX_OPEN_VIDEOS:
            _open.popitem(last=False)[1].close()
    _open[key] = cursor  # most recently used last
    return cursor.frame(seconds, 0.5 / fps)


def close_videos() -> None:
    """Close the decoders :func:`read_frame` keeps open in this process."""
    while _open:
        _open.popitem()[1].close()
