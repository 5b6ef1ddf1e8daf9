"""Named starting points of ``beast train --preset`` and the configs built from them.

A preset gives fields of the training config (``"train"``) and of the policy config
(``"policy"``); :func:`make_configs` applies a preset, then a ``{"train": ..., "policy": ...}``
mapping, then single-field overrides, and checks every value against its field.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Any

from beast._config import field_types, parse_value, renamed
from beast.policies.config import LEGACY_SETTINGS
from beast.policies.registry import POLICIES, policy_spec
from beast.tokenizer_registry import TokenizerChoice, tokenizer_spec
from beast.training.config import TrainConfig

__all__ = ["PRESETS", "make_configs", "override_field", "parse_overrides", "resume_changes"]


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


def _choice_field(tp: Any) -> bool:
    """Whether annotation ``tp`` is a registered component with its own settings (``policy.tokenizer``)."""
    return isinstance(tp, type) and issubclass(tp, TokenizerChoice)


def override_field(policy: str, key: str, *, warn: bool = True) -> tuple[str, str, Any]:
    """Where an override ``key`` goes: ``(section, field, annotation)``.

    ``key`` is ``train.<field>``, ``policy.<field>`` or a bare field name that only one of the
    two configs of ``policy`` has; ``policy.tokenizer.<setting>`` is a setting of the chosen
    tokenizer (``field`` is then ``"tokenizer.<setting>"`` and the annotation ``None``: it depends on
    which tokenizer, known once the overrides are merged). An old field name (``policy.num_basis``)
    is taken with a :class:`~beast._config.RenamedFieldWarning` naming the new one.
    Unknown names raise ``ValueError`` listing the known ones.
    """
    spec = policy_spec(policy)
    types = {"train": field_types(TrainConfig), "policy": field_types(spec.config_class)}
    if not isinstance(key, str):
        raise TypeError(f"override keys expected strings such as 'train.lr', got {type(key).__name__} {key!r}")
    head, _, rest = key.partition(".")
    if head in types and rest:
        section, name = head, rest
    else:
        section, name = "", key
    if not section:
        owners = [s for s, names in types.items() if name.split(".")[0] in names]
        if len(owners) != 1 and name in RENAMED_POLICY_FIELDS and "tokenizer" in types["policy"]:
            owners = ["policy"]
        if len(owners) != 1:
            raise ValueError(
                f"override {key!r} expected a field of the train or the {policy} config"
                + (" (it is in both: write train.NAME or policy.NAME)" if owners else "")
            )
        section = owners[0]
    if section == "policy" and name in RENAMED_POLICY_FIELDS and "tokenizer" in types["policy"]:
        new = RENAMED_POLICY_FIELDS[name]
        if warn:
            renamed(name, new)
        name = new
    field_name, _, setting = name.partition(".")
    if field_name not in types[section]:
        raise ValueError(
            f"override {key!r}: unknown field {field_name!r} of the {section} config; known: {sorted(types[section])}"
        )
    tp = types[section][field_name]
    if setting:
        if not _choice_field(tp) or "." in setting:
            raise ValueError(f"override {key!r}: the {section} field {field_name!r} has no settings of its own")
        return section, name, None
    return section, name, tp


# Old flat names of the token policies' tokenizer settings -> their place in ``policy.tokenizer``.
RENAMED_POLICY_FIELDS = {"action_tokens": "tokenizer"} | {
    old: f"tokenizer.{new}" for moved in LEGACY_SETTINGS.values() for old, new in moved.items()
}


class RawValue(str):
    """An override's text whose type is known only once the overrides are merged (a tokenizer's setting)."""


def _set_setting(values: dict[str, Any], field_name: str, setting: str, value: Any, default: Any, where: str) -> None:
    """Set ``setting`` of the choice field ``field_name`` in ``values`` (a section's fields), in place."""
    current = values.get(field_name, default)
    if isinstance(current, TokenizerChoice):
        choice = current.to_dict()
    elif isinstance(current, str):
        choice = {"name": current}
    elif isinstance(current, Mapping):
        choice = dict(current)
    else:
        raise TypeError(f"`{where}` expected a tokenizer name or mapping, got {type(current).__name__}")
    tp = tokenizer_spec(choice.get("name", "beast"), where).setting_type(setting, where)
    choice[setting] = parse_value(str(value), tp) if isinstance(value, RawValue) else value
    values[field_name] = choice


def make_configs(
    policy: str,
    *,
    preset: str = "default",
    config: Mapping[str, Mapping[str, Any]] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> tuple[Any, TrainConfig]:
    """Policy and training configs: the preset, then ``config`` (``{"train": ..., "policy": ...}``), then ``overrides``.

    ``overrides`` map ``train.<field>``, ``policy.<field>`` or a bare field name (when only one
    of the two configs has it) to a typed value (``beast train key=value`` parses the text);
    ``policy.tokenizer.<setting>`` sets one setting of the chosen tokenizer (after any
    ``policy.tokenizer=NAME``, whatever the order). Every value is checked against its field's
    type and range; errors name the section and field.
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
        values = dict(values)
        if section == "policy":  # a config file in the older, flat layout
            values = spec.config_class.upgrade(values, warn=True)
        parts.setdefault(section, {}).update(values)
    settings = []
    for key, value in (overrides or {}).items():
        section, name, _ = override_field(policy, key)
        old = key.rpartition(".")[2]
        if section == "policy" and old in RENAMED_POLICY_FIELDS and "tokenizer." not in key and "." in name:
            settings.append((section, name, value, old))  # an old flat name: applies where it applied
        elif "." in name:
            settings.append((section, name, value, None))
        else:
            parts.setdefault(section, {})[name] = value
    for section, name, value, old in settings:  # after the choices they belong to
        field_name, _, setting = name.partition(".")
        if old is not None:
            chosen = parts.get(section, {}).get(field_name, spec.config_class.__dataclass_fields__[field_name].default)
            chosen = chosen.name if isinstance(chosen, TokenizerChoice) else chosen
            chosen = chosen.get("name", "beast") if isinstance(chosen, Mapping) else chosen
            if old not in LEGACY_SETTINGS.get(chosen, {}):  # where it did not apply, it never did
                continue
        config_class = spec.config_class if section == "policy" else TrainConfig
        default = config_class.__dataclass_fields__[field_name].default
        _set_setting(parts.setdefault(section, {}), field_name, setting, value, default, f"{section}.{field_name}")
    policy_cfg = spec.config_class.from_dict({"type": policy, **parts.get("policy", {})}, source="policy config")
    return policy_cfg, TrainConfig.from_dict(parts.get("train", {}), source="train config")


def resume_changes(
    policy: str,
    saved: Mapping[str, Any],
    *,
    preset: str | None = None,
    config: Mapping[str, Mapping[str, Any]] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The training fields a resumed command changes, checked against the run's saved ``config.json``.

    The fields the command gives (every field of ``preset`` when it is given, of ``config``, and
    ``overrides``) are built as for a new run and compared with the saved ones: a field equal to
    its saved value is accepted silently, so the command that made the run resumes it with
    ``--resume`` appended. A changed field that does not change what the run computes
    (:data:`beast.training.trainer.RESUMABLE_FIELDS`: ``train.steps``, ``train.log_every``, ...)
    is returned as ``{name: value}``; any other change raises one ``ValueError`` naming each such
    field with its saved and its new value.

    Parameters
    ----------
    policy : str
        The ``--policy`` of the command; must be the run's.
    saved : mapping
        The run's ``config.json`` (``{"policy": {...}, "train": {...}, ...}``).
    """
    from beast._io import strict_json
    from beast.training.trainer import RESUMABLE_FIELDS

    kind = saved["policy"].get("type")
    if kind != policy:
        raise ValueError(f"--resume: `--policy` {policy!r} is not the run's policy {kind!r}")
    given: set[tuple[str, str]] = set()
    if preset is not None:
        if preset not in policy_spec(policy).presets:
            raise ValueError(f"`preset` expected one of {sorted(policy_spec(policy).presets)}, got {preset!r}")
        given |= {(section, name) for section, values in policy_spec(policy).presets[preset].items() for name in values}
    given |= {(section, name) for section, values in (config or {}).items() for name in values}
    given |= {(s, n.split(".")[0]) for s, n, _ in (override_field(policy, key, warn=False) for key in overrides or {})}
    policy_cfg, train_cfg = make_configs(policy, preset=preset or "default", config=config, overrides=overrides)
    new = {"policy": strict_json(policy_cfg.to_dict()), "train": strict_json(train_cfg.to_dict())}
    # a run saved in an older layout, in today's (its flat tokenizer fields as `tokenizer`)
    saved = {**saved, "policy": strict_json(policy_spec(policy).config_class.from_dict(saved["policy"]).to_dict())}
    changes: dict[str, Any] = {}
    refused = []
    for section, name in sorted(given):
        before, after = saved[section].get(name, "<not saved>"), new[section].get(name)
        if before == after:
            continue
        if section == "train" and name in RESUMABLE_FIELDS:
            changes[name] = getattr(train_cfg, name)
        else:
            refused.append(f"{section}.{name} (saved {before!r}, given {after!r})")
    if refused:
        raise ValueError(
            f"--resume continues the run with its saved configuration; this command changes {'; '.join(refused)}. "
            f"Give the run's values or leave them out (fields that may change: "
            f"{', '.join(f'train.{k}' for k in sorted(RESUMABLE_FIELDS))})"
        )
    return changes


def parse_overrides(policy: str, items: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` arguments of ``beast train`` as typed overrides for :func:`beast.training.make_configs`."""
    overrides = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ValueError(f"overrides expected KEY=VALUE such as train.lr=1e-4, got {item!r}")
        _, _, tp = override_field(policy, key, warn=False)  # make_configs says the new name of an old one
        overrides[key] = RawValue(text) if tp is None else parse_value(text, tp)
    return overrides
