"""Demonstrations in robomimic's HDF5 layout: robomimic, robosuite's own recordings and LIBERO's datasets.

Layout (one file)::

    data/                       attrs: env_args (JSON: env_name, env_kwargs.controller_configs,
                                       control_freq, robots), or env_info (JSON, robosuite's
                                       collection scripts), problem_info (JSON, LIBERO: the
                                       language_instruction)
    data/demo_<i>/actions       (S, D) the commanded actions
    data/demo_<i>/states        (S, M) flat MuJoCo states (optional)
    data/demo_<i>/obs/<key>     (S, ...) low-dimensional observations and camera images
                                (optional; robosuite's raw recordings have none)

Human demonstrations come in it: robomimic's and LIBERO's data sets, and the teleoperated
demonstrations robosuite ships under ``robosuite/models/assets/demonstrations/``. This reader
maps it onto the episodes of :mod:`beast.data.episodes`:

* ``action``: ``actions``;
* ``qpos``: the proprioception in ``obs`` (robomimic's ``robot<k>_joint_pos`` and
  ``robot<k>_gripper_qpos``, LIBERO's ``joint_states`` and ``gripper_states``), concatenated;
* ``env_state``: robomimic's ``obs/object``; ``sim_state``: ``states``;
* ``images``: every ``obs`` array of shape (S, H, W, 3) uint8, named by its key without the
  ``_image`` / ``_rgb`` suffix (``agentview_image`` is the camera ``agentview``), as stored;
* ``task``: LIBERO's ``language_instruction``.

The action space comes from the controller in the metadata: robosuite's operational-space and
inverse-kinematics controllers (``OSC_POSE``, ``OSC_POSITION``, ``IK_POSE``) and
``JOINT_POSITION`` take displacements per step unless ``control_delta`` is false, so their actions
are ``kind="delta"``; other controllers (velocities, torques, absolute targets) are ``"absolute"``.
Gripper DoFs are the action values that are only ever -1 or +1 (robosuite's gripper command).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from beast.action_space import ActionSpace
from beast.data.hdf5 import natural_key, read_hdf5
from beast.data.validation import check_actions, check_episode, steps_of
from beast.errors import require

__all__ = ["is_robomimic", "read_robomimic", "robomimic_cameras", "robomimic_metadata"]

DELTA_CONTROLLERS = ("OSC_POSE", "OSC_POSITION", "IK_POSE", "JOINT_POSITION")
PROPRIO_KEYS = ("joint_pos", "gripper_qpos", "joint_states", "gripper_states")  # in this order, per robot
IMAGE_SUFFIXES = ("_image", "_rgb")


def is_robomimic(path: str | Path) -> bool:
    """Whether ``path`` is an HDF5 file in robomimic's layout (``data/demo_*/actions``)."""
    path = Path(path)
    if not path.is_file():
        return False
    h5py = require("h5py", "reading HDF5")
    try:
        with h5py.File(path, "r") as f:
            data = f.get("data")
            return isinstance(data, h5py.Group) and any(_is_demo(data[k], h5py) for k in data)
    except OSError:
        return False  # not HDF5: the caller's reader says why


def _is_demo(node: Any, h5py: Any) -> bool:
    return isinstance(node, h5py.Group) and isinstance(node.get("actions"), h5py.Dataset)


def _demos(data: Any, path: Path, h5py: Any) -> list[Any]:
    """The demonstration groups of ``data/`` in natural order; a ``demo_*`` group without ``actions`` is an error."""
    demos = []
    for key in sorted(data, key=natural_key):
        node = data[key]
        if _is_demo(node, h5py):
            demos.append(node)
        elif isinstance(node, h5py.Group) and key.startswith("demo"):
            what = "a group" if isinstance(node.get("actions"), h5py.Group) else "missing"
            raise ValueError(f"{path}: {node.name}: expected an `actions` dataset (steps, D), got {what}")
    return demos


def _json_attr(group: Any, name: str, path: Path) -> dict[str, Any] | None:
    """The JSON object stored in the attribute ``name`` of ``group``; ``None`` when absent."""
    raw = group.attrs.get(name)
    if raw is None:
        return None
    if isinstance(raw, np.ndarray) and raw.shape == ():
        raw = raw[()]
    if not isinstance(raw, (str, bytes, np.bytes_, np.str_)):
        raise ValueError(f"{path}: the attribute data/{name} expected a JSON string, got {type(raw).__name__} {raw!r}")
    try:
        value = json.loads(raw.decode() if isinstance(raw, bytes) else str(raw))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: the attribute data/{name} is not JSON ({exc})") from None
    if not isinstance(value, dict):
        raise ValueError(f"{path}: the attribute data/{name} expected a JSON object, got {type(value).__name__}")
    return value


def _mapping(value: Any, path: Path, what: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"{path}: {what} expected a JSON object, got {type(value).__name__} {value!r:.60}")
    return value


def _environment(data: Any, path: Path) -> dict[str, Any]:
    """``env_name``, ``controller_configs``, ``control_freq``, ``robots`` from whichever metadata the file has."""
    env_args = _json_attr(data, "env_args", path)
    if env_args is not None:
        kwargs = _mapping(env_args.get("env_kwargs"), path, "the attribute data/env_args `env_kwargs`")
        return {"env_name": env_args.get("env_name"), **kwargs}
    env_info = _json_attr(data, "env_info", path)
    if env_info is not None:
        return env_info
    env = data.attrs.get("env")
    return {"env_name": env.decode() if isinstance(env, bytes) else env}


def _controller_kind(controller: Any) -> str | None:
    """``"delta"`` or ``"absolute"`` for a robosuite controller config; ``None`` when it says nothing."""
    if not isinstance(controller, dict):
        return None
    if "body_parts" in controller:  # robosuite 1.5's composite controller: its arm part
        parts = controller["body_parts"]
        if not isinstance(parts, dict):
            return None
        arms = parts.get("arms")
        controller = parts.get("right", arms.get("right") if isinstance(arms, dict) else None)
        controller = controller or next(iter(parts.values()), {})
        if not isinstance(controller, dict):
            return None
    kind = str(controller.get("type", "")).upper()
    if not kind:
        return None
    if kind in DELTA_CONTROLLERS:
        return "delta" if controller.get("control_delta", True) else "absolute"
    return "absolute"


def robomimic_metadata(path: str | Path) -> dict[str, Any]:
    """What a robomimic-layout file says about its data.

    Returns
    -------
    dict
        ``fps`` (the controller rate, ``None`` when unstated), ``robot_type`` (its robots),
        ``env_name``, ``task`` (LIBERO's instruction or ``None``) and ``action_space``
        (:class:`~beast.action_space.ActionSpace`, ``None`` when the file names no controller).
    """
    path = Path(path)
    with read_hdf5(path) as f:
        data = f["data"]
        env = _environment(data, path)
        problem = _json_attr(data, "problem_info", path) or {}
        h5py = require("h5py", "reading HDF5")
        demos = _demos(data, path, h5py)
        parts = [check_actions(g["actions"], f"{path}: {g['actions'].name}") for g in demos]
        if len({p.shape[1] for p in parts}) > 1:
            dims = {g["actions"].name: p.shape[1] for g, p in zip(demos, parts, strict=True)}
            raise ValueError(f"{path}: expected every demo's actions to have one D, got {dims}")
        actions = np.concatenate(parts) if parts else np.zeros((0, 0))
    kind = _controller_kind(env.get("controller_configs"))
    space = None
    if kind is not None and actions.size:
        gripper = tuple(int(d) for d in range(actions.shape[1]) if np.isin(actions[:, d], (-1.0, 1.0)).all())
        start = tuple(-1.0 for _ in gripper) if kind == "delta" else ()
        space = ActionSpace(kind=kind, gripper_dims=gripper, gripper_start=start)
    robots = env.get("robots")
    robot_type = "+".join(map(str, robots)) if isinstance(robots, list) else (str(robots) if robots else "unknown")
    fps = env.get("control_freq")
    task = problem.get("language_instruction")
    if task is not None and not isinstance(task, str):
        raise ValueError(
            f"{path}: the attribute data/problem_info `language_instruction` expected a string, got "
            f"{type(task).__name__} {task!r:.60}"
        )
    return {
        "fps": int(fps) if isinstance(fps, (int, float)) and not isinstance(fps, bool) and 0 < fps < 1e6 else None,
        "robot_type": robot_type,
        "env_name": None if env.get("env_name") is None else str(env.get("env_name")),
        "task": task or None,
        "action_space": space,
    }


def _proprio_keys(obs_keys: Sequence[str]) -> list[str]:
    """The proprioception keys of ``obs``, robot by robot (``robot0_joint_pos, robot0_gripper_qpos, robot1_...``)."""
    keys = []
    prefixes = sorted({k.split("_", 1)[0] for k in obs_keys if k.startswith("robot")}, key=natural_key)
    for prefix in [*prefixes, ""]:
        for name in PROPRIO_KEYS:
            key = f"{prefix}_{name}" if prefix else name
            if key in obs_keys:
                keys.append(key)
    return keys


def _camera_name(key: str) -> str:
    for suffix in IMAGE_SUFFIXES:
        if key.endswith(suffix):
            return key[: -len(suffix)]
    return key


def read_robomimic(
    path: str | Path, *, cameras: Sequence[str] | None = (), require_state: bool = True, lazy_images: bool = False
) -> list[dict[str, Any]]:
    """Episodes of a robomimic-layout HDF5 file, as :func:`beast.data.hdf5.read_episodes` gives them.

    Parameters
    ----------
    path : str or Path
    cameras : sequence of str or None
        Cameras to read (names without the ``_image`` / ``_rgb`` suffix); ``None``: every one.
    require_state : bool
        Every demonstration must have proprioception in ``obs`` (policies read it); data
        without it (robosuite's raw recordings) serves the tokenizer commands.
    lazy_images : bool
        Cameras as frame sources that read a frame when asked for it.

    Returns
    -------
    list of dict
        ``action`` (S, D) and, where present, ``qpos``, ``env_state``, ``sim_state``, ``images``,
        ``task``; demonstrations in natural order (``demo_2`` before ``demo_10``).
    """
    h5py = require("h5py", "reading HDF5")
    path = Path(path)
    task = robomimic_metadata(path)["task"]
    with read_hdf5(path) as f:
        data = f["data"]
        demos = _demos(data, path, h5py)
        if not demos:
            raise ValueError(f"{path}: expected robomimic's layout, data/demo_<i> groups holding `actions`")
        episodes = []
        for g in demos:
            where = f"{path}: {g.name}"
            action = check_actions(g["actions"], f"{path}: {g['actions'].name}")
            steps = len(action)
            episode: dict[str, Any] = {"action": action}
            obs = g.get("obs")
            obs = obs if isinstance(obs, h5py.Group) else None
            arrays = {k: v for k, v in obs.items() if isinstance(v, h5py.Dataset)} if obs is not None else {}
            proprio = _proprio_keys(list(arrays))
            if proprio:
                parts = [steps_of(arrays[k], steps, f"{path}: {arrays[k].name}") for k in proprio]
                episode["qpos"] = np.concatenate(parts, axis=1)
            elif require_state:
                raise ValueError(
                    f"{where} has no proprioception in obs/ (expected robot0_joint_pos or joint_states; it "
                    f"has {sorted(arrays) or 'no obs datasets'}): such data serves the tokenizer commands (fit, "
                    "compare, suggest-n), not policy training"
                )
            if "object" in arrays:
                episode["env_state"] = steps_of(arrays["object"], steps, f"{path}: {arrays['object'].name}")
            if isinstance(g.get("states"), h5py.Dataset):
                episode["sim_state"] = steps_of(g["states"], steps, f"{path}: {g['states'].name}")
            stored = {_camera_name(k): v for k, v in arrays.items() if _is_camera(v)}
            wanted = list(stored) if cameras is None else list(cameras)
            missing = [c for c in wanted if c not in stored]
            if missing:
                raise ValueError(f"{where}: cameras {missing} are not in its obs (it has {sorted(stored)})")
            for c in wanted:
                if stored[c].shape[0] != steps:
                    raise ValueError(
                        f"{path}: {stored[c].name}: expected one frame per action ({steps}), got {stored[c].shape[0]}"
                    )
            if lazy_images:
                from beast.data.frames import HDF5Frames

                episode["images"] = {c: HDF5Frames(path, stored[c].name, stored[c].shape) for c in wanted}
            else:
                episode["images"] = {c: stored[c][()] for c in wanted}
            if task:
                episode["task"] = task
            episodes.append(check_episode(episode, where))
    return episodes


def robomimic_cameras(path: str | Path) -> list[str]:
    """The cameras of a robomimic-layout file's first demonstration."""
    h5py = require("h5py", "reading HDF5")
    with read_hdf5(path) as f:
        data = f["data"]
        first = next((data[k] for k in sorted(data, key=natural_key) if _is_demo(data[k], h5py)), None)
        obs = first.get("obs") if first is not None else None
        if not isinstance(obs, h5py.Group):
            return []
        return sorted(_camera_name(k) for k, v in obs.items() if _is_camera(v))


def _is_camera(node: Any) -> bool:
    """An ``obs`` dataset of images: (S, H, W, 3) uint8."""
    return getattr(node, "ndim", 0) == 4 and node.shape[-1] == 3 and node.dtype == np.uint8
