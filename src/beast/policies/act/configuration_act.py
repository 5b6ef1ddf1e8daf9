"""Configuration of ACT (Zhao et al. 2023) and BEAST-ACT (ACT that predicts BEAST control points)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

__all__ = ["ACTConfig", "BeastACTConfig"]


@dataclass
class ACTConfig:
    """ACT: a CVAE whose decoder is a transformer encoder-decoder predicting a chunk of actions.

    Defaults are ACT's published ones (hidden 512, 4 encoder and 7 decoder layers, 8 heads,
    feed-forward 3200, latent 32, KL weight 10, chunk 100). The published code builds 7
    decoder layers but reads the output of the first only; we use all of them.

    Observations
        obs: ``"state"`` (joint positions plus the privileged object pose through a small
            MLP, one token) or ``"pixels"`` (joint positions plus ResNet-18 features of
            ``cameras``, one token per feature-map cell).
        state_dim: joint-position dimension (14 for ALOHA).
        env_state_dim: object-pose dimension (7 TransferCube, 14 Insertion); set from the data.
        cameras, image_size: camera names and (H, W) in pixels, with ``obs="pixels"``.
        backbone_norm: ``"group"`` (from scratch) or ``"batch"`` (torchvision weights).
        backbone_weights: optional torchvision ResNet-18 state dict file.
    Output
        action_dim: D.
        chunk_size: T actions per chunk.
        control_hz: control rate of the actions (ALOHA: 50 Hz); a chunk spans
            ``chunk_size / control_hz`` seconds.
    Network
        hidden_dim, n_heads, dim_feedforward, n_encoder_layers, n_decoder_layers, dropout,
        pre_norm: the transformer (post-norm as ACT by default).
        use_vae, latent_dim, n_vae_encoder_layers, kl_weight: the CVAE style variable
            (zero at inference).
    Inference
        replan_every: actions executed per predicted chunk (default: the whole chunk).
        temporal_ensemble_coeff: ACT's temporal ensembling (query every step, average the
            overlapping predictions with weights exp(-coeff * age)); ``None`` disables it.
    """

    obs: str = "state"
    state_dim: int = 14
    env_state_dim: int = 0
    cameras: tuple[str, ...] = ("top",)
    image_size: tuple[int, int] = (480, 640)
    backbone_norm: str = "group"
    backbone_weights: str | None = None
    action_dim: int = 14
    chunk_size: int = 100
    control_hz: float = 50.0
    hidden_dim: int = 512
    n_heads: int = 8
    dim_feedforward: int = 3200
    n_encoder_layers: int = 4
    n_decoder_layers: int = 7
    dropout: float = 0.1
    pre_norm: bool = False
    use_vae: bool = True
    latent_dim: int = 32
    n_vae_encoder_layers: int = 4
    kl_weight: float = 10.0
    replan_every: int | None = None
    temporal_ensemble_coeff: float | None = None

    type: str = field(default="act", init=False)

    def __post_init__(self) -> None:
        self.cameras = tuple(self.cameras)
        self.image_size = tuple(self.image_size)
        if self.obs not in ("state", "pixels"):
            raise ValueError(f"`obs` expected 'state' or 'pixels', got {self.obs!r}")
        if self.obs == "pixels" and not self.cameras:
            raise ValueError("`cameras` expected at least one camera with obs='pixels'")
        if self.hidden_dim % self.n_heads:
            raise ValueError(f"`hidden_dim` ({self.hidden_dim}) expected a multiple of `n_heads` ({self.n_heads})")
        for name in ("state_dim", "action_dim", "chunk_size", "hidden_dim", "dim_feedforward", "latent_dim"):
            if getattr(self, name) < 1:
                raise ValueError(f"`{name}` expected >= 1, got {getattr(self, name)}")
        if self.replan_every is not None and not 1 <= self.replan_every <= self.chunk_size:
            raise ValueError(f"`replan_every` expected in [1, chunk_size={self.chunk_size}], got {self.replan_every}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"`dropout` expected in [0, 1), got {self.dropout}")

    @property
    def output_len(self) -> int:
        """Query tokens of the decoder: one per predicted action."""
        return self.chunk_size

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ACTConfig:
        data = dict(data)
        kind = data.pop("type", cls.type)
        config_cls = {c.type: c for c in (ACTConfig, BeastACTConfig)}.get(kind)
        if config_cls is None:
            raise ValueError(f"`type` expected 'act' or 'beast-act', got {kind!r}")
        names = {f.name for f in fields(config_cls) if f.init}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown {kind} config fields {unknown}; known: {sorted(names)}")
        return config_cls(**data)

    def updated(self, **changes: Any) -> ACTConfig:
        return replace(self, **changes)


@dataclass
class BeastACTConfig(ACTConfig):
    """BEAST-ACT: the ACT network with ``num_basis`` decoder queries that output continuous BEAST tokens.

    Each query predicts one control point of every DoF (normalised units, shape (N, D));
    :meth:`beast.BeastTokenizer.decode_continuous` turns them into the T-step chunk, with the
    first control point fixed to the last executed action.

    Tokenizer
        num_basis: N control points per DoF (the paper: 15, 6.67x fewer outputs than T=100).
        degree: B-spline degree.
        gripper_dims: DoFs encoded as binary grippers. Empty by default: ALOHA's grippers
            move in ramps, which the binary encoding loses (measured in the README).
    Loss
        beast_loss: ``"actions"`` (L1 between the decoded chunk and the demonstration,
            tokenizer-normalised units, padded steps masked), ``"control_points"`` (L1 on the
            fitted control points) or ``"both"`` (their sum).
    """

    num_basis: int = 15
    degree: int = 4
    gripper_dims: tuple[int, ...] = ()
    beast_loss: str = "actions"

    type: str = field(default="beast-act", init=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.gripper_dims = tuple(self.gripper_dims)
        if self.beast_loss not in ("actions", "control_points", "both"):
            raise ValueError(f"`beast_loss` expected 'actions', 'control_points' or 'both', got {self.beast_loss!r}")
        if not self.degree + 1 <= self.num_basis <= self.chunk_size:
            raise ValueError(
                f"`num_basis` expected in [degree + 1 = {self.degree + 1}, chunk_size = {self.chunk_size}], "
                f"got {self.num_basis}"
            )

    @property
    def output_len(self) -> int:
        return self.num_basis


# Named starting points for `beast train --preset`; keys are TrainConfig / policy config fields.
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    # ACT's published hyperparameters (the config defaults) and its optimiser settings.
    "default": {"train": {"batch_size": 8, "lr": 1e-5, "lr_backbone": 1e-5, "steps": 100_000}, "policy": {}},
    # A few minutes to tens of minutes on 2 CPU cores. Dropout off: on CPU, drawing the
    # attention-dropout masks takes half of each step.
    "cpu": {
        "train": {
            "batch_size": 16,
            "lr": 1e-4,
            "lr_backbone": 1e-4,
            "steps": 3000,
            "warmup_steps": 100,
            "log_every": 25,
            "save_every": 1000,
        },
        "policy": {
            "hidden_dim": 128,
            "n_heads": 4,
            "dim_feedforward": 512,
            "n_encoder_layers": 4,
            "n_decoder_layers": 4,
            "n_vae_encoder_layers": 4,
            "dropout": 0.0,
        },
    },
    # The paper's ALOHA setting: ACT's network and chunk on the top camera (record it at 480x640).
    "paper": {
        "train": {"batch_size": 8, "lr": 1e-5, "lr_backbone": 1e-5, "steps": 100_000},
        "policy": {"obs": "pixels", "cameras": ["top"]},
    },
}
