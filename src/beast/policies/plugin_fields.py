"""The fields a LeRobot policy config of a core policy carries: derived from the core config, never kept by hand.

The LeRobot plugin (``plugins/lerobot``) makes one LeRobot config class per core policy
(``--policy.type=beast_act`` ...). Its fields are the core config's (:func:`mirrored_fields`), with
the core defaults, except those set from LeRobot's features and dataset when the policy is built
(:data:`FROM_FEATURES`) and those LeRobot does another way (:data:`NOT_MIRRORED`, each with why). A
token policy's ``tokenizer`` becomes BEAST's settings as flat fields (the plugin offers BEAST tokens
only), which :func:`core_values` puts back under ``tokenizer``. A field added to a core config
therefore appears in the plugin's config with no edit there (tests/test_plugin_configs.py).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from typing import Any

from beast._config import field_types
from beast.policies.registry import policy_spec
from beast.tokenizer_registry import TokenizerChoice, tokenizer_spec

__all__ = ["FROM_FEATURES", "NOT_MIRRORED", "MirroredField", "core_values", "mirrored_fields"]

# Set from LeRobot's features and dataset when the policy is built.
FROM_FEATURES = frozenset({"obs", "state_dim", "env_state_dim", "cameras", "image_size", "action_dim", "action_space"})
# Core fields the plugin does not carry, and why.
NOT_MIRRORED = {
    "replan_every": "n_action_steps executes part of a chunk",
    "temporal_ensemble_coeff": "not offered by the plugin",
    "backbone_weights": "LeRobot loads weights through --policy.path",
    "language_model": "the plugin offers language='task' (offline) only",
    "action_id_offset": "Florence-2's <loc> ids, the default",
    "tokenizer": "BEAST tokens only: BEAST's settings are flat fields (num_basis, degree, ...)",
}


@dataclasses.dataclass(frozen=True)
class MirroredField:
    """One field of a plugin config: its name, an annotation LeRobot's parser reads, its default."""

    name: str
    annotation: Any
    default: Any


def _plain_annotation(tp: Any) -> Any:
    """``tp`` as LeRobot's config parser reads it: a ``Literal`` of strings is ``str`` (the core config checks it)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Literal:
        return type(args[0])
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1 and len(args) == 2:
            return _plain_annotation(inner[0]) | None
    return tp


def _beast_settings(config_class: type) -> dict[str, tuple[Any, Any]]:
    """BEAST's settings with this policy's starting values: ``{name: (annotation, default)}``."""
    spec = tokenizer_spec("beast")
    defaults = TokenizerChoice.parse("beast", defaults=getattr(config_class, "tokenizer_defaults", {})).settings
    return {name: (spec.setting_type(name), defaults[name]) for name in spec.settings_fields()}


def mirrored_fields(policy: str) -> list[MirroredField]:
    """The fields of the plugin's config for core policy ``policy``, in the core config's order."""
    config_class = policy_spec(policy).config_class
    types = field_types(config_class)
    out = []
    for f in dataclasses.fields(config_class):
        if not f.init or f.name in FROM_FEATURES or f.name in NOT_MIRRORED:
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        out.append(MirroredField(f.name, _plain_annotation(types[f.name]), default))
    if "tokenizer" in types:
        names = {m.name for m in out}
        for name, (tp, default) in _beast_settings(config_class).items():
            if name not in names:
                out.append(MirroredField(name, _plain_annotation(tp), default))
    return out


def core_values(policy: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """A plugin config's mirrored values as the core config's fields (BEAST's settings under ``tokenizer``)."""
    config_class = policy_spec(policy).config_class
    out = dict(values)
    if "tokenizer" in field_types(config_class):
        settings = {name: out.pop(name) for name in _beast_settings(config_class) if name in out}
        out["tokenizer"] = {"name": "beast", **settings}
    return out
