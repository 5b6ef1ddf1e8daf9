"""``BeastFPolicy``: LeRobot's policy interface around this repository's BEAST-F module (see ``_base``)."""

from lerobot_policy_beast._base import BeastLeRobotPolicy
from lerobot_policy_beast.configuration_beast_f import BeastFConfig

__all__ = ["BeastFPolicy"]


class BeastFPolicy(BeastLeRobotPolicy):
    config_class = BeastFConfig
    name = "beast_f"
    MODEL_TYPE = "beast-f"
