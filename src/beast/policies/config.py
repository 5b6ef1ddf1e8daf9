"""What every chunk-predicting policy config has: observations, the action chunk, inference settings.

Policy configs (``ACTConfig``, ``BeastDConfig``, ...) are dataclasses that extend
:class:`PolicyConfig`; their ``type`` field names them in ``config.json`` and
:meth:`PolicyConfig.from_dict` builds the right class from it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any, TypeVar

__all__ = ["PolicyConfig"]

C = TypeVar("C", bound="PolicyConfig")


@dataclass
class PolicyConfig:
    """Fields shared by every policy.

    Observations
        obs: ``"state"`` (joint positions plus the privileged object pose) or ``"pixels"``
            (joint positions plus camera images).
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
    replan_every: int | None = None
    temporal_ensemble_coeff: float | None = None

    type: str = field(default="", init=False)

    def __post_init__(self) -> None:
        self.cameras = tuple(self.cameras)
        self.image_size = tuple(self.image_size)
        if self.obs not in ("state", "pixels"):
            raise ValueError(f"`obs` expected 'state' or 'pixels', got {self.obs!r}")
        if self.obs == "pixels" and not self.cameras:
            raise ValueError("`cameras` expected at least one camera with obs='pixels'")
        if self.backbone_norm not in ("group", "batch"):
            raise ValueError(f"`backbone_norm` expected 'group' or 'batch', got {self.backbone_norm!r}")
        for name in ("state_dim", "action_dim", "chunk_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"`{name}` expected >= 1, got {getattr(self, name)}")
        if self.replan_every is not None and not 1 <= self.replan_every <= self.chunk_size:
            raise ValueError(f"`replan_every` expected in [1, chunk_size={self.chunk_size}], got {self.replan_every}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def _types(cls) -> dict[str, type[PolicyConfig]]:
        found, todo = {}, [cls]
        while todo:
            c = todo.pop()
            kind = c.__dataclass_fields__["type"].default
            if kind:
                found[kind] = c
            todo.extend(c.__subclasses__())
        return found

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PolicyConfig:
        """The config ``to_dict`` wrote; ``data["type"]`` picks the class among ``cls`` and its subclasses."""
        data = dict(data)
        types = cls._types()
        kind = data.pop("type", cls.__dataclass_fields__["type"].default)
        config_cls = types.get(kind)
        if config_cls is None:
            raise ValueError(f"`type` expected one of {sorted(types)}, got {kind!r}")
        names = {f.name for f in fields(config_cls) if f.init}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown {kind} config fields {unknown}; known: {sorted(names)}")
        return config_cls(**data)

    def updated(self: C, **changes: Any) -> C:
        return replace(self, **changes)
