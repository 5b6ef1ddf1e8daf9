"""``--policy.type=beast_f``: BEAST-F (Florence-2 predicting BEAST tokens, the paper's VLA) for LeRobot."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from lerobot_policy_beast._base import BeastLeRobotConfig

__all__ = ["BeastFConfig"]


@PreTrainedConfig.register_subclass("beast_f")
@dataclass
class BeastFConfig(BeastLeRobotConfig):
    """BEAST-F for LeRobot: camera images and the instruction into Florence-2, BEAST tokens out.

    The fields mirror :class:`beast.policies.beast_f.BeastFConfig` (``docs/policies.md``):
    ``vlm`` is a hub id or local folder of Florence-2 weights, or ``"tiny"`` (random, for tests);
    each sample's ``task`` is the instruction of the prompt (``instruction`` when a batch has none).
    Needs camera features (``observation.images.<name>``).
    """

    decoding: str = "parallel"
    fix_first_point: bool = True
    vocab_size: int = 256
    instruction: str = ""
    vlm: str = "florence-community/Florence-2-base"
    vlm_image_size: tuple[int, int] = (224, 224)
    freeze_vision: bool = False
    use_proprio: bool = True
    agent: str = "2-arm ALOHA"
    prompt_action_space: str = "Joint Position"
    max_prompt_tokens: int = 77

    MODEL_FIELDS = (*BeastLeRobotConfig.MODEL_FIELDS, "decoding", "fix_first_point", "vocab_size", "instruction",
                    "vlm", "vlm_image_size", "freeze_vision", "use_proprio", "agent", "prompt_action_space",
                    "max_prompt_tokens")  # fmt: skip

    def validate_features(self) -> None:
        super().validate_features()
        if not self.image_features:
            raise ValueError("beast_f expected camera features (`observation.images.<name>`); the dataset has none")
