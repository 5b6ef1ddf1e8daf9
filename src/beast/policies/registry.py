"""Names, presets and builders of the trainable policies, and loading a trained one for inference."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from torch import nn

from beast._base import TokenizerBase
from beast._config import field_types
from beast.baselines import FastTokenizer
from beast.data.chunks import ChunkDataset
from beast.policies.act import PRESETS as ACT_PRESETS
from beast.policies.act import ACTConfig, ACTPolicy, BeastACTConfig
from beast.policies.beast_d import PRESETS as BEAST_D_PRESETS
from beast.policies.beast_d import BeastDConfig, BeastDPolicy
from beast.policies.beast_f import PRESETS as BEAST_F_PRESETS
from beast.policies.beast_f import BeastFConfig, BeastFPolicy
from beast.policies.tokens import make_tokenizer
from beast.tokenizer import BeastTokenizer
from beast.training.config import TrainConfig

__all__ = [
    "POLICIES",
    "PolicySpec",
    "build_policy",
    "fit_tokenizer",
    "load_tokenizer",
    "load_trained_policy",
    "make_configs",
    "override_field",
]


@dataclass(frozen=True)
class PolicySpec:
    """A trainable policy: its config class, how to build the module, its presets and its action tokenizer.

    ``tokenizer(config)`` returns the unfitted tokenizer the policy needs, or ``None``.
    """

    config_class: type
    build: Callable[[Any, TokenizerBase | None], nn.Module]
    presets: Mapping[str, Mapping[str, Mapping[str, Any]]]
    tokenizer: Callable[[Any], TokenizerBase | None]


def _beast_act_tokenizer(config: BeastACTConfig) -> BeastTokenizer:
    return BeastTokenizer(
        config.action_dim, config.chunk_size, config.num_basis, config.degree, gripper_dims=config.gripper_dims
    )


POLICIES: dict[str, PolicySpec] = {
    "act": PolicySpec(ACTConfig, ACTPolicy, ACT_PRESETS, tokenizer=lambda config: None),
    "beast-act": PolicySpec(BeastACTConfig, ACTPolicy, ACT_PRESETS, tokenizer=_beast_act_tokenizer),
    "beast-d": PolicySpec(BeastDConfig, BeastDPolicy, BEAST_D_PRESETS, tokenizer=make_tokenizer),
    "beast-f": PolicySpec(BeastFConfig, BeastFPolicy, BEAST_F_PRESETS, tokenizer=make_tokenizer),
}


def _spec(policy: str) -> PolicySpec:
    if policy not in POLICIES:
        raise ValueError(f"`policy` expected one of {sorted(POLICIES)}, got {policy!r}")
    return POLICIES[policy]


def override_field(policy: str, key: str) -> tuple[str, str, Any]:
    """Where an override ``key`` goes: ``(section, field, annotation)``.

    ``key`` is ``train.<field>``, ``policy.<field>`` or a bare field name that only one of the
    two configs of ``policy`` has. Unknown names raise ``ValueError`` listing the known ones.
    """
    spec = _spec(policy)
    types = {"train": field_types(TrainConfig), "policy": field_types(spec.config_class)}
    if not isinstance(key, str):
        raise TypeError(f"override keys expected strings such as 'train.lr', got {type(key).__name__} {key!r}")
    section, _, name = key.rpartition(".")
    if not section:
        owners = [s for s, names in types.items() if name in names]
        if len(owners) != 1:
            raise ValueError(
                f"override {key!r} expected a field of the train or the {policy} config"
                + (" (it is in both: write train.NAME or policy.NAME)" if owners else "")
            )
        section = owners[0]
    if section not in types:
        raise ValueError(f"override {key!r} expected the prefix 'train.' or 'policy.'")
    if name not in types[section]:
        raise ValueError(
            f"override {key!r}: unknown field {name!r} of the {section} config; known: {sorted(types[section])}"
        )
    return section, name, types[section][name]


def make_configs(
    policy: str,
    *,
    preset: str = "default",
    config: Mapping[str, Mapping[str, Any]] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> tuple[Any, TrainConfig]:
    """Policy and training configs: the preset, then ``config`` (``{"train": ..., "policy": ...}``), then ``overrides``.

    ``overrides`` map ``train.<field>``, ``policy.<field>`` or a bare field name (when only one
    of the two configs has it) to a typed value (``beast train key=value`` parses the text).
    Every value is checked against its field's type and range; errors name the section and field.
    """
    spec = _spec(policy)
    if preset not in spec.presets:
        raise ValueError(f"`preset` expected one of {sorted(spec.presets)}, got {preset!r}")
    parts = {k: dict(v) for k, v in spec.presets[preset].items()}
    if not isinstance(config or {}, Mapping):
        raise TypeError(
            f"`config` expected a mapping {{'train': {{...}}, 'policy': {{...}}}}, got {type(config).__name__}"
        )
    for section, values in (config or {}).items():
        if section not in ("train", "policy"):
            raise ValueError(f"`config` expected sections 'train' and 'policy', got {section!r}")
        if not isinstance(values, Mapping):
            raise TypeError(f"`config[{section!r}]` expected a mapping of fields, got {type(values).__name__}")
        parts.setdefault(section, {}).update(values)
    for key, value in (overrides or {}).items():
        section, name, _ = override_field(policy, key)
        parts.setdefault(section, {})[name] = value
    policy_cfg = spec.config_class.from_dict({"type": policy, **parts.get("policy", {})}, source="policy config")
    return policy_cfg, TrainConfig.from_dict(parts.get("train", {}), source="train config")


def fit_tokenizer(config: Any, data: ChunkDataset | np.ndarray) -> TokenizerBase | None:
    """The tokenizer a policy config asks for, fitted on the training data; ``None`` for ACT.

    ``data``: the training :class:`~beast.data.chunks.ChunkDataset` (BEAST and binning fit on
    its actions, FAST on its sample chunks), or an array of actions (S, D) / chunks (B, T, D).
    """
    tok = _spec(config.type).tokenizer(config)
    if tok is None:
        return None
    if isinstance(data, ChunkDataset):
        data = data.action_chunks() if isinstance(tok, FastTokenizer) else data.all_actions()
    return tok.fit(data)


def load_tokenizer(config: Any, folder: str | Path) -> TokenizerBase | None:
    """The fitted tokenizer of a policy config saved in ``folder`` (``save_pretrained``); ``None`` for ACT."""
    tok = _spec(config.type).tokenizer(config)
    return None if tok is None else type(tok).from_pretrained(folder)


def build_policy(config: Any, tokenizer: BeastTokenizer | None = None) -> nn.Module:
    """The module of a policy config (randomly initialised)."""
    return _spec(config.type).build(config, tokenizer)


def load_trained_policy(
    checkpoint_dir: str | Path,
    *,
    replan_every: int | None = None,
    temporal_ensemble_coeff: float | None = None,
    match_velocity: bool = False,
    device: str = "cpu",
    use_ema: bool = True,
) -> Any:
    """A trained policy as a :class:`~beast.policies.ChunkExecutor` (``reset``, ``predict_chunk``, ``select_action``).

    Loads the latest checkpoint of a ``beast train`` output folder (the EMA weights when
    there are some and ``use_ema``). ``replan_every`` / ``temporal_ensemble_coeff`` override
    the policy config's inference settings; ``match_velocity`` see :class:`ChunkExecutor`.
    """
    from beast.policies.executor import ChunkExecutor
    from beast.training.checkpoint import load_model

    model = load_model(checkpoint_dir, device=device, use_ema=use_ema)
    cfg = model.config
    return ChunkExecutor(
        model,
        replan_every=replan_every if replan_every is not None else cfg.replan_every,
        temporal_ensemble_coeff=(
            temporal_ensemble_coeff if temporal_ensemble_coeff is not None else cfg.temporal_ensemble_coeff
        ),
        match_velocity=match_velocity,
    )
