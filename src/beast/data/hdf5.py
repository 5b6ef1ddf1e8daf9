"""Episodes in ACT's HDF5 layout, several per file, written atomically and reproducibly.

Layout: one group ``episode_<i>`` per episode holding ``action`` (T, 14),
``observations/qpos`` (T, 14), ``observations/qvel`` (T, 14), ``observations/env_state``
(T, 7 or 14) and ``observations/images/<camera>`` (T, H, W, 3) uint8, as ACT writes one
episode; file attributes hold the task, fps, seeds and package versions. No timestamps are
stored, so the same demonstrations give the same bytes.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

__all__ = ["write_episodes"]


def write_episodes(path: str | Path, episodes: Iterable[Mapping[str, Any]], attrs: Mapping[str, Any]) -> Path:
    """Write episodes to ``path`` (temporary file, then rename: a crash leaves no half file).

    Each episode maps ``action``, ``qpos``, ``qvel``, ``env_state`` to arrays and ``images`` to a
    dict of camera arrays (may be empty).
    """
    try:
        import h5py
    except ImportError as exc:
        raise RuntimeError("writing HDF5 needs h5py: pip install 'beast-tokenizer[data]'") from exc
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        with h5py.File(tmp, "w", track_order=True) as f:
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
            for key, value in {**attrs, "num_episodes": count}.items():
                f.attrs[key] = value
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
