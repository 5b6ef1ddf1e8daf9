"""Episodes from files (ACT's HDF5, robomimic's HDF5, LeRobot v3 folders, .npy/.npz) or the built-in generator.

:func:`load_demonstrations` gives :class:`Episode` objects with observations (for training
policies); :func:`load_episodes` gives the actions alone (for tokenizers), from the same readers.
"""

from __future__ import annotations

import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from beast._config import check_arg
from beast.action_space import ActionSpace, default_action_space
from beast.data.frames import to_memory
from beast.data.hdf5 import HDF5_SUFFIXES, natural_key, read_episodes
from beast.data.robomimic import is_robomimic, read_robomimic, robomimic_cameras, robomimic_metadata
from beast.data.synthetic import smooth_chunks
from beast.data.validation import check_actions, check_episode, check_numbers

__all__ = [
    "Episode",
    "cache_images",
    "camera_names",
    "load_array",
    "load_demonstrations",
    "load_episodes",
    "read_action_space",
    "sliding_chunks",
    "synthetic_episodes",
]


@dataclass
class Episode:
    """One demonstration: ``action`` (S, D), ``qpos`` (S, J), ``env_state`` (S, E), ``images[cam]`` (S, H, W, 3) uint8.

    Stored as float32. ``images[cam]`` is an array or a lazy frame source (:mod:`beast.data.frames`):
    ``images[cam][t]`` is frame ``t`` either way. ``task``: its language instruction, when the data
    has one (LeRobot's ``tasks``, an HDF5 ``instruction`` attribute).
    """

    action: np.ndarray
    qpos: np.ndarray
    env_state: np.ndarray | None = None
    images: dict[str, Any] = field(default_factory=dict)
    task: str | None = None

    def __post_init__(self) -> None:  # the policies compute in float32
        self.action = np.asarray(self.action, dtype=np.float32)
        self.qpos = np.asarray(self.qpos, dtype=np.float32)
        if self.env_state is not None:
            self.env_state = np.asarray(self.env_state, dtype=np.float32)

    def __len__(self) -> int:
        return len(self.action)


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
    """One array of actions from a ``.npy`` file, or the array ``key`` (or the only one) of an ``.npz`` file.

    Never unpickles: a file that holds Python objects, or is no NumPy file at all, raises
    ``ValueError`` naming the path; so do non-numeric values and NaN / inf (naming the first).
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"`data` expected an existing .npy or .npz file, got {path} (not found)")
    with open(path, "rb") as fh:
        magic = fh.read(6)
    if magic != b"\x93NUMPY" and not magic.startswith(b"PK"):
        raise ValueError(f"{path}: not a NumPy .npy or .npz file (it does not start with their signature)")
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        reason = "it holds Python objects, which are never unpickled" if "pickle" in str(exc) else str(exc)
        raise ValueError(f"{path}: not a readable NumPy .npy/.npz array file ({reason.split(chr(10))[0]})") from None
    if isinstance(data, np.lib.npyio.NpzFile):
        with data:
            names = sorted(data.keys(), key=natural_key)
            if not names:
                raise ValueError(f"{path}: expected at least one array, it holds none")
            if key is None and len(names) != 1:
                raise ValueError(f"{path} holds the arrays {names}; choose one with `key` (--key)")
            if key is not None and key not in names:
                raise ValueError(f"{path}: no array {key!r}; it holds {names}")
            try:
                array = data[key or names[0]]
            except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
                raise ValueError(f"{path}: the array {key or names[0]!r} is not readable ({exc})") from None
            return check_numbers(array, f"{path}[{key or names[0]}]")
    if key is not None:
        raise ValueError(f"`key` applies to .npz files only, got key={key!r} for {path}")
    return check_numbers(data, str(path))


def _episode_dicts(path: Path, cameras: Sequence[str], require_state: bool, lazy: bool = False) -> list[dict[str, Any]]:
    """The one dispatcher from a path to episodes: a LeRobot v3 folder, an HDF5 file or a folder of them."""
    if path.is_dir() and (path / "meta").is_dir():
        from beast.data.lerobot import read_lerobot_v3

        episodes = read_lerobot_v3(path, videos=bool(cameras), lazy=True)
        for i, ep in enumerate(episodes):
            check_episode(ep, f"{path}: episode {ep.get('episode_index', i)}")
            if require_state and "qpos" not in ep:
                raise ValueError(f"{path}: expected an observation.state column for the joint positions")
            missing = [c for c in cameras if c not in ep.get("images", {})]
            if missing:
                have = sorted(ep.get("images", {}))
                raise ValueError(f"{path}: cameras {missing} are not in the data (it has {have})")
            ep["images"] = {c: ep["images"][c] for c in cameras}
            if not lazy:
                ep["images"] = {c: to_memory(frames) for c, frames in ep["images"].items()}
        return episodes
    if path.is_dir():
        files = sorted((p for p in path.iterdir() if p.suffix in HDF5_SUFFIXES), key=lambda p: natural_key(p.name))
        if not files:
            raise ValueError(f"{path}: expected .h5/.hdf5 files or a LeRobot v3 dataset, found neither")
        return [ep for f in files for ep in _read_hdf5_episodes(f, cameras, require_state, lazy)]
    if path.suffix in HDF5_SUFFIXES and path.is_file():
        return _read_hdf5_episodes(path, cameras, require_state, lazy)
    if not path.exists():
        raise ValueError(
            f"`data` expected an existing HDF5 file (ACT's or robomimic's layout) or LeRobot v3 folder, got {path}"
        )
    raise ValueError(
        f"`data` expected an .h5/.hdf5 file (ACT's or robomimic's layout) or LeRobot v3 folder, got {path}"
    )


def _read_hdf5_episodes(path: Path, cameras: Sequence[str], require_state: bool, lazy: bool) -> list[dict[str, Any]]:
    """One HDF5 file in ACT's layout (ours) or robomimic's (robomimic, robosuite, LIBERO)."""
    reader = read_robomimic if is_robomimic(path) else read_episodes
    return reader(path, cameras=cameras, require_state=require_state, lazy_images=lazy)


def _hdf5_action_space(file: Path) -> ActionSpace | None:
    """The action space one HDF5 file declares: our ``action_space`` attribute, or robomimic's controller."""
    if is_robomimic(file):
        return robomimic_metadata(file)["action_space"]
    from beast.data.hdf5 import ACTION_SPACE_ATTR, read_hdf5

    with read_hdf5(file) as f:
        stored = f.attrs.get(ACTION_SPACE_ATTR)
    return None if stored is None else ActionSpace.from_json(stored, source=f"{file} attribute 'action_space'")


def read_action_space(path: str | Path) -> ActionSpace:
    """The :class:`~beast.action_space.ActionSpace` a demonstrations file or folder declares.

    HDF5: the file attribute ``action_space`` (JSON; a folder of files must agree), or for
    robomimic's layout the kind its controller implies (:mod:`beast.data.robomimic`); LeRobot v3:
    the ``beast_action_space`` object of ``meta/info.json``. Data that declares none (ACT's own
    files, other LeRobot datasets) gets :data:`~beast.action_space.DEFAULT_ACTION_SPACE` with a
    :class:`~beast.action_space.MissingActionSpaceWarning`.
    """

    path = Path(path)
    if path.is_dir() and (path / "meta").is_dir():
        from beast.data.lerobot import read_info

        info_path = path / "meta" / "info.json"
        stored = read_info(path).get("beast_action_space")
        if stored is None:
            return default_action_space(str(path))
        return ActionSpace.from_dict(stored, source=f"{info_path} `beast_action_space`")
    files = [path]
    if path.is_dir():
        files = sorted((p for p in path.iterdir() if p.suffix in HDF5_SUFFIXES), key=lambda p: natural_key(p.name))
    found = {_hdf5_action_space(file) for file in files}
    if len(found) > 1:
        raise ValueError(f"{path}: its files declare different action spaces {sorted(map(str, found))}")
    space = next(iter(found), None)
    return default_action_space(str(path)) if space is None else space


def camera_names(path: str | Path) -> list[str]:
    """The cameras a demonstrations file or folder holds (LeRobot ``observation.images.<cam>``, HDF5 ``images/<cam>``).

    Read from the metadata (LeRobot ``meta/info.json``) or the first episode (HDF5); nothing decoded.
    """
    path = Path(path)
    if path.is_dir() and (path / "meta").is_dir():
        from beast.data.lerobot import read_info

        features = read_info(path)["features"]
        return sorted(
            k.removeprefix("observation.images.") for k, v in features.items() if v.get("dtype") in ("video", "image")
        )
    files = sorted(path.glob("*.h5")) + sorted(path.glob("*.hdf5")) if path.is_dir() else [path]
    if not files or files[0].suffix not in HDF5_SUFFIXES or not files[0].is_file():
        return []
    if is_robomimic(files[0]):
        return robomimic_cameras(files[0])
    from beast.data.hdf5 import read_hdf5

    with read_hdf5(files[0]) as f:
        group = f if "action" in f else next((f[k] for k in sorted(f, key=natural_key) if "action" in f[k]), f)
        images = group.get("observations/images")
        return sorted(images) if images is not None else []


def load_demonstrations(
    path: str | Path, *, cameras: Sequence[str] = (), images: Literal["lazy", "memory"] = "lazy"
) -> list[Episode]:
    """Episodes with observations from HDF5 (ACT's or robomimic's layout; a file or a folder of files) or LeRobot v3.

    Only the ``cameras`` asked for are read. ``images="lazy"`` (default): each camera is a frame
    source that reads a frame when a batch needs it (HDF5 by slices, video by timestamp, encoded
    images decoded one at a time; :mod:`beast.data.frames`), so memory does not grow with the
    dataset; ``"memory"``: every frame decoded up front into arrays (faster batches for data
    that fits in RAM).
    """
    check_arg("images", images, Literal["lazy", "memory"])
    return [
        Episode(ep["action"], ep["qpos"], ep.get("env_state"), ep["images"], ep.get("task"))
        for ep in _episode_dicts(Path(path), tuple(cameras), require_state=True, lazy=images == "lazy")
    ]


def cache_images(episodes: Sequence[Episode], max_gb: float | None = None) -> bool:
    """Decode every camera of ``episodes`` into memory, in place, if the frames take at most ``max_gb`` GiB.

    ``None``: whatever their size. Returns whether the frames are now in memory.
    """
    from beast.data.frames import frames_nbytes

    total = sum(frames_nbytes(frames) for ep in episodes for frames in ep.images.values())
    if max_gb is not None and total > max_gb * 2**30:
        return False
    for ep in episodes:
        ep.images = {c: to_memory(frames) for c, frames in ep.images.items()}
    return True


def load_episodes(path: str | Path, key: str | None = None) -> list[NDArray[np.float64]]:
    """Episodes of raw actions, each (steps, D), from a file or folder.

    Accepted:

    * ``.npy``: shape (episodes, steps, D), or (steps, D) for one episode;
    * ``.npz``: the array ``key``; else its only array; else every array is one episode (names in
      natural order, e.g. ``episode_0, episode_1, ...``);
    * ``.h5`` / ``.hdf5`` in ACT's layout: ``/action`` (one episode), or groups each holding
      ``action``; or in robomimic's (robomimic, robosuite, LIBERO): ``data/demo_<i>/actions``;
    * a folder: a LeRobot v3 dataset (``meta/info.json``; its ``action`` column), or every
      ``.h5`` / ``.hdf5`` file in it (ACT writes ``episode_<i>.hdf5``).
    """
    path = Path(path)
    if path.is_dir() or path.suffix in HDF5_SUFFIXES:
        if key is not None:
            raise ValueError(f"`key` applies to .npz files only, got key={key!r} for {path}")
        episodes = [ep["action"] for ep in _episode_dicts(path, (), require_state=False)]
    elif not path.is_file():
        raise ValueError(f"`path` expected an existing file or folder, got {path}")
    elif path.suffix == ".npy":
        episodes = _episodes_from_array(load_array(path, key), str(path))
    elif path.suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as data:
                names = sorted(data.keys(), key=natural_key)
        except (ValueError, OSError, EOFError, zipfile.BadZipFile):
            names = []  # load_array reports why
        if key is not None or len(names) <= 1:
            episodes = _episodes_from_array(load_array(path, key), f"{path}[{key}]" if key else str(path))
        else:
            episodes = [load_array(path, n) for n in names]
    else:
        raise ValueError(f"`path` expected .npy, .npz, .h5 or .hdf5 (or a folder), got {path.suffix!r}")
    if not episodes:
        raise ValueError(f"{path}: expected at least one episode, found none")
    named = len(episodes) > 1
    episodes = [
        np.asarray(check_actions(ep, f"{path}: episode {i}" if named else str(path)), dtype=np.float64)
        for i, ep in enumerate(episodes)
    ]
    dims = {ep.shape[-1] for ep in episodes}
    if len(dims) != 1:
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
