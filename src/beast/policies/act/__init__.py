"""ACT and BEAST-ACT."""

from beast.policies.act.configuration_act import PRESETS, ACTConfig, BeastACTConfig
from beast.policies.act.modeling_act import ACTPolicy

__all__ = ["PRESETS", "ACTConfig", "ACTPolicy", "BeastACTConfig"]
