"""BEAST-D, BEAST-AR and Binning-AR: one small transformer trained from scratch on discrete action tokens."""

from beast.policies.beast_d.configuration_beast_d import BeastDConfig
from beast.policies.beast_d.modeling_beast_d import BeastDPolicy

__all__ = ["BeastDConfig", "BeastDPolicy"]
