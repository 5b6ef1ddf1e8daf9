"""The LeRobot plugin's config fields and defaults equal the core policy configs' (read from its source).

The plugin's configs are LeRobot dataclasses that cannot import here without LeRobot; their fields
are read from the plugin's source with ``ast`` instead, so ``make test`` keeps them in line with
``beast.policies`` whatever LeRobot is installed.
"""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import pytest

from beast.policies import policy_spec

PLUGIN = Path(__file__).resolve().parents[1] / "plugins" / "lerobot" / "lerobot_policy_beast"
# Core fields the plugin does not mirror, and why: set from LeRobot's features and dataset when the
# policy is built, or belonging to beast eval's executor (LeRobot's n_action_steps does that job).
FROM_FEATURES = {"obs", "state_dim", "env_state_dim", "cameras", "image_size", "action_dim", "action_space"}
NOT_IN_LEROBOT = {
    "replan_every": "n_action_steps executes part of a chunk",
    "temporal_ensemble_coeff": "not offered by the plugin",
    "backbone_weights": "LeRobot loads weights through --policy.path",
    "tokenizer": "the plugin supports BEAST tokens only; their settings are its flat num_basis, degree, ...",
    "language_model": "the plugin offers language='task' (offline) only",
    "action_id_offset": "Florence-2's <loc> ids, the default",
}


def _class_fields(path: Path, name: str) -> tuple[dict[str, object], tuple[str, ...], str | None]:
    """``{field: default}`` (literals only), the MODEL_FIELDS names and the base class of class ``name``."""
    tree = ast.parse(path.read_text())
    cls = next(n for n in ast.walk(tree) if isinstance(n, ast.ClassDef) and n.name == name)
    fields, model_fields = {}, ()
    for node in cls.body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value is not None:
            try:
                fields[node.target.id] = ast.literal_eval(node.value)
            except ValueError:
                pass  # field(default_factory=...): LeRobot-specific
        if isinstance(node, ast.Assign) and node.targets[0].id == "MODEL_FIELDS":
            model_fields = tuple(e.value for e in node.value.elts if isinstance(e, ast.Constant))
    base = cls.bases[0].id if cls.bases and isinstance(cls.bases[0], ast.Name) else None
    return fields, model_fields, base


def _plugin_configs() -> list[tuple[str, str, str]]:
    """(policy name of the core, plugin config module, plugin config class) for every plugin policy type."""
    out = []
    for modeling in sorted(PLUGIN.glob("modeling_*.py")):
        tree = ast.parse(modeling.read_text())
        model_type = next((
            n.value.value for n in ast.walk(tree)
            if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "MODEL_TYPE"
        ), None)  # fmt: skip
        if model_type is None:  # pi0_beast: LeRobot's pi0-FAST with BEAST tokens, no core policy to mirror
            continue
        config_class = next(
            n.value.id for n in ast.walk(tree)
            if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "config_class"
        )  # fmt: skip
        out.append((model_type, modeling.name.replace("modeling_", "configuration_"), config_class))
    return out


def test_the_plugin_has_four_policy_types():
    assert sorted(t for t, _, _ in _plugin_configs()) == ["beast-act", "beast-d", "beast-f", "beast-flow"]


@pytest.mark.parametrize(("policy", "module", "name"), _plugin_configs(), ids=lambda v: str(v))
def test_every_core_field_is_mirrored_with_its_default(policy, module, name):
    base_fields, base_model_fields, _ = _class_fields(PLUGIN / "_base.py", "BeastLeRobotConfig")
    fields, model_fields, base = _class_fields(PLUGIN / module, name)
    assert base == "BeastLeRobotConfig"
    fields = {**base_fields, **fields}
    mirrored = set(base_model_fields) | set(model_fields)
    config_class = policy_spec(policy).config_class
    core = {f.name: f.default for f in dataclasses.fields(config_class) if f.init}
    if "tokenizer" in core:  # the token policies: BEAST's settings, with this policy's starting values
        from beast.tokenizer_registry import TokenizerChoice

        beast = TokenizerChoice.parse("beast", defaults=config_class.tokenizer_defaults).settings
        core |= {k: beast[k] for k in ("num_basis", "degree", "gripper_dims", "vocab_size")}
    for field_name in sorted(mirrored):
        assert field_name in core, f"{module}: {field_name} is not a field of the core {policy} config"
        default = core[field_name]
        mine = fields[field_name]
        assert (list(mine) if isinstance(mine, tuple) else mine) == (
            list(default) if isinstance(default, tuple) else default
        ), f"{module}: {field_name} defaults to {mine!r}, the core {policy} config to {default!r}"
    missing = set(core) - mirrored - FROM_FEATURES - set(NOT_IN_LEROBOT)
    assert not missing, f"{module} does not mirror the core {policy} fields {sorted(missing)}"
