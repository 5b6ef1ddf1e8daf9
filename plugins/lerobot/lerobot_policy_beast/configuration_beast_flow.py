"""``--policy.type=beast_flow``: BEAST-Flow (flow matching on continuous BEAST control points) for LeRobot."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from lerobot_policy_beast._base import BeastLeRobotConfig, mirror_core_fields

__all__ = ["BeastFlowConfig"]


@PreTrainedConfig.register_subclass("beast_flow")
@dataclass
@mirror_core_fields("beast-flow")
class BeastFlowConfig(BeastLeRobotConfig):
    """BEAST-Flow for LeRobot: the N - 1 free control points of every DoF generated from noise.

    The fields mirror :class:`beast.policies.flow.BeastFlowConfig` (``docs/policies.md``):
    ``num_flow_steps`` Euler steps at inference, ``flow_time_sampling`` of the training times,
    ``action_loss_weight`` of the decoded-action term, the language fields and the transformer
    sizes of BEAST-D.
    """

    optimizer_lr: float = 3e-4
    optimizer_lr_backbone: float = 3e-4
    optimizer_weight_decay: float = 0.05
