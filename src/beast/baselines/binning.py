"""Uniform per-step binning (OpenVLA, Kim et al. 2024) and its chunked form, Binning+AC.

Per DoF, the 1st and 99th percentiles of the fitted actions map to -1 and +1; ``[-1, 1]`` is
cut into ``vocab_size`` equal bins and every action value becomes the index of its bin.
Values outside ``[-1, 1]`` (by construction about 2% of the fitted data) go to the first or last
bin, as in OpenVLA. Decoding returns bin centres. With ``seq_len = 1`` this is OpenVLA's
single-step tokenizer; with a chunk it is "Binning+AC": ``T * D`` tokens, token ``t * D + d``
for step ``t`` and DoF ``d``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from beast import _arrays as xp
from beast._arrays import Array
from beast._base import TokenizerBase, VLMIdsMixin
from beast._config import ConfigMixin, bounded, check_quantiles
from beast.errors import NotFittedError
from beast.normalization import RangeNormalizer

__all__ = ["BinningConfig", "BinningTokenizer"]


@dataclass(frozen=True)
class BinningConfig(ConfigMixin):
    """Args:
    action_dim: DoF ``D`` per action.
    seq_len: Steps ``T`` per chunk; 1 for OpenVLA's single-step binning.
    vocab_size: Bins per DoF (256 in OpenVLA).
    normalize: Normalise with fitted quantiles; with False, actions must be in ``[-1, 1]``.
    low_quantile, high_quantile: Quantiles mapped to -1 and +1.
    """

    action_dim: int = bounded(ge=1)
    seq_len: int = bounded(1, ge=1)
    vocab_size: int = bounded(256, ge=2)
    normalize: bool = True
    low_quantile: float = 0.01
    high_quantile: float = 0.99

    def __post_init__(self) -> None:
        super().__post_init__()
        check_quantiles(self.low_quantile, self.high_quantile)


class BinningTokenizer(VLMIdsMixin, TokenizerBase):
    """Uniform binning of every action value: ``(..., T, D)`` to ``(..., T * D)`` tokens.

    Parameters
    ----------
    action_dim, seq_len, vocab_size
        See :class:`BinningConfig`; the same meaning as in :class:`beast.BeastTokenizer`.
    **options
        ``normalize``, ``low_quantile``, ``high_quantile``.

    Examples
    --------
    >>> import numpy as np
    >>> actions = np.random.default_rng(0).uniform(-2, 2, (100, 10, 3))
    >>> tok = BinningTokenizer(action_dim=3, seq_len=10).fit(actions)
    >>> tok.encode(actions[0]).shape
    (30,)
    """

    config_class = BinningConfig

    def __init__(self, action_dim: int, seq_len: int = 1, vocab_size: int = 256, **options: Any) -> None:
        self.config = BinningConfig(action_dim, seq_len, vocab_size, **options)
        self.normalizer: RangeNormalizer | None = None
        if not self.config.normalize:
            self.normalizer = RangeNormalizer(-np.ones(action_dim), np.ones(action_dim))
        self._is_fitted = False

    @property
    def fixed_num_tokens(self) -> int:
        """Tokens per chunk, ``T * D``."""
        return self.config.seq_len * self.config.action_dim

    num_tokens = fixed_num_tokens

    def __repr__(self) -> str:
        c = self.config
        return f"BinningTokenizer(action_dim={c.action_dim}, seq_len={c.seq_len}, vocab_size={c.vocab_size})"

    def _normalizer(self) -> RangeNormalizer:
        if self.normalizer is None:
            raise NotFittedError("this BinningTokenizer has no normalisation statistics: call fit() first")
        return self.normalizer

    def fit(self, actions: ArrayLike | Array) -> BinningTokenizer:
        """Fit the per-DoF quantiles on raw actions ``(B, T, D)`` or ``(S, D)``; returns ``self``."""
        c = self.config
        _, samples = xp.fit_input(actions, c.seq_len, c.action_dim)
        if c.normalize:
            self.normalizer = RangeNormalizer.fit(samples, c.low_quantile, c.high_quantile)
        self._is_fitted = True
        return self

    def encode(self, actions: ArrayLike | Array) -> Array:
        """Tokens of raw chunks.

        Parameters
        ----------
        actions : ndarray or Tensor, shape (..., T, D)

        Returns
        -------
        tokens : int64, shape (..., T * D), values in [0, vocab_size); same type and device
        """
        c = self.config
        x = xp.as_float_array(actions, "actions")
        batch = xp.check_trailing_shape(x, "actions", (c.seq_len, c.action_dim), "(batch..., seq_len, action_dim)")
        xp.check_finite(x, "actions")
        y = self._normalizer().normalize(x)
        bins = xp.quantize_(xp.affine_(y, c.vocab_size / 2, c.vocab_size / 2), 0, c.vocab_size - 1, floor=True)
        return bins.reshape(*batch, self.fixed_num_tokens)

    __call__ = encode

    def decode(self, tokens: ArrayLike | Array, *, dtype: Any = None) -> Array:
        """Bin centres, unnormalised: ``(..., T * D)`` ints to ``(..., T, D)`` raw actions.

        ``dtype`` defaults to float64 for NumPy and torch's default dtype for tensors.
        """
        c = self.config
        tokens = xp.check_int_tokens(tokens, "tokens", self.fixed_num_tokens, c.vocab_size)
        batch = tuple(tokens.shape[:-1])
        values = xp.as_float_like(tokens, dtype)
        centers = xp.affine_(values, 2.0 / c.vocab_size, 1.0 / c.vocab_size - 1.0)
        return self._normalizer().unnormalize(centers.reshape(*batch, c.seq_len, c.action_dim))

    def token_lengths(self, tokens: ArrayLike | Array) -> np.ndarray:
        """Tokens of each encoded chunk: ``T * D`` for every row of ``tokens`` (..., T * D)."""
        return np.full(np.shape(tokens)[:-1], self.fixed_num_tokens, dtype=np.int64)

    def _fitted_dict(self) -> dict[str, Any]:
        return {"normalizer": self.normalizer.to_dict()}

    @classmethod
    def _from_description(cls, data: dict[str, Any], folder: Path, **overrides: Any) -> BinningTokenizer:
        config = cls._config_from_description(data, overrides)
        self = cls(**config.to_dict())
        if data.get("fitted") is not None:
            try:
                stats = data["fitted"]["normalizer"]
            except (KeyError, TypeError) as exc:
                raise ValueError(f"fitted statistics are corrupt: missing {exc}") from None
            self.normalizer = RangeNormalizer.from_dict(stats, config.action_dim)
            self._is_fitted = True
        return self
