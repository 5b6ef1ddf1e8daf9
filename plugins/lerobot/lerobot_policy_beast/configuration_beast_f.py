"""``--policy.type=beast_f``: BEAST-F (Florence-2 predicting BEAST tokens, the paper's VLA) for LeRobot."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from lerobot_policy_beast._base import BeastLeRobotConfig, mirror_core_fields

__all__ = ["BeastFConfig"]


@PreTrainedConfig.register_subclass("beast_f")
@dataclass
@mirror_core_fields("beast-f")
class BeastFConfig(BeastLeRobotConfig):
    """BEAST-F for LeRobot: camera images and the instruction into Florence-2, BEAST tokens out.

    The fields mirror :class:`beast.policies.beast_f.BeastFConfig` (``docs/policies.md``):
    ``vlm`` is a hub id or local folder of Florence-2 weights, or ``"tiny"`` (random, for tests);
    each sample's ``task`` is the instruction of the prompt (``instruction`` when a batch has none).
    Needs camera features (``observation.images.<name>``).
    """

    def validate_features(self) -> None:
        super().validate_features()
        if not self.image_features:
            raise ValueError("beast_f expected camera features (`observation.images.<name>`); the dataset has none")
