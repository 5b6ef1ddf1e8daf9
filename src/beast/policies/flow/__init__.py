"""Flow and BEAST-Flow: conditional flow matching on action chunks or on continuous BEAST tokens."""

from beast.policies.base import continuous_tokenizer
from beast.policies.beast_d.presets import BEAST_D_PRESETS
from beast.policies.flow.configuration_flow import BeastFlowConfig, FlowConfig
from beast.policies.flow.modeling_flow import FlowPolicy
from beast.policies.registry import PolicySpec, register_policy

__all__ = ["BeastFlowConfig", "FlowConfig", "FlowPolicy"]


def _outputs(cfg: FlowConfig) -> tuple[str, int]:
    """The observation once, then K passes over the generated tokens."""
    what = "control points" if cfg.type == "beast-flow" else "actions"
    return f"{cfg.num_generated_tokens} {what} x {cfg.num_flow_steps} steps", 1 + cfg.num_flow_steps


# BEAST-D's network and optimiser: the flow heads differ from it only in their output.
register_policy(
    PolicySpec(
        "flow", FlowConfig, FlowPolicy, presets=BEAST_D_PRESETS,
        summary="conditional flow matching generating the T actions of a chunk from noise",
        variants={f"flow-k{k}": ({"num_flow_steps": k}, f"Flow (K={k})") for k in (1, 5, 10)}, outputs=_outputs,
    )
)  # fmt: skip
register_policy(
    PolicySpec(
        "beast-flow", BeastFlowConfig, FlowPolicy, continuous_tokenizer, BEAST_D_PRESETS,
        summary="flow matching generating the N - 1 free continuous BEAST control points",
        variants={f"beast-flow-k{k}": ({"num_flow_steps": k}, f"BEAST-Flow (K={k})") for k in (1, 5, 10)},
        outputs=_outputs,
    )
)  # fmt: skip
