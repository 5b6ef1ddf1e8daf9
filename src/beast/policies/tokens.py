"""What the policies that classify discrete action tokens share (BEAST-D, BEAST-F).

:class:`ActionTokensConfig` holds the tokenizer choice and the decoding mode,
:func:`make_tokenizer` builds the tokenizer, and :class:`TokenPolicy` implements the loss, the
metrics and the decoding to actions around a subclass's ``logits`` and ``predict_tokens``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from beast.baselines import BinningTokenizer
from beast.models.standardizer import Standardizer
from beast.policies.config import PolicyConfig
from beast.tokenizer import BeastTokenizer

__all__ = ["ActionTokensConfig", "TokenPolicy", "make_tokenizer"]


@dataclass
class ActionTokensConfig(PolicyConfig):
    """Action tokens
    action_tokens: ``"beast"`` (N·D BEAST tokens, the first control point fixed to the last
        executed action at decoding) or ``"binning"`` (T·D tokens of
        :class:`~beast.baselines.BinningTokenizer`, the paper's Binning baseline).
    decoding: ``"parallel"`` (one pass over learned action queries, bidirectional attention)
        or ``"autoregressive"`` (causal, teacher forcing, greedy decoding with a KV cache).
    num_basis, degree, gripper_dims: the BEAST tokenizer (ignored by binning). No
        ``gripper_dims`` by default: ALOHA's grippers move in ramps (see the README).
    vocab_size: bins per value (256).
    """

    action_tokens: str = "beast"
    decoding: str = "parallel"
    num_basis: int = 15
    degree: int = 4
    gripper_dims: tuple[int, ...] = ()
    vocab_size: int = 256

    def __post_init__(self) -> None:
        super().__post_init__()
        self.gripper_dims = tuple(self.gripper_dims)
        if self.action_tokens not in ("beast", "binning"):
            raise ValueError(f"`action_tokens` expected 'beast' or 'binning', got {self.action_tokens!r}")
        if self.decoding not in ("parallel", "autoregressive"):
            raise ValueError(f"`decoding` expected 'parallel' or 'autoregressive', got {self.decoding!r}")
        if self.action_tokens == "beast" and not self.degree + 1 <= self.num_basis <= self.chunk_size:
            raise ValueError(
                f"`num_basis` expected in [degree + 1 = {self.degree + 1}, chunk_size = {self.chunk_size}], "
                f"got {self.num_basis}"
            )
        if self.vocab_size < 2:
            raise ValueError(f"`vocab_size` expected >= 2, got {self.vocab_size}")

    @property
    def slots(self) -> int:
        """Token groups of D values: N control points (BEAST) or T steps (binning)."""
        return self.num_basis if self.action_tokens == "beast" else self.chunk_size

    @property
    def num_action_tokens(self) -> int:
        """Tokens per chunk: N·D (BEAST) or T·D (binning); token ``k * D + d`` belongs to slot ``k``, DoF ``d``."""
        return self.slots * self.action_dim


def make_tokenizer(config: ActionTokensConfig) -> BeastTokenizer | BinningTokenizer:
    """The (unfitted) tokenizer of a config: BEAST or, for the baseline, chunk binning."""
    if config.action_tokens == "beast":
        return BeastTokenizer(
            config.action_dim, config.chunk_size, config.num_basis, config.degree,
            vocab_size=config.vocab_size, gripper_dims=config.gripper_dims,
        )  # fmt: skip
    return BinningTokenizer(config.action_dim, config.chunk_size, config.vocab_size)


class TokenPolicy(nn.Module):
    """Cross-entropy on action tokens and decoding to actions; subclasses provide the network.

    Subclasses call ``super().__init__(config, tokenizer)`` and implement ``logits(batch,
    tokens=None) -> (B, L, vocab_size)`` (teacher-forced on ``tokens`` when autoregressive)
    and ``predict_tokens(batch) -> (B, L)``.
    """

    def __init__(self, config: ActionTokensConfig, tokenizer: BeastTokenizer | BinningTokenizer | None) -> None:
        super().__init__()
        self.config = config
        expected = make_tokenizer(config)
        if tokenizer is None or type(tokenizer) is not type(expected) or tokenizer.config != expected.config:
            got = "None" if tokenizer is None else f"{type(tokenizer).__name__}({tokenizer.config})"
            raise ValueError(f"`tokenizer` expected a fitted {type(expected).__name__}({expected.config}), got {got}")
        if not tokenizer.is_fitted:
            raise ValueError("`tokenizer` expected a fitted tokenizer (call fit on the training actions)")
        self.tokenizer = tokenizer
        self.qpos_norm = Standardizer(config.state_dim)
        self.action_norm = Standardizer(config.action_dim)  # only for the reported L1

    def set_normalization(self, stats: dict[str, dict]) -> None:
        """Install mean/std of ``qpos``, ``action`` and (when present) ``env_state``, from the training data."""
        self.qpos_norm.set_stats(stats["qpos"]["mean"], stats["qpos"]["std"])
        self.action_norm.set_stats(stats["action"]["mean"], stats["action"]["std"])
        if hasattr(self, "env_norm"):
            self.env_norm.set_stats(stats["env_state"]["mean"], stats["env_state"]["std"])

    def logits(self, batch: dict[str, torch.Tensor], tokens: torch.Tensor | None = None) -> torch.Tensor:
        raise NotImplementedError

    def predict_tokens(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        raise NotImplementedError

    def target_tokens(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """(B, L) int64 tokens of the demonstrated chunks (BEAST: first control point at the previous action)."""
        if self.config.action_tokens == "beast":
            return self.tokenizer.encode(batch["action"], init_action=batch["prev_action"])
        return self.tokenizer.encode(batch["action"])

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """Training loss (mean cross-entropy per token, nats) and metrics as floats.

        ``accuracy``: of the argmax tokens; ``l1``: mean/std-unit L1 of the chunk decoded from
        them (padded steps masked; teacher-forced for the autoregressive variants).
        """
        tokens = self.target_tokens(batch)
        logits = self.logits(batch, tokens)
        loss = F.cross_entropy(logits.flatten(0, 1).float(), tokens.flatten())
        with torch.no_grad():
            pred = logits.argmax(-1)
            chunk = self.decode_tokens(pred, batch["prev_action"])
            valid = (~batch["action_is_pad"]).unsqueeze(-1).to(chunk.dtype)
            err = (self.action_norm(chunk) - self.action_norm(batch["action"])).abs()
            l1 = (err * valid).sum() / (valid.sum() * chunk.shape[-1])
            accuracy = (pred == tokens).float().mean()
        return loss, {"ce": float(loss.detach()), "accuracy": float(accuracy), "l1": float(l1)}

    def decode_tokens(
        self, tokens: torch.Tensor, init_action: torch.Tensor, init_velocity: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Raw chunks (B, T, D) float32 from tokens (B, L); binning ignores ``init_action`` / ``init_velocity``."""
        if self.config.action_tokens == "binning":  # no continuity constraint to apply
            return self.tokenizer.decode(tokens, dtype=torch.float32)
        cfg = self.config
        return self.tokenizer.decode(
            tokens,
            init_action=init_action,
            init_velocity=init_velocity,
            duration=cfg.chunk_size / cfg.control_hz if init_velocity is not None else None,
            dtype=torch.float32,
        )

    @torch.no_grad()
    def predict_action_chunk(
        self,
        batch: dict[str, torch.Tensor],
        init_action: torch.Tensor | None = None,
        init_velocity: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Raw joint-position chunks (B, T, D) float32.

        ``init_action`` (B, D): the last executed actions, where BEAST fixes the first control
        point (default ``qpos``); ``init_velocity`` (B, D) raw units per second also fixes the
        second (C1). Binning ignores both.
        """
        tokens = self.predict_tokens(batch)
        return self.decode_tokens(tokens, batch["qpos"] if init_action is None else init_action, init_velocity)
