"""Configuration of BEAST-D: a small transformer over observation and action tokens, trained from scratch."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from beast._config import bounded
from beast.models.text import TEXT_ENCODERS
from beast.policies.tokens import ActionTokensConfig

__all__ = ["PRESETS", "BeastDConfig"]


@dataclass
class BeastDConfig(ActionTokensConfig):
    """BEAST-D (the paper's Figure 7) and its autoregressive and binning variants on the same network.

    Observations, output and inference fields: see :class:`~beast.policies.config.PolicyConfig`;
    action tokens and decoding: :class:`~beast.policies.tokens.ActionTokensConfig` (``decoding=
    "parallel"``: N·D learned query tokens after the observation, bidirectional attention, one
    forward pass; ``"autoregressive"``: the tokens themselves after the observation, causal).
    The observation tokens are a language token, a proprio token (two-layer MLP of the joint
    positions) and, with ``obs="state"``, an object-pose token (two-layer MLP), or with
    ``obs="pixels"`` one token per camera from its own FiLM-ResNet-18 (FiLM on the language
    embedding after every residual block, then global average pooling).

    Language (the instruction of a sample: its ``task`` in the batch, else ``instruction``)
        language: ``"task"`` (a learned embedding per instruction of ``tasks``, one shared
            embedding when ``tasks`` is empty; works offline), ``"clip"`` or ``"sentence"``
            (a frozen text encoder of :class:`~beast.models.text.TextEncoder` embeds
            ``tasks`` and ``instruction`` once, at construction).
        language_model: hub id or local folder of the text encoder (default per kind).
        tasks: the instructions the policy knows; ``beast train`` sets them from the data's
            episode tasks (LeRobot ``tasks``). Other instructions raise ``ValueError``.
    Network
        d_model, n_layer, n_head, mlp_ratio, dropout: the transformer (the paper: 256, 6, 8,
            4, 0.1 on attention, residual and MLP).
    """

    language: str = "task"
    language_model: str | None = None
    tasks: tuple[str, ...] = ()
    d_model: int = bounded(256, ge=1)
    n_layer: int = bounded(6, ge=1)
    n_head: int = bounded(8, ge=1)
    mlp_ratio: int = bounded(4, ge=1)
    dropout: float = bounded(0.1, ge=0, lt=1)

    type: str = field(default="beast-d", init=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.language not in ("task", *TEXT_ENCODERS):
            raise ValueError(f"`language` expected one of {('task', *TEXT_ENCODERS)}, got {self.language!r}")
        if len(set(self.tasks)) != len(self.tasks) or not all(isinstance(t, str) and t for t in self.tasks):
            raise ValueError(f"`tasks` expected distinct non-empty strings, got {self.tasks!r}")
        if self.language != "task" and not (self.instruction or self.tasks):
            raise ValueError(f"`instruction` or `tasks` expected with language={self.language!r}")
        if self.d_model % self.n_head:
            raise ValueError(f"`d_model` ({self.d_model}) expected a multiple of `n_head` ({self.n_head})")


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
