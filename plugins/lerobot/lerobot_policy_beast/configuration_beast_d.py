"""``--policy.type=beast_d``: BEAST-D (a transformer over observation tokens predicting BEAST tokens) for LeRobot."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from lerobot_policy_beast._base import BeastLeRobotConfig, mirror_core_fields

__all__ = ["BeastDConfig"]


@PreTrainedConfig.register_subclass("beast_d")
@dataclass
@mirror_core_fields("beast-d")
class BeastDConfig(BeastLeRobotConfig):
    """BEAST-D for LeRobot: discrete BEAST tokens decoded in parallel (or autoregressively).

    The fields mirror :class:`beast.policies.beast_d.BeastDConfig` (``docs/policies.md``);
    ``language="task"`` learns one embedding per instruction of the dataset (its tasks, stored in
    ``tasks`` when the policy is first built), read from each sample's ``task``.
    """
