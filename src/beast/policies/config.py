"""What every chunk-predicting policy config has: observations, the action chunk, inference settings.

Policy configs (``ACTConfig``, ``BeastDConfig``, ...) are dataclasses that extend
:class:`PolicyConfig`; their ``type`` field names them in ``config.json`` and
:meth:`PolicyConfig.from_dict` builds the right class from it.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar, Literal, TypeVar

from beast._config import MAX_IMAGE_SIDE, ConfigMixin, bounded, config_from_dict, renamed
from beast.action_space import DEFAULT_ACTION_SPACE, ActionSpace
from beast.tokenizer_registry import TokenizerChoice

__all__ = ["LEGACY_SETTINGS", "PolicyConfig", "TokenizerFields", "check_continuous", "upgrade_token_fields"]

C = TypeVar("C", bound="PolicyConfig")


@dataclass
class PolicyConfig(ConfigMixin):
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
        action_space: what an action is (:class:`~beast.action_space.ActionSpace`: absolute or
            delta, bounds, grippers); it decides the action before the first of an episode. Set
            from the training data; configs saved without it are absolute (the first D joints).
        chunk_size: T actions per chunk.
        control_hz: control rate of the actions (ALOHA: 50 Hz); a chunk spans
            ``chunk_size / control_hz`` seconds.
    Inference
        replan_every: actions executed per predicted chunk (default: the whole chunk).
        temporal_ensemble_coeff: ACT's temporal ensembling (query every step, average the
            overlapping predictions with weights exp(-coeff * age)); ``None`` disables it.
    """

    obs: Literal["state", "pixels"] = "state"
    state_dim: int = bounded(14, ge=1)
    env_state_dim: int = bounded(0, ge=0)
    cameras: tuple[str, ...] = ("top",)
    image_size: tuple[int, int] = bounded((480, 640), ge=1, le=MAX_IMAGE_SIDE)
    backbone_norm: Literal["group", "batch"] = "group"
    backbone_weights: str | None = None
    action_dim: int = bounded(14, ge=1)
    action_space: ActionSpace = DEFAULT_ACTION_SPACE
    chunk_size: int = bounded(100, ge=1)
    control_hz: float = bounded(50.0, gt=0)
    replan_every: int | None = bounded(None, ge=1)
    temporal_ensemble_coeff: float | None = bounded(None, ge=0)

    type: str = field(default="", init=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.obs == "pixels" and not self.cameras:
            raise ValueError("`cameras` expected at least one camera with obs='pixels'")
        if len(set(self.cameras)) != len(self.cameras) or not all(self.cameras):
            raise ValueError(f"`cameras` expected distinct non-empty names, got {self.cameras!r}")
        try:
            self.action_space.check(self.action_dim, self.state_dim)
        except ValueError as exc:  # the three fields together: say which ones
            raise ValueError(
                f"`action_dim` ({self.action_dim}), `state_dim` ({self.state_dim}) and `action_space` do not fit: {exc}"
            ) from None
        if self.replan_every is not None and self.replan_every > self.chunk_size:
            raise ValueError(f"`replan_every` expected in [1, chunk_size={self.chunk_size}], got {self.replan_every}")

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
    def from_dict(cls, data: Mapping[str, Any], *, source: str | None = None) -> PolicyConfig:
        """The config ``to_dict`` wrote; ``data["type"]`` picks the class among ``cls`` and its subclasses.

        Unknown fields and mistyped values raise, naming the field (and ``source``, a file's path).
        """
        if not isinstance(data, Mapping):
            prefix = f"{source}: " if source else ""
            raise TypeError(f"{prefix}policy config expected a mapping (JSON object), got {type(data).__name__}")
        data = dict(data)
        types = cls._types()
        kind = data.pop("type", cls.__dataclass_fields__["type"].default)
        config_cls = types.get(kind) if isinstance(kind, str) else None
        if config_cls is None:
            prefix = f"{source}: " if source else ""
            raise ValueError(f"{prefix}`type` expected one of {sorted(types)}, got {kind!r}")
        try:
            data = config_cls.upgrade(data)
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"{source}: {exc}" if source else str(exc)) from None
        return config_from_dict(config_cls, data, source=source)

    @classmethod
    def upgrade(cls, data: dict[str, Any], *, warn: bool = False) -> dict[str, Any]:
        """``data`` (a config's fields) with the fields of older layouts moved to where they are now, in place.

        The base moves nothing; configs whose fields moved override it (``warn``: say each new name).
        """
        return data

    @property
    def trained_delay(self) -> int:
        """The inference delay (control steps) the network was trained for; 0 unless a config says otherwise."""
        return 0

    def language_from_data(self, tasks: tuple[str, ...]) -> dict[str, Any]:
        """The language fields ``beast train`` sets from the data's instructions (``tasks``, sorted).

        The base has none; language-conditioned configs fill what the user left empty (their
        ``tasks`` from all of them, their ``instruction`` from a single one).
        """
        return {}

    def updated(self: C, **changes: Any) -> C:
        return replace(self, **changes)


# The flat fields of configs saved before the tokenizer had its own config, and where each went.
# For each tokenizer, its old flat field names and the setting each is now; ``action_tokens`` was its name.
LEGACY_SETTINGS: dict[str, dict[str, str]] = {
    "beast": {"num_basis": "num_basis", "degree": "degree", "gripper_dims": "gripper_dims", "vocab_size": "vocab_size"},
    "binning": {"vocab_size": "vocab_size"},
    "fast": {"fast_vocab_size": "vocab_size", "fast_scale": "scale"},
}
LEGACY_TOKEN_FIELDS = ("action_tokens", *dict.fromkeys(k for m in LEGACY_SETTINGS.values() for k in m))


def upgrade_token_fields(data: dict[str, Any], defaults: Mapping[str, Mapping[str, Any]], *, warn: bool) -> None:
    """Move the flat tokenizer fields of an older config (``action_tokens``, ``num_basis``, ...) into ``tokenizer``.

    In place. ``action_tokens`` becomes ``tokenizer.name``; ``num_basis``, ``degree``,
    ``gripper_dims`` and ``vocab_size`` BEAST's settings (``vocab_size`` binning's too);
    ``fast_vocab_size`` and ``fast_scale`` FAST's ``vocab_size`` and ``scale``; what does not
    apply to the chosen tokenizer is dropped, as it was never used. ``warn``: say each new name
    (a user's override or file; saved runs load silently).
    """
    old = {k: data.pop(k) for k in LEGACY_TOKEN_FIELDS if k in data}
    if not old:
        return
    if "tokenizer" in data:
        raise ValueError(f"`tokenizer` and the old fields {sorted(old)} given together; give `tokenizer` only")
    name = old.pop("action_tokens", "beast")
    moved = LEGACY_SETTINGS.get(name, {})
    settings = dict(defaults.get(name, {}))
    for key, value in old.items():
        if key in moved:
            settings[moved[key]] = value
            if warn:
                renamed(key, f"tokenizer.{moved[key]}")
    if warn and name != "beast":
        renamed("action_tokens", "tokenizer")
    data["tokenizer"] = {"name": name, **settings}


class TokenizerFields:
    """What a policy config with a ``tokenizer`` field (a :class:`~beast.tokenizer_registry.TokenizerChoice`) shares.

    The config declares ``tokenizer: TokenizerChoice = "beast"`` and calls :meth:`choose_tokenizer`
    first in ``__post_init__``; :attr:`tokenizer_defaults` are this policy's starting values for a
    tokenizer's settings where they differ from the tokenizer's own (BEAST's ``num_basis`` 15 here).
    ``num_basis``, ``degree`` and ``gripper_dims`` read BEAST's settings; configs saved with them as
    flat fields (before the tokenizer had its own config) load through :meth:`upgrade`.
    """

    tokenizer_defaults: ClassVar[Mapping[str, Mapping[str, Any]]] = {"beast": {"num_basis": 15}}
    tokenizer: TokenizerChoice

    def check_tokenizer(self) -> None:
        """The tokenizer's own config built for this policy's chunks (``action_dim``, ``chunk_size``): its checks
        (BEAST's ``degree + 1 <= num_basis <= T``, ...) are the only ones, and name ``tokenizer.<field>``."""
        config_class = getattr(self.tokenizer.spec.tokenizer_class, "config_class", None)
        if config_class is None:
            return
        try:
            config_class(action_dim=self.action_dim, seq_len=self.chunk_size, **self.tokenizer.settings)
        except (TypeError, ValueError) as exc:
            message = re.sub(r"`(\w+)`", r"`tokenizer.\1`", str(exc)).replace("seq_len", "chunk_size")
            raise type(exc)(message) from None

    def choose_tokenizer(self) -> None:
        """``tokenizer`` (a name, a mapping or a choice) as a checked choice with this policy's starting values."""
        self.tokenizer = TokenizerChoice.parse(self.tokenizer, defaults=self.tokenizer_defaults)

    @classmethod
    def upgrade(cls, data: dict[str, Any], *, warn: bool = False) -> dict[str, Any]:
        upgrade_token_fields(data, cls.tokenizer_defaults, warn=warn)
        return data

    @property
    def action_tokens(self) -> str:
        """The tokenizer's registered name (the field was called so before it had its own config)."""
        return self.tokenizer.name

    @property
    def num_basis(self) -> int:
        """BEAST's control points per DoF (a setting of :attr:`tokenizer`)."""
        return self.tokenizer.settings["num_basis"]

    @property
    def degree(self) -> int:
        return self.tokenizer.settings["degree"]

    @property
    def gripper_dims(self) -> tuple[int, ...]:
        return tuple(self.tokenizer.settings.get("gripper_dims", ()))


def check_continuous(choice: TokenizerChoice) -> None:
    """Refuse a tokenizer other than BEAST for a policy that predicts continuous control points (BEAST-ACT, -Flow)."""
    from beast.tokenizer import BeastTokenizer

    if not issubclass(choice.spec.tokenizer_class, BeastTokenizer):
        raise ValueError(f"`tokenizer` expected 'beast' (this policy predicts continuous control points), got "
                         f"{choice.name!r}; the token policies (beast-d, beast-f) take any registered one")  # fmt: skip
