"""BEAST-D, BEAST-AR and Binning-AR: one small transformer trained from scratch on discrete action tokens."""

from beast.policies.beast_d.configuration_beast_d import BeastDConfig
from beast.policies.beast_d.modeling_beast_d import BeastDPolicy
from beast.policies.beast_d.presets import BEAST_D_PRESETS
from beast.policies.registry import PolicySpec, register_policy
from beast.policies.tokens import make_tokenizer, token_outputs

__all__ = ["BeastDConfig", "BeastDPolicy"]

register_policy(
    PolicySpec(
        "beast-d", BeastDConfig, BeastDPolicy, make_tokenizer, BEAST_D_PRESETS,
        summary="BEAST-D: N·D discrete BEAST tokens in one parallel pass (decoding=autoregressive: BEAST-AR)",
        variants={
            "beast-d": ({}, "BEAST-D (PD)"),
            "beast-d-ar": ({"decoding": "autoregressive"}, "BEAST-D (AR)"),
            "binning-ar": ({"tokenizer": "binning", "decoding": "autoregressive"}, "Binning-AR"),
        },
        outputs=token_outputs, bench_by_default=True,
        speedups={
            "pd_over_ar": ("beast-d-ar", "beast-d", "BEAST-D parallel decoding is {:.1f}x faster than autoregressive.")
        },
    )
)  # fmt: skip
