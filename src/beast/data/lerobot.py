"""LeRobot dataset v3.0 folders, written and read with pyarrow and PyAV (no ``lerobot`` dependency).

Layout (one chunk, one file per table, which v3 readers accept)::

    meta/info.json                                   codebase_version "v3.0", fps, features, path templates
    meta/stats.json                                  min / max / mean / std / count per numeric feature
    meta/tasks.parquet                               task, task_index
    meta/episodes/chunk-000/file-000.parquet         one row per episode: length, dataset_from/to_index,
                                                     data/ and videos/<key>/ chunk, file and timestamps
    data/chunk-000/file-000.parquet                  one row per frame: observation.state, action, ...,
                                                     timestamp, frame_index, episode_index, index, task_index
    videos/observation.images.<cam>/chunk-000/file-000.mp4   every episode's frames back to back

Our episodes map as: ``qpos`` -> ``observation.state``, ``env_state`` ->
``observation.environment_state``, ``action`` -> ``action``, ``images[cam]`` ->
``observation.images.<cam>``.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from beast._io import write_json_atomic
from beast.data.hdf5 import read_episodes, read_hdf5
from beast.data.video import read_video, write_video
from beast.errors import require

__all__ = ["hdf5_to_lerobot_v3", "read_lerobot_v3", "write_lerobot_v3"]

DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
VECTORS = {"qpos": "observation.state", "env_state": "observation.environment_state", "action": "action"}


def _modules():
    return require("pyarrow", "LeRobot folders"), require("pyarrow.parquet", "LeRobot folders")


def _vector_column(pa: Any, values: np.ndarray) -> Any:
    return pa.FixedSizeListArray.from_arrays(pa.array(values.astype(np.float32).reshape(-1)), values.shape[1])


def write_lerobot_v3(
    root: str | Path,
    episodes: Sequence[Mapping[str, Any]],
    *,
    fps: int,
    task: str,
    robot_type: str = "aloha",
) -> Path:
    """Write episodes (``action``, ``qpos``, optional ``env_state``, ``images`` and ``task``) as a LeRobot v3 folder.

    ``task``: the instruction of the episodes that carry no ``task`` of their own.
    """
    pa, pq = _modules()

    root = Path(root)
    if not episodes:
        raise ValueError("`episodes` expected at least one episode, got none")
    if (root / "meta" / "info.json").exists():
        raise ValueError(f"`root` {root} already holds a dataset; choose an empty folder")
    lengths = [len(ep["action"]) for ep in episodes]
    starts = np.concatenate([[0], np.cumsum(lengths)])
    keys = [k for k in VECTORS if all(k in ep for ep in episodes)]
    cams = sorted(episodes[0].get("images", {})) if episodes else []
    columns: dict[str, Any] = {VECTORS[k]: _vector_column(pa, np.concatenate([ep[k] for ep in episodes])) for k in keys}
    frame_index = np.concatenate([np.arange(n) for n in lengths])
    columns["timestamp"] = pa.array((frame_index / fps).astype(np.float32))
    columns["frame_index"] = pa.array(frame_index.astype(np.int64))
    columns["episode_index"] = pa.array(np.repeat(np.arange(len(episodes)), lengths).astype(np.int64))
    columns["index"] = pa.array(np.arange(starts[-1], dtype=np.int64))
    episode_tasks = [str(ep.get("task") or task) for ep in episodes]
    task_names = list(dict.fromkeys(episode_tasks))  # first-appearance order
    task_of_episode = np.array([task_names.index(t) for t in episode_tasks], dtype=np.int64)
    columns["task_index"] = pa.array(np.repeat(task_of_episode, lengths))
    data_file = root / DATA_PATH.format(chunk_index=0, file_index=0)
    data_file.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table(columns), data_file)

    episode_rows: dict[str, Any] = {
        "episode_index": np.arange(len(episodes), dtype=np.int64),
        "tasks": [[t] for t in episode_tasks],
        "length": np.array(lengths, dtype=np.int64),
        "data/chunk_index": np.zeros(len(episodes), dtype=np.int64),
        "data/file_index": np.zeros(len(episodes), dtype=np.int64),
        "dataset_from_index": starts[:-1].astype(np.int64),
        "dataset_to_index": starts[1:].astype(np.int64),
        "meta/episodes/chunk_index": np.zeros(len(episodes), dtype=np.int64),
        "meta/episodes/file_index": np.zeros(len(episodes), dtype=np.int64),
    }
    features: dict[str, Any] = {
        VECTORS[k]: {"dtype": "float32", "shape": [int(episodes[0][k].shape[1])], "names": None} for k in keys
    }
    for cam in cams:
        key = f"observation.images.{cam}"
        frames = np.concatenate([ep["images"][cam] for ep in episodes])
        write_video(root / VIDEO_PATH.format(video_key=key, chunk_index=0, file_index=0), frames, fps)
        episode_rows[f"videos/{key}/chunk_index"] = np.zeros(len(episodes), dtype=np.int64)
        episode_rows[f"videos/{key}/file_index"] = np.zeros(len(episodes), dtype=np.int64)
        episode_rows[f"videos/{key}/from_timestamp"] = starts[:-1] / fps
        episode_rows[f"videos/{key}/to_timestamp"] = starts[1:] / fps
        h, w = frames.shape[1:3]
        features[key] = {
            "dtype": "video",
            "shape": [int(h), int(w), 3],
            "names": ["height", "width", "channels"],
            "info": {"video.fps": fps, "video.codec": "h264", "video.pix_fmt": "yuv420p"},
        }
    for name in ("timestamp",):
        features[name] = {"dtype": "float32", "shape": [1], "names": None}
    for name in ("frame_index", "episode_index", "index", "task_index"):
        features[name] = {"dtype": "int64", "shape": [1], "names": None}
    (root / EPISODES_PATH).parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table(episode_rows), root / EPISODES_PATH)
    tasks_table = {"task": task_names, "task_index": np.arange(len(task_names), dtype=np.int64)}
    pq.write_table(pa.table(tasks_table), root / "meta/tasks.parquet")
    stats = {}
    for k in keys:
        values = np.concatenate([ep[k] for ep in episodes])
        stats[VECTORS[k]] = {
            "min": values.min(0).tolist(),
            "max": values.max(0).tolist(),
            "mean": values.mean(0).tolist(),
            "std": values.std(0).tolist(),
            "count": [len(values)],
        }
    write_json_atomic(root / "meta/stats.json", stats)
    info = {
        "codebase_version": "v3.0",
        "robot_type": robot_type,
        "total_episodes": len(episodes),
        "total_frames": int(starts[-1]),
        "total_tasks": len(task_names),
        "fps": fps,
        "chunks_size": 1000,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH if cams else None,
        "features": features,
    }
    (root / "meta/info.json").write_text(json.dumps(info, indent=2) + "\n")
    return root


def _decode_images(column: Any) -> np.ndarray:
    """(S, H, W, 3) uint8 frames of an ``image`` feature (PNG/JPEG bytes in the parquet file)."""
    Image = require("PIL.Image", "image features of LeRobot datasets")
    frames = []
    for cell in column.to_pylist():
        data = cell["bytes"] if isinstance(cell, dict) else cell
        if data is None:
            raise ValueError("an image feature holds a path instead of bytes; only embedded images can be read")
        frames.append(np.asarray(Image.open(io.BytesIO(data)).convert("RGB")))
    return np.stack(frames)


def read_lerobot_v3(root: str | Path, *, videos: bool = True) -> list[dict[str, Any]]:
    """Episodes of a LeRobot v3 folder: ``action``, ``qpos`` / ``env_state`` when present, ``images``, ``task``.

    Reads every episodes and data file the metadata names; frames of a video feature are
    decoded and cut by each episode's ``from_timestamp`` / ``to_timestamp``, frames of an
    ``image`` feature (LIBERO's datasets) decoded from the data file. ``task``: the episode's
    first task string (``meta/episodes`` ``tasks``, else ``meta/tasks.parquet`` by ``task_index``).
    ``videos=False`` skips every camera.
    """
    _, pq = _modules()
    root = Path(root)
    try:
        info = json.loads((root / "meta" / "info.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{root}: expected a LeRobot dataset with meta/info.json ({exc})") from None
    if not str(info.get("codebase_version", "")).startswith("v3"):
        raise ValueError(f"{root}: expected codebase_version v3.x, got {info.get('codebase_version')!r}")
    fps = info["fps"]
    meta = pq.read_table(sorted((root / "meta" / "episodes").rglob("*.parquet"))).to_pydict()
    tasks_file = root / "meta" / "tasks.parquet"
    task_names = {}
    if tasks_file.is_file():
        table = pq.read_table(tasks_file).to_pydict()
        names = table.get("task", table.get("__index_level_0__", []))  # pandas writes the index column
        task_names = dict(zip(table["task_index"], names, strict=True))
    tables: dict[tuple[int, int], Any] = {}
    frames_cache: dict[str, np.ndarray] = {}
    out = []
    inverse = {v: k for k, v in VECTORS.items()}
    for i in range(len(meta["episode_index"])):
        where = (meta["data/chunk_index"][i], meta["data/file_index"][i])
        if where not in tables:
            path = root / info["data_path"].format(chunk_index=where[0], file_index=where[1])
            tables[where] = pq.read_table(path)
        table = tables[where]
        index = np.asarray(table.column("index"))
        rows = (index >= meta["dataset_from_index"][i]) & (index < meta["dataset_to_index"][i])
        episode: dict[str, Any] = {}
        for feature, ours in inverse.items():
            if feature in table.column_names:
                column = table.column(feature).combine_chunks()
                flat = column.flatten().to_numpy(zero_copy_only=False).astype(np.float64)
                episode[ours] = flat.reshape(len(column), -1)[rows]
        listed = meta.get("tasks", [None] * len(meta["episode_index"]))[i]
        if listed:
            episode["task"] = str(listed[0])
        elif "task_index" in table.column_names and rows.any():
            first = int(np.asarray(table.column("task_index"))[rows][0])
            if first in task_names:
                episode["task"] = str(task_names[first])
        if videos:
            episode["images"] = {}
            for key, spec in info["features"].items():
                if spec.get("dtype") == "image":
                    frames = _decode_images(table.column(key).take(np.flatnonzero(rows)))
                    episode["images"][key.removeprefix("observation.images.")] = frames
                if spec.get("dtype") != "video":
                    continue
                ci, fi = meta[f"videos/{key}/chunk_index"][i], meta[f"videos/{key}/file_index"][i]
                path = root / info["video_path"].format(video_key=key, chunk_index=ci, file_index=fi)
                if str(path) not in frames_cache:
                    frames_cache[str(path)] = read_video(path)
                start = round(meta[f"videos/{key}/from_timestamp"][i] * fps)
                stop = round(meta[f"videos/{key}/to_timestamp"][i] * fps)
                episode["images"][key.removeprefix("observation.images.")] = frames_cache[str(path)][start:stop]
        out.append(episode)
    return out


def hdf5_to_lerobot_v3(h5_path: str | Path, root: str | Path) -> Path:
    """Convert a file written by ``beast record-demos`` (ACT layout) into a LeRobot v3 folder (every camera)."""
    with read_hdf5(h5_path) as f:
        task = str(f.attrs.get("instruction", f.attrs.get("task", "unknown")))
        fps = int(f.attrs.get("fps", 50))
    episodes = read_episodes(h5_path, cameras=None)
    for ep in episodes:
        ep.pop("qvel", None)
    return write_lerobot_v3(root, episodes, fps=fps, task=task)
