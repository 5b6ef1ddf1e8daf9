"""Episodes in ACT's HDF5 layout, several per file, written atomically and reproducibly.

Layout: one group ``episode_<i>`` per episode holding ``action`` (T, 14),
``observations/qpos`` (T, 14), ``observations/qvel`` (T, 14), ``observations/env_state``
(T, 7 or 14) and ``observations/images/<camera>`` (T, H, W, 3) uint8, as ACT writes one
episode; file attributes hold the task, fps, seeds and package versions. No timestamps are
stored, so the same demonstrations give the same bytes.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from beast._io import atomic_path
from beast.errors import require

__all__ = ["read_hdf5", "write_episodes"]


@contextmanager
def read_hdf5(path: str | Path) -> Iterator[Any]:
    """Open an HDF5 file for reading; unreadable or truncated files and missing entries raise ``ValueError``."""
    h5py = require("h5py", "reading HDF5")
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"`data` expected an existing HDF5 file, got {path} (not found)")
    try:
        with h5py.File(path, "r") as f:
            yield f
    except OSError as exc:
        raise ValueError(f"{path}: not a readable HDF5 file ({' '.join(str(exc).split())})") from None
    except KeyError as exc:
        raise ValueError(f"{path}: expected ACT's layout, missing the entry {exc}") from None


def write_episodes(path: str | Path, episodes: Iterable[Mapping[str, Any]], attrs: Mapping[str, Any]) -> Path:
    """Write episodes to ``path`` (temporary file, then rename: a crash leaves no half file).

    Each episode maps ``action``, ``qpos``, ``qvel``, ``env_state`` to arrays and ``images`` to a
    dict of camera arrays (may be empty).
    """
    h5py = require("h5py", "writing HDF5")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, h5py.File(tmp, "w", track_order=True) as f:
        count = 0
        for i, ep in enumerate(episodes):
            g = f.create_group(f"episode_{i}")
            g.create_dataset("action", data=ep["action"], track_times=False)
            obs = g.create_group("observations")
            for key in ("qpos", "qvel", "env_state"):
                obs.create_dataset(key, data=ep[key], track_times=False)
            images = obs.create_group("images")
            for cam, frames in ep.get("images", {}).items():
                images.create_dataset(
                    cam, data=frames, chunks=(1, *frames.shape[1:]), compression="gzip", track_times=False
                )
            count += 1
        if count == 0:
            raise ValueError(f"`episodes` expected at least one episode to write to {path}, got none")
        for key, value in {**attrs, "num_episodes": count}.items():
            f.attrs[key] = value
    return path
