"""ACT and BEAST-ACT."""

from beast.policies.act.configuration_act import ACTConfig, BeastACTConfig
from beast.policies.act.modeling_act import ACTPolicy

__all__ = ["ACTConfig", "ACTPolicy", "BeastACTConfig"]
