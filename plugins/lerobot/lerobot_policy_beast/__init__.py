"""BEAST policies in LeRobot: ``lerobot-train --policy.type=beast_act`` (``beast_d``, ``beast_f``, ``beast_flow``).

LeRobot imports this package at start-up (its distribution name starts with
``lerobot_policy_``), which registers the policy types below with ``PreTrainedConfig``.
"""

from lerobot_policy_beast.configuration_beast_act import BeastACTConfig
from lerobot_policy_beast.configuration_beast_d import BeastDConfig
from lerobot_policy_beast.configuration_beast_f import BeastFConfig
from lerobot_policy_beast.configuration_beast_flow import BeastFlowConfig

__all__ = ["BeastACTConfig", "BeastDConfig", "BeastFConfig", "BeastFlowConfig"]
