"""Streaming statistics of data seen block by block: count, mean, std, min and max per dimension."""

from __future__ import annotations

import numpy as np

__all__ = ["RunningMoments"]


class RunningMoments:
    """Min / max / mean / (population) std / count of (n, d) blocks added one after another.

    Mean and sum of squared deviations are merged pairwise (Chan, Golub and LeVeque), which stays
    accurate for data far from zero; nothing is kept but the running values.
    """

    def __init__(self) -> None:
        self.count = 0
        self.mean = self.m2 = self.low = self.high = None

    def add(self, x: np.ndarray) -> None:
        """Fold in the rows of ``x`` (n, d); empty blocks change nothing."""
        x = np.asarray(x, dtype=np.float64)
        if not len(x):
            return
        n, m = len(x), x.mean(0)
        d2 = ((x - m) ** 2).sum(0)
        if self.mean is None:
            self.count, self.mean, self.m2, self.low, self.high = n, m, d2, x.min(0), x.max(0)
            return
        delta, total = m - self.mean, self.count + n
        self.mean = self.mean + delta * (n / total)
        self.m2 = self.m2 + d2 + delta**2 * (self.count * n / total)
        self.count = total
        self.low, self.high = np.minimum(self.low, x.min(0)), np.maximum(self.high, x.max(0))

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(self.m2 / self.count)

    def as_dict(self, shape: tuple[int, ...] = (-1,)) -> dict[str, list]:
        """LeRobot's ``stats.json`` entry: lists reshaped to ``shape``, and the count."""

        def out(v: np.ndarray) -> list:
            return v.reshape(shape).tolist()

        return {"min": out(self.low), "max": out(self.high), "mean": out(self.mean), "std": out(self.std),
                "count": [int(self.count)]}  # fmt: skip
