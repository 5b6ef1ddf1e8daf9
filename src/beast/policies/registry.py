"""Names and builders of the trainable policies: config class, module, action tokenizer.

Presets and the configs built from them are in :mod:`beast.training.presets`; trained policies
are loaded by :mod:`beast.policies.pretrained`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from torch import nn

from beast._base import TokenizerBase
from beast.baselines import FastTokenizer
from beast.data.chunks import ChunkDataset
from beast.policies.act import ACTConfig, ACTPolicy, BeastACTConfig
from beast.policies.beast_d import BeastDConfig, BeastDPolicy
from beast.policies.beast_f import BeastFConfig, BeastFPolicy
from beast.policies.flow import BeastFlowConfig, FlowConfig, FlowPolicy
from beast.policies.tokens import make_tokenizer
from beast.tokenizer import BeastTokenizer

__all__ = ["POLICIES", "PolicySpec", "build_policy", "fit_tokenizer", "load_policy_tokenizer", "policy_spec"]


@dataclass(frozen=True)
class PolicySpec:
    """A trainable policy: its config class, how to build the module, and its action tokenizer.

    ``tokenizer(config)`` returns the unfitted tokenizer the policy needs, or ``None``.
    """

    config_class: type
    build: Callable[[Any, TokenizerBase | None], nn.Module]
    tokenizer: Callable[[Any], TokenizerBase | None]


def _continuous_tokenizer(config: BeastACTConfig | BeastFlowConfig) -> BeastTokenizer:
    return BeastTokenizer(
        config.action_dim, config.chunk_size, config.num_basis, degree=config.degree, gripper_dims=config.gripper_dims
    )


POLICIES: dict[str, PolicySpec] = {
    "act": PolicySpec(ACTConfig, ACTPolicy, tokenizer=lambda config: None),
    "beast-act": PolicySpec(BeastACTConfig, ACTPolicy, tokenizer=_continuous_tokenizer),
    "beast-d": PolicySpec(BeastDConfig, BeastDPolicy, tokenizer=make_tokenizer),
    "beast-f": PolicySpec(BeastFConfig, BeastFPolicy, tokenizer=make_tokenizer),
    "flow": PolicySpec(FlowConfig, FlowPolicy, tokenizer=lambda config: None),
    "beast-flow": PolicySpec(BeastFlowConfig, FlowPolicy, tokenizer=_continuous_tokenizer),
}


def policy_spec(policy: str) -> PolicySpec:
    """The :class:`PolicySpec` of a policy name; unknown names raise ``ValueError`` listing the known ones."""
    if not isinstance(policy, str) or policy not in POLICIES:
        raise ValueError(f"`policy` expected one of {sorted(POLICIES)}, got {policy!r}")
    return POLICIES[policy]


FAST_FIT_CHUNKS = 50_000  # chunks FAST fits on at most (50 x 14 float64 each: 280 MB)


def fit_tokenizer(config: Any, data: ChunkDataset | np.ndarray) -> TokenizerBase | None:
    """The tokenizer a policy config asks for, fitted on the training data; ``None`` for ACT and Flow.

    ``data``: the training :class:`~beast.data.chunks.ChunkDataset` (BEAST and binning fit on
    its actions, FAST on its sample chunks), or an array of actions (S, D) / chunks (B, T, D).
    """
    tok = policy_spec(config.type).tokenizer(config)
    if tok is None:
        return None
    if isinstance(data, ChunkDataset):
        if isinstance(tok, FastTokenizer):  # its BPE needs chunks; a seeded subset bounds memory on large data
            rows = None
            if len(data) > FAST_FIT_CHUNKS:
                rows = np.sort(np.random.default_rng(0).choice(len(data), FAST_FIT_CHUNKS, replace=False))
            data = data.action_chunks(rows)
        else:
            data = data.all_actions()
    return tok.fit(data)


def load_policy_tokenizer(config: Any, folder: str | Path) -> TokenizerBase | None:
    """The fitted tokenizer of a policy config saved in ``folder`` (``save_pretrained``); ``None`` for ACT and Flow."""
    tok = policy_spec(config.type).tokenizer(config)
    return None if tok is None else type(tok).from_pretrained(folder)


def build_policy(config: Any, tokenizer: BeastTokenizer | None = None) -> nn.Module:
    """The module of a policy config (randomly initialised)."""
    return policy_spec(config.type).build(config, tokenizer)
