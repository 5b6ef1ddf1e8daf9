"""ACT and BEAST-ACT: one CVAE transformer predicting T actions or N continuous BEAST control points."""

from beast.policies.act.configuration_act import ACTConfig, BeastACTConfig
from beast.policies.act.modeling_act import ACTPolicy
from beast.policies.act.presets import ACT_PRESETS
from beast.policies.base import continuous_tokenizer
from beast.policies.registry import PolicySpec, register_policy

__all__ = ["ACTConfig", "ACTPolicy", "BeastACTConfig"]

register_policy(
    PolicySpec(
        "act", ACTConfig, ACTPolicy, presets=ACT_PRESETS, summary="ACT (Zhao et al. 2023): T actions per chunk",
        variants={"act": ({}, "ACT")}, outputs=lambda cfg: (f"{cfg.chunk_size} actions", 1), bench_by_default=True,
    )
)  # fmt: skip
register_policy(
    PolicySpec(
        "beast-act", BeastACTConfig, ACTPolicy, continuous_tokenizer, ACT_PRESETS,
        summary="the ACT network predicting N continuous BEAST control points per DoF",
        variants={"beast-act": ({}, "BEAST-ACT")}, outputs=lambda cfg: (f"{cfg.num_basis} control points", 1),
        bench_by_default=True,
    )
)  # fmt: skip
