"""``--policy.type=beast_act``: BEAST-ACT (ACT regressing B-spline control points) as a LeRobot policy config."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from lerobot_policy_beast._base import BeastLeRobotConfig, mirror_core_fields

__all__ = ["BeastACTConfig"]


@PreTrainedConfig.register_subclass("beast_act")
@dataclass
@mirror_core_fields("beast-act")
class BeastACTConfig(BeastLeRobotConfig):
    """BEAST-ACT for LeRobot. Inputs: ``observation.state`` and either camera images
    (``observation.images.*``) or ``observation.environment_state``; output: ``action``.

    The fields mirror :class:`beast.policies.act.BeastACTConfig` (``docs/policies.md``):
    ``chunk_size`` actions per chunk, ``n_action_steps`` of them executed before replanning,
    ``num_basis`` control points per DoF of a degree-``degree`` B-spline, ``gripper_dims`` binary
    grippers, the transformer sizes, the CVAE (``use_vae``, ``latent_dim``, ``kl_weight``) and
    ``beast_loss`` (``"actions"``, ``"control_points"`` or ``"both"``), ``beast_loss_units``
    (``"tokenizer"`` or ``"std"``) and ``tail_weight`` (the loss weight at the chunk's end);
    ``max_delay`` (0: off) trains for inference delays up to that many steps, the network reading
    the committed actions (real-time chunking passes the leftover's first ``inference_delay``).
    ``tasks``: the dataset's instructions (stored when the policy is first built); with two or
    more, each sample's ``task`` selects a learned task token (ACT reads no language).
    """

    optimizer_lr: float = 1e-5
    optimizer_lr_backbone: float = 1e-5
