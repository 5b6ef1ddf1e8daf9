"""BEAST policies in LeRobot: ``lerobot-train --policy.type=beast_act`` (``beast_d``, ``beast_f``, ``beast_flow``,
and from LeRobot 0.7 ``pi0_beast``: pi0-FAST with BEAST tokens).

LeRobot imports this package at start-up (its distribution name starts with
``lerobot_policy_``), which registers the policy types below with ``PreTrainedConfig``.
"""

from importlib.metadata import version

from lerobot_policy_beast.configuration_beast_act import BeastACTConfig
from lerobot_policy_beast.configuration_beast_d import BeastDConfig
from lerobot_policy_beast.configuration_beast_f import BeastFConfig
from lerobot_policy_beast.configuration_beast_flow import BeastFlowConfig

__all__ = ["BeastACTConfig", "BeastDConfig", "BeastFConfig", "BeastFlowConfig"]

# pi0_beast builds on pi0-FAST's 0.7 interfaces (the action code mask, the processor artifacts)
if tuple(int(p) for p in version("lerobot").split(".")[:2]) >= (0, 7):
    from lerobot_policy_beast.configuration_pi0_beast import PI0BeastConfig

    __all__ += ["PI0BeastConfig"]
