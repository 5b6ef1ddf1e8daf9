"""Episodes in ACT's HDF5 layout, several per file, written atomically and reproducibly.

Layout: one group ``episode_<i>`` per episode holding ``action`` (T, 14),
``observations/qpos`` (T, 14), ``observations/qvel`` (T, 14), ``observations/env_state``
(T, 7 or 14) and ``observations/images/<camera>`` (T, H, W, 3) uint8, as ACT writes one
episode; file attributes hold the task, fps, seeds and package versions. No timestamps are
stored, so the same demonstrations give the same bytes.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from beast._io import atomic_path
from beast.data.validation import PER_STEP_KEYS, check_actions, check_episode, steps_of
from beast.errors import require

__all__ = ["ACTION_SPACE_ATTR", "HDF5_SUFFIXES", "natural_key", "read_episodes", "read_hdf5", "write_episodes"]

HDF5_SUFFIXES = (".h5", ".hdf5")
ACTION_SPACE_ATTR = "action_space"  # file attribute: the dataset's ActionSpace, as JSON


def natural_key(name: str) -> list:
    """Sort key that puts ``episode_2`` before ``episode_10``."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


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

    Each episode maps ``action``, ``qpos``, ``env_state`` (and ``qvel``, ``sim_state``: the
    simulator's state, where it has them) to arrays, ``images`` to a dict of camera arrays (may be
    empty) and, optionally, ``task`` to its instruction and ``task_name`` to its benchmark task
    (the group's ``instruction`` and ``task_name`` attributes, which :func:`read_episodes` reads).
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
            for key in ("qpos", "qvel", "env_state", "sim_state"):
                if key not in ("qvel", "sim_state") or ep.get(key) is not None:
                    obs.create_dataset(key, data=ep[key], track_times=False)
            if ep.get("task"):
                g.attrs["instruction"] = str(ep["task"])
            if ep.get("task_name"):
                g.attrs["task_name"] = str(ep["task_name"])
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


def read_episodes(
    path: str | Path, *, cameras: Sequence[str] | None = (), require_state: bool = True, lazy_images: bool = False
) -> list[dict[str, Any]]:
    """Episodes of an ACT-layout HDF5 file, as :func:`write_episodes` takes them.

    The file holds one episode at its root (``/action``, ACT's own files) or one group per episode
    (``episode_<i>``, in natural order). Each episode is a dict with ``action`` and, where present,
    ``qpos``, ``qvel``, ``env_state``, ``sim_state``, ``task_name``, ``images`` (``{camera: (S, H,
    W, 3) uint8}``, only the ``cameras`` asked for; ``None``: every camera) and ``task`` (the
    ``instruction`` attribute of the group or the file). ``require_state``: every episode must
    have ``observations/qpos``.
    ``lazy_images``: cameras as :class:`~beast.data.frames.HDF5Frames` that read a frame when
    asked for it, instead of arrays.
    """
    h5py = require("h5py", "reading HDF5")
    with read_hdf5(path) as f:
        if isinstance(f.get("action"), h5py.Dataset):
            groups = [f]
        else:
            groups = [f[k] for k in sorted(f, key=natural_key) if _is_episode(f[k], h5py)]
        if not groups:
            raise ValueError(f"{path}: expected ACT's layout, an /action dataset or episode groups holding one")
        episodes = []
        for g in groups:
            obs = g.get("observations")
            obs = obs if isinstance(obs, h5py.Group) else None
            if require_state and (obs is None or not isinstance(obs.get("qpos"), h5py.Dataset)):
                raise ValueError(f"{path}: expected /observations/qpos beside /action in {g.name}")
            action = check_actions(g["action"], f"{path}: {g['action'].name}")
            episode: dict[str, Any] = {"action": action}
            for key in PER_STEP_KEYS:
                if obs is not None and isinstance(obs.get(key), h5py.Dataset):
                    episode[key] = steps_of(obs[key], len(action), f"{path}: {obs[key].name}")
            if "task_name" in g.attrs:
                episode["task_name"] = str(g.attrs["task_name"])
            stored = obs["images"] if obs is not None and isinstance(obs.get("images"), h5py.Group) else {}
            wanted = list(stored) if cameras is None else list(cameras)
            missing = [c for c in wanted if c not in stored]
            if missing:
                raise ValueError(f"{path}: cameras {missing} are not in the data (it has {list(stored)})")
            for c in wanted:
                frames = stored[c]
                if not isinstance(frames, h5py.Dataset) or frames.ndim != 4 or frames.shape[-1] != 3:
                    got = frames.shape if isinstance(frames, h5py.Dataset) else "a group"
                    raise ValueError(f"{path}: expected images (S, H, W, 3) in {frames.name}, got {got}")
                if frames.dtype != "uint8":
                    raise ValueError(f"{path}: expected uint8 images in {frames.name}, got dtype {frames.dtype}")
                if frames.shape[0] != len(action):
                    raise ValueError(
                        f"{path}: {frames.name}: expected one frame per action ({len(action)}), got {frames.shape[0]}"
                    )
            if lazy_images:
                from beast.data.frames import HDF5Frames

                episode["images"] = {c: HDF5Frames(path, stored[c].name, stored[c].shape) for c in wanted}
            else:
                episode["images"] = {c: stored[c][()] for c in wanted}
            task = _instruction(g) or _instruction(f)
            if task:
                episode["task"] = task
            episodes.append(check_episode(episode, f"{path}: {g.name}"))
    return episodes


def _is_episode(node: Any, h5py: Any) -> bool:
    return isinstance(node, h5py.Group) and isinstance(node.get("action"), h5py.Dataset)


def _instruction(node: Any) -> str | None:
    value = node.attrs.get("instruction")
    if value is None:
        return None
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]
    if isinstance(value, bytes):
        try:
            return value.decode()
        except UnicodeDecodeError:
            raise ValueError(
                f"{node.file.filename}: the attribute {node.name} `instruction` is not UTF-8 text"
            ) from None
    if not isinstance(value, str):
        raise ValueError(
            f"{node.file.filename}: the attribute {node.name} `instruction` expected a string, got "
            f"{type(value).__name__} {value!r:.60}"
        )
    return value
