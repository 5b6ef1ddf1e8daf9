"""LeRobot dataset v3.0 folders, written and read with pyarrow and PyAV (no ``lerobot`` dependency).

(One module above 500 lines, for a reason: the reader and the streaming writer of one format,
kept side by side so that what one writes the other reads; video I/O is in :mod:`beast.data.video`.)

Layout (``chunk-XXX/file-YYY``: a new file once one passes its size limit, 1000 files per chunk)::

    meta/info.json                                   codebase_version "v3.0", fps, features, path templates
    meta/stats.json                                  min / max / mean / std / count per numeric feature
    meta/tasks.parquet                               task, task_index
    meta/episodes/chunk-000/file-000.parquet         one row per episode: length, dataset_from/to_index,
                                                     data/ and videos/<key>/ chunk, file and timestamps
    data/chunk-000/file-000.parquet                  one row per frame: observation.state, action, ...,
                                                     timestamp, frame_index, episode_index, index, task_index
    videos/observation.images.<cam>/chunk-000/file-000.mp4   episodes' frames back to back, a keyframe every 2

Our episodes map as: ``qpos`` -> ``observation.state``, ``env_state`` ->
``observation.environment_state``, ``action`` -> ``action``, ``images[cam]`` ->
``observation.images.<cam>``.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from beast._io import write_json_atomic
from beast.action_space import ActionSpace
from beast.data.hdf5 import ACTION_SPACE_ATTR, read_episodes, read_hdf5
from beast.data.moments import RunningMoments
from beast.errors import require

__all__ = [
    "ACTION_SPACE_KEY",
    "LeRobotV3Writer",
    "hdf5_to_lerobot_v3",
    "read_info",
    "read_lerobot_v3",
    "write_lerobot_v3",
]

DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
CHUNKS_SIZE = 1000  # files per chunk folder, as LeRobot
ACTION_SPACE_KEY = "beast_action_space"  # meta/info.json: the dataset's ActionSpace, as a JSON object
VECTORS = {"qpos": "observation.state", "env_state": "observation.environment_state", "action": "action"}


def _modules():
    return require("pyarrow", "LeRobot folders"), require("pyarrow.parquet", "LeRobot folders")


def _vector_column(pa: Any, values: np.ndarray) -> Any:
    return pa.FixedSizeListArray.from_arrays(pa.array(values.astype(np.float32).reshape(-1)), values.shape[1])


def _file_path(template: str, number: int, chunks_size: int, **keys: str) -> tuple[str, int, int]:
    """The relative path of file ``number`` (counted across chunks), and its chunk and file index."""
    chunk, file = divmod(number, chunks_size)
    return template.format(chunk_index=chunk, file_index=file, **keys), chunk, file


def _tasks_table(pa: Any, task_names: list[str]) -> Any:
    """``meta/tasks.parquet`` as LeRobot writes it: a pandas frame of ``task_index`` indexed by the task strings.

    LeRobot reads an item's ``task`` as the index label of its ``task_index`` row, so the strings
    must be the (pandas) index, stored in the column ``__index_level_0__`` with pandas' metadata.
    """
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
             "metadata": None},
            {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object",
             "metadata": None},
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }  # fmt: skip
    table = pa.table({"task_index": np.arange(len(task_names), dtype=np.int64), "__index_level_0__": task_names})
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})


class LeRobotV3Writer:
    """Writes episodes one at a time into a LeRobot v3.0 folder, in bounded memory.

    Low-dimensional columns are gathered in memory (they are small) and written on
    :meth:`close`; camera frames go straight into H.264 videos with a keyframe every
    :data:`~beast.data.video.DATASET_KEYFRAME_INTERVAL` frames, a new file once one passes
    ``video_file_mb`` (episodes never straddle files, as in LeRobot). ``meta/stats.json`` holds
    min / max / mean / std / count of every numeric feature and, per camera, of its pixels in
    [0, 1] (shape (3, 1, 1), every other pixel of every frame), as LeRobot's own writer does.

    Parameters
    ----------
    root : path
        An empty or new folder.
    fps : int
    task : str
        The instruction of episodes that carry no ``task`` of their own.
    robot_type : str
    video_file_mb, data_file_mb : float
        Size at which a new video / data file is started.
    action_space : ActionSpace, optional
        Stored as ``beast_action_space`` in ``meta/info.json`` (LeRobot ignores the key).
    """

    def __init__(
        self, root: str | Path, *, fps: int, task: str, robot_type: str = "unknown",
        video_file_mb: float = 200.0, data_file_mb: float = 100.0, action_space: ActionSpace | None = None,
    ) -> None:  # fmt: skip
        _modules()
        self.root, self.fps, self.task, self.robot_type = Path(root), int(fps), task, robot_type
        self.action_space = action_space
        self.video_file_mb, self.data_file_mb = video_file_mb, data_file_mb
        if (self.root / "meta" / "info.json").exists():
            raise ValueError(f"`root` {self.root} already holds a dataset; choose an empty folder")
        self._created = not self.root.exists()  # removed again by abort()
        self._columns: dict[str, list[np.ndarray]] = {}
        self._episodes: list[dict[str, Any]] = []
        self._keys: list[str] | None = None
        self._cams: list[str] | None = None
        self._videos: dict[str, Any] = {}  # cam -> open VideoWriter
        self._video_file: dict[str, int] = {}  # cam -> number of the file being written
        self._video_frames: dict[str, int] = {}  # cam -> frames in that file so far
        self._image_shape: dict[str, tuple[int, int]] = {}
        self._stats: dict[str, RunningMoments] = {}

    def add_episode(self, episode: Mapping[str, Any]) -> None:
        """Append one episode: ``action`` (S, D), optional ``qpos``, ``env_state``, ``images`` {cam: frames}, ``task``.

        ``images[cam]`` may be an (S, H, W, 3) uint8 array or any frame source
        (:mod:`beast.data.frames`), read in blocks.
        """
        from beast.data.video import DATASET_KEYFRAME_INTERVAL, VideoWriter

        action = np.asarray(episode["action"])
        if action.ndim != 2 or not len(action):
            raise ValueError(f"`action` expected shape (steps, D) with steps >= 1, got {action.shape}")
        n = len(action)
        keys = [k for k in VECTORS if episode.get(k) is not None]
        cams = sorted(episode.get("images", {}) or {})
        if self._keys is None:
            self._keys, self._cams = keys, cams
        if keys != self._keys or cams != self._cams:
            raise ValueError(
                f"episode {len(self._episodes)} has {keys} and cameras {cams}; "
                f"the first had {self._keys} and {self._cams}"
            )
        for k in keys:
            values = np.asarray(episode[k], dtype=np.float64)
            if values.ndim != 2 or len(values) != n:
                raise ValueError(f"`{k}` expected shape ({n}, dim) like `action`, got {values.shape}")
            self._columns.setdefault(k, []).append(values.astype(np.float32))
            self._stats.setdefault(VECTORS[k], RunningMoments()).add(values)
        row: dict[str, Any] = {"length": n, "task": str(episode.get("task") or self.task)}
        for cam in cams:
            key = f"observation.images.{cam}"
            frames = episode["images"][cam]
            if len(frames) != n:
                raise ValueError(f"`images[{cam!r}]` expected {n} frames like `action`, got {len(frames)}")
            writer = self._videos.get(cam)
            if writer is not None and writer.nbytes > self.video_file_mb * 2**20:
                writer.close()
                writer = None
                self._video_file[cam] += 1
            if writer is None:
                number = self._video_file.setdefault(cam, 0)
                rel, _, _ = _file_path(VIDEO_PATH, number, CHUNKS_SIZE, video_key=key)
                writer = self._videos[cam] = VideoWriter(
                    self.root / rel, self.fps, keyframe_interval=DATASET_KEYFRAME_INTERVAL
                )
                self._video_frames[cam] = 0
            start = self._video_frames[cam]
            stats = self._stats.setdefault(key, RunningMoments())
            for lo in range(0, n, 64):
                block = (
                    np.asarray(frames[lo : lo + 64])
                    if isinstance(frames, np.ndarray)
                    else np.stack([frames[t] for t in range(lo, min(n, lo + 64))])
                )
                writer.write(block)
                stats.add(block[:, ::2, ::2].reshape(-1, 3) / 255.0)
            self._image_shape[cam] = tuple(int(v) for v in np.asarray(frames[0]).shape[:2])
            self._video_frames[cam] = start + n
            chunk, file = divmod(self._video_file[cam], CHUNKS_SIZE)
            row[f"videos/{key}/chunk_index"], row[f"videos/{key}/file_index"] = chunk, file
            row[f"videos/{key}/from_timestamp"] = start / self.fps
            row[f"videos/{key}/to_timestamp"] = (start + n) / self.fps
        self._episodes.append(row)

    def abort(self) -> None:
        """Discard what was written: the folder if this writer created it, else the videos being written."""
        for writer in self._videos.values():
            writer.abort()
        self._videos.clear()
        if self._created:
            shutil.rmtree(self.root, ignore_errors=True)

    def close(self) -> Path:
        """Write the data files and the metadata; return ``root``."""
        pa, pq = _modules()
        if not self._episodes:
            raise ValueError("`episodes` expected at least one episode, got none")
        for writer in self._videos.values():
            writer.close()
        self._videos.clear()
        lengths = np.array([r["length"] for r in self._episodes], dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(lengths)])
        task_names = list(dict.fromkeys(r["task"] for r in self._episodes))  # first-appearance order
        task_of_episode = np.array([task_names.index(r["task"]) for r in self._episodes], dtype=np.int64)
        bytes_per_frame = 4 * sum(self._columns[k][0].shape[1] for k in self._keys) + 40
        per_file = max(1, int(self.data_file_mb * 2**20 / bytes_per_frame))
        files: list[list[int]] = [[]]  # episodes of each data file, never split
        for e, n in enumerate(lengths):
            if files[-1] and sum(lengths[i] for i in files[-1]) + n > per_file:
                files.append([])
            files[-1].append(e)
        data_where = np.zeros((len(self._episodes), 2), dtype=np.int64)
        for number, members in enumerate(files):
            rel, chunk, file = _file_path(DATA_PATH, number, CHUNKS_SIZE)
            data_where[members] = (chunk, file)
            columns: dict[str, Any] = {
                VECTORS[k]: _vector_column(pa, np.concatenate([self._columns[k][e] for e in members]))
                for k in self._keys
            }
            frame_index = np.concatenate([np.arange(lengths[e]) for e in members])
            columns["timestamp"] = pa.array((frame_index / self.fps).astype(np.float32))
            columns["frame_index"] = pa.array(frame_index.astype(np.int64))
            columns["episode_index"] = pa.array(np.repeat(np.array(members), lengths[members]).astype(np.int64))
            columns["index"] = pa.array(np.concatenate([np.arange(starts[e], starts[e + 1]) for e in members]))
            columns["task_index"] = pa.array(np.repeat(task_of_episode[members], lengths[members]))
            (self.root / rel).parent.mkdir(parents=True, exist_ok=True)
            pq.write_table(pa.table(columns), self.root / rel)

        episode_rows: dict[str, Any] = {
            "episode_index": np.arange(len(self._episodes), dtype=np.int64),
            "tasks": [[r["task"]] for r in self._episodes],
            "length": lengths,
            "data/chunk_index": data_where[:, 0],
            "data/file_index": data_where[:, 1],
            "dataset_from_index": starts[:-1].astype(np.int64),
            "dataset_to_index": starts[1:].astype(np.int64),
        }
        features: dict[str, Any] = {
            VECTORS[k]: {"dtype": "float32", "shape": [int(self._columns[k][0].shape[1])], "names": None}
            for k in self._keys
        }
        for cam in self._cams:
            key = f"observation.images.{cam}"
            for column in ("chunk_index", "file_index", "from_timestamp", "to_timestamp"):
                episode_rows[f"videos/{key}/{column}"] = [r[f"videos/{key}/{column}"] for r in self._episodes]
            h, w = self._image_shape[cam]
            features[key] = {
                "dtype": "video",
                "shape": [h, w, 3],
                "names": ["height", "width", "channels"],
                "info": {"video.height": h, "video.width": w, "video.channels": 3, "video.fps": self.fps,
                         "video.codec": "h264", "video.pix_fmt": "yuv420p", "video.is_depth_map": False,
                         "has_audio": False},
            }  # fmt: skip
        episode_rows["meta/episodes/chunk_index"] = np.zeros(len(self._episodes), dtype=np.int64)
        episode_rows["meta/episodes/file_index"] = np.zeros(len(self._episodes), dtype=np.int64)
        features["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
        for name in ("frame_index", "episode_index", "index", "task_index"):
            features[name] = {"dtype": "int64", "shape": [1], "names": None}
        (self.root / EPISODES_PATH).parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.table(episode_rows), self.root / EPISODES_PATH)
        pq.write_table(_tasks_table(pa, task_names), self.root / "meta/tasks.parquet")
        stats = {}
        for name, moments in self._stats.items():
            stats[name] = moments.as_dict((3, 1, 1) if name.startswith("observation.images.") else (-1,))
        write_json_atomic(self.root / "meta/stats.json", stats)
        info = {
            "codebase_version": "v3.0",
            "robot_type": self.robot_type,
            "total_episodes": len(self._episodes),
            "total_frames": int(starts[-1]),
            "total_tasks": len(task_names),
            "fps": self.fps,
            "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": self.data_file_mb,
            "video_files_size_in_mb": self.video_file_mb,
            "splits": {"train": f"0:{len(self._episodes)}"},
            "data_path": DATA_PATH,
            "video_path": VIDEO_PATH if self._cams else None,
            "features": features,
        }
        if self.action_space is not None:
            info[ACTION_SPACE_KEY] = self.action_space.to_dict()
        write_json_atomic(self.root / "meta/info.json", info)  # last: its presence marks a complete dataset
        return self.root

    def __enter__(self) -> LeRobotV3Writer:
        return self

    def __exit__(self, kind: Any, value: Any, tb: Any) -> None:
        if kind is not None:
            self.abort()
            return
        try:
            self.close()
        except BaseException:
            self.abort()
            raise


def write_lerobot_v3(
    root: str | Path,
    episodes: Iterable[Mapping[str, Any]],
    *,
    fps: int,
    task: str,
    robot_type: str = "unknown",
    action_space: ActionSpace | None = None,
) -> Path:
    """Write episodes (``action``, ``qpos``, optional ``env_state``, ``images`` and ``task``) as a LeRobot v3 folder.

    ``task``: the instruction of the episodes that carry no ``task`` of their own. ``episodes``
    may be any iterable (a generator keeps one episode in memory at a time); see
    :class:`LeRobotV3Writer`.
    """
    with LeRobotV3Writer(root, fps=fps, task=task, robot_type=robot_type, action_space=action_space) as writer:
        for episode in episodes:
            writer.add_episode(episode)
    return Path(root)


def _image_shape(spec: Mapping[str, Any], key: str, root: Path) -> tuple[int, int]:
    """(H, W) of an image / video feature from its ``shape`` and ``names``."""
    shape, names = list(spec.get("shape", [])), spec.get("names") or []
    if len(shape) != 3:
        raise ValueError(f"{root}: feature {key} expected a shape of 3 numbers, got {shape}")
    if names and list(names)[:1] in (["channels"], ["channel"], ["c"]):
        return int(shape[1]), int(shape[2])
    return int(shape[0]), int(shape[1])


def _fail(path: Path, field: str, expected: str, got: Any) -> ValueError:
    return ValueError(f"{path}: `{field}` expected {expected}, got {got!r:.80}")


def read_info(root: str | Path) -> dict[str, Any]:
    """``meta/info.json`` of a LeRobot v3 folder, checked field by field against what this package reads.

    ``codebase_version`` (v3.x), ``fps`` (a number > 0), ``features`` (an object of objects, each
    with a ``dtype`` string and a ``shape`` list of positive ints; 3 of them for images and
    videos), ``data_path`` and, with video features, ``video_path`` (templates). Anything else
    raises ``ValueError`` naming the file and the field.
    """
    path = Path(root) / "meta" / "info.json"
    if not path.is_file():
        raise ValueError(f"{root}: meta/ exists but meta/info.json does not (every LeRobot v3 dataset has one)")
    try:
        info = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not readable JSON ({' '.join(str(exc).split())})") from None
    if not isinstance(info, dict):
        raise ValueError(f"{path}: expected a JSON object, got a JSON {type(info).__name__}")
    version = info.get("codebase_version")
    if not (isinstance(version, str) and version.startswith("v3")):
        raise _fail(path, "codebase_version", "'v3.x'", version)
    fps = info.get("fps")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
        raise _fail(path, "fps", "a number of frames per second > 0", fps)
    features = info.get("features")
    if not isinstance(features, dict):
        raise _fail(path, "features", "an object of features", features)
    for key, spec in features.items():
        if not isinstance(spec, dict) or not isinstance(spec.get("dtype"), str):
            raise _fail(path, f"features.{key}", "an object with a `dtype` string", spec)
        shape = spec.get("shape")
        visual = spec["dtype"] in ("image", "video")
        if not isinstance(shape, list) or not all(isinstance(s, int) and not isinstance(s, bool) and s > 0
                                                  for s in shape) or (visual and len(shape) != 3):  # fmt: skip
            raise _fail(
                path, f"features.{key}.shape", "3 positive ints" if visual else "a list of positive ints", shape
            )
    templates = ["data_path", *(["video_path"] if any(s["dtype"] == "video" for s in features.values()) else [])]
    for field in templates:
        if not isinstance(info.get(field), str) or "{file_index" not in info[field]:
            raise _fail(path, field, "a path template with {chunk_index} and {file_index}", info.get(field))
    return info


def read_lerobot_v3(root: str | Path, *, videos: bool = True, lazy: bool = False) -> list[dict[str, Any]]:
    """Episodes of a LeRobot v3 folder: ``action``, ``qpos`` / ``env_state`` when present, ``images``, ``task``.

    Reads the data files the metadata names once each; a camera of a video feature is the
    episode's frames from its ``from_timestamp`` on, of an ``image`` feature the PNG / JPEG
    bytes in the data file (LIBERO's datasets). ``lazy``: cameras as frame sources that decode
    a frame when asked for it (:class:`~beast.data.frames.VideoFrames`,
    :class:`~beast.data.frames.EncodedFrames`; the encoded bytes stay in memory), else decoded
    (S, H, W, 3) uint8 arrays. ``task``: the episode's first task string (``meta/episodes``
    ``tasks``, else ``meta/tasks.parquet`` by ``task_index``). ``videos=False`` skips every camera.
    """
    from beast.data.frames import EncodedFrames, VideoFrames, to_memory

    pa, pq = _modules()
    root = Path(root)
    info = read_info(root)
    fps = info["fps"]
    features = info["features"]
    episode_files = sorted((root / "meta" / "episodes").rglob("*.parquet"))
    if not episode_files:
        raise ValueError(f"{root}: expected meta/episodes/*/*.parquet, found none")
    meta = pa.concat_tables([pq.read_table(f) for f in episode_files], promote_options="default").to_pydict()
    tasks_file = root / "meta" / "tasks.parquet"
    task_names = {}
    if tasks_file.is_file():
        table = pq.read_table(tasks_file).to_pydict()
        # LeRobot (and we) keep the strings in the pandas index column; early exports had a `task` column
        names = table.get("__index_level_0__", table.get("task", []))
        task_names = dict(zip(table["task_index"], names, strict=True))
    images = [k for k, spec in features.items() if spec.get("dtype") == "image"] if videos else []
    video_keys = [k for k, spec in features.items() if spec.get("dtype") == "video"] if videos else []
    tables: dict[tuple[int, int], dict[str, Any]] = {}

    def data_file(where: tuple[int, int]) -> dict[str, Any]:
        """The columns of one data file as arrays (read once), rows sorted by ``index``."""
        if where not in tables:
            path = root / info["data_path"].format(chunk_index=where[0], file_index=where[1])
            wanted = ["index", "task_index", *VECTORS.values(), *images]
            try:
                present = pq.read_schema(path).names
                table = pq.read_table(path, columns=[c for c in wanted if c in present])
            except (OSError, pa.ArrowInvalid) as exc:
                raise ValueError(f"{path}: not a readable parquet data file ({exc})") from None
            if "index" not in table.column_names:
                raise ValueError(f"{path}: expected an `index` column")
            index = np.asarray(table.column("index"))
            order = np.argsort(index, kind="stable") if np.any(index[1:] < index[:-1]) else None
            columns: dict[str, Any] = {"index": index if order is None else index[order]}
            for feature, ours in ((v, k) for k, v in VECTORS.items()):
                if feature in table.column_names:
                    column = table.column(feature).combine_chunks()
                    flat = column.flatten().to_numpy(zero_copy_only=False)  # float32 as stored: exact
                    dtype = np.float32 if flat.dtype.itemsize <= 4 else np.float64
                    values = flat.reshape(len(column), -1).astype(dtype, copy=False)
                    columns[ours] = values if order is None else values[order]
            if "task_index" in table.column_names:
                task = np.asarray(table.column("task_index"))
                columns["task_index"] = task if order is None else task[order]
            for key in images:
                if key in table.column_names:
                    cells = table.column(key).to_pylist()
                    cells = cells if order is None else [cells[i] for i in order]
                    columns[key] = [c["bytes"] if isinstance(c, dict) else c for c in cells]
            del table
            tables[where] = columns
        return tables[where]

    if videos and video_keys:  # every video the metadata names exists and opens, before any work on it
        from beast.data.video import check_video

        paths = {
            root / info["video_path"].format(video_key=key, chunk_index=ci, file_index=fi): key
            for key in video_keys
            for ci, fi in zip(meta[f"videos/{key}/chunk_index"], meta[f"videos/{key}/file_index"], strict=True)
        }
        for path, key in sorted(paths.items()):
            check_video(path, f"video of {key}")
    out = []
    for i in range(len(meta["episode_index"])):
        columns = data_file((meta["data/chunk_index"][i], meta["data/file_index"][i]))
        lo, hi = np.searchsorted(columns["index"], [meta["dataset_from_index"][i], meta["dataset_to_index"][i]])
        episode: dict[str, Any] = {k: columns[k][lo:hi] for k in VECTORS if k in columns}
        listed = meta.get("tasks", [None] * len(meta["episode_index"]))[i]
        if listed:
            episode["task"] = str(listed[0])
        elif "task_index" in columns and hi > lo:
            first = int(columns["task_index"][lo])
            if first in task_names:
                episode["task"] = str(task_names[first])
        if videos:
            episode["images"] = {}
            source = f"{root}: episode {meta['episode_index'][i]}"
            for key in images:
                if key in columns:
                    cells = columns[key][lo:hi]
                    if any(c is None for c in cells):
                        raise ValueError(
                            f"{source}: an image of {key} is a path, not bytes; only embedded images can be read"
                        )
                    h, w = _image_shape(features[key], key, root)
                    frames = EncodedFrames(cells, (hi - lo, h, w, 3), source=f"{source} {key}")
                    episode["images"][key.removeprefix("observation.images.")] = frames
            for key in video_keys:
                ci, fi = meta[f"videos/{key}/chunk_index"][i], meta[f"videos/{key}/file_index"][i]
                path = root / info["video_path"].format(video_key=key, chunk_index=ci, file_index=fi)
                h, w = _image_shape(features[key], key, root)
                frames = VideoFrames(path, meta[f"videos/{key}/from_timestamp"][i], fps, (hi - lo, h, w, 3))
                episode["images"][key.removeprefix("observation.images.")] = frames
            if not lazy:
                episode["images"] = {k: to_memory(v) for k, v in episode["images"].items()}
        out.append(episode)
    pa.default_memory_pool().release_unused()  # the parquet buffers are gone; give their pages back
    return out


def hdf5_to_lerobot_v3(h5_path: str | Path, root: str | Path) -> Path:
    """Convert a file written by ``beast record-demos`` (ACT layout) or in robomimic's layout into a LeRobot v3 folder.

    Every camera is converted. Frames are read from the HDF5 file as they are written: one
    episode's frames are never all in memory. Robomimic-layout files (robomimic, robosuite,
    LIBERO; :mod:`beast.data.robomimic`) need proprioception in ``obs/`` (``observation.state``).
    """
    from beast.data.robomimic import is_robomimic, read_robomimic, robomimic_metadata

    if is_robomimic(h5_path):
        meta = robomimic_metadata(h5_path)
        episodes = read_robomimic(h5_path, cameras=None, lazy_images=True)
        return write_lerobot_v3(
            root,
            episodes,
            fps=meta["fps"] or 20,
            task=meta["task"] or meta["env_name"] or "unknown",
            robot_type=meta["robot_type"],
            action_space=meta["action_space"],
        )
    with read_hdf5(h5_path) as f:
        task = str(f.attrs.get("instruction", f.attrs.get("task", "unknown")))
        fps = int(f.attrs.get("fps", 50))
        stored = f.attrs.get(ACTION_SPACE_ATTR)
        # what the recording's benchmark declared (older recordings: their benchmark's name)
        robot_type = str(f.attrs.get("robot_type", f.attrs.get("benchmark", "unknown")))
    space = (
        None if stored is None else ActionSpace.from_json(stored, source=f"{h5_path} attribute {ACTION_SPACE_ATTR!r}")
    )
    episodes = read_episodes(h5_path, cameras=None, lazy_images=True)
    for ep in episodes:
        ep.pop("qvel", None)
    return write_lerobot_v3(root, episodes, fps=fps, task=task, robot_type=robot_type, action_space=space)
