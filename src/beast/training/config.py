"""The optimisation settings shared by every policy, as a dataclass saved beside the checkpoint."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

__all__ = ["TrainConfig"]


@dataclass
class TrainConfig:
    """How to train (the policy's own config says what).

    Args:
        steps: optimiser steps in total (``--resume`` continues up to it).
        batch_size: samples per step and process.
        lr, lr_backbone: AdamW learning rates of the policy and of its image backbone.
        betas, weight_decay: AdamW.
        warmup_steps: linear warm-up from 0, then a cosine decay to ``final_lr_fraction * lr``.
        hold_steps: steps at the full rate between warm-up and decay (BEAST-F's schedule).
        grad_clip: maximum global gradient norm (``0`` disables clipping).
        ema_decay: keep an exponential moving average of the weights (used for evaluation);
            ``None`` disables it.
        amp: ``"auto"`` (bf16 autocast on a GPU that supports it, none on CPU), ``"bf16"``,
            ``"fp16"`` (with loss scaling) or ``"none"``.
        seed: seeds the initialisation, the batches and dropout; a run is reproducible on CPU.
        device: ``"auto"``, ``"cpu"``, ``"cuda"``, ...
        num_threads: torch CPU threads (``None``: torch's default).
        log_every: steps per row of ``metrics.csv``.
        save_every: steps between checkpoints (one is always written at the end).
        keep_checkpoints: how many recent checkpoints to keep.
        val_episodes: the last episodes of the data held out for a validation loss (0: none).
        val_every: steps between validation losses.
    """

    steps: int = 100_000
    batch_size: int = 8
    lr: float = 1e-5
    lr_backbone: float = 1e-5
    betas: tuple[float, float] = (0.9, 0.999)
    weight_decay: float = 1e-4
    warmup_steps: int = 500
    hold_steps: int = 0
    final_lr_fraction: float = 0.1
    grad_clip: float = 10.0
    ema_decay: float | None = None
    amp: str = "auto"
    seed: int = 0
    device: str = "auto"
    num_threads: int | None = None
    log_every: int = 50
    save_every: int = 5_000
    keep_checkpoints: int = 2
    val_episodes: int = 0
    val_every: int = 1_000

    def __post_init__(self) -> None:
        self.betas = tuple(self.betas)
        for name in ("steps", "batch_size", "log_every", "save_every", "keep_checkpoints", "val_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"`{name}` expected >= 1, got {getattr(self, name)}")
        if self.hold_steps < 0:
            raise ValueError(f"`hold_steps` expected >= 0, got {self.hold_steps}")
        if self.warmup_steps < 0 or self.val_episodes < 0:
            raise ValueError(
                f"`warmup_steps` and `val_episodes` expected >= 0, got {self.warmup_steps}, {self.val_episodes}"
            )
        if self.amp not in ("auto", "bf16", "fp16", "none"):
            raise ValueError(f"`amp` expected 'auto', 'bf16', 'fp16' or 'none', got {self.amp!r}")
        if self.ema_decay is not None and not 0.0 < self.ema_decay < 1.0:
            raise ValueError(f"`ema_decay` expected in (0, 1) or None, got {self.ema_decay}")
        if not 0.0 <= self.final_lr_fraction <= 1.0:
            raise ValueError(f"`final_lr_fraction` expected in [0, 1], got {self.final_lr_fraction}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown train config fields {unknown}; known: {sorted(names)}")
        return cls(**data)
