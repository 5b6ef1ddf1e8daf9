"""``--policy.type=beast_d``: BEAST-D (a transformer over observation tokens predicting BEAST tokens) for LeRobot."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from lerobot_policy_beast._base import BeastLeRobotConfig

__all__ = ["BeastDConfig"]


@PreTrainedConfig.register_subclass("beast_d")
@dataclass
class BeastDConfig(BeastLeRobotConfig):
    """BEAST-D for LeRobot: discrete BEAST tokens decoded in parallel (or autoregressively).

    The fields mirror :class:`beast.policies.beast_d.BeastDConfig` (``docs/policies.md``);
    ``language="task"`` learns one embedding per instruction of the dataset (its tasks, stored in
    ``tasks`` when the policy is first built), read from each sample's ``task``.
    """

    decoding: str = "parallel"
    fix_first_point: bool = True
    vocab_size: int = 256
    language: str = "task"
    tasks: tuple[str, ...] = ()
    instruction: str = ""
    d_model: int = 256
    n_layer: int = 6
    n_head: int = 8
    mlp_ratio: int = 4
    dropout: float = 0.1

    MODEL_FIELDS = (*BeastLeRobotConfig.MODEL_FIELDS, "decoding", "fix_first_point", "vocab_size", "language",
                    "tasks", "instruction", "d_model", "n_layer", "n_head", "mlp_ratio", "dropout")  # fmt: skip
