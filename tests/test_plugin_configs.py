"""The LeRobot plugin's config fields are derived from the core policy configs: none is kept by hand.

The plugin's config classes are LeRobot dataclasses that cannot import here without LeRobot; what
they carry is :func:`beast.policies.plugin_fields.mirrored_fields` (checked here against the core
configs, including a field added to one), and their source is read with ``ast`` to check that
they declare no core field themselves. ``make test-lerobot`` builds the real classes.
"""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import pytest

from beast.policies import policy_spec
from beast.policies.plugin_fields import FROM_FEATURES, NOT_MIRRORED, core_values, mirrored_fields
from beast.tokenizer_registry import TokenizerChoice

PLUGIN = Path(__file__).resolve().parents[1] / "plugins" / "lerobot" / "lerobot_policy_beast"
POLICIES = ["beast-act", "beast-d", "beast-f", "beast-flow"]
# What the plugin's own classes may declare: LeRobot's optimiser presets and the fields of LeRobot's protocol.
LEROBOT_ONLY = {
    "n_obs_steps",
    "chunk_size",
    "n_action_steps",
    "normalization_mapping",
    "optimizer_lr",
    "optimizer_lr_backbone",
    "optimizer_weight_decay",
    "tokenizer_json",
    "action_space_json",
    "MODEL_FIELDS",
    "MODEL_TYPE",
}  # fmt: skip  (the last two: class variables mirror_core_fields sets)


def _declared(path: Path) -> dict[str, set[str]]:
    """``{class name: annotated field names}`` of the classes in a plugin module."""
    tree = ast.parse(path.read_text())
    return {
        n.name: {b.target.id for b in n.body if isinstance(b, ast.AnnAssign) and isinstance(b.target, ast.Name)}
        for n in ast.walk(tree)
        if isinstance(n, ast.ClassDef)
    }


@pytest.mark.parametrize("policy", POLICIES)
def test_every_core_field_is_mirrored_with_its_default(policy):
    config_class = policy_spec(policy).config_class
    mirrored = {m.name: m.default for m in mirrored_fields(policy)}
    core = {f.name: f.default for f in dataclasses.fields(config_class) if f.init}
    if "tokenizer" in core:  # BEAST's settings, flat, with this policy's starting values
        core |= TokenizerChoice.parse("beast", defaults=config_class.tokenizer_defaults).settings
    for name, default in mirrored.items():
        assert default == core[name], (name, default, core[name])
    missing = set(core) - set(mirrored) - FROM_FEATURES - set(NOT_MIRRORED)
    assert not missing, f"the plugin would not carry the core {policy} fields {sorted(missing)}"
    assert core_values(policy, mirrored).keys() <= set(core) | {"tokenizer"}
    built = config_class.from_dict(core_values(policy, mirrored))  # the plugin's defaults build the core config
    assert built == config_class()


def test_a_field_added_to_a_core_config_appears_in_the_plugin(monkeypatch):
    from beast.policies import registry

    spec = policy_spec("beast-act")

    @dataclasses.dataclass
    class Wider(spec.config_class):
        new_knob: float = 0.5

    monkeypatch.setitem(registry.POLICIES, "beast-act", dataclasses.replace(spec, config_class=Wider))
    assert ("new_knob", 0.5) in {(m.name, m.default) for m in mirrored_fields("beast-act")}


def test_the_plugin_declares_no_core_field_itself():
    base = _declared(PLUGIN / "_base.py")["BeastLeRobotConfig"]
    assert base <= LEROBOT_ONLY, sorted(base - LEROBOT_ONLY)
    for module in sorted(PLUGIN.glob("configuration_beast_*.py")):
        source = module.read_text()
        assert "mirror_core_fields(" in source and "MODEL_FIELDS =" not in source, module.name
        for name, fields in _declared(module).items():
            assert fields <= LEROBOT_ONLY, f"{module.name}: {name} declares {sorted(fields - LEROBOT_ONLY)} by hand"
