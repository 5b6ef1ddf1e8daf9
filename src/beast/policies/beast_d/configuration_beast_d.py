"""Configuration of BEAST-D: a small transformer over observation and action tokens, trained from scratch."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from beast._config import bounded
from beast.policies.observation import check_language_fields
from beast.policies.tokens import ActionTokensConfig

__all__ = ["BeastDConfig"]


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
    Continuous outputs (the action-representation study: the same network, another head)
        decoding: also ``"regression"``: the same queries as ``"parallel"``, each read off as
            one real value (a ``Linear(d_model, 1)`` head) instead of 256 logits: the
            tokenizer's continuous representation. With ``tokenizer="beast"`` the N·D
            normalised control points (decoded with the first point fixed as ``fix_first_point``
            says), trained with an L1 on the decoded chunk in the tokenizer's units plus, for
            declared grippers, an L1 on their encoding; with ``"binning"`` the T·D per-step
            actions normalised as binning normalises them (quantiles to [-1, 1]), trained with an
            L1 on them: per-step regression.
    """

    decoding: Literal["parallel", "autoregressive", "regression"] = "parallel"  # type: ignore[assignment]

    language: str = "task"
    language_model: str | None = None
    tasks: tuple[str, ...] = ()
    d_model: int = bounded(256, ge=1)
    n_layer: int = bounded(6, ge=1)
    n_head: int = bounded(8, ge=1)
    mlp_ratio: int = bounded(4, ge=1)
    dropout: float = bounded(0.1, ge=0, lt=1)

    type: str = field(default="beast-d", init=False)

    def language_from_data(self, tasks: tuple[str, ...]) -> dict[str, Any]:
        """``tasks`` (and, for single-task data, ``instruction``) where left empty."""
        changes = super().language_from_data(tasks)
        if tasks and not self.tasks:
            changes["tasks"] = tasks
        return changes

    def __post_init__(self) -> None:
        super().__post_init__()
        check_language_fields(self)
        if self.decoding == "regression" and self.tokenizer.name not in ("beast", "binning"):
            raise ValueError(f"`decoding` 'regression' expected tokenizer 'beast' or 'binning' (a continuous "
                             f"representation), got {self.tokenizer.name!r}")  # fmt: skip
        if self.d_model % self.n_head:
            raise ValueError(f"`d_model` ({self.d_model}) expected a multiple of `n_head` ({self.n_head})")
