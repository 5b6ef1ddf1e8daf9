"""Per-dimension standardisation whose statistics travel with the weights."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

__all__ = ["Standardizer"]

# ACT clips the standard deviations it divides by.
MIN_STD = 1e-2


class Standardizer(nn.Module):
    """(x - mean) / std per dimension; the statistics are buffers, so they are saved with the weights."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def set_stats(self, mean: np.ndarray, std: np.ndarray) -> None:
        self.mean.copy_(torch.as_tensor(mean, dtype=self.mean.dtype))
        self.std.copy_(torch.as_tensor(np.maximum(std, MIN_STD), dtype=self.std.dtype))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std

    def inverse(self, y: torch.Tensor) -> torch.Tensor:
        return y * self.std + self.mean
