"""Per-DoF affine normalisation fitted from data quantiles (paper §4.1)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beast._arrays import Array, ConstantCache

__all__ = ["RangeNormalizer"]

# Dimensions whose fitted range is below this are treated as constant: they map to 0
# instead of being divided by almost zero.
RANGE_EPS = 1e-8


@dataclass(eq=False)
class RangeNormalizer:
    """Maps per-DoF ``[low, high]`` affinely onto ``[-1, 1]``.

    Parameters
    ----------
    low, high : ndarray, shape (D,)
        Raw values (action units) that map to -1 and +1.

    Notes
    -----
    Dimensions with ``high - low < 1e-8`` keep scale 1 around their centre, so a constant
    signal maps to 0 and back exactly. ``unnormalize(normalize(x)) == x`` up to rounding.

    Examples
    --------
    >>> norm = RangeNormalizer.fit(np.array([[0.0, 5.0], [2.0, 5.0], [4.0, 5.0]]), 0.0, 1.0)
    >>> norm.normalize(np.array([[2.0, 5.0], [4.0, 5.0]]))
    array([[0., 0.],
           [1., 0.]])
    """

    low: NDArray[np.float64]
    high: NDArray[np.float64]
    _cache: ConstantCache = field(default_factory=ConstantCache, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.low = np.asarray(self.low, dtype=np.float64).reshape(-1)
        self.high = np.asarray(self.high, dtype=np.float64).reshape(-1)
        if self.low.shape != self.high.shape:
            raise ValueError(f"`low` and `high` expected equal shapes, got {self.low.shape} and {self.high.shape}")
        if not (np.isfinite(self.low).all() and np.isfinite(self.high).all()):
            raise ValueError("`low` and `high` expected finite values")
        if (self.high < self.low).any():
            d = int(np.argmax(self.high < self.low))
            raise ValueError(f"`high` expected >= `low`, got {self.high[d]} < {self.low[d]} at dim {d}")
        half = (self.high - self.low) / 2
        self._center = (self.high + self.low) / 2
        self._half = np.where(half < RANGE_EPS / 2, 1.0, half)

    @classmethod
    def fit(
        cls, samples: ArrayLike, low_quantile: ArrayLike = 0.01, high_quantile: ArrayLike = 0.99
    ) -> RangeNormalizer:
        """Fit per-dimension quantile bounds.

        Parameters
        ----------
        samples : array_like, shape (S, D)
            Raw values, one row per sample.
        low_quantile, high_quantile : float or array_like of shape (D,)
            Quantiles in [0, 1] that map to -1 and +1; per-dimension values are allowed
            (the tokenizer uses 0 and 1, i.e. min and max, for gripper dimensions).
        """
        samples = np.asarray(samples, dtype=np.float64)
        if samples.ndim != 2 or samples.shape[0] == 0:
            raise ValueError(f"`samples` expected shape (S, D) with S >= 1, got {samples.shape}")
        dims = samples.shape[1]
        lo_q = np.broadcast_to(np.asarray(low_quantile, dtype=np.float64), (dims,))
        hi_q = np.broadcast_to(np.asarray(high_quantile, dtype=np.float64), (dims,))
        levels = np.unique(np.concatenate([lo_q, hi_q]))
        if levels.min() < 0 or levels.max() > 1:
            raise ValueError(f"quantiles expected in [0, 1], got min {levels.min()}, max {levels.max()}")
        table = np.quantile(samples, levels, axis=0)  # (L, D)
        cols = np.arange(dims)
        return cls(table[np.searchsorted(levels, lo_q), cols], table[np.searchsorted(levels, hi_q), cols])

    @property
    def scale(self) -> NDArray[np.float64]:
        """Raw units per normalised unit, shape (D,)."""
        return self._half

    def _constants(self, like: Array, dims: list[int] | None) -> tuple[Array, Array]:
        key = None if dims is None else tuple(dims)
        sel = slice(None) if dims is None else dims
        center = self._cache.get(("center", key), like, lambda: self._center[sel])
        half = self._cache.get(("half", key), like, lambda: self._half[sel])
        return center, half

    def scale_like(self, like: Array, dims: list[int] | None = None) -> Array:
        """:attr:`scale` (of ``dims`` only, if given) in the backend, device and dtype of ``like``."""
        return self._constants(like, dims)[1]

    def normalize(self, x: Array, dims: list[int] | None = None) -> Array:
        """Raw ``(..., D)`` to normalised ``(..., D)``; same backend, device and dtype.

        With ``dims``, ``x`` holds only those DoFs: shape ``(..., len(dims))``.
        """
        center, half = self._constants(x, dims)
        return (x - center) / half

    def unnormalize(self, y: Array, dims: list[int] | None = None) -> Array:
        """Normalised ``(..., D)`` to raw ``(..., D)``; ``dims`` as in :meth:`normalize`."""
        center, half = self._constants(y, dims)
        return y * half + center

    def to_dict(self) -> dict[str, Any]:
        return {"low": self.low.tolist(), "high": self.high.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, Any], action_dim: int | None = None) -> RangeNormalizer:
        """Inverse of :meth:`to_dict`; with ``action_dim``, also check the number of DoFs."""
        try:
            low, high = np.asarray(data["low"]), np.asarray(data["high"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"normalizer statistics are corrupt: {exc!r}") from None
        if low.dtype.kind not in "iuf" or high.dtype.kind not in "iuf":
            raise TypeError(
                f"normalizer `low` and `high` expected lists of numbers, got dtypes {low.dtype}, {high.dtype}"
            )
        norm = cls(low.astype(np.float64), high.astype(np.float64))
        if action_dim is not None and norm.low.shape != (action_dim,):
            raise ValueError(f"normalizer statistics expected shape ({action_dim},), got {norm.low.shape}")
        return norm
