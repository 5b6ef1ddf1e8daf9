"""What every policy module shares: its config, the standardisers of joints, object pose and actions.

:class:`ChunkPolicy` builds them from the config (checking that a state-observation policy has an
object pose), installs the training data's statistics (:meth:`~ChunkPolicy.set_normalization`)
and turns camera images into floats (:func:`images_to_float`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from beast.action_space import start_action
from beast.models.standardizer import Standardizer
from beast.policies.config import PolicyConfig
from beast.tokenizer import BeastTokenizer

__all__ = ["ChunkPolicy", "backbone_split", "continuous_tokenizer", "decoded_action_l1", "images_to_float"]


def backbone_split(
    named_parameters: Iterable[tuple[str, nn.Parameter]], *, trainable_only: bool = False
) -> tuple[list[nn.Parameter], list[nn.Parameter]]:
    """``(backbone, rest)``: a parameter belongs to a backbone when a module on its path is called ``backbone``.

    The one rule for ``lr_backbone``: ``beast train`` and the LeRobot plugin's optimiser groups
    (``backbone.conv1.weight``, ``obs.backbone.0.conv1.weight`` and ``model.backbone.fc.bias`` are
    backbone parameters, ``backbones_norm.weight`` is not). ``trainable_only`` leaves out frozen ones.
    """
    backbone, rest = [], []
    for name, param in named_parameters:
        if trainable_only and not param.requires_grad:
            continue
        (backbone if "backbone" in name.split(".") else rest).append(param)
    return backbone, rest


def continuous_tokenizer(config: Any) -> BeastTokenizer:
    """The BEAST tokenizer of a policy that predicts continuous control points (BEAST-ACT, BEAST-Flow)."""
    return config.tokenizer.build(config.action_dim, config.chunk_size)


def images_to_float(images: torch.Tensor) -> torch.Tensor:
    """Camera images (..., 3, H, W) as floats in [0, 1]: uint8 is divided by 255, floats pass as they are."""
    return images.float() / 255.0 if images.dtype == torch.uint8 else images


def decoded_action_l1(
    tokenizer: Any,
    control_points: torch.Tensor,
    batch: dict[str, torch.Tensor],
    valid: torch.Tensor,
    scale: torch.Tensor | None = None,
) -> torch.Tensor:
    """L1 between the chunk decoded from continuous BEAST tokens and the demonstrated one.

    ``control_points`` (B, N, D) normalised, decoded by ``tokenizer`` (a fitted
    :class:`~beast.BeastTokenizer`) with the first point at ``batch["prev_action"]``; the error
    is divided by ``scale`` (D,) (default: the tokenizer's half range, its normalised units) and
    averaged over the steps weighted by ``valid`` (B, T, 1) (1 where real, 0 at padding).
    """
    # Decoded in float32 even under a bf16 autocast (the spline's basis would lose the 1/255 steps).
    with torch.autocast(control_points.device.type, enabled=False):
        if control_points.dtype in (torch.bfloat16, torch.float16):
            control_points = control_points.float()
        decoded = tokenizer.decode_continuous(control_points, init_action=batch["prev_action"])  # (B, T, D) raw
        err = (decoded - batch["action"]).abs() / (tokenizer.normalizer.scale_like(decoded) if scale is None else scale)
        return (err * valid.float()).sum() / (valid.sum() * control_points.shape[-1])


def gripper_points_l1(
    pred: torch.Tensor, target: torch.Tensor, gripper_dims: Sequence[int], action_dim: int
) -> torch.Tensor | None:
    """L1 on the control points of declared grippers (B, N, D), weighted as their share of the D DoFs; or ``None``.

    A declared gripper decodes through a threshold (its state and switch times), so a loss on
    decoded actions gives its outputs no gradient: a policy that regresses continuous BEAST
    control points learns its grippers from their encoding instead.
    """
    grippers = sorted({d % action_dim for d in gripper_dims})
    if not grippers:
        return None
    return F.l1_loss(pred[..., grippers].float(), target[..., grippers].float()) * len(grippers) / action_dim


@dataclass(frozen=True)
class ChunkCapabilities:
    """What a chunk-predicting model can do beyond predicting a chunk (what the ChunkExecutor reads).

    Attributes
    ----------
    continuation : bool
        Its chunks are BEAST splines (``model.tokenizer`` has ``continue_actions``): the ``beast``
        strategy corrects them to continue the committed actions.
    guidance : bool
        ``predict_action_chunk`` takes ``guide=(leftover, steps)`` (guided flow sampling): the
        ``rtc`` strategy.
    max_delay : int
        The inference delay (control steps) it was trained for: it reads the committed actions
        (``predict_action_chunk(..., committed=)``), and a longer delay is refused. 0: none.
    """

    continuation: bool = False
    guidance: bool = False
    max_delay: int = 0


def capabilities_of(model: Any) -> ChunkCapabilities:
    """What ``model`` declares (:attr:`ChunkPolicy.capabilities`); a model that declares nothing can do none."""
    declared = getattr(model, "capabilities", None)
    if declared is None:
        return ChunkCapabilities()
    if not isinstance(declared, ChunkCapabilities):
        raise TypeError(f"`{type(model).__name__}.capabilities` expected ChunkCapabilities, got {declared!r:.60}")
    return declared


class ChunkPolicy(nn.Module):
    """Base of the policy modules: ``config``, ``qpos_norm``, ``action_norm`` and, with ``obs="state"``, ``env_norm``.

    ``action_norm`` standardises actions where a policy needs mean/std units (ACT's regression
    target, the L1 the token policies report).

    The contract every policy module keeps (``beast train``, :class:`~beast.policies.ChunkExecutor`,
    the evaluation and the LeRobot plugin rely on it):

    * ``__init__(config, tokenizer)``: ``tokenizer`` is what the policy's registry entry makes,
      fitted (``None`` for policies without one), checked by :meth:`check_tokenizer`;
    * ``forward(batch) -> (loss, {name: float})`` on a batch of :class:`~beast.data.ChunkDataset`;
    * :meth:`predict_action_chunk`;
    * :attr:`capabilities`: what it supports beyond that (a subclass that samples with guidance sets
      ``guided_sampling``; BEAST continuation follows from its tokenizer's registration, the delay it
      was trained for from its config's ``trained_delay``).
    """

    guided_sampling: ClassVar[bool] = False  # predict_action_chunk takes guide= (flow policies)

    @property
    def capabilities(self) -> ChunkCapabilities:
        """What :class:`~beast.policies.ChunkExecutor` may ask of this policy (declared, never probed)."""
        from beast.tokenizer_registry import TOKENIZERS

        tokenizer = getattr(self, "tokenizer", None)
        spec = None if tokenizer is None else TOKENIZERS.for_class(type(tokenizer).__name__)
        return ChunkCapabilities(
            continuation=bool(spec is not None and spec.continuity),
            guidance=self.guided_sampling,
            max_delay=self.config.trained_delay,
        )

    def predict_action_chunk(
        self,
        batch: dict[str, Any],
        init_action: torch.Tensor | None = None,
        init_velocity: torch.Tensor | None = None,
        *,
        return_valid: bool = False,
    ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """Raw action chunks (B, T, D) for a batch of observations; with ``return_valid`` also (B,) bool.

        ``init_action`` (B, D): the last executed actions, where a BEAST policy fixes the first
        control point (default :meth:`start_action`: nothing executed yet); ``init_velocity``
        (B, D), raw units per second, also fixes the second (C1). Policies without a spline ignore
        both. A chunk marked invalid (a FAST sequence that does not decode) is never executed.
        """
        raise NotImplementedError

    def check_tokenizer(self, tokenizer: Any, expected: Any) -> None:
        """Refuse a ``tokenizer`` other than ``expected``'s type and config, fitted (``expected=None``: none needed)."""
        if expected is None:
            return
        if tokenizer is None or type(tokenizer) is not type(expected) or tokenizer.config != expected.config:
            got = "None" if tokenizer is None else f"{type(tokenizer).__name__}({getattr(tokenizer, 'config', '?')})"
            raise ValueError(f"`tokenizer` expected a fitted {type(expected).__name__}({expected.config}), got {got}")
        if not tokenizer.is_fitted:
            raise ValueError("`tokenizer` expected a fitted tokenizer (call fit on the training actions)")

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self.config = config
        self.qpos_norm = Standardizer(config.state_dim)
        self.action_norm = Standardizer(config.action_dim)
        if config.obs == "state":
            if config.env_state_dim < 1:
                raise ValueError(
                    f"`env_state_dim` expected >= 1 with obs='state' (the object pose; the data has none), "
                    f"got {config.env_state_dim}: train with obs='pixels' or on data with an environment state"
                )
            self.env_norm = Standardizer(config.env_state_dim)

    def start_action(self, batch: dict[str, Any]) -> torch.Tensor:
        """(B, D) the action before the first of an episode, from ``batch["qpos"]`` (the config's action space)."""
        return start_action(self.config.action_space, batch["qpos"], self.config.action_dim)

    def instructions(self, batch: dict[str, Any], size: int) -> list[str]:
        """The instruction of each of the ``size`` samples: ``batch["task"]``, else ``config.instruction``."""
        tasks = batch.get("task")
        if tasks is None:
            return [getattr(self.config, "instruction", "")] * size
        if isinstance(tasks, str) or len(tasks) != size or not all(isinstance(t, str) for t in tasks):
            raise ValueError(f"`batch['task']` expected a list of {size} strings, got {tasks!r}")
        return list(tasks)

    def instruction_rows(self, batch: dict[str, Any], size: int, names: Sequence[str]) -> torch.Tensor:
        """(B,) int64: the row in ``names`` of each sample's instruction (:meth:`instructions`).

        An instruction that is not among ``names`` raises ``ValueError`` naming the ones it knows.
        """
        rows = []
        for text in self.instructions(batch, size):
            if text not in names:
                raise ValueError(
                    f"instruction {text!r} (batch['task'] or config.instruction) expected one of the "
                    f"{len(names)} this policy was built with: {list(names)}"
                )
            rows.append(list(names).index(text))
        return torch.tensor(rows, dtype=torch.long)

    def set_normalization(self, stats: dict[str, dict[str, Any]]) -> None:
        """Install mean/std of ``qpos``, ``action`` and (state setting) ``env_state``, from the training data."""
        self.qpos_norm.set_stats(stats["qpos"]["mean"], stats["qpos"]["std"])
        self.action_norm.set_stats(stats["action"]["mean"], stats["action"]["std"])
        if hasattr(self, "env_norm"):
            self.env_norm.set_stats(stats["env_state"]["mean"], stats["env_state"]["std"])
