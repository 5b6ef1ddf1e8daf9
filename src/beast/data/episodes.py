"""Episodes of actions from files or the built-in generator, and chunks cut from them."""

from __future__ import annotations

import re
import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from beast.data.hdf5 import read_hdf5
from beast.data.synthetic import smooth_chunks
from beast.errors import require

__all__ = ["load_array", "load_episodes", "sliding_chunks", "synthetic_episodes"]

HDF5_SUFFIXES = (".h5", ".hdf5")


def synthetic_episodes(
    num_episodes: int = 64,
    num_steps: int = 400,
    action_dim: int = 7,
    *,
    chunk_len: int = 50,
    seed: int = 0,
    gripper_dims: Sequence[int] = (),
) -> list[NDArray[np.float64]]:
    """Smooth multi-DoF episodes: :func:`smooth_chunks` stretched over ``num_steps / chunk_len`` chunks.

    Each DoF is a sum of sines with 0.2 to 1.5 cycles per ``chunk_len`` steps, so a chunk of
    ``chunk_len`` steps looks like one of :func:`smooth_chunks`; 400 steps is an ALOHA episode at
    50 Hz. Returns ``num_episodes`` arrays of shape (num_steps, action_dim).
    """
    x = smooth_chunks(
        num_episodes, num_steps, action_dim, seed=seed, span=num_steps / chunk_len, gripper_dims=gripper_dims
    )
    return list(x)


def _natural_key(name: str) -> list:
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def _episodes_from_array(arr: np.ndarray, source: str) -> list[np.ndarray]:
    if arr.dtype == object:
        raise ValueError(f"{source}: object arrays are not loaded (no pickle); save one array per episode in an .npz")
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{source}: expected numeric actions, got an array of dtype {arr.dtype}")
    if arr.ndim == 3:
        return list(arr)
    if arr.ndim == 2:
        return [arr]
    raise ValueError(f"{source}: expected actions of shape (episodes, steps, D) or (steps, D), got {arr.shape}")


def load_array(path: str | Path, key: str | None = None) -> np.ndarray:
    """One array from a ``.npy`` file, or the array ``key`` (or the only one) of an ``.npz`` file.

    Never unpickles: a file that holds Python objects, or is no NumPy file at all, raises
    ``ValueError`` naming the path.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"`data` expected an existing .npy or .npz file, got {path} (not found)")
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        reason = "it holds Python objects, which are never unpickled" if "pickle" in str(exc) else str(exc)
        raise ValueError(f"{path}: not a readable NumPy .npy/.npz array file ({reason.split(chr(10))[0]})") from None
    if isinstance(data, np.lib.npyio.NpzFile):
        with data:
            names = sorted(data.keys(), key=_natural_key)
            if key is None and len(names) != 1:
                raise ValueError(f"{path} holds the arrays {names}; choose one with `key` (--key)")
            if key is not None and key not in names:
                raise ValueError(f"{path}: no array {key!r}; it holds {names}")
            try:
                return data[key or names[0]]
            except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
                raise ValueError(f"{path}: the array {key or names[0]!r} is not readable ({exc})") from None
    if key is not None:
        raise ValueError(f"`key` applies to .npz files only, got key={key!r} for {path}")
    return data


def _episodes_from_hdf5(path: Path) -> list[np.ndarray]:
    h5py = require("h5py", "reading HDF5")
    episodes = []
    with read_hdf5(path) as f:
        if "action" in f:  # one episode per file, ACT's layout
            return [np.asarray(f["action"], dtype=np.float64)]
        for name in sorted(f, key=_natural_key):  # episodes as groups holding /action
            group = f[name]
            if isinstance(group, h5py.Group) and "action" in group:
                episodes.append(np.asarray(group["action"], dtype=np.float64))
    if not episodes:
        raise ValueError(f"{path}: expected an /action dataset (ACT's layout) or groups that hold one")
    return episodes


def load_episodes(path: str | Path, key: str | None = None) -> list[NDArray[np.float64]]:
    """Episodes of raw actions, each (steps, D), from a file or folder.

    Accepted:

    * ``.npy``: shape (episodes, steps, D), or (steps, D) for one episode;
    * ``.npz``: the array ``key``; else its only array; else every array is one episode (names in
      natural order, e.g. ``episode_0, episode_1, ...``);
    * ``.h5`` / ``.hdf5`` in ACT's layout: ``/action`` (one episode), or groups each holding
      ``action``;
    * a folder: a LeRobot v3 dataset (``meta/info.json``; its ``action`` column), or every
      ``.h5`` / ``.hdf5`` file in it (ACT writes ``episode_<i>.hdf5``).
    """
    path = Path(path)
    if path.is_dir() and (path / "meta" / "info.json").is_file():  # a LeRobot v3 folder
        from beast.data.lerobot import read_lerobot_v3

        return [ep["action"] for ep in read_lerobot_v3(path, videos=False)]
    if path.is_dir():
        files = sorted((p for p in path.iterdir() if p.suffix in HDF5_SUFFIXES), key=lambda p: _natural_key(p.name))
        if not files:
            raise ValueError(f"{path}: expected .h5 or .hdf5 episode files in this folder, found none")
        episodes = [ep for f in files for ep in _episodes_from_hdf5(f)]
    elif not path.is_file():
        raise ValueError(f"`path` expected an existing file or folder, got {path}")
    elif path.suffix in HDF5_SUFFIXES:
        episodes = _episodes_from_hdf5(path)
    elif path.suffix == ".npy":
        episodes = _episodes_from_array(load_array(path, key), str(path))
    elif path.suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as data:
                names = sorted(data.keys(), key=_natural_key)
        except (ValueError, OSError, EOFError, zipfile.BadZipFile):
            names = []  # load_array reports why
        if key is not None or len(names) <= 1:
            episodes = _episodes_from_array(load_array(path, key), f"{path}[{key}]" if key else str(path))
        else:
            episodes = [load_array(path, n) for n in names]
    else:
        raise ValueError(f"`path` expected .npy, .npz, .h5 or .hdf5 (or a folder), got {path.suffix!r}")
    episodes = [np.asarray(ep, dtype=np.float64) for ep in episodes]
    dims = {ep.shape[-1] if ep.ndim == 2 else None for ep in episodes}
    if len(dims) != 1 or None in dims:
        shapes = sorted({ep.shape for ep in episodes})[:4]
        raise ValueError(f"{path}: expected 2-D episodes (steps, D) with one D, got shapes {shapes}")
    return episodes


def sliding_chunks(episodes: Sequence[np.ndarray], seq_len: int, stride: int = 1) -> NDArray[np.float64]:
    """Every window of ``seq_len`` consecutive actions, every ``stride`` steps, of every episode: (B, T, D).

    Windows never cross episodes; episodes shorter than ``seq_len`` give none.
    """
    if stride < 1:
        raise ValueError(f"`stride` expected >= 1, got {stride}")
    parts = []
    for ep in episodes:
        if len(ep) >= seq_len:
            windows = np.lib.stride_tricks.sliding_window_view(ep, seq_len, axis=0)[::stride]  # (W, D, T)
            parts.append(windows.transpose(0, 2, 1))
    if not parts:
        raise ValueError(f"no episode has seq_len = {seq_len} steps (longest: {max(len(e) for e in episodes)})")
    return np.ascontiguousarray(np.concatenate(parts))
