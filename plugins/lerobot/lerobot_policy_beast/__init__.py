"""BEAST policies inside LeRobot: ``lerobot-train --policy.type=beast_act``, ``lerobot-eval --policy.path=...``.

LeRobot imports this package at start-up (its distribution name starts with
``lerobot_policy_``), which registers the policy types below with ``PreTrainedConfig``.
"""

from lerobot_policy_beast.configuration_beast_act import BeastACTConfig

__all__ = ["BeastACTConfig"]
