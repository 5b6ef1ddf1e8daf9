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

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from beast._config import _RANGE, ConfigMixin, _plain, check_value, field_types
from beast._registry import LazyRegistry

__all__ = ["TOKENIZERS", "TokenizerChoice", "TokenizerSpec", "register_tokenizer",
           "tokenizer_spec"]  # fmt: skip

Settings = Mapping[str, Any]

# The config fields a policy (or command) gives every tokenizer itself; the rest are the tokenizer's settings.
SHAPE_FIELDS = ("action_dim", "seq_len")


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
    build : callable, optional
        ``build(action_dim, seq_len, settings) -> tokenizer``, unfitted; ``settings`` are the
        tokenizer's own (:meth:`settings_fields`, checked). Default:
        ``tokenizer_class(action_dim=..., seq_len=..., **settings)``.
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
    defaults : mapping
        Values for settings its config class requires without a default (BEAST's ``num_basis``).

    The tokenizer's settings are the fields of its ``tokenizer_class.config_class`` (a
    :class:`~beast._config.ConfigMixin` dataclass) other than ``action_dim`` and ``seq_len``,
    with that class's defaults, types and bounds: what ``policy.tokenizer.<field>=...`` and
    ``beast compare <name>.<field>=...`` set.
    """

    name: str
    tokenizer_class: type
    build: Callable[[int, int, Settings], Any] | None = None
    label: str = ""
    discrete: bool = True
    variable_length: bool = False
    max_tokens: Callable[[int, int, Settings], int] | None = None
    count: Callable[[int, int, Settings], int] | None = None
    continuity: bool = False
    fit_on: Literal["actions", "chunks"] = "actions"
    defaults: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or not self.name.replace("-", "").replace("_", "").isalnum():
            raise ValueError(f"`name` expected letters, digits, '-' or '_', got {self.name!r}")
        if not isinstance(self.tokenizer_class, type):
            raise TypeError(f"`tokenizer_class` expected a class, got {type(self.tokenizer_class).__name__}")
        if self.build is not None and not callable(self.build):
            raise TypeError(f"`build` expected a callable (action_dim, seq_len, settings), got {self.build!r}")
        config_class = getattr(self.tokenizer_class, "config_class", None)
        if config_class is None and self.build is None:
            raise TypeError(f"tokenizer {self.name!r}: give `build`, or a `tokenizer_class.config_class` dataclass "
                            "(its settings) that the class takes as keyword arguments")  # fmt: skip
        if config_class is not None and not (isinstance(config_class, type) and dataclasses.is_dataclass(config_class)):
            raise TypeError(f"tokenizer {self.name!r}: `tokenizer_class.config_class` expected a config dataclass "
                            f"(its settings), got {config_class!r}")  # fmt: skip
        if self.variable_length and self.max_tokens is None:
            raise ValueError(f"tokenizer {self.name!r}: `max_tokens` is required with variable_length=True")
        if self.fit_on not in ("actions", "chunks"):
            raise ValueError(f"`fit_on` expected 'actions' or 'chunks', got {self.fit_on!r}")

    @property
    def display(self) -> str:
        return self.label or self.name

    def settings_fields(self) -> dict[str, dataclasses.Field]:
        """The tokenizer's own settings: its config class's fields but ``action_dim`` and ``seq_len``, by name."""
        config_class = getattr(self.tokenizer_class, "config_class", None)
        if config_class is None:  # a tokenizer without a config class has no settings
            return {}
        return {f.name: f for f in dataclasses.fields(config_class) if f.init and f.name not in SHAPE_FIELDS}

    def setting_type(self, key: str, where: str = "tokenizer") -> Any:
        """The annotation of setting ``key``; an unknown one raises ``ValueError`` naming ``where.key``."""
        if key not in self.settings_fields():
            raise ValueError(f"`{where}.{key}`: tokenizer {self.name!r} has no setting {key!r}; its settings: "
                             f"{sorted(self.settings_fields())}")  # fmt: skip
        return field_types(self.tokenizer_class.config_class)[key]

    def check_settings(self, settings: Mapping[str, Any], where: str = "tokenizer") -> dict[str, Any]:
        """Every setting of this tokenizer, ``settings`` over its defaults, each checked against its field.

        Unknown keys, mistyped values and values out of range raise, naming ``where.<key>``. Checks
        that need the chunk's shape (``num_basis <= seq_len``) run when the tokenizer is built.
        """
        if not isinstance(settings, Mapping):
            raise TypeError(f"`{where}` expected a mapping of {self.name!r} settings, got {type(settings).__name__}")
        fields = self.settings_fields()
        out: dict[str, Any] = {}
        for key in settings:
            self.setting_type(key, where)
        for key, f in fields.items():
            if key in settings:
                value = settings[key]
            elif key in self.defaults:
                value = self.defaults[key]
            elif f.default is not dataclasses.MISSING:
                value = f.default
            elif f.default_factory is not dataclasses.MISSING:
                value = f.default_factory()
            else:
                raise ValueError(f"`{where}.{key}`: tokenizer {self.name!r} needs this setting (no default)")
            out[key] = check_value(f"{where}.{key}", value, self.setting_type(key, where), f.metadata.get(_RANGE))
        return out

    def make(self, action_dim: int, seq_len: int, settings: Settings) -> Any:
        """The unfitted tokenizer for chunks of ``seq_len`` x ``action_dim`` with checked ``settings``."""
        if self.build is not None:
            return self.build(action_dim, seq_len, settings)
        return self.tokenizer_class(action_dim=action_dim, seq_len=seq_len, **settings)

    def num_tokens(self, action_dim: int, seq_len: int, settings: Settings) -> int:
        """Tokens per chunk (fixed length) or the most a chunk gives (variable length)."""
        if self.variable_length:
            return int(self.max_tokens(action_dim, seq_len, settings))
        if self.count is not None:
            return int(self.count(action_dim, seq_len, settings))
        return int(self.make(action_dim, seq_len, settings).fixed_num_tokens)


@dataclass(frozen=True)
class TokenizerChoice(ConfigMixin):
    """A registered tokenizer by name with its own settings: the ``tokenizer`` field of a config.

    Written ``{"name": "beast", "num_basis": 15, "degree": 4, ...}`` in JSON (every setting, so a
    saved config says exactly what was built); on the command line ``policy.tokenizer=fast``
    picks one (with its defaults) and ``policy.tokenizer.num_basis=6`` sets one of its settings.

    Attributes
    ----------
    name : str
        A name of :data:`TOKENIZERS`.
    settings : dict
        Its settings, complete and checked (:meth:`TokenizerSpec.check_settings`).
    """

    name: str = "beast"
    settings: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        spec = tokenizer_spec(self.name, "tokenizer")
        object.__setattr__(self, "settings", spec.check_settings(self.settings))

    @property
    def spec(self) -> TokenizerSpec:
        return tokenizer_spec(self.name, "tokenizer")

    @classmethod
    def parse(
        cls, value: Any, *, defaults: Mapping[str, Mapping[str, Any]] | None = None, where: str = "tokenizer"
    ) -> TokenizerChoice:
        """A choice from a name (``"fast"``), a mapping (``{"name": "fast", "scale": 5}``) or a choice.

        ``defaults`` (``{name: {setting: value}}``) are the owner's starting values for the settings
        a mapping leaves out (a policy's own, such as BEAST-D's ``num_basis`` 15).
        """
        if isinstance(value, TokenizerChoice):
            return value
        if isinstance(value, str):
            value = {"name": value}
        if not isinstance(value, Mapping):
            raise TypeError(f"`{where}` expected a tokenizer name or a mapping with `name` and its settings, got "
                            f"{type(value).__name__} {value!r:.60}")  # fmt: skip
        data = dict(value)
        name = data.pop("name", "beast")
        spec = tokenizer_spec(name, where)
        start = dict((defaults or {}).get(name, {}))
        return cls(name, spec.check_settings({**start, **data}, where))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str | None = None) -> TokenizerChoice:
        try:
            return cls.parse(data)
        except (TypeError, ValueError) as exc:
            if not source:
                raise
            raise type(exc)(f"{source}: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, **{k: _plain(v) for k, v in self.settings.items()}}

    def build(self, action_dim: int, seq_len: int) -> Any:
        """The unfitted tokenizer for chunks of ``seq_len`` x ``action_dim``."""
        return self.spec.make(action_dim, seq_len, self.settings)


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

    specs = (
        # BeastConfig requires num_basis: 10, the paper's LIBERO setting, when nothing says otherwise
        TokenizerSpec(
            "beast",
            BeastTokenizer,
            label="BEAST",
            continuity=True,
            defaults={"num_basis": 10},
            count=lambda D, T, s: s["num_basis"] * D,
        ),
        TokenizerSpec("binning", BinningTokenizer, label="Binning+AC", count=lambda D, T, s: T * D),
        # BPE never lengthens the T·D DCT coefficients of a chunk
        TokenizerSpec(
            "fast", FastTokenizer, label="FAST", variable_length=True, max_tokens=lambda D, T, s: T * D, fit_on="chunks"
        ),
    )
    for spec in specs:
        TOKENIZERS.add(spec.name, spec)
