"""``--policy.type=beast_act``: BEAST-ACT (ACT regressing B-spline control points) as a LeRobot policy config.

The network and the tokenizer are this repository's (``beast.policies.act``, ``beast.BeastTokenizer``);
this config carries the fields a LeRobot user sets, and the tokenizer fitted on the dataset
(``tokenizer_json``, filled when the policy is first built and saved in ``config.json``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import NormalizationMode
from lerobot.optim.optimizers import AdamWConfig

__all__ = ["BeastACTConfig"]


@PreTrainedConfig.register_subclass("beast_act")
@dataclass
class BeastACTConfig(PreTrainedConfig):
    """BEAST-ACT for LeRobot. Inputs: ``observation.state`` and either camera images
    (``observation.images.*``) or ``observation.environment_state``; output: ``action``.

    The fields mirror :class:`beast.policies.act.BeastACTConfig` (see ``docs/policies.md``):
    ``chunk_size`` actions per chunk, ``n_action_steps`` of them executed before replanning,
    ``num_basis`` control points per DoF of a degree-``degree`` B-spline, ``gripper_dims`` binary
    grippers, the transformer sizes, the CVAE (``use_vae``, ``latent_dim``, ``kl_weight``) and
    ``beast_loss`` (``"actions"``, ``"control_points"`` or ``"both"``). State and actions are
    standardised by LeRobot's processors (mean / std of the dataset); the first control point of
    every chunk is fixed to the last executed action, as in ``beast train``.
    """

    n_obs_steps: int = 1
    chunk_size: int = 100
    n_action_steps: int = 100
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,  # the backbone takes [0, 1] images, as in beast train
            "STATE": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MEAN_STD,
        }
    )
    num_basis: int = 15
    degree: int = 4
    gripper_dims: tuple[int, ...] = ()
    beast_loss: str = "actions"
    hidden_dim: int = 512
    n_heads: int = 8
    dim_feedforward: int = 3200
    n_encoder_layers: int = 4
    n_decoder_layers: int = 7
    n_vae_encoder_layers: int = 4
    pre_norm: bool = False
    use_vae: bool = True
    latent_dim: int = 32
    kl_weight: float = 10.0
    dropout: float = 0.1
    backbone_norm: str = "group"
    control_hz: float = 50.0
    optimizer_lr: float = 1e-5
    optimizer_lr_backbone: float = 1e-5
    optimizer_weight_decay: float = 1e-4
    tokenizer_json: str | None = None  # the fitted BeastTokenizer; set on first use

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_obs_steps != 1:
            raise ValueError(f"`n_obs_steps` expected 1 (one observation per chunk), got {self.n_obs_steps}")
        if not 1 <= self.n_action_steps <= self.chunk_size:
            raise ValueError(
                f"`n_action_steps` expected in [1, chunk_size={self.chunk_size}], got {self.n_action_steps}"
            )

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        if self.robot_state_feature is None:
            raise ValueError("beast_act expected an `observation.state` feature (the joint positions) in the dataset")
        if not self.image_features and self.env_state_feature is None:
            raise ValueError(
                "beast_act expected camera features (`observation.images.<name>`) or an "
                "`observation.environment_state` feature; the dataset has neither"
            )
        if self.action_feature is None:
            raise ValueError("beast_act expected an `action` feature")

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        # the action before the chunk (the last executed one, the first control point) and the chunk
        return list(range(-1, self.chunk_size))

    @property
    def reward_delta_indices(self) -> None:
        return None
