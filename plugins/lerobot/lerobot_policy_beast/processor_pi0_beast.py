"""Pre- and post-processors of ``pi0_beast``: pi0-FAST's steps, the policy's BEAST processor as action tokenizer.

The BEAST processor travels as an object (fitted when the policy is built, kept in
``config.tokenizer_json``), never by name, so loading a checkpoint needs no remote code; the
checkpoint still holds it as a Hugging Face processor folder (``action_tokenizer/``) that
``AutoProcessor`` loads on its own.
"""

from __future__ import annotations

from copy import deepcopy
from typing import Any

from lerobot.policies.pi0_fast.processor_pi0_fast import Pi0FastPrepareStateAndLanguageTokenizerProcessorStep
from lerobot.processor import (
    AbsoluteActionsProcessorStep,
    ActionTokenizerProcessorStep,
    RelativeActionsProcessorStep,
    TokenizerProcessorStep,
    load_pretrained_policy_processors,
    make_default_policy_processor_steps,
    make_policy_processor_pipelines,
)

from lerobot_policy_beast.configuration_pi0_beast import PI0BeastConfig
from lerobot_policy_beast.modeling_pi0_beast import beast_processor

__all__ = ["make_pi0_beast_pre_post_processors", "make_pi0_beast_pre_post_processors_from_pretrained"]


def make_pi0_beast_pre_post_processors(config: PI0BeastConfig, dataset_stats: dict[str, Any] | None = None) -> Any:
    """pi0-FAST's order: relative -> normalise -> state and language prompt -> text tokens -> BEAST tokens -> device."""
    relative = RelativeActionsProcessorStep(
        enabled=config.use_relative_actions,
        exclude_joints=getattr(config, "relative_exclude_joints", []),
        action_names=getattr(config, "action_feature_names", None),
    )
    steps = make_default_policy_processor_steps(config, dataset_stats)
    inputs = [
        steps.rename_observations,
        steps.add_batch_dim,
        relative,
        steps.normalize,
        Pi0FastPrepareStateAndLanguageTokenizerProcessorStep(max_state_dim=config.max_state_dim),
        TokenizerProcessorStep(
            tokenizer_name=config.text_tokenizer_name,
            max_length=config.tokenizer_max_length,
            padding_side="right",
            padding="max_length",
        ),
        ActionTokenizerProcessorStep(
            action_tokenizer_input_object=beast_processor(config),
            max_action_tokens=config.max_action_tokens,
            fast_skip_tokens=config.fast_skip_tokens,
            paligemma_tokenizer_name=config.text_tokenizer_name,
            allow_truncation=False,  # a BEAST chunk is always N·D tokens: one that does not fit is a config error
        ),
        steps.to_device,
    ]
    outputs = [
        steps.unnormalize,
        AbsoluteActionsProcessorStep(enabled=config.use_relative_actions, relative_step=relative),
        steps.to_cpu,
    ]
    return make_policy_processor_pipelines(input_steps=inputs, output_steps=outputs)


def make_pi0_beast_pre_post_processors_from_pretrained(
    config: PI0BeastConfig, pretrained_path: str, **kwargs: Any
) -> Any:
    """A checkpoint's saved pipelines, with the BEAST processor of its config in the action tokenizer step."""
    for unused in ("dataset_stats", "dataset_meta"):
        kwargs.pop(unused, None)
    overrides = deepcopy(kwargs.pop("preprocessor_overrides", None) or {})
    overrides.setdefault("action_tokenizer_processor", {})["action_tokenizer_input_object"] = beast_processor(config)
    return load_pretrained_policy_processors(
        pretrained_path, preprocessor_overrides=overrides, trust_remote_code=config.trust_remote_code, **kwargs
    )
