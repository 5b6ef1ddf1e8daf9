"""The policy registry: every folder registers itself; the CLI, presets, inference rows and docs read it."""

from dataclasses import dataclass, field
from pathlib import Path

import pytest
from typer.testing import CliRunner

from beast.cli import app
from beast.experiments.inference import inference_variants
from beast.policies import POLICIES, PolicySpec, policy_spec, register_policy
from beast.policies.config import PolicyConfig
from beast.training import PRESETS, make_configs

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_the_built_in_policies_register_from_their_folders():
    assert set(POLICIES) >= {"act", "beast-act", "beast-d", "beast-f", "flow", "beast-flow"}
    for name, spec in POLICIES.items():
        assert spec.config_class.__dataclass_fields__["type"].default == name
        assert "default" in PRESETS[name] and PRESETS[name] is spec.presets
        assert spec.summary
    rows = inference_variants()
    assert rows["beast-d-ar"] == ("beast-d", {"decoding": "autoregressive"}, "BEAST-D (AR)")
    assert {policy for policy, _, _ in rows.values()} == set(POLICIES)


def test_every_policy_is_listed_by_the_command_line_and_documented():
    out = " ".join(CliRunner().invoke(app, ["policies"]).output.split())
    text = (DOCS / "policies.md").read_text()
    rows = {line.split("|")[1].strip(): line for line in text.splitlines() if line.startswith("| `")}
    for name, spec in POLICIES.items():
        assert f"{name}: {' '.join(spec.summary.split())}" in out
        if spec.config_class.__module__.startswith("beast.policies."):  # the package's own policies
            assert f"`{name}`" in rows, f"docs/policies.md's table has no row for `{name}`"
            documented = rows[f"`{name}`"].split("|")[3].strip().split(", ")
            assert sorted(documented) == sorted(spec.presets), name


def test_a_spec_must_name_its_config_and_have_a_default_preset():
    @dataclass
    class Other(PolicyConfig):
        type: str = field(default="other", init=False)

    with pytest.raises(ValueError, match="writes type 'other', not 'mine'"):
        PolicySpec("mine", Other, lambda c, t: None, presets={"default": {}})
    with pytest.raises(ValueError, match="expected a 'default' preset"):
        PolicySpec("other", Other, lambda c, t: None)
    with pytest.raises(TypeError, match="PolicySpec"):
        register_policy("other")
    with pytest.raises(ValueError, match=r"`policy` expected one of \["):
        policy_spec("nope")
    with pytest.raises(ValueError, match="`preset` expected one of"):
        make_configs("beast-d", preset="paper")


def test_one_rule_names_the_backbone_parameters_for_lr_backbone():
    """beast train and the LeRobot plugin group parameters by one rule: a module called `backbone` on the path."""
    from torch import nn

    from beast.policies.base import backbone_split

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            self.backbone = nn.Linear(2, 2)
            self.obs = nn.Module()
            self.obs.backbone = nn.Linear(2, 2)  # nested: a backbone too
            self.backbones_norm = nn.LayerNorm(2)  # not a module called `backbone`
            self.head = nn.Linear(2, 2)
            self.head.weight.requires_grad_(False)

    net = Net()
    backbone, rest = backbone_split(net.named_parameters())
    names = {id(p): n for n, p in net.named_parameters()}
    assert sorted(names[id(p)] for p in backbone) == ["backbone.bias", "backbone.weight", "obs.backbone.bias",
                                                       "obs.backbone.weight"]  # fmt: skip
    assert sorted(names[id(p)] for p in rest) == ["backbones_norm.bias", "backbones_norm.weight", "head.bias",
                                                   "head.weight"]  # fmt: skip
    wrapped = nn.Module()
    wrapped.model = net  # the plugin's names start with `model.`
    _, trainable = backbone_split(wrapped.named_parameters(), trainable_only=True)
    assert len(trainable) == 3 and all(p.requires_grad for p in trainable)


def test_the_trainer_keeps_the_older_grouping_only_to_load_older_optimizer_states():
    from torch import nn

    from beast.training.config import TrainConfig
    from beast.training.trainer import _param_groups

    net = nn.Module()
    net.backbone, net.obs = nn.Linear(2, 2), nn.Module()
    net.obs.backbone = nn.Linear(2, 2)
    cfg = TrainConfig(lr=1e-3, lr_backbone=1e-5)
    assert [len(g["params"]) for g in _param_groups(net, cfg)] == [0, 4]  # both backbones at lr_backbone
    assert [len(g["params"]) for g in _param_groups(net, cfg, legacy=True)] == [2, 2]  # before: the top-level one
    assert [g["lr"] for g in _param_groups(net, cfg)] == [1e-3, 1e-5]
