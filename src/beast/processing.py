"""BEAST behind FAST's processor interface, loadable with ``transformers.AutoProcessor`` (``trust_remote_code``).

VLA code that loads FAST does::

    tok = AutoProcessor.from_pretrained(path, trust_remote_code=True)
    tokens = tok(action_chunk)                                  # a list of token lists
    actions = tok.decode(tokens, time_horizon=H, action_dim=D)  # (B, H, D)
    tok = tok.fit(action_data)                                  # a new processor, fitted

:class:`BeastProcessor` answers the same calls with BEAST tokens: every chunk gives exactly
``N·D`` tokens; ``decode`` never raises on model output (wrong lengths are padded or cut, ids
outside the vocabulary clipped, and ``return_valid=True`` says which rows needed that); fitting
returns a new processor whose statistics are frozen, so data-loader workers encode alike. What
only BEAST has stays available: continuation from the last executed action (``init_action``),
decoding at any rate and duration (``time_horizon``, ``times``, ``duration``, ``derivative``),
and continuous tokens.

``save_pretrained(dir)`` writes the tokenizer's ``tokenizer_config.json``, a
``processor_config.json`` whose ``auto_map`` points ``AutoProcessor`` at ``processing_beast.py``,
and that module: a few lines that import this class from the installed package (and say
``pip install beast-tokenizer`` when it is missing), so the math has one implementation.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from beast._arrays import check_finite_as as _check_finite
from beast._arrays import optional_int as _optional_int
from beast._arrays import to_float64_numpy as _to_numpy
from beast._arrays import token_rows
from beast.baselines.fast import SYMBOL_BASE, FastTokenizer
from beast.hub import PROCESSOR_CONFIG, REMOTE_MODULE
from beast.tokenizer import BeastTokenizer

__all__ = ["PROCESSOR_CONFIG", "REMOTE_MODULE", "BeastProcessor", "FastProcessor", "token_rows"]


class _class_or_instance:
    """A method that receives the class when called on it and the instance when called on one."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.fn = fn
        functools.update_wrapper(self, fn)

    def __get__(self, obj: Any, cls: type) -> Callable[..., Any]:
        return functools.partial(self.fn, cls if obj is None else obj)


class _Processor:
    """What both processors share: a fitted tokenizer behind FAST's persistence and shape calls."""

    tokenizer_class: type = BeastTokenizer

    def __init__(self, tokenizer: Any) -> None:
        name = self.tokenizer_class.__name__
        if not isinstance(tokenizer, self.tokenizer_class):
            raise TypeError(f"`tokenizer` expected a {name}, got {type(tokenizer).__name__}")
        if not tokenizer.is_fitted:
            raise ValueError(f"`tokenizer` expected a fitted {name} ({type(self).__name__}.fit fits one)")
        self.tokenizer = tokenizer

    @property
    def vocab_size(self) -> int:
        return self.tokenizer.vocab_size

    @property
    def time_horizon(self) -> int:
        return self.tokenizer.config.seq_len

    @property
    def action_dim(self) -> int:
        return self.tokenizer.config.action_dim

    def _chunks(self, action_chunk: Any) -> np.ndarray:
        """(B, H, D) float64 from one chunk (H, D) or a batch, NumPy, torch or nested lists; checked by name."""
        x = _to_numpy(action_chunk, "action_chunk")
        if x.ndim == 2:
            x = x[None]
        want = (self.time_horizon, self.action_dim)
        if x.ndim != 3 or x.shape[1:] != want:
            raise ValueError(f"`action_chunk` expected shape {want} or (B, {want[0]}, {want[1]}), got {x.shape}")
        _check_finite(x, "action_chunk")
        return x

    def save_pretrained(self, save_directory: str | os.PathLike, **kwargs: Any) -> list[str]:
        """Write what ``AutoProcessor.from_pretrained(dir, trust_remote_code=True)`` needs; return the files."""
        directory = Path(save_directory)
        self.tokenizer.save_pretrained(directory)  # a fitted tokenizer writes the processor files itself
        names = ("tokenizer_config.json", "bpe_tokenizer.json", PROCESSOR_CONFIG, REMOTE_MODULE)
        return [str(directory / n) for n in names if (directory / n).is_file()]

    @classmethod
    def from_pretrained(cls, pretrained_model_name_or_path: str | os.PathLike, **kwargs: Any) -> Any:
        """What :meth:`save_pretrained` wrote: a folder or a Hub repo id (transformers' keyword arguments too)."""
        from beast.hub import resolve_folder

        hub = {k: kwargs[k] for k in ("revision", "cache_dir", "token") if k in kwargs}
        folder = resolve_folder(pretrained_model_name_or_path, **hub)
        if not folder.is_dir():
            raise ValueError(
                f"`pretrained_model_name_or_path` expected a folder written by save_pretrained, got {folder}"
            )
        return cls(cls.tokenizer_class.from_pretrained(folder))

    @classmethod
    def register_for_auto_class(cls, auto_class: str = "AutoProcessor") -> None:
        """What ``AutoProcessor`` calls on a remote-code class; the auto map is in ``processor_config.json``."""


class BeastProcessor(_Processor):
    """A fitted :class:`~beast.BeastTokenizer` with FAST's processor interface.

    Parameters
    ----------
    tokenizer : BeastTokenizer
        Fitted; its statistics are never updated by calls.

    Attributes
    ----------
    vocab_size : int
        Token values ``0 .. vocab_size - 1``.
    time_horizon : int
        T, the chunk's steps.
    action_dim : int
        D.
    num_tokens : int
        ``N·D``, the tokens of every chunk.
    """

    @property
    def num_tokens(self) -> int:
        return self.tokenizer.num_tokens

    def __repr__(self) -> str:
        c = self.tokenizer.config
        return (
            f"BeastProcessor(time_horizon={c.seq_len}, action_dim={c.action_dim}, num_basis={c.num_basis}, "
            f"vocab_size={c.vocab_size}, gripper_dims={tuple(c.gripper_dims)})"
        )

    # ------------------------------------------------------------------ FAST's calls
    def __call__(self, action_chunk: Any, *, init_action: Any = None) -> list[list[int]]:
        """Tokens of one chunk (H, D) or a batch (B, H, D), NumPy, torch or nested lists: a list of B token lists.

        Each list has :attr:`num_tokens` ints in ``[0, vocab_size)``. ``init_action`` (D,) or
        (B, D): the last executed action, where the first control point is fixed (BEAST only).
        """
        init = None if init_action is None else _to_numpy(init_action, "init_action")
        return self.tokenizer.encode(self._chunks(action_chunk), init_action=init).tolist()

    def decode(
        self,
        tokens: Any,
        *,
        time_horizon: int | None = None,
        action_dim: int | None = None,
        init_action: Any = None,
        times: Any = None,
        duration: float | None = None,
        derivative: int = 0,
        return_valid: bool = False,
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Actions (B, H, D) float64 from token lists (B of them, or one list), whatever a model produced.

        A row with fewer than :attr:`num_tokens` ids is padded with the middle bin, a longer one
        cut; ids outside ``[0, vocab_size)`` are clipped and non-integers rounded. Such rows still
        decode (never an exception on model output) and are marked ``False`` in the validity mask
        (``return_valid=True``: ``(actions, valid)``).

        Parameters
        ----------
        tokens : list of int lists, array or tensor (B, L) or (L,)
        time_horizon : int, optional
            Steps to decode over the chunk's span (default T): another number resamples the same
            spline, ``H`` points at ``u = t / H``.
        action_dim : int, optional
            Checked against D (FAST's signature).
        init_action : (D,) or (B, D), optional
            The last executed action: overrides the first control point (BEAST only).
        times, duration, derivative
            As :meth:`BeastTokenizer.decode`; ``times`` overrides ``time_horizon``.
        """
        action_dim = _optional_int(action_dim, "action_dim")
        time_horizon = _optional_int(time_horizon, "time_horizon")
        if action_dim is not None and action_dim != self.action_dim:
            raise ValueError(f"`action_dim` expected {self.action_dim} (this processor's D), got {action_dim}")
        rows, valid = self._repair(tokens)
        if times is None and time_horizon is not None and time_horizon != self.time_horizon:
            times = np.arange(1, time_horizon + 1) / time_horizon
        init = None if init_action is None else _to_numpy(init_action, "init_action")
        actions = self.tokenizer.decode(rows, init, times=times, duration=duration, derivative=derivative)
        return (actions, valid) if return_valid else actions

    def _repair(self, tokens: Any) -> tuple[np.ndarray, np.ndarray]:
        """(B, N·D) int64 tokens that decode, and which rows came so (True) or were repaired (False)."""
        rows = token_rows(tokens)
        L, middle = self.num_tokens, self.vocab_size // 2
        out = np.full((len(rows), L), middle, dtype=np.int64)
        valid = np.ones(len(rows), dtype=bool)
        for i, values in enumerate(rows):
            if values is None:  # not numbers: decoded as the middle bin
                valid[i] = False
                continue
            finite = np.isfinite(values)
            ints = np.rint(np.where(finite, values, middle))
            clipped = np.clip(ints, 0, self.vocab_size - 1).astype(np.int64)
            n = min(len(clipped), L)
            out[i, :n] = clipped[:n]
            valid[i] = len(values) == L and bool(finite.all()) and np.array_equal(clipped, values)
        return out, valid

    @_class_or_instance
    def fit(
        self_or_cls: Any,
        action_data: Any,
        *,
        time_horizon: int | None = None,
        action_dim: int | None = None,
        num_basis: int | None = None,
        degree: int | None = None,
        gripper_dims: Sequence[int] | None = None,
        vocab_size: int | None = None,
    ) -> BeastProcessor:
        """A new processor fitted on chunks (B, T, D), or on consecutive actions (S, D) with ``time_horizon``.

        Called on the class, the defaults are BEAST's (N = 10, degree 4, 256 bins); called on a
        processor, its settings, with the given ones replaced. The processor it is called on is
        left as it was.
        """
        base, x, T, D = _fit_input(self_or_cls, BeastProcessor, action_data, time_horizon, action_dim)
        defaults = {"num_basis": 10, "degree": 4, "gripper_dims": (), "vocab_size": 256}
        if base is not None:
            defaults = {k: getattr(base, k) for k in defaults}
        given = {"num_basis": num_basis, "degree": degree, "gripper_dims": gripper_dims, "vocab_size": vocab_size}
        settings = {**defaults, **{k: v for k, v in given.items() if v is not None}}
        settings["num_basis"] = min(settings["num_basis"], T)
        return BeastProcessor(BeastTokenizer(D, T, **settings).fit(x))

    # ------------------------------------------------------------------ what only BEAST has
    def encode_continuous(self, action_chunk: Any, *, init_action: Any = None) -> np.ndarray:
        """Continuous tokens (B, N, D), normalised units (see :meth:`BeastTokenizer.encode_continuous`)."""
        x = _to_numpy(action_chunk, "action_chunk")
        init = None if init_action is None else _to_numpy(init_action, "init_action")
        return self.tokenizer.encode_continuous(x[None] if x.ndim == 2 else x, init_action=init)

    def decode_continuous(self, control_points: Any, **kwargs: Any) -> np.ndarray:
        """Actions from continuous tokens (see :meth:`BeastTokenizer.decode_continuous`)."""
        return self.tokenizer.decode_continuous(_to_numpy(control_points, "control_points"), **kwargs)

    # ------------------------------------------------------------------ persistence
    def push_to_hub(self, repo_id: str, **kwargs: Any) -> str:
        """Upload the processor (and a model card) to the Hub; see :meth:`BeastTokenizer.push_to_hub`."""
        return self.tokenizer.push_to_hub(repo_id, **kwargs)


def _fit_input(
    self_or_cls: Any, cls: type, action_data: Any, time_horizon: Any, action_dim: Any
) -> tuple[Any, np.ndarray, int, int]:
    """(config of the processor fit is called on or None, data, T, D) for ``fit``, checked by the argument names."""
    base = self_or_cls.tokenizer.config if isinstance(self_or_cls, cls) else None
    time_horizon = _optional_int(time_horizon, "time_horizon")
    action_dim = _optional_int(action_dim, "action_dim")
    x = _to_numpy(action_data, "action_data")
    if x.ndim not in (2, 3) or x.shape[-1] == 0 or x.shape[0] == 0 or (x.ndim == 3 and x.shape[1] == 0):
        raise ValueError(f"`action_data` expected chunks (B, T, D) or consecutive actions (S, D), B, T, S, D >= 1, "
                         f"got shape {x.shape}")  # fmt: skip
    _check_finite(x, "action_data")
    if x.ndim == 3 and time_horizon is not None and time_horizon != x.shape[1]:
        raise ValueError(f"`time_horizon` {time_horizon} does not apply to chunks of {x.shape[1]} steps "
                         f"(action_data {x.shape}): leave it out, or pass consecutive actions (S, D)")  # fmt: skip
    T = time_horizon or (x.shape[1] if x.ndim == 3 else None) or (base.seq_len if base else None)
    if T is None:
        raise ValueError("`time_horizon` is required to fit on consecutive actions (S, D)")
    if x.ndim == 2 and x.shape[0] < T:
        raise ValueError(f"`action_data` expected at least time_horizon = {T} consecutive actions, got {x.shape[0]}")
    D = action_dim or x.shape[-1]
    if D != x.shape[-1]:
        raise ValueError(f"`action_dim` expected {x.shape[-1]} (the data's last axis), got {D}")
    return base, x, T, D


class FastProcessor(_Processor):
    """The FAST baseline (a fitted :class:`~beast.baselines.FastTokenizer`, no normalisation) as FAST's processor.

    For the same-backbone comparison in code written for the published FAST processor: besides
    the calls (``__call__``, ``decode(tokens, time_horizon=, action_dim=)``, ``fit``,
    ``save_pretrained``, ``AutoProcessor``), it has the attributes code that reads FAST's
    internals uses (LeRobot's pi0-FAST decodes with them): ``bpe_tokenizer`` (a
    ``PreTrainedTokenizerFast`` whose ``decode`` gives one character per DCT coefficient),
    ``min_token`` (``ord(character) + min_token`` is the rounded coefficient) and ``scale``.
    Like FAST it takes actions already normalised (LeRobot standardises them before), so the
    tokenizer must have ``normalize=False``.
    """

    tokenizer_class = FastTokenizer

    def __init__(self, tokenizer: FastTokenizer) -> None:
        super().__init__(tokenizer)
        if tokenizer.config.normalize:
            raise ValueError(
                "`tokenizer` expected normalize=False: FAST's processor takes normalised actions "
                "(FastProcessor.fit builds one that way)"
            )
        self._bpe_fast: Any = None

    @property
    def scale(self) -> float:
        return self.tokenizer.config.scale

    @property
    def min_token(self) -> int:
        """``ord(c) + min_token`` of a character ``c`` of :attr:`bpe_tokenizer` is its rounded coefficient."""
        return self.tokenizer.coefficient_range[0] - SYMBOL_BASE

    @property
    def bpe_tokenizer(self) -> Any:
        """The BPE as a ``transformers.PreTrainedTokenizerFast``: ``decode(ids)`` joins the ids' characters."""
        if self._bpe_fast is None:
            from tokenizers import Tokenizer, decoders
            from transformers import PreTrainedTokenizerFast

            bpe = Tokenizer.from_str(self.tokenizer._bpe.to_str())
            bpe.decoder = decoders.Fuse()
            self._bpe_fast = PreTrainedTokenizerFast(tokenizer_object=bpe, clean_up_tokenization_spaces=False)
        return self._bpe_fast

    def __repr__(self) -> str:
        c = self.tokenizer.config
        return (f"FastProcessor(time_horizon={c.seq_len}, action_dim={c.action_dim}, vocab_size={self.vocab_size}, "
                f"scale={c.scale})")  # fmt: skip

    def __call__(self, action_chunk: Any) -> list[list[int]]:
        """Tokens of one chunk (H, D) or a batch (B, H, D): a list of B token lists (their lengths vary)."""
        return [t.tolist() for t in self.tokenizer.encode(self._chunks(action_chunk))]

    def decode(
        self,
        tokens: Any,
        *,
        time_horizon: int | None = None,
        action_dim: int | None = None,
        return_valid: bool = False,
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Actions (B, H, D) float64 from token lists; a row that does not decode to ``H·D`` coefficients is NaN.

        ``return_valid=True``: ``(actions, valid)``, which rows decoded. ``time_horizon`` and
        ``action_dim`` are checked against the tokenizer's (FAST's signature).
        """
        for name, value, want in (("time_horizon", time_horizon, self.time_horizon),
                                  ("action_dim", action_dim, self.action_dim)):  # fmt: skip
            value = _optional_int(value, name)
            if value is not None and value != want:
                raise ValueError(f"`{name}` expected {want} (this processor's), got {value}")
        values = token_rows(tokens)
        readable = [v is not None and bool(np.isfinite(v).all()) and np.array_equal(v, np.rint(v))
                    and bool((np.abs(v) < 2**62).all()) for v in values]  # fmt: skip
        rows = [v.astype(np.int64) if ok else np.zeros(0, dtype=np.int64)
                for v, ok in zip(values, readable, strict=True)]  # fmt: skip
        if not rows:
            actions = np.zeros((0, self.time_horizon, self.action_dim))
            valid = np.zeros(0, dtype=bool)
        else:
            actions, valid = self.tokenizer.decode(rows, on_error="mask")
            valid = valid & np.array(readable)
        return (actions, valid) if return_valid else actions

    @_class_or_instance
    def fit(
        self_or_cls: Any,
        action_data: Any,
        *,
        time_horizon: int | None = None,
        action_dim: int | None = None,
        vocab_size: int | None = None,
        scale: float | None = None,
    ) -> FastProcessor:
        """A new processor fitted on normalised chunks (B, T, D), or consecutive actions (S, D) with ``time_horizon``.

        Defaults: FAST's (vocabulary 1024, scale 10), or those of the processor it is called on.
        """
        base, x, T, D = _fit_input(self_or_cls, FastProcessor, action_data, time_horizon, action_dim)
        vocab = vocab_size or (base.vocab_size if base else 1024)
        scale = scale or (base.scale if base else 10.0)
        return FastProcessor(FastTokenizer(D, T, vocab, scale=scale, normalize=False).fit(x))
