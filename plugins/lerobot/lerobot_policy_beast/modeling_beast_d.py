"""``BeastDPolicy``: LeRobot's policy interface around this repository's BEAST-D module (see ``_base``)."""

from lerobot_policy_beast._base import BeastLeRobotPolicy
from lerobot_policy_beast.configuration_beast_d import BeastDConfig

__all__ = ["BeastDPolicy"]


class BeastDPolicy(BeastLeRobotPolicy):
    config_class = BeastDConfig
    name = "beast_d"
    MODEL_TYPE = "beast-d"
