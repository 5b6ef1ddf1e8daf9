"""Training batches through a torch DataLoader: a step-indexed sampler, sharded across ranks, and image augmentation.

The batch of training step ``s`` is a pure function of ``(seed, s, rank, world_size)``:

* every epoch is a permutation of the samples drawn from ``(seed, epoch)``, the same on every
  rank; rank ``r`` of ``W`` takes positions ``r, r + W, ...`` of it (padded by wrapping to a
  multiple of ``W``, as ``DistributedSampler`` does), so across ranks every sample is seen once
  per epoch;
* each rank reads its shard as one stream across epochs, ``batch_size`` samples per step;
* augmentation draws from a generator seeded by ``(seed, s, rank)`` in whichever worker builds
  the batch.

So a run resumed at step ``s`` (the position checkpoints save) gets the same batches as one
that never stopped, with any number of workers.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler, get_worker_info

from beast.data.chunks import ChunkDataset

__all__ = [
    "BatchLoader",
    "ChunkBatches",
    "StepBatchSampler",
    "default_workers",
    "make_loader",
    "random_shift",
    "unwrap_worker_error",
]


class StepBatchSampler(Sampler):
    """The (step, rows) of steps ``start .. stop - 1`` of one rank: see the module docstring.

    Parameters
    ----------
    num_samples : int
        Samples in the dataset (``len(ChunkDataset)``).
    batch_size : int
        Samples per step and rank.
    seed : int
    start, stop : int
        Steps to yield.
    rank, world_size : int
        This process's place among the training processes.
    """

    def __init__(
        self, num_samples: int, batch_size: int, seed: int, start: int, stop: int, *, rank: int = 0, world_size: int = 1
    ) -> None:
        if num_samples < 1:
            raise ValueError(f"`num_samples` expected >= 1, got {num_samples}")
        if batch_size < 1:
            raise ValueError(f"`batch_size` expected >= 1, got {batch_size}")
        if not 0 <= rank < world_size:
            raise ValueError(f"`rank` expected in [0, {world_size}), got {rank}")
        self.num_samples, self.batch_size, self.seed = num_samples, batch_size, seed
        self.start, self.stop, self.rank, self.world_size = start, stop, rank, world_size
        self.shard = -(-num_samples // world_size)  # samples per rank and epoch
        self._epoch, self._perm = -1, np.empty(0, dtype=np.int64)

    def __len__(self) -> int:
        return max(self.stop - self.start, 0)

    def permutation(self, epoch: int) -> np.ndarray:
        """Epoch ``epoch``'s order of the samples (the same on every rank)."""
        if epoch != self._epoch:
            self._epoch, self._perm = epoch, np.random.default_rng([self.seed, epoch]).permutation(self.num_samples)
        return self._perm

    def rows(self, step: int) -> np.ndarray:
        """The sample rows of ``step`` on this rank, (batch_size,) int64."""
        position = step * self.batch_size + np.arange(self.batch_size, dtype=np.int64)
        epoch, offset = position // self.shard, position % self.shard
        out = np.empty(self.batch_size, dtype=np.int64)
        for e in np.unique(epoch):  # a batch spans at most a few epochs
            at = epoch == e
            out[at] = self.permutation(int(e))[(offset[at] * self.world_size + self.rank) % self.num_samples]
        return out

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        for step in range(self.start, self.stop):
            yield step, self.rows(step)


def random_shift(images: np.ndarray, pad: int, rng: np.random.Generator) -> np.ndarray:
    """Shift every image by up to ``pad`` pixels each way, edges repeated (DrQ's random shift): same shape.

    ``images``: (B, C, 3, H, W) uint8 (a batch's ``images``), one independent integer shift per
    (sample, camera), as pixel policies trained with random shifts augment each camera.
    """
    if pad <= 0:
        return images
    B, C, _, H, W = images.shape
    padded = np.pad(images, ((0, 0), (0, 0), (0, 0), (pad, pad), (pad, pad)), mode="edge")
    dy, dx = rng.integers(0, 2 * pad + 1, size=(2, B, C))
    out = np.empty_like(images)
    for b in range(B):
        for c in range(C):
            out[b, c] = padded[b, c, :, dy[b, c] : dy[b, c] + H, dx[b, c] : dx[b, c] + W]
    return out


class ChunkBatches(Dataset):
    """A map-style dataset whose keys are ``(step, rows)``: the batch of those rows, augmented for that step.

    Built in DataLoader workers; ``images`` are read from their frame sources there.
    """

    def __init__(self, dataset: ChunkDataset, *, seed: int, rank: int = 0, shift: int = 0) -> None:
        self.dataset, self.seed, self.rank, self.shift = dataset, seed, rank, shift

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, key: tuple[int, np.ndarray]) -> dict[str, Any]:
        step, rows = key
        batch = self.dataset.batch(rows)
        if "images" in batch and self.shift:
            rng = np.random.default_rng([self.seed, step, self.rank, 1])
            shifted = random_shift(batch["images"].numpy(), self.shift, rng)
            batch["images"].numpy()[...] = shifted  # in place: the tensor may live in shared memory
        if get_worker_info() is not None:
            # Small arrays travel pickled with the batch; every tensor would cost a file descriptor
            # handed over on its own. Only the images stay a (shared-memory) tensor.
            batch = {k: v.numpy() if isinstance(v, torch.Tensor) and k != "images" else v for k, v in batch.items()}
        return batch


def _identity(batch: Any) -> Any:
    return batch


class BatchLoader:
    """The batches of a DataLoader over :class:`ChunkBatches`, every array as a CPU tensor again."""

    def __init__(self, loader: DataLoader) -> None:
        self.loader = loader

    def __len__(self) -> int:
        return len(self.loader)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        for batch in self.loader:
            yield {k: torch.from_numpy(v) if isinstance(v, np.ndarray) else v for k, v in batch.items()}


def default_workers(dataset: ChunkDataset) -> int:
    """Workers for :func:`make_loader` when none are asked for: up to 4 when images are read lazily, else 0.

    Batches of low-dimensional data or of frames in memory take well under a millisecond to
    assemble, less than passing them between processes.
    """
    lazy = any(not isinstance(ep.images[c], np.ndarray) for ep in dataset.episodes for c in dataset.cameras)
    return min(4, os.cpu_count() or 1) if lazy else 0


def make_loader(
    dataset: ChunkDataset,
    sampler: StepBatchSampler,
    *,
    seed: int,
    num_workers: int = 0,
    pin_memory: bool = False,
    prefetch_factor: int = 2,
    shift: int = 0,
) -> BatchLoader:
    """The batches of ``sampler``'s steps in order (dicts of CPU tensors), built by ``num_workers`` processes."""
    from beast.data.frames import close_open_files

    close_open_files()  # forked workers open their own
    workers = dict(num_workers=num_workers)
    if num_workers > 0:
        workers.update(prefetch_factor=prefetch_factor, persistent_workers=False)
    loader = DataLoader(
        ChunkBatches(dataset, seed=seed, rank=sampler.rank, shift=shift),
        sampler=sampler,
        batch_size=None,
        collate_fn=_identity,
        pin_memory=pin_memory,
        **workers,
    )
    return BatchLoader(loader)


def unwrap_worker_error(exc: BaseException) -> BaseException:
    """The error a DataLoader worker raised, without PyTorch's "Caught X in DataLoader worker process N" wrapper.

    PyTorch re-raises a worker's exception in the main process with the worker's whole traceback
    in its message; the last line holds the original message (the file and the frame that failed).
    Other exceptions come back as they are.
    """
    text = str(exc)
    if "in DataLoader worker process" not in text or "Original Traceback" not in text:
        return exc
    last = [line for line in text.strip().splitlines() if line.strip()][-1].strip()
    name, sep, message = last.partition(": ")
    try:
        return type(exc)(message if sep and name.isidentifier() else last)
    except Exception:  # an exception type that takes other arguments
        return RuntimeError(message or last)
