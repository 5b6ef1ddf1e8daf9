"""``--policy.type=beast_flow``: BEAST-Flow (flow matching on continuous BEAST control points) for LeRobot."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from lerobot_policy_beast._base import BeastLeRobotConfig

__all__ = ["BeastFlowConfig"]


@PreTrainedConfig.register_subclass("beast_flow")
@dataclass
class BeastFlowConfig(BeastLeRobotConfig):
    """BEAST-Flow for LeRobot: the N - 1 free control points of every DoF generated from noise.

    The fields mirror :class:`beast.policies.flow.BeastFlowConfig` (``docs/policies.md``):
    ``num_flow_steps`` Euler steps at inference, ``flow_time_sampling`` of the training times,
    ``action_loss_weight`` of the decoded-action term, the language fields and the transformer
    sizes of BEAST-D.
    """

    num_flow_steps: int = 10
    flow_time_sampling: str = "beta"
    action_loss_weight: float = 0.0
    language: str = "task"
    tasks: tuple[str, ...] = ()
    instruction: str = ""
    d_model: int = 256
    n_layer: int = 6
    n_head: int = 8
    mlp_ratio: int = 4
    dropout: float = 0.1
    optimizer_lr: float = 3e-4
    optimizer_lr_backbone: float = 3e-4
    optimizer_weight_decay: float = 0.05

    MODEL_FIELDS = (*BeastLeRobotConfig.MODEL_FIELDS, "num_flow_steps", "flow_time_sampling", "action_loss_weight",
                    "language", "tasks", "instruction", "d_model", "n_layer", "n_head", "mlp_ratio",
                    "dropout")  # fmt: skip
