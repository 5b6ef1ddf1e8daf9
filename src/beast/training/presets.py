"""Named starting points of ``beast train --preset`` and the configs built from them.

A preset gives fields of the training config (``"train"``) and of the policy config
(``"policy"``); :func:`make_configs` applies a preset, then a ``{"train": ..., "policy": ...}``
mapping, then single-field overrides, and checks every value against its field.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from beast._config import field_types
from beast.policies.registry import POLICIES, policy_spec
from beast.training.config import TrainConfig

__all__ = ["PRESETS", "make_configs", "override_field"]


class _Presets(Mapping[str, Mapping[str, Mapping[str, Mapping[str, Any]]]]):
    """Policy name -> its presets, read from the policy registry (each policy folder declares its own)."""

    def __getitem__(self, policy: str) -> Mapping[str, Mapping[str, Mapping[str, Any]]]:
        return POLICIES[policy].presets

    def __iter__(self) -> Iterator[str]:
        return iter(POLICIES)

    def __len__(self) -> int:
        return len(POLICIES)


PRESETS: Mapping[str, Mapping[str, Mapping[str, Mapping[str, Any]]]] = _Presets()
"""``PRESETS[policy][preset]`` is ``{"train": {...}, "policy": {...}}``: what each policy folder declares."""


def override_field(policy: str, key: str) -> tuple[str, str, Any]:
    """Where an override ``key`` goes: ``(section, field, annotation)``.

    ``key`` is ``train.<field>``, ``policy.<field>`` or a bare field name that only one of the
    two configs of ``policy`` has. Unknown names raise ``ValueError`` listing the known ones.
    """
    spec = policy_spec(policy)
    types = {"train": field_types(TrainConfig), "policy": field_types(spec.config_class)}
    if not isinstance(key, str):
        raise TypeError(f"override keys expected strings such as 'train.lr', got {type(key).__name__} {key!r}")
    section, _, name = key.rpartition(".")
    if not section:
        owners = [s for s, names in types.items() if name in names]
        if len(owners) != 1:
            raise ValueError(
                f"override {key!r} expected a field of the train or the {policy} config"
                + (" (it is in both: write train.NAME or policy.NAME)" if owners else "")
            )
        section = owners[0]
    if section not in types:
        raise ValueError(f"override {key!r} expected the prefix 'train.' or 'policy.'")
    if name not in types[section]:
        raise ValueError(
            f"override {key!r}: unknown field {name!r} of the {section} config; known: {sorted(types[section])}"
        )
    return section, name, types[section][name]


def make_configs(
    policy: str,
    *,
    preset: str = "default",
    config: Mapping[str, Mapping[str, Any]] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> tuple[Any, TrainConfig]:
    """Policy and training configs: the preset, then ``config`` (``{"train": ..., "policy": ...}``), then ``overrides``.

    ``overrides`` map ``train.<field>``, ``policy.<field>`` or a bare field name (when only one
    of the two configs has it) to a typed value (``beast train key=value`` parses the text).
    Every value is checked against its field's type and range; errors name the section and field.
    """
    spec = policy_spec(policy)
    presets = spec.presets
    if preset not in presets:
        raise ValueError(f"`preset` expected one of {sorted(presets)}, got {preset!r}")
    parts = {k: dict(v) for k, v in presets[preset].items()}
    if not isinstance(config or {}, Mapping):
        raise TypeError(
            f"`config` expected a mapping {{'train': {{...}}, 'policy': {{...}}}}, got {type(config).__name__}"
        )
    for section, values in (config or {}).items():
        if section not in ("train", "policy"):
            raise ValueError(f"`config` expected sections 'train' and 'policy', got {section!r}")
        if not isinstance(values, Mapping):
            raise TypeError(f"`config[{section!r}]` expected a mapping of fields, got {type(values).__name__}")
        parts.setdefault(section, {}).update(values)
    for key, value in (overrides or {}).items():
        section, name, _ = override_field(policy, key)
        parts.setdefault(section, {})[name] = value
    policy_cfg = spec.config_class.from_dict({"type": policy, **parts.get("policy", {})}, source="policy config")
    return policy_cfg, TrainConfig.from_dict(parts.get("train", {}), source="train config")
