"""Camera frames of one episode, read on demand: from HDF5 by slices, from video by timestamp, or decoded from bytes.

A frame source is a sequence of (H, W, 3) uint8 frames with a ``shape`` (S, H, W, 3): a NumPy
array is one (frames in memory), and so are the lazy sources here, which hold only where the
frames are. They pickle without open files (DataLoader workers get a copy each) and open what
they read lazily, once per process: an HDF5 file handle, or a video decoder through
:func:`beast.data.video.read_frame`. :func:`to_memory` decodes a source into an array (the in-RAM
cache for small datasets).
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from beast.data.video import close_videos, read_frame
from beast.errors import require

__all__ = [
    "EncodedFrames",
    "FrameSource",
    "HDF5Frames",
    "VideoFrames",
    "close_open_files",
    "frames_nbytes",
    "to_memory",
]


class FrameSource(Protocol):
    """What a camera of an :class:`~beast.data.Episode` must offer."""

    @property
    def shape(self) -> tuple[int, ...]: ...  # (S, H, W, 3)

    def __len__(self) -> int: ...

    def __getitem__(self, t: int) -> np.ndarray: ...  # (H, W, 3) uint8


def _check_step(t: Any, length: int, source: str) -> int:
    if isinstance(t, (bool, np.bool_)) or not isinstance(t, (int, np.integer)):
        raise TypeError(f"{source}: frames are read one at a time by an int step, got {type(t).__name__}")
    t = int(t)
    if not -length <= t < length:
        raise IndexError(f"{source}: step {t} is outside the episode's {length} frames")
    return t % length


class HDF5Frames:
    """Frames of one HDF5 dataset (S, H, W, 3) uint8, read one step at a time (its chunks are single frames)."""

    def __init__(self, path: str | Path, dataset: str, shape: Sequence[int]) -> None:
        self.path, self.dataset, self.shape = str(path), dataset, tuple(int(s) for s in shape)
        self._file: Any = None
        self._pid = -1

    def __len__(self) -> int:
        return self.shape[0]

    def __getstate__(self) -> dict[str, Any]:
        return {"path": self.path, "dataset": self.dataset, "shape": self.shape}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["path"], state["dataset"], state["shape"])

    def __getitem__(self, t: int) -> np.ndarray:
        t = _check_step(t, len(self), f"{self.path}:{self.dataset}")
        if self._file is None or self._pid != os.getpid():
            self._file, self._pid = _open_hdf5(self.path), os.getpid()
        try:
            return self._file[self.dataset][t]
        except (OSError, KeyError) as exc:
            raise ValueError(f"{self.path}: cannot read {self.dataset}[{t}] ({' '.join(str(exc).split())})") from None


_hdf5_files: dict[tuple[int, str], Any] = {}


def _open_hdf5(path: str) -> Any:
    """One read-only handle per file and process, shared by every episode of the file."""
    key = (os.getpid(), path)
    if key not in _hdf5_files:
        h5py = require("h5py", "reading HDF5")
        try:
            _hdf5_files[key] = h5py.File(path, "r")
        except OSError as exc:
            raise ValueError(f"{path}: not a readable HDF5 file ({' '.join(str(exc).split())})") from None
    return _hdf5_files[key]


class VideoFrames:
    """Frames ``t = 0 .. S-1`` of an episode stored in a video file from ``start`` seconds on, at ``fps``."""

    def __init__(self, path: str | Path, start: float, fps: float, shape: Sequence[int]) -> None:
        self.path, self.start, self.fps = str(path), float(start), float(fps)
        self.shape = tuple(int(s) for s in shape)

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, t: int) -> np.ndarray:
        t = _check_step(t, len(self), self.path)
        frame = read_frame(self.path, self.start + t / self.fps, self.fps)
        if frame.shape != self.shape[1:]:
            raise ValueError(f"{self.path}: expected frames of shape {self.shape[1:]}, got {frame.shape}")
        return frame


class EncodedFrames:
    """Frames kept as their PNG / JPEG bytes (LeRobot ``image`` features), decoded one at a time."""

    def __init__(self, images: Sequence[bytes], shape: Sequence[int] | None = None, *, source: str = "images") -> None:
        self.images, self.source = list(images), source
        if not self.images:
            raise ValueError(f"{source}: expected at least one encoded image, got none")
        self.shape = (len(self.images), *self._decode(0).shape) if shape is None else tuple(int(s) for s in shape)

    def __len__(self) -> int:
        return len(self.images)

    def _decode(self, t: int) -> np.ndarray:
        Image = require("PIL.Image", "image features of LeRobot datasets")
        try:
            return np.asarray(Image.open(io.BytesIO(self.images[t])).convert("RGB"))
        except (OSError, ValueError) as exc:
            raise ValueError(f"{self.source}: image {t} is not a readable PNG/JPEG ({exc})") from None

    def __getitem__(self, t: int) -> np.ndarray:
        return self._decode(_check_step(t, len(self), self.source))


def frames_nbytes(source: FrameSource) -> int:
    """Bytes of ``source``'s frames decoded (uint8)."""
    return int(np.prod(source.shape, dtype=np.int64))


def to_memory(source: FrameSource) -> np.ndarray:
    """Every frame of ``source`` as one (S, H, W, 3) uint8 array (an array comes back as it is)."""
    if isinstance(source, np.ndarray):
        return source
    if isinstance(source, HDF5Frames):  # one read of the whole dataset
        if source._file is None or source._pid != os.getpid():
            source._file, source._pid = _open_hdf5(source.path), os.getpid()
        return source._file[source.dataset][()]
    out = np.empty(source.shape, dtype=np.uint8)
    for t in range(len(source)):  # videos: consecutive frames decode forward, without seeking
        out[t] = source[t]
    return out


def close_open_files() -> None:
    """Close this process's HDF5 handles and video decoders (before forking DataLoader workers)."""
    for key in [k for k in _hdf5_files if k[0] == os.getpid()]:
        _hdf5_files.pop(key).close()
    close_videos()
