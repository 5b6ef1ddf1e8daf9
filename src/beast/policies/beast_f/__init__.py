"""BEAST-F: Florence-2 with parallel (or autoregressive) decoding of discrete action tokens (extra ``[vlm]``)."""

from beast.policies.beast_f.configuration_beast_f import BeastFConfig
from beast.policies.beast_f.modeling_beast_f import BeastFPolicy

__all__ = ["BeastFConfig", "BeastFPolicy"]
