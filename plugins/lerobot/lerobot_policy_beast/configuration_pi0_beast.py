"""``--policy.type=pi0_beast``: LeRobot's pi0-FAST with BEAST tokens (LeRobot 0.7 and later).

Everything of pi0-FAST is kept (PaliGemma backbone, prompt with the discretised state, processors,
training loss, autoregressive decoding with a KV cache, optimiser and schedule); the action
tokenizer is a :class:`beast.processing.BeastProcessor` fitted on the training dataset's
standardised actions when the policy is first built (kept in ``tokenizer_json``), instead of FAST
loaded by name. A chunk is always ``num_basis * D`` tokens, so ``decoding="parallel"`` predicts all
of them in one pass of the backbone (the action block attends bidirectionally, every position
predicting its own token), and each decoded chunk continues from the last executed action: the
spline's first control point is set there (the robot's pose before an episode's first chunk).
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.pi0_fast.configuration_pi0_fast import PI0FastConfig

__all__ = ["PI0BeastConfig"]

DECODINGS = ("autoregressive", "parallel")


@PreTrainedConfig.register_subclass("pi0_beast")
@dataclass
class PI0BeastConfig(PI0FastConfig):
    """pi0-FAST's fields, plus the BEAST tokenizer's and the decoding.

    ``num_basis`` control points per DoF of a spline of ``degree`` (``gripper_dims``: DoFs coded as
    open/close switches), quantised into ``beast_vocab_size`` bins; ``decoding``: ``autoregressive``
    (pi0-FAST's loop, one token per backbone step) or ``parallel`` (one backbone pass for the chunk;
    train and evaluate with the same). ``action_tokenizer_name`` is not used.
    """

    num_basis: int = 15
    degree: int = 4
    gripper_dims: tuple[int, ...] = ()
    beast_vocab_size: int = 256
    decoding: str = "autoregressive"
    action_tokenizer_name: str = ""
    tokenizer_json: str | None = None  # the fitted BEAST tokenizer; set when the policy is first built
    action_space_json: str | None = None  # the dataset's ActionSpace; set when the policy is first built
    start_action_map: list[list[float]] | None = None  # (2, D) start action from the standardised state

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.decoding not in DECODINGS:
            raise ValueError(f"`decoding` expected one of {DECODINGS}, got {self.decoding!r}")
        if self.beast_vocab_size < 2:
            raise ValueError(f"`beast_vocab_size` expected >= 2, got {self.beast_vocab_size}")
