"""The optimisation settings shared by every policy, as a dataclass saved beside the checkpoint."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch

from beast._config import ConfigMixin, bounded

__all__ = ["TrainConfig"]


@dataclass
class TrainConfig(ConfigMixin):
    """How to train (the policy's own config says what).

    Args:
        steps: optimiser steps in total (``--resume`` continues up to it).
        batch_size: samples per step and process.
        lr, lr_backbone: AdamW learning rates of the policy and of its image backbone.
        betas, weight_decay: AdamW.
        warmup_steps: linear warm-up from 0, then a cosine decay to ``final_lr_fraction * lr``.
        final_lr_fraction: where the cosine decay ends, as a fraction of ``lr``.
        stop_at: stop (with a checkpoint) after this many steps although the schedule spans
            ``steps``; ``--resume`` with a later ``stop_at`` (or none) continues exactly as one run
            would (a study evaluates its checkpoints along the way). ``None``: train to ``steps``.
        hold_steps: steps at the full rate between warm-up and decay (BEAST-F's schedule).
        grad_clip: maximum global gradient norm (``0`` disables clipping).
        ema_decay: keep an exponential moving average of the weights (used for evaluation);
            ``None`` disables it.
        amp: ``"auto"`` (bf16 autocast on a GPU that supports it, none on CPU), ``"bf16"``,
            ``"fp16"`` (with loss scaling) or ``"none"``. On a CPU with native bf16 (AVX-512
            BF16 or AMX) ``"bf16"`` trains ACT and BEAST-D about twice as fast (attention then
            runs as explicit matrix products; docs/results/inference.md); opt-in: the published
            results say which runs used it.
        fused_adamw: AdamW's fused kernel (one pass over all parameters, on CPU too) instead of
            the per-tensor loop: the same update up to rounding, 3 to 4 times faster.
        seed: seeds the initialisation, the batches and dropout; a run is reproducible on CPU.
        device: ``"auto"``, ``"cpu"``, ``"cuda"``, ...
        num_threads: torch CPU threads (``None``: torch's default).
        log_every: steps per row of ``metrics.csv``.
        save_every: steps between checkpoints (one is always written at the end).
        keep_checkpoints: how many recent checkpoints to keep.
        val_episodes: the last episodes of the data held out for a validation loss (0: none).
        val_every: steps between validation losses.
        num_workers: DataLoader worker processes that read and assemble batches (``None``: up
            to 4 when camera frames are read lazily, else 0, which is faster for batches in
            memory). The batches, and so the run, are the same for any number.
        prefetch_factor: batches each worker prepares ahead.
        image_cache: where camera frames come from. ``"auto"``: decoded into memory when they
            take at most ``image_cache_gb``, else read lazily per batch; ``"memory"``, ``"lazy"``
            force either.
        image_cache_gb: the limit of ``"auto"`` in GiB of decoded uint8 frames.
        random_shift: augment camera images by random shifts of up to this many pixels each
            way (edges repeated, one shift per sample and camera; DrQ's augmentation, which the
            official BEAST-F applies with 10 pixels at 224 and 4 at 112); 0: none.
    """

    steps: int = bounded(100_000, ge=1)
    batch_size: int = bounded(8, ge=1)
    lr: float = bounded(1e-5, ge=0)
    lr_backbone: float = bounded(1e-5, ge=0)
    betas: tuple[float, float] = bounded((0.9, 0.999), ge=0, lt=1)
    weight_decay: float = bounded(1e-4, ge=0)
    warmup_steps: int = bounded(500, ge=0)
    stop_at: int | None = bounded(None, ge=1)
    hold_steps: int = bounded(0, ge=0)
    final_lr_fraction: float = bounded(0.1, ge=0, le=1)
    grad_clip: float = bounded(10.0, ge=0)
    ema_decay: float | None = bounded(None, gt=0, lt=1)
    amp: Literal["auto", "bf16", "fp16", "none"] = "auto"
    fused_adamw: bool = False
    seed: int = bounded(0, ge=0)
    device: str = "auto"
    num_threads: int | None = bounded(None, ge=1)
    log_every: int = bounded(50, ge=1)
    save_every: int = bounded(5_000, ge=1)
    keep_checkpoints: int = bounded(2, ge=1)
    val_episodes: int = bounded(0, ge=0)
    val_every: int = bounded(1_000, ge=1)
    num_workers: int | None = bounded(None, ge=0)
    prefetch_factor: int = bounded(2, ge=1)
    image_cache: Literal["auto", "memory", "lazy"] = "auto"
    image_cache_gb: float = bounded(2.0, ge=0)
    random_shift: int = bounded(0, ge=0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.device != "auto":
            try:
                torch.device(self.device)
            except RuntimeError:
                raise ValueError(
                    f"`device` expected 'auto', 'cpu', 'cuda', 'cuda:<index>', ..., got {self.device!r}"
                ) from None
