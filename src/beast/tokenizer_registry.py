"""Every action tokenizer the package's tools can use, by name: one module and one registration each.

A tokenizer is a class that follows :class:`~beast.interface.ActionTokenizer` (``fit``,
``encode``, ``decode``, ``token_lengths``, ``save_pretrained`` / ``from_pretrained``, ...) and one
:func:`register_tokenizer` call with a :class:`TokenizerSpec`: its name, how to build it from the
common settings, whether its token count is fixed, whether it continues from the last executed
action, what it fits on. :func:`~beast.interface.load_tokenizer`, the token policies (BEAST-D and
BEAST-F's ``action_tokens``), ``beast compare`` and the command line's choices read this registry;
none of them names a tokenizer class. docs/architecture.md adds one in a few lines.

Built in: ``beast`` (:class:`~beast.BeastTokenizer`), ``binning`` (:class:`~beast.baselines.BinningTokenizer`,
the paper's Binning+AC) and ``fast`` (:class:`~beast.baselines.FastTokenizer`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

from beast._registry import LazyRegistry

__all__ = ["TOKENIZERS", "TokenizerSpec", "register_tokenizer", "tokenizer_spec"]

Settings = Mapping[str, Any]


@dataclass(frozen=True)
class TokenizerSpec:
    """One registered tokenizer.

    Attributes
    ----------
    name : str
        What configs and the command line call it (``policy.action_tokens=NAME``,
        ``beast compare --tokenizer NAME``).
    tokenizer_class : type
        Its class; a saved folder's ``tokenizer_class`` (the class name) finds it again, so run
        folders and ``load_tokenizer`` reload it.
    build : callable
        ``build(action_dim, seq_len, settings) -> tokenizer``, unfitted. ``settings`` holds the
        common options (``num_basis``, ``degree``, ``vocab_size``, ``gripper_dims``,
        ``fast_vocab_size``, ``fast_scale``, and any other field of the config that builds it):
        read what applies.
    label : str
        Its name in tables (default ``name``).
    discrete : bool
        Its tokens are integer ids in ``[0, vocab_size)`` (every registered tokenizer is; BEAST's
        control points also serve as continuous tokens).
    variable_length : bool
        Chunks give different numbers of tokens (FAST): ``encode`` returns a list of 1-D arrays,
        ``decode(tokens, lengths=..., on_error="mask")`` returns ``(chunks, valid)``, and token
        policies decode it autoregressively, ended by an ``eos`` class.
    max_tokens : callable, optional
        ``max_tokens(action_dim, seq_len, settings) -> int``: the most tokens a chunk gives
        (required with ``variable_length``).
    count : callable, optional
        ``count(action_dim, seq_len, settings) -> int``: the tokens per chunk of a fixed-length
        tokenizer without building one (default: build one and read ``fixed_num_tokens``).
    continuity : bool
        ``encode`` / ``decode`` take ``init_action`` (the last executed action; BEAST fixes its
        first control point there).
    fit_on : {"actions", "chunks"}
        What ``fit`` needs: consecutive actions (S, D) (or chunks), or chunks (B, T, D) only
        (FAST's BPE learns from whole chunks).
    """

    name: str
    tokenizer_class: type
    build: Callable[[int, int, Settings], Any]
    label: str = ""
    discrete: bool = True
    variable_length: bool = False
    max_tokens: Callable[[int, int, Settings], int] | None = None
    count: Callable[[int, int, Settings], int] | None = None
    continuity: bool = False
    fit_on: Literal["actions", "chunks"] = "actions"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or not self.name.replace("-", "").replace("_", "").isalnum():
            raise ValueError(f"`name` expected letters, digits, '-' or '_', got {self.name!r}")
        if not isinstance(self.tokenizer_class, type):
            raise TypeError(f"`tokenizer_class` expected a class, got {type(self.tokenizer_class).__name__}")
        if not callable(self.build):
            raise TypeError(f"`build` expected a callable (action_dim, seq_len, settings), got {self.build!r}")
        if self.variable_length and self.max_tokens is None:
            raise ValueError(f"tokenizer {self.name!r}: `max_tokens` is required with variable_length=True")
        if self.fit_on not in ("actions", "chunks"):
            raise ValueError(f"`fit_on` expected 'actions' or 'chunks', got {self.fit_on!r}")

    @property
    def display(self) -> str:
        return self.label or self.name

    def num_tokens(self, action_dim: int, seq_len: int, settings: Settings) -> int:
        """Tokens per chunk (fixed length) or the most a chunk gives (variable length)."""
        if self.variable_length:
            return int(self.max_tokens(action_dim, seq_len, settings))
        if self.count is not None:
            return int(self.count(action_dim, seq_len, settings))
        return int(self.build(action_dim, seq_len, settings).fixed_num_tokens)


class _Registry(LazyRegistry[TokenizerSpec]):
    """Name -> :class:`TokenizerSpec`; the built-in tokenizers are registered on first access."""

    def for_class(self, class_name: str) -> TokenizerSpec | None:
        """The spec whose class is called ``class_name`` (what a saved folder names), or ``None``."""
        return next((s for s in self.values() if s.tokenizer_class.__name__ == class_name), None)


TOKENIZERS = _Registry("TOKENIZERS", lambda: _register_builtins())
"""Every registered tokenizer by name (``beast``, ``binning``, ``fast``, and those registered since)."""


def register_tokenizer(spec: TokenizerSpec) -> TokenizerSpec:
    """Make ``spec`` known by its name (registering a name again replaces it); returns it."""
    if not isinstance(spec, TokenizerSpec):
        raise TypeError(f"`spec` expected a TokenizerSpec, got {type(spec).__name__}")
    TOKENIZERS.add(spec.name, spec)
    return spec


def tokenizer_spec(name: str, argument: str = "tokenizer") -> TokenizerSpec:
    """The spec of ``name``; an unknown name raises ``ValueError`` naming ``argument`` and the registered ones."""
    if not isinstance(name, str) or name not in TOKENIZERS:
        raise ValueError(f"`{argument}` expected a registered tokenizer ({', '.join(sorted(TOKENIZERS))}), "
                         f"got {name!r}")  # fmt: skip
    return TOKENIZERS[name]


def _register_builtins() -> None:
    from beast.baselines import BinningTokenizer, FastTokenizer
    from beast.tokenizer import BeastTokenizer

    def beast(D: int, T: int, s: Settings) -> BeastTokenizer:
        options = {"degree": s.get("degree", 4), "vocab_size": s.get("vocab_size", 256)}
        return BeastTokenizer(D, T, s.get("num_basis", 10), gripper_dims=tuple(s.get("gripper_dims", ())), **options)

    def binning(D: int, T: int, s: Settings) -> BinningTokenizer:
        return BinningTokenizer(D, T, s.get("vocab_size", 256))

    def fast(D: int, T: int, s: Settings) -> FastTokenizer:
        return FastTokenizer(D, T, s.get("fast_vocab_size", 1024), scale=s.get("fast_scale", 10.0))

    specs = (
        TokenizerSpec(
            "beast",
            BeastTokenizer,
            beast,
            label="BEAST",
            continuity=True,
            count=lambda D, T, s: s.get("num_basis", 10) * D,
        ),
        TokenizerSpec("binning", BinningTokenizer, binning, label="Binning+AC", count=lambda D, T, s: T * D),
        # BPE never lengthens the T·D DCT coefficients of a chunk
        TokenizerSpec(
            "fast",
            FastTokenizer,
            fast,
            label="FAST",
            variable_length=True,
            max_tokens=lambda D, T, s: T * D,
            fit_on="chunks",
        ),
    )
    for spec in specs:
        TOKENIZERS.add(spec.name, spec)
