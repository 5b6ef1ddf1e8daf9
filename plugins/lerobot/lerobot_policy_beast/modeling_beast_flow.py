"""``BeastFlowPolicy``: LeRobot's policy interface around this repository's BEAST-Flow module (see ``_base``)."""

from lerobot_policy_beast._base import BeastLeRobotPolicy
from lerobot_policy_beast.configuration_beast_flow import BeastFlowConfig

__all__ = ["BeastFlowPolicy"]


class BeastFlowPolicy(BeastLeRobotPolicy):
    config_class = BeastFlowConfig
    name = "beast_flow"
    MODEL_TYPE = "beast-flow"
