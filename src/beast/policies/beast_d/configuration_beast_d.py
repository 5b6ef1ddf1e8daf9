"""Configuration of BEAST-D: a small transformer over observation and action tokens, trained from scratch."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from beast.models.text import TEXT_ENCODERS
from beast.policies.config import PolicyConfig

__all__ = ["PRESETS", "BeastDConfig"]


@dataclass
class BeastDConfig(PolicyConfig):
    """BEAST-D (the paper's Figure 7) and its autoregressive and binning variants on the same network.

    Observations, output and inference fields: see :class:`~beast.policies.config.PolicyConfig`.
    The observation tokens are a language token, a proprio token (two-layer MLP of the joint
    positions) and, with ``obs="state"``, an object-pose token (two-layer MLP), or with
    ``obs="pixels"`` one token per camera from its own FiLM-ResNet-18 (FiLM on the language
    embedding after every residual block, then global average pooling).

    Action tokens
        action_tokens: ``"beast"`` (N·D BEAST tokens, the first control point fixed to the last
            executed action at decoding) or ``"binning"`` (T·D tokens of
            :class:`~beast.baselines.BinningTokenizer`, the paper's Binning baseline).
        decoding: ``"parallel"`` (N·D learned query tokens after the observation, bidirectional
            attention, one forward pass: BEAST-D) or ``"autoregressive"`` (the tokens
            themselves after the observation, causal attention, teacher forcing, greedy
            decoding with a KV cache: BEAST-AR / Binning-AR).
        num_basis, degree, gripper_dims: the BEAST tokenizer (ignored by binning). No
            ``gripper_dims`` by default: ALOHA's grippers move in ramps (see the README).
        vocab_size: bins per value (256).
    Language
        language: ``"task"`` (one learned embedding: single-task data, works offline),
            ``"clip"`` or ``"sentence"`` (a frozen text encoder of
            :class:`~beast.models.text.TextEncoder` embeds ``instruction`` once).
        language_model: hub id or local folder of the text encoder (default per kind).
        instruction: the task's instruction.
    Network
        d_model, n_layer, n_head, mlp_ratio, dropout: the transformer (the paper: 256, 6, 8,
            4, 0.1 on attention, residual and MLP).
    """

    action_tokens: str = "beast"
    decoding: str = "parallel"
    num_basis: int = 15
    degree: int = 4
    gripper_dims: tuple[int, ...] = ()
    vocab_size: int = 256
    language: str = "task"
    language_model: str | None = None
    instruction: str = ""
    d_model: int = 256
    n_layer: int = 6
    n_head: int = 8
    mlp_ratio: int = 4
    dropout: float = 0.1

    type: str = field(default="beast-d", init=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.gripper_dims = tuple(self.gripper_dims)
        if self.action_tokens not in ("beast", "binning"):
            raise ValueError(f"`action_tokens` expected 'beast' or 'binning', got {self.action_tokens!r}")
        if self.decoding not in ("parallel", "autoregressive"):
            raise ValueError(f"`decoding` expected 'parallel' or 'autoregressive', got {self.decoding!r}")
        if self.language not in ("task", *TEXT_ENCODERS):
            raise ValueError(f"`language` expected one of {('task', *TEXT_ENCODERS)}, got {self.language!r}")
        if self.language != "task" and not self.instruction:
            raise ValueError(f"`instruction` expected a non-empty string with language={self.language!r}")
        if self.d_model % self.n_head:
            raise ValueError(f"`d_model` ({self.d_model}) expected a multiple of `n_head` ({self.n_head})")
        if self.action_tokens == "beast" and not self.degree + 1 <= self.num_basis <= self.chunk_size:
            raise ValueError(
                f"`num_basis` expected in [degree + 1 = {self.degree + 1}, chunk_size = {self.chunk_size}], "
                f"got {self.num_basis}"
            )
        if self.vocab_size < 2:
            raise ValueError(f"`vocab_size` expected >= 2, got {self.vocab_size}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"`dropout` expected in [0, 1), got {self.dropout}")

    @property
    def slots(self) -> int:
        """Token groups of D values: N control points (BEAST) or T steps (binning)."""
        return self.num_basis if self.action_tokens == "beast" else self.chunk_size

    @property
    def num_action_tokens(self) -> int:
        """Tokens per chunk: N·D (BEAST) or T·D (binning)."""
        return self.slots * self.action_dim


_ADAMW = {"betas": [0.9, 0.999], "weight_decay": 0.05}
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    # The paper's BEAST-D hyperparameters (appendix, real-robot table): AdamW 3e-4, betas
    # (0.9, 0.999), weight decay 0.05, no EMA; batch 256 needs a GPU.
    "default": {
        "train": {**_ADAMW, "batch_size": 256, "lr": 3e-4, "lr_backbone": 3e-4, "steps": 60_000, "warmup_steps": 1000},
        "policy": {},
    },
    # Minutes on 2 CPU cores: a narrower network, no dropout (its masks cost half a step on CPU).
    "cpu": {
        "train": {
            **_ADAMW,
            **{"batch_size": 16, "lr": 3e-4, "lr_backbone": 1e-4, "steps": 3000, "warmup_steps": 100},
            **{"log_every": 25, "save_every": 1000},
        },
        "policy": {"d_model": 128, "n_layer": 4, "n_head": 4, "dropout": 0.0},
    },
}
