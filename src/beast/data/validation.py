"""The one check every data reader applies before it reshapes or returns an episode.

A demonstration file is a user's file: a dataset may be missing, 1-D, shorter or longer than the
actions, stored as strings, or hold NaN / inf. Every reader (ACT's and robomimic's HDF5 layouts,
LIBERO, LeRobot v3 folders, ``.npy`` / ``.npz``) goes through these functions, so each such file
gets one ``ValueError`` that names the file, the demonstration and the dataset, and never a
silently reshaped array.

``steps_of`` checks a per-step dataset's leading length against the actions *before* anything is
reshaped; ``check_episode`` checks a whole episode as the readers return it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["PER_STEP_KEYS", "check_actions", "check_episode", "check_numbers", "steps_of"]

# The per-step arrays of an episode dict (beside ``action`` and ``images``), as the readers name them.
PER_STEP_KEYS = ("qpos", "qvel", "env_state", "sim_state")


def _numeric(array: Any, where: str) -> None:
    dtype = np.dtype(array.dtype)
    if dtype.kind not in "biuf":
        raise ValueError(f"{where}: expected an array of numbers, got values of dtype {dtype} (strings or objects)")


def _finite(values: np.ndarray, where: str) -> None:
    if values.dtype.kind == "f" and not np.isfinite(values).all():
        bad = np.argwhere(~np.isfinite(values))[0]
        value = values[tuple(bad)]
        if values.ndim <= 2:
            at = f"step {bad[0]}" + (f", DoF {bad[1]}" if len(bad) > 1 else "")
        elif values.ndim == 3:  # (episodes, steps, D)
            at = f"episode {bad[0]}, step {bad[1]}, DoF {bad[2]}"
        else:
            at = f"index {tuple(int(i) for i in bad)}"
        raise ValueError(f"{where}: expected finite values, got {value} at {at}")


def check_numbers(values: np.ndarray, where: str) -> np.ndarray:
    """``values`` (any shape) if numeric and finite; else ``ValueError`` naming ``where`` and the first bad entry."""
    _numeric(values, where)
    _finite(np.asarray(values), where)
    return values


def check_actions(actions: Any, where: str) -> np.ndarray:
    """``actions`` as an (S, D) array with S, D >= 1, numeric and finite; else ``ValueError`` naming ``where``.

    Parameters
    ----------
    actions : array_like or h5py.Dataset
        One episode's actions.
    where : str
        What to name in an error: the file and the dataset (``"demo.hdf5: /data/demo_3/actions"``).

    Returns
    -------
    ndarray, shape (S, D)
        The values as stored (no copy for an array).
    """
    if getattr(actions, "ndim", None) is None:
        actions = np.asarray(actions)
    _numeric(actions, where)
    if actions.ndim != 2:
        raise ValueError(f"{where}: expected actions of shape (steps, D), got {tuple(actions.shape)}")
    if actions.shape[0] == 0 or actions.shape[1] == 0:
        raise ValueError(f"{where}: expected at least one step of at least one DoF, got shape {tuple(actions.shape)}")
    values = np.asarray(actions[()])
    _finite(values, where)
    return values


def steps_of(dataset: Any, steps: int, where: str, *, flat: bool = True) -> np.ndarray:
    """A per-step dataset read after its length is checked against the episode's ``steps``.

    Parameters
    ----------
    dataset : array_like or h5py.Dataset, shape (S, ...)
        One value (or one image) per step.
    steps : int
        The number of actions of the episode.
    where : str
        The file and dataset to name in an error.
    flat : bool
        Return (S, prod(...)) (vectors); ``False``: as stored (images).
    """
    shape = tuple(getattr(dataset, "shape", np.shape(dataset)))
    _numeric(dataset if hasattr(dataset, "dtype") else np.asarray(dataset), where)
    if len(shape) == 0 or shape[0] != steps:
        rows = "a scalar" if not shape else f"{shape[0]} rows (shape {shape})"
        raise ValueError(f"{where}: expected one row per action ({steps}), got {rows}")
    values = np.asarray(dataset[()])
    if flat:
        values = values.reshape(steps, -1)
        _finite(values, where)
    return values


def check_episode(episode: Mapping[str, Any], where: str) -> Mapping[str, Any]:
    """Check an episode dict as the readers return it; ``where`` names the file and the episode.

    ``action`` (S, D) numeric and finite with S, D >= 1; each of :data:`PER_STEP_KEYS` present
    2-D with S rows, numeric and finite; each camera of ``images`` S frames of (H, W, 3).
    Returns ``episode`` unchanged.
    """
    if "action" not in episode:
        raise ValueError(f"{where}: expected an `action` dataset")
    action = check_actions(episode["action"], f"{where} `action`")
    steps = len(action)
    for key in PER_STEP_KEYS:
        value = episode.get(key)
        if value is None:
            continue
        label = f"{where} `{key}`"
        array = np.asarray(value)
        if array.ndim != 2:
            raise ValueError(f"{label}: expected shape (steps, dim), got {array.shape}")
        steps_of(array, steps, label)
    for camera, frames in (episode.get("images") or {}).items():
        shape = tuple(getattr(frames, "shape", ()))
        label = f"{where} camera {camera!r}"
        if len(shape) != 4 or shape[-1] != 3:
            raise ValueError(f"{label}: expected frames of shape (steps, H, W, 3), got {shape}")
        if shape[0] != steps:
            raise ValueError(f"{label}: expected one frame per action ({steps}), got {shape[0]} frames")
    return episode
