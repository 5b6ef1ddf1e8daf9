"""The registry of trainable policies: each policy folder declares its :class:`PolicySpec` and registers it.

A spec holds everything the rest of the package needs to know about a policy: its config class,
how to build the module, its action tokenizer, its presets (``beast train --preset``), its
variants for ``beast bench-inference`` and a one-line summary for the command line's help. The
CLI, :func:`~beast.training.make_configs`, the inference benchmark and
:func:`~beast.policies.from_pretrained` read it from here; nothing else lists the policies.

Adding a policy: a folder ``beast/policies/<name>/`` with ``configuration_<name>.py``,
``modeling_<name>.py`` and a ``register_policy(PolicySpec(...))`` call in its ``__init__.py``,
plus its folder name in :data:`BUILTIN_FOLDERS` (or, outside this package, an import of your
module before use). docs/architecture.md walks through it.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from torch import nn

from beast._base import TokenizerBase
from beast._registry import LazyRegistry
from beast.data.chunks import ChunkDataset
from beast.tokenizer_registry import TOKENIZERS

__all__ = [
    "BUILTIN_FOLDERS",
    "POLICIES",
    "PolicySpec",
    "build_policy",
    "fit_tokenizer",
    "load_policy_tokenizer",
    "policy_spec",
    "register_policy",
]

# The folders of beast/policies/ whose __init__ registers policies (imported on first use of the registry).
BUILTIN_FOLDERS = ("act", "beast_d", "beast_f", "flow")

Presets = Mapping[str, Mapping[str, Mapping[str, Any]]]  # preset -> {"train": {...}, "policy": {...}}


def _no_tokenizer(config: Any) -> None:
    return None


@dataclass(frozen=True)
class PolicySpec:
    """A trainable policy.

    Parameters
    ----------
    name : str
        ``beast train --policy NAME``; also the ``type`` its config class writes.
    config_class : type
        A :class:`~beast.policies.config.PolicyConfig` subclass.
    build : callable
        ``build(config, tokenizer) -> nn.Module``, the module randomly initialised.
    tokenizer : callable
        ``tokenizer(config)``: the unfitted action tokenizer the policy needs, or ``None``.
    presets : mapping
        ``{preset: {"train": {...}, "policy": {...}}}``; ``"default"`` at least.
    summary : str
        One line for help texts.
    variants : mapping
        ``beast bench-inference`` rows: ``{row name: (policy config overrides, label)}``
        (default: one row named after the policy).
    outputs : callable, optional
        ``outputs(config) -> (what one chunk's prediction outputs, forward passes per chunk)``.
    pixels_only : bool
        The policy reads camera images only (BEAST-F).
    bench_by_default : bool
        Its rows are in ``beast bench-inference``'s default set.
    speedups : mapping
        Ratios ``beast bench-inference`` reports: ``{key: (slow row, fast row, sentence)}``, the slow
        row's latency over the fast one's (BEAST-D: autoregressive over parallel decoding), and the
        sentence that reports it (``{:.1f}`` for the ratio).
    """

    name: str
    config_class: type
    build: Callable[[Any, TokenizerBase | None], nn.Module]
    tokenizer: Callable[[Any], TokenizerBase | None] = _no_tokenizer
    presets: Presets = field(default_factory=dict)
    summary: str = ""
    variants: Mapping[str, tuple[Mapping[str, Any], str]] = field(default_factory=dict)
    outputs: Callable[[Any], tuple[str, int]] | None = None
    pixels_only: bool = False
    bench_by_default: bool = False
    speedups: Mapping[str, tuple[str, str, str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        kind = self.config_class.__dataclass_fields__["type"].default
        if kind != self.name:
            raise ValueError(f"`config_class` {self.config_class.__name__} writes type {kind!r}, not {self.name!r}")
        if "default" not in self.presets:
            raise ValueError(f"`presets` of {self.name!r} expected a 'default' preset, got {sorted(self.presets)}")

    def bench_variants(self) -> dict[str, tuple[Mapping[str, Any], str]]:
        """The rows ``beast bench-inference`` offers for this policy."""
        return dict(self.variants) or {self.name: ({}, self.name)}


def _import_builtin_folders() -> None:
    for folder in BUILTIN_FOLDERS:  # each folder's __init__ registers its policy
        importlib.import_module(f"beast.policies.{folder}")


POLICIES: LazyRegistry[PolicySpec] = LazyRegistry("POLICIES", _import_builtin_folders)
"""Every registered policy by name (``act``, ``beast-act``, ``beast-d``, ``beast-f``, ``flow``, ``beast-flow``, ...)."""


def register_policy(spec: PolicySpec) -> PolicySpec:
    """Make ``spec`` known by its name (registering a name again replaces it); returns it."""
    if not isinstance(spec, PolicySpec):
        raise TypeError(f"`spec` expected a PolicySpec, got {type(spec).__name__}")
    POLICIES.add(spec.name, spec)
    return spec


def policy_spec(policy: str) -> PolicySpec:
    """The :class:`PolicySpec` of a policy name; unknown names raise ``ValueError`` listing the known ones."""
    if not isinstance(policy, str) or policy not in POLICIES:
        raise ValueError(f"`policy` expected one of {sorted(POLICIES)}, got {policy!r}")
    return POLICIES[policy]


FIT_CHUNKS = 50_000  # chunks a tokenizer that fits on chunks (FAST) takes at most (50 x 14 float64 each: 280 MB)


def fit_tokenizer(config: Any, data: ChunkDataset | np.ndarray) -> TokenizerBase | None:
    """The tokenizer a policy config asks for, fitted on the training data; ``None`` for ACT and Flow.

    ``data``: the training :class:`~beast.data.chunks.ChunkDataset` (BEAST and binning fit on
    its actions, FAST on its sample chunks), or an array of actions (S, D) / chunks (B, T, D).
    """
    tok = policy_spec(config.type).tokenizer(config)
    if tok is None:
        return None
    if isinstance(data, ChunkDataset):
        spec = TOKENIZERS.for_class(type(tok).__name__)
        if spec is not None and spec.fit_on == "chunks":  # FAST's BPE: a seeded subset of chunks bounds memory
            rows = None
            if len(data) > FIT_CHUNKS:
                rows = np.sort(np.random.default_rng(0).choice(len(data), FIT_CHUNKS, replace=False))
            data = data.action_chunks(rows)
        else:
            data = data.all_actions()
    return tok.fit(data)


def load_policy_tokenizer(config: Any, folder: str | Path) -> TokenizerBase | None:
    """The fitted tokenizer of a policy config saved in ``folder`` (``save_pretrained``); ``None`` for ACT and Flow."""
    tok = policy_spec(config.type).tokenizer(config)
    return None if tok is None else type(tok).from_pretrained(folder)


def build_policy(config: Any, tokenizer: TokenizerBase | None = None) -> nn.Module:
    """The module of a policy config (randomly initialised)."""
    return policy_spec(config.type).build(config, tokenizer)
