"""BEAST-F: Florence-2 with parallel (or autoregressive) decoding of discrete action tokens (extra ``[vlm]``)."""

from beast.policies.beast_f.configuration_beast_f import BeastFConfig
from beast.policies.beast_f.modeling_beast_f import BeastFPolicy
from beast.policies.beast_f.presets import BEAST_F_PRESETS
from beast.policies.registry import PolicySpec, register_policy
from beast.policies.tokens import make_tokenizer, token_outputs

__all__ = ["BeastFConfig", "BeastFPolicy"]

register_policy(
    PolicySpec(
        "beast-f", BeastFConfig, BeastFPolicy, make_tokenizer, BEAST_F_PRESETS,
        summary="BEAST-F: Florence-2 decoding the BEAST tokens in one parallel pass (extra [vlm])",
        variants={"beast-f": ({}, "BEAST-F (PD)"), "beast-f-ar": ({"decoding": "autoregressive"}, "BEAST-F (AR)")},
        speedups={
            "f_pd_over_ar": (
                "beast-f-ar", "beast-f", "BEAST-F parallel decoding is {:.1f}x faster than autoregressive."
            )
        },
        outputs=token_outputs, pixels_only=True,
    )
)  # fmt: skip
