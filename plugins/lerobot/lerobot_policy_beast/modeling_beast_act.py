"""``BeastACTPolicy``: LeRobot's policy interface around this repository's BEAST-ACT module (see ``_base``)."""

from lerobot_policy_beast._base import BeastLeRobotPolicy
from lerobot_policy_beast.configuration_beast_act import BeastACTConfig

__all__ = ["BeastACTPolicy"]


class BeastACTPolicy(BeastLeRobotPolicy):
    config_class = BeastACTConfig
    name = "beast_act"
    MODEL_TYPE = "beast-act"
