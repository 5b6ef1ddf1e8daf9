"""One optimiser step and what shapes it: the learning-rate schedule, mixed precision, AdamW's options.

:func:`train_step` is the step of ``beast train`` (:mod:`beast.training.trainer`) and of ``beast
bench-train`` (:mod:`beast.experiments.train_bench`), so the benchmark times exactly what training runs.
"""

from __future__ import annotations

import math
import time
from contextlib import ExitStack, nullcontext
from typing import Any

import numpy as np
import torch
from torch import nn

from beast.training.config import TrainConfig

__all__ = ["lr_factor", "train_step"]


def lr_factor(step: int, cfg: TrainConfig) -> float:
    """Learning-rate multiplier at ``step`` (0-based): linear warm-up, hold, cosine to ``final_lr_fraction``."""
    if step < cfg.warmup_steps:
        return (step + 1) / cfg.warmup_steps
    decay_start = cfg.warmup_steps + cfg.hold_steps
    if step < decay_start:
        return 1.0
    span = max(cfg.steps - decay_start, 1)
    progress = min((step - decay_start) / span, 1.0)
    return cfg.final_lr_fraction + (1 - cfg.final_lr_fraction) * 0.5 * (1 + math.cos(math.pi * progress))


class _CpuBf16:
    """bf16 autocast on a CPU, with attention as explicit products (reusable as ``with`` many times).

    On CPU, bf16 matrix products run at about four times the fp32 rate where the CPU has
    native bf16 (AVX-512 BF16, AMX), but PyTorch's fused attention kernels do not: the flash
    kernel's backward in bf16 is about three times *slower* than in fp32, the math kernel's about
    as slow as fp32. Attention is then computed as two matrix products and a softmax
    (:func:`beast.models.transformer.explicit_attention`: our transformer for BEAST-D, Flow and
    BEAST-Flow, ACT's and BEAST-ACT's layers), 2-3 times faster than either; anything else that
    calls the fused kernel gets the math one (docs/results/inference.md, training table).
    """

    def __enter__(self) -> None:
        from torch.nn.attention import SDPBackend, sdpa_kernel

        from beast.models.transformer import explicit_attention

        self._stack = ExitStack()
        self._stack.enter_context(torch.autocast("cpu", dtype=torch.bfloat16))
        self._stack.enter_context(sdpa_kernel(SDPBackend.MATH))
        self._stack.enter_context(explicit_attention())

    def __exit__(self, *exc: Any) -> None:
        self._stack.close()


def autocast_for(amp: str, device: torch.device) -> tuple[Any, bool]:
    """The autocast context and whether to scale the loss (fp16)."""
    if amp == "auto":
        amp = "bf16" if device.type == "cuda" and torch.cuda.is_bf16_supported() else "none"
    if amp == "none":
        return nullcontext(), False
    if amp == "bf16" and device.type == "cpu":
        return _CpuBf16(), False
    dtype = torch.bfloat16 if amp == "bf16" else torch.float16
    return torch.autocast(device.type, dtype=dtype), amp == "fp16"


def adamw_options(cfg: TrainConfig) -> dict[str, Any]:
    """``fused=True`` with ``train.fused_adamw`` (else PyTorch's default implementation)."""
    return {"fused": True} if cfg.fused_adamw else {}


def train_step(
    state: Any,
    net: nn.Module,
    batch: dict[str, Any],
    cfg: TrainConfig,
    step: int,
    rank: int = 0,
    marks: list[float] | None = None,
) -> tuple[torch.Tensor, dict[str, float], torch.Tensor]:
    """One optimiser step of ``state`` on ``batch`` (already on the device): loss, metrics, gradient norm.

    The step's randomness (dropout, the CVAE's noise) is seeded by ``(seed, step, rank)``, so a
    run resumes exactly. ``marks``, when given, gets the ``time.perf_counter()`` after the
    forward pass, the backward pass, the clipping and the optimiser (``beast bench-train``).
    """
    model, optimizer, scaler = state.model, state.optimizer, state.scaler
    net.train()
    torch.manual_seed(int(np.random.default_rng([cfg.seed, step, rank]).integers(2**62)))
    factor = lr_factor(step, cfg)
    for group in optimizer.param_groups:
        group["lr"] = group["base_lr"] * factor
    with state.autocast:
        loss, info = net(batch)
    if marks is not None:
        marks.append(time.perf_counter())
    optimizer.zero_grad(set_to_none=True)
    scaler.scale(loss).backward()
    if marks is not None:
        marks.append(time.perf_counter())
    scaler.unscale_(optimizer)
    grad_norm = torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip if cfg.grad_clip > 0 else math.inf)
    if marks is not None:
        marks.append(time.perf_counter())
    scaler.step(optimizer)
    scaler.update()
    if state.ema is not None:
        state.ema.update_parameters(model)
    if marks is not None:
        marks.append(time.perf_counter())
    return loss, info, grad_norm
