"""Demonstrations with observations, and training chunks cut from them as ACT does.

A sample is a start step ``t`` of an episode: the observation at ``t`` and the next
``chunk_size`` actions. Chunks that run past the episode end are padded with the last action
(holding the pose, which a spline can fit) and flagged in ``action_is_pad``, so losses skip
those steps. ``prev_action`` is the action executed before ``t`` (at ``t = 0`` the action
space's start action, :func:`~beast.action_space.start_action`: the pose for absolute actions,
zero motion for deltas): BEAST fixes its first control point to it. Episodes that carry a
language instruction (``task``) put it in the batches as ``task``, a list of strings, which the
language-conditioned policies read.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from beast.action_space import DEFAULT_ACTION_SPACE, ActionSpace, start_action
from beast.data.episodes import Episode
from beast.data.moments import RunningMoments

__all__ = ["ChunkDataset", "move_batch"]


class ChunkDataset:
    """Every (episode, start step) pair of ``episodes``, served as batches of tensors.

    Parameters
    ----------
    episodes : list of Episode
    chunk_size : int
        T actions per sample.
    cameras : sequence of str
        Images to include, stacked as ``images`` (B, C, 3, H, W) uint8. Each episode's
        ``images[camera]`` is any frame source (an array in memory or a lazy reader, see
        :mod:`beast.data.frames`): only the frames of a batch are read.
    action_space : ActionSpace
        What the actions are (:func:`~beast.data.read_action_space` reads a dataset's); it gives
        ``prev_action`` at the first step of every episode. Default: absolute actions, the pose the
        first D joints (:data:`~beast.action_space.DEFAULT_ACTION_SPACE`).
    """

    def __init__(
        self,
        episodes: Sequence[Episode],
        chunk_size: int,
        *,
        cameras: Sequence[str] = (),
        action_space: ActionSpace = DEFAULT_ACTION_SPACE,
    ) -> None:
        if not episodes:
            raise ValueError("`episodes` expected at least one episode, got none")
        if chunk_size < 1:
            raise ValueError(f"`chunk_size` expected >= 1, got {chunk_size}")
        dims = {(ep.action.shape[1], ep.qpos.shape[1]) for ep in episodes}
        if len(dims) != 1:
            raise ValueError(f"`episodes` expected one (action_dim, state_dim) for all, got {sorted(dims)}")
        env_dims = {0 if ep.env_state is None else ep.env_state.shape[1] for ep in episodes}
        if len(env_dims) != 1:
            raise ValueError(f"`episodes` expected one env_state size for all (0: none), got {sorted(env_dims)}")
        for camera in cameras:
            shapes = {tuple(ep.images[camera].shape[1:]) for ep in episodes if camera in ep.images}
            if any(camera not in ep.images for ep in episodes) or len(shapes) != 1:
                raise ValueError(f"`episodes` expected camera {camera!r} in every episode at one size, got {shapes}")
            if next(iter(shapes))[-1] != 3:
                raise ValueError(f"`episodes` expected RGB frames (H, W, 3) for camera {camera!r}, got {shapes}")
        if not isinstance(action_space, ActionSpace):
            raise TypeError(f"`action_space` expected an ActionSpace, got {type(action_space).__name__}")
        self.action_space = action_space.check(*next(iter(dims)))
        self.episodes, self.chunk_size, self.cameras = list(episodes), chunk_size, tuple(cameras)
        self.index = np.array([(e, t) for e, ep in enumerate(self.episodes) for t in range(len(ep))], dtype=np.int64)

    def __len__(self) -> int:
        return len(self.index)

    @property
    def action_dim(self) -> int:
        return self.episodes[0].action.shape[1]

    @property
    def state_dim(self) -> int:
        return self.episodes[0].qpos.shape[1]

    @property
    def env_state_dim(self) -> int:
        env = self.episodes[0].env_state
        return 0 if env is None else env.shape[1]

    @property
    def image_size(self) -> tuple[int, int] | None:
        if not self.cameras:
            return None
        return tuple(self.episodes[0].images[self.cameras[0]].shape[1:3])

    @property
    def tasks(self) -> tuple[str, ...]:
        """The distinct instructions of the episodes, sorted (empty when none has one)."""
        return tuple(sorted({ep.task for ep in self.episodes if ep.task is not None}))

    def stats(self) -> dict[str, dict[str, np.ndarray]]:
        """Mean and (population) std of ``qpos``, ``action`` and ``env_state`` over every step of every episode.

        One streaming pass, episode by episode (:class:`~beast.data.moments.RunningMoments`), so
        nothing is concatenated.
        """
        out = {}
        for key in ("qpos", "action", "env_state"):
            moments = RunningMoments()
            for ep in self.episodes:
                if getattr(ep, key) is not None:
                    moments.add(getattr(ep, key))
            if moments.count:
                out[key] = {"mean": moments.mean, "std": moments.std}
        return out

    def all_actions(self) -> np.ndarray:
        """Every action of every episode laid end to end, (S, D) float64 (for fitting a tokenizer)."""
        return np.concatenate([ep.action for ep in self.episodes]).astype(np.float64)

    def _chunk(self, e: int, t: int) -> np.ndarray:
        """Actions ``t .. t + T`` of episode ``e``, padded with its last action."""
        chunk = self.episodes[e].action[t : t + self.chunk_size]
        return np.concatenate([chunk, np.repeat(chunk[-1:], self.chunk_size - len(chunk), axis=0)])

    def action_chunks(self, rows: np.ndarray | None = None) -> np.ndarray:
        """The action chunk of every sample (or of ``rows``), (B, T, D) float64, padded as in :meth:`batch`.

        No images are read.
        """
        index = self.index if rows is None else self.index[rows]
        return np.stack([self._chunk(e, t) for e, t in index]).astype(np.float64)

    def _image_buffer(self, size: int) -> tuple[torch.Tensor, np.ndarray]:
        """A (size, C, 3, H, W) uint8 tensor to fill, and its NumPy view.

        In a DataLoader worker the tensor is allocated in shared memory from the start, so
        passing the batch to the training process copies no pixels.
        """
        from torch.utils.data import get_worker_info

        H, W = self.image_size
        tensor = torch.empty((size, len(self.cameras), 3, H, W), dtype=torch.uint8)
        if get_worker_info() is not None:
            tensor.share_memory_()
        return tensor, tensor.numpy()

    def batch(self, rows: np.ndarray) -> dict[str, torch.Tensor]:
        """The samples ``self.index[rows]`` as a dict of CPU tensors (float32; ``images`` uint8)."""
        T = self.chunk_size
        qpos, env, action, pad, prev, tasks = [], [], [], [], [], []
        images_tensor, images = self._image_buffer(len(rows)) if self.cameras else (None, None)
        for i, (e, t) in enumerate(self.index[rows]):
            ep = self.episodes[e]
            action.append(self._chunk(e, t))
            pad.append(np.arange(T) >= len(ep) - t)
            qpos.append(ep.qpos[t])
            if t > 0:
                prev.append(ep.action[t - 1])
            else:  # nothing executed yet: the action space's start action
                prev.append(start_action(self.action_space, ep.qpos[0], self.action_dim))
            tasks.append(ep.task)
            if ep.env_state is not None:
                env.append(ep.env_state[t])
            for c, camera in enumerate(self.cameras):
                images[i, c] = np.asarray(ep.images[camera][t]).transpose(2, 0, 1)  # (3, H, W)
        out = {
            "qpos": torch.from_numpy(np.stack(qpos)),
            "action": torch.from_numpy(np.stack(action)),
            "action_is_pad": torch.from_numpy(np.stack(pad)),
            "prev_action": torch.from_numpy(np.stack(prev)),
        }
        if env:
            out["env_state"] = torch.from_numpy(np.stack(env))
        if images_tensor is not None:
            out["images"] = images_tensor  # (B, C, 3, H, W)
        if all(task is not None for task in tasks):
            out["task"] = tasks
        return out


def move_batch(batch: dict[str, Any], device: torch.device | str) -> dict[str, Any]:
    """``batch`` with its tensors on ``device`` (other values, such as ``task`` strings, as they are)."""
    return {k: v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}
