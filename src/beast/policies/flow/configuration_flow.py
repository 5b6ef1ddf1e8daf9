"""Configuration of the flow-matching policies: Flow (raw action chunks) and BEAST-Flow (continuous BEAST tokens)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from beast._config import bounded
from beast.models.flow_matching import FLOW_TIME_SAMPLINGS
from beast.policies.config import PolicyConfig, TokenizerFields, check_continuous
from beast.policies.observation import check_language_fields
from beast.tokenizer_registry import TokenizerChoice

__all__ = ["BeastFlowConfig", "FlowConfig"]


@dataclass
class FlowConfig(PolicyConfig):
    """Flow: a conditional flow-matching head that generates the normalised chunk of T actions from noise.

    The network is BEAST-D's (``beast.policies.beast_d``) with a continuous output: the
    observation tokens (language, proprio, object pose or one FiLM-ResNet-18 token per camera)
    form a prefix that attends only to itself, so it is encoded once per chunk; the generated
    tokens (one per action, each a D-vector mixed with the flow time by an MLP, as pi0's action
    expert) attend to the prefix and to each other, and a linear head reads their velocity.
    Observations, output and inference fields: see :class:`~beast.policies.config.PolicyConfig`.

    Language
        language, language_model, tasks, instruction: as for BEAST-D
            (:class:`~beast.policies.beast_d.BeastDConfig`).
    Network
        d_model, n_layer, n_head, mlp_ratio, dropout: the transformer (BEAST-D's sizes).
    Flow matching (:mod:`beast.models.flow_matching`)
        num_flow_steps: Euler steps K from noise to a chunk at inference (pi0: 10).
        flow_time_sampling: training times, ``"beta"`` (pi0's Beta(1.5, 1), more weight on
            noisy inputs), ``"uniform"`` (rectified flow) or ``"logit_normal"`` (SD3).
    """

    language: str = "task"
    language_model: str | None = None
    tasks: tuple[str, ...] = ()
    instruction: str = ""
    d_model: int = bounded(256, ge=1)
    n_layer: int = bounded(6, ge=1)
    n_head: int = bounded(8, ge=1)
    mlp_ratio: int = bounded(4, ge=1)
    dropout: float = bounded(0.1, ge=0, lt=1)
    num_flow_steps: int = bounded(10, ge=1)
    flow_time_sampling: Literal["beta", "uniform", "logit_normal"] = "beta"

    type: str = field(default="flow", init=False)

    def language_from_data(self, tasks: tuple[str, ...]) -> dict[str, Any]:
        """``tasks`` (and, for single-task data, ``instruction``) where left empty."""
        changes = dict(super().language_from_data(tasks))
        if tasks and not self.tasks:
            changes["tasks"] = tasks
        if len(tasks) == 1 and not self.instruction:
            changes["instruction"] = tasks[0]
        return changes

    def __post_init__(self) -> None:
        super().__post_init__()
        check_language_fields(self)
        if self.d_model % self.n_head or self.d_model % 2:
            raise ValueError(f"`d_model` ({self.d_model}) expected an even multiple of `n_head` ({self.n_head})")
        if self.flow_time_sampling not in FLOW_TIME_SAMPLINGS:
            raise ValueError(
                f"`flow_time_sampling` expected one of {FLOW_TIME_SAMPLINGS}, got {self.flow_time_sampling!r}"
            )

    @property
    def num_generated_tokens(self) -> int:
        """Tokens the flow generates per chunk: one per action."""
        return self.chunk_size


@dataclass
class BeastFlowConfig(TokenizerFields, FlowConfig):
    """BEAST-Flow: the Flow network generating the continuous BEAST control points instead of the actions.

    The first control point of every joint is the last executed action (fixed, not generated),
    so the flow generates the other N - 1 points of every DoF (one token each, a D-vector, in
    the tokenizer's normalised units); with ``gripper_dims`` it generates all N (the grippers'
    first values are not fixed) and the joints' first point is ignored.
    :meth:`beast.BeastTokenizer.decode_continuous` turns them into the T-step chunk; the
    executor's ``match_velocity`` (``beast eval --c1``) also fixes the second point (C1).

    Tokenizer
        tokenizer: BEAST with its own settings (``policy.tokenizer.num_basis`` ...), as for BEAST-ACT.
    Loss
        action_loss_weight: weight of an L1 on the chunk decoded from the one-step estimate of
            the control points (``x_t + (1 - t) v``), tokenizer-normalised units, added to the
            flow loss on the control points; 0 (off) by default.
    """

    tokenizer: TokenizerChoice = "beast"  # type: ignore[assignment]  # a name or mapping, made a choice
    action_loss_weight: float = bounded(0.0, ge=0)

    type: str = field(default="beast-flow", init=False)

    def __post_init__(self) -> None:
        self.choose_tokenizer()
        super().__post_init__()
        check_continuous(self.tokenizer)
        self.check_tokenizer()

    @property
    def num_generated_tokens(self) -> int:
        """N - 1 control points per DoF (all N with grippers), one token of D values each."""
        return self.num_basis - (not self.gripper_dims)
