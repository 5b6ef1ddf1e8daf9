"""Named starting points of ``beast train --preset`` and the configs built from them.

A preset gives fields of the training config (``"train"``) and of the policy config
(``"policy"``); :func:`make_configs` applies a preset, then a ``{"train": ..., "policy": ...}``
mapping, then single-field overrides, and checks every value against its field.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from beast._config import field_types
from beast.policies.registry import policy_spec
from beast.training.config import TrainConfig

__all__ = ["PRESETS", "make_configs", "override_field"]

# Named starting points for `beast train --preset`; keys are TrainConfig / policy config fields.
ACT_PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    # ACT's published hyperparameters (the config defaults) and its optimiser settings.
    "default": {"train": {"batch_size": 8, "lr": 1e-5, "lr_backbone": 1e-5, "steps": 100_000}, "policy": {}},
    # A few minutes to tens of minutes on 2 CPU cores. Dropout off: on CPU, drawing the
    # attention-dropout masks takes half of each step.
    "cpu": {
        "train": {
            "batch_size": 16,
            "lr": 1e-4,
            "lr_backbone": 1e-4,
            "steps": 3000,
            "warmup_steps": 100,
            "log_every": 25,
            "save_every": 1000,
        },
        "policy": {
            "hidden_dim": 128,
            "n_heads": 4,
            "dim_feedforward": 512,
            "n_encoder_layers": 4,
            "n_decoder_layers": 4,
            "n_vae_encoder_layers": 4,
            "dropout": 0.0,
        },
    },
    # The paper's ALOHA setting: ACT's network and chunk on the top camera (record it at 480x640).
    "paper": {
        "train": {"batch_size": 8, "lr": 1e-5, "lr_backbone": 1e-5, "steps": 100_000},
        "policy": {"obs": "pixels", "cameras": ["top"]},
    },
}

_BEAST_D_ADAMW = {"betas": [0.9, 0.999], "weight_decay": 0.05}
BEAST_D_PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    # The paper's BEAST-D hyperparameters (appendix, real-robot table): AdamW 3e-4, betas
    # (0.9, 0.999), weight decay 0.05, no EMA; batch 256 needs a GPU.
    "default": {
        "train": {
            **_BEAST_D_ADAMW,
            "batch_size": 256,
            "lr": 3e-4,
            "lr_backbone": 3e-4,
            "steps": 60_000,
            "warmup_steps": 1000,
        },
        "policy": {},
    },
    # Minutes on 2 CPU cores: a narrower network, no dropout (its masks cost half a step on CPU).
    "cpu": {
        "train": {
            **_BEAST_D_ADAMW,
            **{"batch_size": 16, "lr": 3e-4, "lr_backbone": 1e-4, "steps": 3000, "warmup_steps": 100},
            **{"log_every": 25, "save_every": 1000},
        },
        "policy": {"d_model": 128, "n_layer": 4, "n_head": 4, "dropout": 0.0},
    },
}

_BEAST_F_ADAMW = {"lr": 2e-5, "lr_backbone": 2e-5, "betas": [0.9, 0.95], "weight_decay": 0.0}
BEAST_F_PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    # Florence-2-base with the paper's optimiser (appendix: AdamW 2e-5, betas (0.9, 0.95)) and the
    # official warm-up / hold / cosine schedule (5 % / 10 % / 85 %, down to half the rate), EMA
    # weights for evaluation, bf16 where the GPU has it.
    "default": {
        "train": {
            **_BEAST_F_ADAMW,
            "batch_size": 32,
            "steps": 30_000,
            "warmup_steps": 1500,
            "hold_steps": 3000,
            "final_lr_fraction": 0.5,
            "ema_decay": 0.999,
        },
        "policy": {},
    },
    # The paper's LIBERO-Long setting: T = 20, N = 10, batch 128, 70k steps.
    "paper": {
        "train": {
            **_BEAST_F_ADAMW,
            "batch_size": 128,
            "steps": 70_000,
            "warmup_steps": 3500,
            "hold_steps": 7000,
            "final_lr_fraction": 0.5,
            "ema_decay": 0.999,
        },
        "policy": {"chunk_size": 20, "num_basis": 10},
    },
    # The tiny random Florence-2 from scratch on 2 CPU cores, small images. The learning rate 1e-3 was
    # chosen by benchmarks/token_heads.py (docs/results/beast-f.md).
    "cpu": {
        "train": {
            "lr": 1e-3,
            "lr_backbone": 1e-3,
            "betas": [0.9, 0.95],
            "weight_decay": 0.0,
            "batch_size": 16,
            "steps": 3000,
            "warmup_steps": 100,
            "log_every": 25,
            "save_every": 500,
        },
        "policy": {"vlm": "tiny", "vlm_image_size": [96, 128], "max_prompt_tokens": 192},
    },
}

PRESETS: dict[str, dict[str, dict[str, dict[str, Any]]]] = {
    "act": ACT_PRESETS,
    "beast-act": ACT_PRESETS,
    "beast-d": BEAST_D_PRESETS,
    "beast-f": BEAST_F_PRESETS,
    # BEAST-D's network and optimiser: the flow heads differ from it only in their output.
    "flow": BEAST_D_PRESETS,
    "beast-flow": BEAST_D_PRESETS,
}


def override_field(policy: str, key: str) -> tuple[str, str, Any]:
    """Where an override ``key`` goes: ``(section, field, annotation)``.

    ``key`` is ``train.<field>``, ``policy.<field>`` or a bare field name that only one of the
    two configs of ``policy`` has. Unknown names raise ``ValueError`` listing the known ones.
    """
    spec = policy_spec(policy)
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
    spec = policy_spec(policy)
    presets = PRESETS[policy]
    if preset not in presets:
        raise ValueError(f"`preset` expected one of {sorted(presets)}, got {preset!r}")
    parts = {k: dict(v) for k, v in presets[preset].items()}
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
