"""Configuration of ACT (Zhao et al. 2023) and BEAST-ACT (ACT that predicts BEAST control points)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from beast._config import bounded
from beast.policies.config import PolicyConfig, TokenizerFields, check_continuous
from beast.tokenizer_registry import TokenizerChoice

__all__ = ["ACTConfig", "BeastACTConfig"]


@dataclass
class ACTConfig(PolicyConfig):
    """ACT: a CVAE whose decoder is a transformer encoder-decoder predicting a chunk of actions.

    Defaults are ACT's published ones (hidden 512, 4 encoder and 7 decoder layers, 8 heads,
    feed-forward 3200, latent 32, KL weight 10, chunk 100). The published code builds 7
    decoder layers but reads the output of the first only; we use all of them.
    Observations, output and inference fields: see :class:`~beast.policies.config.PolicyConfig`;
    with ``obs="state"`` the object pose is one token (a small MLP), with ``"pixels"`` every
    ResNet-18 feature-map cell of every camera is one.

    Network
        hidden_dim, n_heads, dim_feedforward, n_encoder_layers, n_decoder_layers, dropout,
        pre_norm: the transformer (post-norm as ACT by default).
        env_projection: how the object pose (``obs="state"``) becomes its token: ``"mlp"``
            (linear, ReLU, linear: ours) or ``"linear"`` (one projection, as LeRobot's ACT).
        use_vae, latent_dim, n_vae_encoder_layers, kl_weight: the CVAE style variable
            (zero at inference).
    Task (multi-task data)
        tasks: the instructions of a multi-task dataset (``beast train`` sets them from the
            data's episode tasks when there are two or more). ACT reads no language: with two
            or more tasks, each sample's instruction (``batch["task"]``) selects a learned
            embedding that is one more encoder token, a task id. Empty (single task, ACT as
            published): no such token. Other instructions raise ``ValueError``.
    Training for inference delay (training-time real-time chunking)
        max_delay: 0 (off) or the largest inference delay, in control steps, the network is
            trained for. Each training sample then draws a delay ``d`` uniformly in
            ``0 .. max_delay`` and the network also reads the chunk's first ``d`` demonstrated
            actions (the actions that are already committed when a chunk requested ``d`` steps
            early arrives) as extra encoder tokens; at inference
            :class:`~beast.policies.ChunkExecutor` passes the committed actions
            (``predict_action_chunk(..., committed=)``). The loss is unchanged (the whole chunk).
    """

    hidden_dim: int = bounded(512, ge=1)
    n_heads: int = bounded(8, ge=1)
    dim_feedforward: int = bounded(3200, ge=1)
    n_encoder_layers: int = bounded(4, ge=1)
    n_decoder_layers: int = bounded(7, ge=1)
    dropout: float = bounded(0.1, ge=0, lt=1)
    pre_norm: bool = False
    env_projection: Literal["mlp", "linear"] = "mlp"
    use_vae: bool = True
    latent_dim: int = bounded(32, ge=1)
    n_vae_encoder_layers: int = bounded(4, ge=1)
    kl_weight: float = bounded(10.0, ge=0)
    max_delay: int = bounded(0, ge=0)
    tasks: tuple[str, ...] = ()

    type: str = field(default="act", init=False)

    def language_from_data(self, tasks: tuple[str, ...]) -> dict[str, Any]:
        """``tasks`` where left empty and the data has two or more (a single task needs no task token)."""
        changes = dict(super().language_from_data(tasks))
        if len(tasks) > 1 and not self.tasks:
            changes["tasks"] = tuple(tasks)
        return changes

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.hidden_dim % self.n_heads:
            raise ValueError(f"`hidden_dim` ({self.hidden_dim}) expected a multiple of `n_heads` ({self.n_heads})")
        if len(set(self.tasks)) != len(self.tasks) or not all(isinstance(t, str) for t in self.tasks):
            raise ValueError(f"`tasks` expected distinct instruction strings, got {self.tasks!r}")
        if not self.max_delay < self.chunk_size:
            raise ValueError(f"`max_delay` expected < chunk_size = {self.chunk_size}, got {self.max_delay}")

    @property
    def trained_delay(self) -> int:
        """``max_delay``: the network reads up to that many committed actions."""
        return self.max_delay

    @property
    def output_len(self) -> int:
        """Query tokens of the decoder: one per predicted action."""
        return self.chunk_size


@dataclass
class BeastACTConfig(TokenizerFields, ACTConfig):
    """BEAST-ACT: the ACT network with ``num_basis`` decoder queries that output continuous BEAST tokens.

    Each query predicts one control point of every DoF (normalised units, shape (N, D));
    :meth:`beast.BeastTokenizer.decode_continuous` turns them into the T-step chunk, with the
    first control point fixed to the last executed action.

    Tokenizer
        tokenizer: BEAST (``"beast"``, the one continuous-token tokenizer) with its own settings
            (:class:`~beast.BeastConfig`'s): ``policy.tokenizer.num_basis`` N control points per DoF
            (15 here, the paper's: 6.67x fewer outputs than T=100), ``degree``, ``gripper_dims``
            (DoFs encoded as binary grippers; empty by default: ALOHA's grippers move in ramps,
            which the binary encoding loses, docs/tokenizer.md, grippers), ...
    Loss
        beast_loss: ``"actions"`` (L1 between the decoded chunk and the demonstration,
            tokenizer-normalised units, padded steps masked), ``"control_points"`` (L1 on the
            fitted control points) or ``"both"`` (their sum).
        beast_loss_units: ``"tokenizer"`` (errors divided by the tokenizer's half range per
            DoF) or ``"std"`` (divided by the action standard deviation per DoF: ACT's loss
            units, so each DoF weighs, and the reconstruction term sits against the KL term,
            as in ACT).
        tail_weight: the weight of the decoded-action loss rises linearly along the chunk,
            from 1 at its first step to ``tail_weight`` at its last (1: uniform, the paper's
            loss); the mean stays a weighted mean. Not applied to the control-point loss.
            Default 2, for whole chunks executed open loop; the measurements behind it and
            where the uniform weight does better are in docs/results/aloha.md (Insertion study).
    """

    tokenizer: TokenizerChoice = "beast"  # type: ignore[assignment]  # a name or mapping, made a choice
    beast_loss: Literal["actions", "control_points", "both"] = "actions"
    beast_loss_units: Literal["tokenizer", "std"] = "tokenizer"
    tail_weight: float = bounded(2.0, gt=0)

    type: str = field(default="beast-act", init=False)

    def __post_init__(self) -> None:
        self.choose_tokenizer()
        super().__post_init__()
        check_continuous(self.tokenizer)
        self.check_tokenizer()

    @property
    def output_len(self) -> int:
        return self.num_basis
