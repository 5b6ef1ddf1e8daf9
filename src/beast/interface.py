"""The interface every action tokenizer here follows, and a loader that dispatches on it."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from beast._base import CONFIG_NAME
from beast._io import read_config

__all__ = ["ActionTokenizer", "load_tokenizer"]


@runtime_checkable
class ActionTokenizer(Protocol):
    """What BEAST, binning and FAST tokenizers share.

    Attributes
    ----------
    action_dim, seq_len : int
        ``D`` and ``T`` of the chunks ``(..., T, D)`` it tokenizes.
    vocab_size : int
        Token ids are in ``[0, vocab_size)``.
    fixed_num_tokens : int or None
        Tokens per chunk when every chunk gives the same number (BEAST: ``N * D``, binning:
        ``T * D``); ``None`` for variable-length tokenizers (FAST), whose ``encode`` returns a
        list of 1-D arrays.
    is_fitted : bool
    """

    @property
    def action_dim(self) -> int: ...

    @property
    def seq_len(self) -> int: ...

    @property
    def vocab_size(self) -> int: ...

    @property
    def fixed_num_tokens(self) -> int | None: ...

    @property
    def is_fitted(self) -> bool: ...

    def fit(self, actions: Any) -> ActionTokenizer: ...

    def encode(self, actions: Any) -> Any: ...

    def __call__(self, actions: Any) -> Any: ...

    def decode(self, tokens: Any) -> Any: ...

    def token_lengths(self, tokens: Any) -> np.ndarray: ...

    def save_pretrained(self, save_directory: str | os.PathLike) -> Path: ...

    @classmethod
    def from_pretrained(cls, pretrained_path: str | os.PathLike, **overrides: Any) -> ActionTokenizer: ...


def load_tokenizer(pretrained_path: str | os.PathLike, **overrides: Any) -> ActionTokenizer:
    """Load any registered tokenizer saved by ``save_pretrained``, choosing it by its folder's ``tokenizer_class``.

    The class comes from :data:`beast.tokenizer_registry.TOKENIZERS` (by its name), never from the folder.
    """
    from beast.tokenizer_registry import TOKENIZERS

    data, _ = read_config(pretrained_path, CONFIG_NAME)
    name = data.get("tokenizer_class")
    spec = TOKENIZERS.for_class(name) if isinstance(name, str) else None
    if spec is None:
        known = sorted(s.tokenizer_class.__name__ for s in TOKENIZERS.values())
        raise ValueError(f"`tokenizer_class` expected a registered tokenizer's class ({', '.join(known)}), "
                         f"got {name!r}")  # fmt: skip
    return spec.tokenizer_class.from_pretrained(pretrained_path, **overrides)
