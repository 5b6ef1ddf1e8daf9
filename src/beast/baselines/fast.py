"""FAST: frequency-space action tokenization (Pertsch et al. 2025), with safe decoding.

The algorithm is the published processor's: per DoF of the normalised chunk, an orthonormal
DCT-II along time (scipy); coefficients times ``scale`` rounded to integers; flattened
frequency-major (every DoF's k = 0 coefficient, then k = 1, ...); each integer mapped to a
symbol; a byte-pair encoding trained by :meth:`FastTokenizer.fit` with Hugging Face
``tokenizers`` (vocabulary 1024 by default). Tokens per chunk vary.

Where we depart from the published processor, and why
-----------------------------------------------------
* **Symbols.** The published code maps ``c - min_token`` to ``chr`` and runs a ByteLevel BPE:
  offsets of 128 and more become two UTF-8 bytes, so a token sequence can split a character
  and decode to U+FFFD, a coefficient of about 6553 / scale, silently; the GPT-2 regex
  pre-split also blocks merges across Unicode categories (more tokens per chunk: docs/baselines.md,
  measured by ``benchmarks/fast_presplit.py``). Here every
  integer in the fitted range is one character of Unicode's private-use plane 15 and the BPE
  sees the whole chunk as one word: no byte splitting, no pre-split.
* **Every in-range encoding decodes.** Every symbol of the fitted range is in the base
  vocabulary (the published one silently drops symbols unseen in ``fit``). Coefficients outside
  the fitted range are clipped to it, and :meth:`FastTokenizer.encode` can report them.
* **No silent zeros.** The published decode prints and returns an all-zero chunk when a token
  sequence does not give exactly ``T * D`` coefficients, which freezes a robot. Here decoding
  raises a ``ValueError`` naming the failing rows (``on_error="raise"``), or returns the
  chunks with those rows set to NaN plus a boolean mask of valid rows (``on_error="mask"``).
* **No hidden state.** ``seq_len`` and ``action_dim`` come from the config; nothing a call does
  changes a later call.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.fft
import torch
from numpy.typing import ArrayLike, NDArray

from beast import _arrays as xp
from beast._arrays import Array
from beast._base import TokenizerBase
from beast._config import ConfigMixin, bounded, check_quantiles
from beast._io import write_text_atomic
from beast.errors import NotFittedError
from beast.normalization import RangeNormalizer

__all__ = ["FastConfig", "FastTokenizer"]

BPE_NAME = "bpe_tokenizer.json"
# First code point of Unicode's supplementary private-use plane 15 (65534 code points): one
# character per integer coefficient, none with special meaning to any tokenizer stage.
SYMBOL_BASE = 0xF0000
# Up to this many chunks, decoding applies the inverse DCT as a matmul (less overhead than an FFT call).
_SMALL_BATCH = 32


@dataclass(frozen=True)
class FastConfig(ConfigMixin):
    """Args:
    action_dim: DoF ``D`` per action.
    seq_len: Steps ``T`` per chunk.
    vocab_size: Largest BPE vocabulary (1024 in the paper); the trained one may be smaller.
    scale: DCT coefficients are multiplied by this before rounding (10 in the paper).
    min_frequency: Least count of a pair to become a merge (2, as published).
    normalize: Normalise with fitted quantiles; with False, actions must be in ``[-1, 1]``.
    low_quantile, high_quantile: Quantiles mapped to -1 and +1.
    """

    action_dim: int = bounded(ge=1)
    seq_len: int = bounded(ge=1)
    vocab_size: int = bounded(1024, ge=2)
    scale: float = bounded(10.0, gt=0)
    min_frequency: int = bounded(2, ge=1)
    normalize: bool = True
    low_quantile: float = 0.01
    high_quantile: float = 0.99

    def __post_init__(self) -> None:
        super().__post_init__()
        check_quantiles(self.low_quantile, self.high_quantile)


class FastTokenizer(TokenizerBase):
    """DCT + BPE action tokenizer with variable-length output.

    ``encode`` returns one 1-D int64 array per chunk (a list for batched input);
    :meth:`pad` turns such a list into ``(ids, lengths)``. ``decode`` takes either form.

    Parameters
    ----------
    action_dim, seq_len, vocab_size
        As in :class:`beast.BeastTokenizer`; ``vocab_size`` is the BPE's upper bound.
    **options
        The other :class:`FastConfig` fields (``scale``, ``min_frequency``, ``normalize``, ...).

    Examples
    --------
    >>> import numpy as np
    >>> from beast.data import smooth_chunks
    >>> chunks = smooth_chunks(500, 20, 3)
    >>> tok = FastTokenizer(action_dim=3, seq_len=20, vocab_size=512).fit(chunks)
    >>> tokens = tok.encode(chunks[:4])
    >>> [len(t) < 60 for t in tokens]
    [True, True, True, True]
    >>> bool(np.abs(tok.decode(tokens) - chunks[:4]).max() < 0.1)
    True
    """

    config_class = FastConfig

    def __init__(self, action_dim: int, seq_len: int, vocab_size: int = 1024, **options: Any) -> None:
        self.config = FastConfig(action_dim, seq_len, vocab_size, **options)
        self._normalizer: RangeNormalizer | None = None
        self._bpe: Any = None
        self._min_token = self._max_token = 0
        self._is_fitted = False

    # ------------------------------------------------------------------ properties
    @property
    def vocab_size(self) -> int:
        """Ids are in ``[0, vocab_size)``: the trained vocabulary, or the configured bound before ``fit``."""
        return self._bpe.get_vocab_size() if self._bpe is not None else self.config.vocab_size

    @property
    def fixed_num_tokens(self) -> None:
        """FAST chunks have variable length: see :meth:`token_lengths`."""
        return None

    @property
    def normalizer(self) -> RangeNormalizer:
        self._check_fitted()
        return self._normalizer

    @property
    def coefficient_range(self) -> tuple[int, int]:
        """``(min, max)`` of the rounded, scaled coefficients seen by ``fit``: the symbol alphabet."""
        self._check_fitted()
        return self._min_token, self._max_token

    def __repr__(self) -> str:
        c = self.config
        return (
            f"FastTokenizer(action_dim={c.action_dim}, seq_len={c.seq_len}, vocab_size={self.vocab_size}, "
            f"scale={c.scale}, fitted={self.is_fitted})"
        )

    def _check_fitted(self) -> None:
        if not self._is_fitted:
            raise NotFittedError("this FastTokenizer has no BPE vocabulary: call fit() first")

    # ------------------------------------------------------------------ fitting
    def fit(self, actions: ArrayLike | Array) -> FastTokenizer:
        """Fit quantiles, the coefficient range and the BPE on raw actions, in place.

        Parameters
        ----------
        actions : shape (B, T, D) or (S, D)
            Chunks, or consecutive actions cut into every window of ``seq_len`` steps.

        Raises
        ------
        ValueError
            If the coefficient range needs more symbols than ``vocab_size`` allows.
        """
        from tokenizers import Tokenizer, models, trainers

        c = self.config
        x, samples = xp.fit_input(actions, c.seq_len, c.action_dim)
        if c.normalize:
            normalizer = RangeNormalizer.fit(samples, c.low_quantile, c.high_quantile)
        else:
            normalizer = RangeNormalizer(-np.ones(c.action_dim), np.ones(c.action_dim))
        coeffs = np.concatenate(
            [self._coefficients(normalizer.normalize(chunk)) for chunk in xp.iter_chunks(x, c.seq_len)]
        )
        low, high = int(coeffs.min()), int(coeffs.max())
        alphabet = high - low + 1
        if alphabet > c.vocab_size:
            raise ValueError(
                f"`vocab_size` expected >= {alphabet}, the number of distinct rounded coefficients in "
                f"[{low}, {high}] at scale {c.scale}, got {c.vocab_size}; raise vocab_size or lower scale"
            )
        bpe = Tokenizer(models.BPE())
        trainer = trainers.BpeTrainer(
            vocab_size=c.vocab_size,
            min_frequency=c.min_frequency,
            initial_alphabet=[chr(SYMBOL_BASE + i) for i in range(alphabet)],
            show_progress=False,
            special_tokens=[],
        )
        bpe.train_from_iterator(_to_strings(coeffs - low), trainer=trainer, length=len(coeffs))
        self._install(normalizer, low, high, bpe)
        return self

    def _install(self, normalizer: RangeNormalizer, low: int, high: int, bpe: Any) -> None:
        self._normalizer, self._min_token, self._max_token, self._bpe = normalizer, low, high, bpe
        # Symbols of every id, concatenated: the values of id i are flat[start[i] : start[i] + lengths[i]].
        vocab = bpe.get_vocab()
        size = bpe.get_vocab_size()
        pieces: list[NDArray] = [np.zeros(0, dtype=np.int64)] * size
        for token, i in vocab.items():
            pieces[i] = np.array([ord(ch) - SYMBOL_BASE + low for ch in token], dtype=np.int64)
        self._symbol_lengths = np.array([len(p) for p in pieces], dtype=np.int64)
        self._symbol_start = np.concatenate([[0], np.cumsum(self._symbol_lengths)[:-1]]).astype(np.int64)
        self._symbol_flat = np.concatenate(pieces) if pieces else np.zeros(0, dtype=np.int64)
        self._is_fitted = True

    def _idct_matrix(self) -> NDArray[np.float64]:
        """The (T, T) matrix of the orthonormal inverse DCT-II: ``idct(c, axis=0) == M @ c`` to rounding."""
        if getattr(self, "_idct", None) is None or self._idct.shape[0] != self.config.seq_len:
            self._idct = scipy.fft.idct(np.eye(self.config.seq_len), type=2, norm="ortho", axis=0)
        return self._idct

    def _coefficients(self, normalized: NDArray) -> NDArray[np.int64]:
        """Rounded scaled DCT coefficients (B, T * D), frequency-major, of normalised chunks (B, T, D)."""
        dct = scipy.fft.dct(normalized, type=2, norm="ortho", axis=1)
        c = self.config
        return np.rint(dct * c.scale).astype(np.int64).reshape(len(normalized), c.seq_len * c.action_dim)

    # ------------------------------------------------------------------ encoding
    def encode(self, actions: ArrayLike | Array, *, return_clipped: bool = False) -> Any:
        """Tokenize raw chunks into variable-length id sequences.

        Parameters
        ----------
        actions : ndarray or Tensor, shape (B, T, D) or (T, D)
        return_clipped : bool
            Also return, per chunk, how many coefficients fell outside the fitted range and were
            clipped to it (0 for data like the fitted data).

        Returns
        -------
        tokens : list of B int64 arrays of shape (L_b,), or one (L,) array for a (T, D) input;
            tensors on the input's device for tensor input. With ``return_clipped``, a tuple
            ``(tokens, clipped)`` with ``clipped`` an int64 array of shape (B,) (or an int).
        """
        self._check_fitted()
        c = self.config
        x = xp.as_float_array(actions, "actions")
        batch = xp.check_trailing_shape(x, "actions", (c.seq_len, c.action_dim), "(B, seq_len, action_dim)")
        if len(batch) > 1:
            shapes = f"(B, {c.seq_len}, {c.action_dim}) or ({c.seq_len}, {c.action_dim})"
            raise ValueError(f"`actions` expected shape {shapes}, got {tuple(x.shape)}")
        xp.check_finite(x, "actions")
        chunks = xp.to_numpy64(x).reshape(-1, c.seq_len, c.action_dim)
        coeffs = self._coefficients(self._normalizer.normalize(chunks))
        clipped = ((coeffs < self._min_token) | (coeffs > self._max_token)).sum(1)
        coeffs = np.clip(coeffs, self._min_token, self._max_token) - self._min_token
        encodings = self._bpe.encode_batch(_to_strings(coeffs), add_special_tokens=False)
        tokens = [np.asarray(e.ids, dtype=np.int64) for e in encodings]
        if xp.is_tensor(x):
            tokens = [torch.from_numpy(t).to(x.device) for t in tokens]
        if not batch:
            return (tokens[0], int(clipped[0])) if return_clipped else tokens[0]
        return (tokens, clipped) if return_clipped else tokens

    __call__ = encode

    def token_lengths(self, tokens: Any) -> np.ndarray:
        """Number of tokens of each encoded chunk, int64 (B,); a single sequence gives shape ()."""
        if _is_single(tokens):
            return np.asarray(len(tokens), dtype=np.int64)
        return np.array([len(t) for t in tokens], dtype=np.int64)

    @staticmethod
    def pad(tokens: Sequence[Any], pad_id: int = -1) -> tuple[np.ndarray, np.ndarray]:
        """``(ids, lengths)``: the sequences right-padded with ``pad_id`` to (B, max length), and (B,)."""
        lengths = np.array([len(t) for t in tokens], dtype=np.int64)
        ids = np.full((len(tokens), int(lengths.max(initial=0))), pad_id, dtype=np.int64)
        for row, t in enumerate(tokens):
            ids[row, : len(t)] = xp.to_numpy64(t).astype(np.int64) if xp.is_tensor(t) else np.asarray(t)
        return ids, lengths

    # ------------------------------------------------------------------ decoding
    def decode(
        self,
        tokens: Any,
        *,
        lengths: ArrayLike | None = None,
        on_error: str = "raise",
        dtype: Any = None,
    ) -> Any:
        """Raw action chunks from id sequences.

        A sequence is invalid when it holds an id outside ``[0, vocab_size)`` or its symbols do
        not add up to exactly ``T * D`` coefficients (model output can do both).

        Parameters
        ----------
        tokens : list of 1-D int arrays (or tensors), one 1-D array, or a 2-D array (B, L)
            A 2-D array is B sequences, cut to ``lengths`` when given.
        lengths : array_like of int, shape (B,), optional
            Valid length of each row of a 2-D ``tokens`` (as from :meth:`pad`).
        on_error : {"raise", "mask"}
            ``"raise"``: a ``ValueError`` naming the invalid rows and why. ``"mask"``: return
            ``(actions, valid)``, invalid rows filled with NaN (never zeros, which would look
            like a real action).
        dtype : optional
            Float dtype of the result (default float64, or torch's default for tensors).

        Returns
        -------
        actions : shape (B, T, D), or (T, D) for one sequence; a tensor if the tokens were.
        valid : bool ndarray of shape (B,) (or a bool), only with ``on_error="mask"``.
        """
        self._check_fitted()
        if on_error not in ("raise", "mask"):
            raise ValueError(f"`on_error` expected 'raise' or 'mask', got {on_error!r}")
        c = self.config
        single = _is_single(tokens)
        rows, device = _as_rows(tokens, lengths)
        length = c.seq_len * c.action_dim
        flat = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
        counts = np.array([len(r) for r in rows], dtype=np.int64)
        row_of = np.repeat(np.arange(len(rows)), counts)
        in_vocab = (flat >= 0) & (flat < self.vocab_size)
        bad_id = np.bincount(row_of, weights=~in_vocab, minlength=len(rows)) > 0
        safe = np.where(in_vocab, flat, 0)
        sizes = np.where(in_vocab, self._symbol_lengths[safe], 0)
        num_coeffs = np.bincount(row_of, weights=sizes, minlength=len(rows)).astype(np.int64)
        valid = ~bad_id & (num_coeffs == length)
        if on_error == "raise" and not valid.all():
            raise ValueError(f"`tokens` could not be decoded: {_describe_failures(bad_id, num_coeffs, valid, length)}")
        # Concatenate the symbols of every token of the valid rows, in order.
        keep = valid[row_of]
        ids = safe[keep]
        lens = self._symbol_lengths[ids]
        ends = np.cumsum(lens)
        # Index of every output symbol in the concatenated table: each id's start, then consecutive.
        first = np.repeat(self._symbol_start[ids] - (ends - lens), lens)
        symbols = self._symbol_flat[first + np.arange(int(ends[-1]) if len(ends) else 0)]
        coeffs = symbols.reshape(-1, c.seq_len, c.action_dim) / c.scale  # (V, T, D) frequency-major
        if len(coeffs) <= _SMALL_BATCH:  # a few chunks: one small matmul with the orthonormal DCT-III matrix
            chunks = self._normalizer.unnormalize(self._idct_matrix() @ coeffs)
        else:
            chunks = self._normalizer.unnormalize(scipy.fft.idct(coeffs, type=2, norm="ortho", axis=1))
        if valid.all():
            actions = chunks
        else:
            actions = np.full((len(rows), c.seq_len, c.action_dim), np.nan)
            actions[valid] = chunks
        if device is not None:
            out: Any = torch.as_tensor(actions, dtype=dtype or torch.get_default_dtype(), device=device)
        else:
            out = actions.astype(dtype or np.float64)
        if single:
            out, valid = out[0], bool(valid[0])
        return (out, valid) if on_error == "mask" else out

    # ------------------------------------------------------------------ persistence
    def _fitted_dict(self) -> dict[str, Any]:
        return {
            "normalizer": self._normalizer.to_dict(),
            "min_token": self._min_token,
            "max_token": self._max_token,
            "bpe_file": BPE_NAME,
        }

    def _save_files(self, directory: Path) -> None:
        if self._is_fitted:
            write_text_atomic(directory / BPE_NAME, self._bpe.to_str(pretty=True) + "\n")
            if not self.config.normalize:  # what FAST's processor takes: AutoProcessor loads the folder too
                from beast.hub import write_processor_files

                write_processor_files(directory, "FastProcessor")

    @classmethod
    def _from_description(cls, data: dict[str, Any], folder: Path, **overrides: Any) -> FastTokenizer:
        from tokenizers import Tokenizer

        config = cls._config_from_description(data, overrides)
        self = cls(**config.to_dict())
        fitted = data.get("fitted")
        if fitted is not None:
            try:
                normalizer = RangeNormalizer.from_dict(fitted["normalizer"], config.action_dim)
                low, high = fitted["min_token"], fitted["max_token"]
                bpe = Tokenizer.from_str((folder / fitted["bpe_file"]).read_text())
            except Exception as exc:  # missing keys, unreadable file, or a BPE that tokenizers rejects
                raise ValueError(f"fitted statistics or BPE file in {folder} are missing or corrupt: {exc}") from None
            for name, value in (("min_token", low), ("max_token", high)):
                if isinstance(value, bool) or not isinstance(value, int):
                    raise TypeError(f"`fitted.{name}` expected an int, got {type(value).__name__} {value!r}")
            if not 0 <= high - low < 0xFFFE:
                raise ValueError(
                    f"`fitted.min_token`, `fitted.max_token` expected min <= max within {0xFFFE} symbols, "
                    f"got {low}, {high}"
                )
            self._install(normalizer, low, high, bpe)
        return self


def _to_strings(offsets: NDArray[np.int64]) -> list[str]:
    """One string per row of non-negative symbol offsets (B, L), built in one decode."""
    if offsets.size == 0:
        return [""] * len(offsets)
    text = (offsets + SYMBOL_BASE).astype("<u4").tobytes().decode("utf-32-le")
    width = offsets.shape[1]
    return [text[i * width : (i + 1) * width] for i in range(len(offsets))]


def _is_single(tokens: Any) -> bool:
    """A single 1-D sequence (array or tensor), as opposed to a batch."""
    return (isinstance(tokens, np.ndarray) or xp.is_tensor(tokens)) and tokens.ndim == 1


def _as_rows(tokens: Any, lengths: ArrayLike | None) -> tuple[list[NDArray[np.int64]], Any]:
    """Integer rows from any accepted token form, and the torch device if they were tensors."""
    device = None
    if _is_single(tokens):
        tokens = [tokens]
    elif isinstance(tokens, np.ndarray) or xp.is_tensor(tokens):
        if tokens.ndim != 2:
            raise ValueError(f"`tokens` expected a 1-D sequence or a 2-D (B, L) array, got shape {tuple(tokens.shape)}")
        if lengths is not None:
            lengths = np.asarray(lengths)
            if lengths.shape != (tokens.shape[0],) or (lengths < 0).any() or (lengths > tokens.shape[1]).any():
                raise ValueError(
                    f"`lengths` expected shape ({tokens.shape[0]},) with values in [0, {tokens.shape[1]}], "
                    f"got shape {lengths.shape}"
                )
            tokens = [row[: int(n)] for row, n in zip(tokens, lengths, strict=True)]
    elif lengths is not None:
        raise ValueError("`lengths` only applies to a 2-D array of padded ids")
    rows = []
    for i, row in enumerate(tokens):
        if xp.is_tensor(row):
            device = row.device
            if row.dtype.is_floating_point or row.dtype == torch.bool:
                raise TypeError(f"`tokens` expected integer ids, got dtype {row.dtype} (row {i})")
            row = row.detach().cpu().numpy()
        row = np.asarray(row)
        if row.ndim != 1 or (row.size and row.dtype.kind not in "iu"):
            raise TypeError(
                f"`tokens` expected 1-D integer sequences, got dtype {row.dtype}, shape {row.shape} (row {i})"
            )
        rows.append(row.astype(np.int64))
    return rows, device


def _describe_failures(bad_id: NDArray, num_coeffs: NDArray, valid: NDArray, length: int) -> str:
    failed = np.flatnonzero(~valid)
    parts = [
        f"row {r}: "
        + ("id outside the vocabulary" if bad_id[r] else f"{num_coeffs[r]} coefficients, expected {length}")
        for r in failed[:5]
    ]
    more = f" and {len(failed) - 5} more" if len(failed) > 5 else ""
    return f"{len(failed)} of {len(valid)} rows invalid ({'; '.join(parts)}{more})"
