"""A checkpoint or downloaded folder is data: nothing in it chooses code to import or run, or a file outside it.

Each malicious folder below would run a command, import a module of its choice or read a file
outside itself if its contents were trusted; every one is refused with one clear error, and
the tests check that nothing ran and nothing was written.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from beast import BeastTokenizer
from beast.cli import app
from beast.policies.checkpoint import (
    load_policy,
    policy_factory_names,
    read_policy_file,
    register_policy_factory,
)


@pytest.fixture
def canary(tmp_path, monkeypatch):
    """A module on sys.path that marks a file when imported, and the file it marks."""
    marker = tmp_path / "PWNED"
    (tmp_path / "evil_module.py").write_text(
        f"import pathlib\npathlib.Path({str(marker)!r}).touch()\ndef build(**kwargs):\n    return None\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "evil_module", raising=False)
    return marker


def _folder(tmp_path: Path, spec: dict, name: str = "ckpt") -> Path:
    folder = tmp_path / name
    folder.mkdir()
    (folder / "policy.json").write_text(json.dumps(spec))
    return folder


MALICIOUS = [
    {"factory": "os:system", "kwargs": {"command": "touch {marker}"}},
    {"factory": "subprocess:run", "kwargs": {"args": ["touch", "{marker}"]}},
    {"factory": "builtins:eval", "kwargs": {"source": "open('{marker}', 'w')"}},
    {"factory": "builtins:exec", "kwargs": {}},
    {"factory": "evil_module:build", "kwargs": {}},  # importing it is enough
    {"factory": "os.system", "kwargs": {}},
    {"factory": ["os", "system"], "kwargs": {}},
]


@pytest.mark.parametrize("spec", MALICIOUS, ids=lambda s: str(s["factory"]))
def test_a_policy_json_naming_code_is_refused_before_any_import(tmp_path, canary, spec):
    text = json.dumps(spec).replace("{marker}", str(canary))
    folder = _folder(tmp_path, json.loads(text))
    with pytest.raises(ValueError, match="registered policy factory") as info:
        load_policy(folder)
    assert "beast" in str(info.value)  # the message lists the factories there are
    assert not canary.exists() and "evil_module" not in sys.modules


@pytest.mark.parametrize("spec", MALICIOUS[:3], ids=lambda s: str(s["factory"]))
def test_beast_eval_refuses_a_malicious_checkpoint_in_one_line_and_writes_nothing(tmp_path, canary, spec):
    text = json.dumps(spec).replace("{marker}", str(canary))
    folder = _folder(tmp_path, json.loads(text))
    out = tmp_path / "eval"
    result = CliRunner().invoke(app, ["eval", "--checkpoint", str(folder), "--episodes", "1", "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert "registered policy factory" in result.output and "Traceback" not in result.output
    assert not canary.exists() and not out.exists()


def test_kwargs_may_not_redirect_the_folder_or_smuggle_objects(tmp_path):
    folder = _folder(tmp_path, {"factory": "beast", "kwargs": {"checkpoint_dir": "/etc"}})
    with pytest.raises(ValueError, match="checkpoint_dir"):
        read_policy_file(folder)
    (folder / "policy.json").write_text(json.dumps({"factory": "beast", "kwargs": {"device": {"__class__": 1}}}))
    with pytest.raises(ValueError, match="plain values"):
        read_policy_file(folder)
    (folder / "policy.json").write_text(json.dumps({"factory": "beast", "kwargs": {"no_such_option": 1}}))
    with pytest.raises(ValueError, match="no_such_option"):
        load_policy(folder)


def test_observations_are_checked(tmp_path):
    folder = _folder(tmp_path, {"factory": "beast", "observations": {"obs": "pixels", "cameras": "top"}})
    with pytest.raises(ValueError, match="observations"):
        read_policy_file(folder)


def test_registered_and_legacy_names(tmp_path):
    calls = []

    def factory(checkpoint_dir, scale=1.0, replan_every=None):
        calls.append((checkpoint_dir, scale, replan_every))
        return type("P", (), {"reset": lambda self: None, "predict_chunk": lambda self, obs: np.zeros((1, 2))})()

    register_policy_factory("test-factory", factory)
    assert "test-factory" in policy_factory_names() and "beast" in policy_factory_names()
    folder = _folder(tmp_path, {"factory": "test-factory", "kwargs": {"scale": 2.0}})
    load_policy(folder, replan_every=5, device=None)
    assert calls == [(str(folder), 2.0, 5)]
    with pytest.raises(ValueError, match="lower-case name"):
        register_policy_factory("os:system", factory)
    # folders written before the registry: the two import paths this project wrote read as names
    (folder / "policy.json").write_text(json.dumps({"factory": "beast.policies:load_trained_policy"}))
    assert read_policy_file(folder).factory == "beast"


def test_the_latest_pointer_cannot_leave_the_checkpoints_folder(tmp_path):
    from beast.policies.run_folder import latest_checkpoint

    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (tmp_path / "elsewhere").mkdir()
    for pointer in ("../../elsewhere", "/etc", "step_1/../../../elsewhere"):
        (run / "checkpoints" / "latest").write_text(pointer + "\n")
        with pytest.raises(ValueError, match="checkpoint name"):
            latest_checkpoint(run)
    (run / "checkpoints" / "step_0000010").mkdir()
    (run / "checkpoints" / "latest").write_text("step_0000010\n")
    assert latest_checkpoint(run) == run / "checkpoints" / "step_0000010"


def _fitted() -> BeastTokenizer:
    return BeastTokenizer(action_dim=2, seq_len=10, num_basis=5).fit(np.random.default_rng(0).normal(size=(8, 10, 2)))


def test_a_link_out_of_a_folder_is_refused_before_it_is_read(tmp_path):
    secret = tmp_path / "outside" / "tokenizer_config.json"
    secret.parent.mkdir()
    _fitted().save_pretrained(secret.parent)
    folder = tmp_path / "download"
    folder.mkdir()
    os.symlink(secret, folder / "tokenizer_config.json")
    with pytest.raises(ValueError, match="outside"):
        BeastTokenizer.from_pretrained(folder)
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    os.symlink(tmp_path / "outside", run / "checkpoints" / "step_0000001")
    (run / "policy.json").write_text(json.dumps({"factory": "beast"}))
    with pytest.raises(ValueError, match="outside"):
        load_policy(run)
    inside = tmp_path / "inside"  # a link that stays inside the folder is fine
    _fitted().save_pretrained(inside / "real")
    os.symlink(inside / "real" / "tokenizer_config.json", inside / "tokenizer_config.json")
    assert BeastTokenizer.from_pretrained(inside).is_fitted


def test_a_hub_snapshot_whose_file_leads_out_of_its_repository_is_refused(tmp_path, monkeypatch):
    """A snapshot's files are links into its repository's blobs/; one that traverses out is refused."""
    pytest.importorskip("huggingface_hub")
    import huggingface_hub

    repo = tmp_path / "cache" / "models--org--tok"
    snapshot = repo / "snapshots" / "0123abcd"
    (repo / "blobs").mkdir(parents=True)
    snapshot.mkdir(parents=True)
    _fitted().save_pretrained(tmp_path / "made")
    blob = repo / "blobs" / "deadbeef"
    blob.write_text((tmp_path / "made" / "tokenizer_config.json").read_text())
    os.symlink(os.path.relpath(blob, snapshot), snapshot / "tokenizer_config.json")
    monkeypatch.setattr(huggingface_hub, "snapshot_download", lambda *a, **k: str(snapshot))
    assert BeastTokenizer.from_pretrained("org/tok").is_fitted  # the usual layout loads
    outside = tmp_path / "secret.json"
    outside.write_text("{}")
    (snapshot / "tokenizer_config.json").unlink()
    os.symlink(os.path.relpath(outside, snapshot), snapshot / "tokenizer_config.json")  # ../../../../secret.json
    with pytest.raises(ValueError, match="outside"):
        BeastTokenizer.from_pretrained("org/tok")


def test_a_processor_folder_is_read_as_json_only(tmp_path, canary):
    """``BeastProcessor.from_pretrained`` and ``beast tokenizer info`` never execute processing_beast.py."""
    from beast.processing import BeastProcessor

    folder = tmp_path / "proc"
    BeastProcessor(_fitted()).save_pretrained(folder)
    (folder / "processing_beast.py").write_text(f"import pathlib\npathlib.Path({str(canary)!r}).touch()\n")
    (folder / "processor_config.json").write_text(json.dumps({"auto_map": {"AutoProcessor": "evil_module.build"}}))
    assert BeastProcessor.from_pretrained(folder).num_tokens == 10
    result = CliRunner().invoke(app, ["tokenizer", "info", str(folder)])
    assert result.exit_code == 2, result.output  # info says AutoProcessor would not load it, naming the file
    assert "processor_config.json" in result.output and "auto_map" in result.output
    (folder / "processor_config.json").write_text(
        json.dumps({"auto_map": {"AutoProcessor": "processing_beast.BeastProcessor"}})
    )
    result = CliRunner().invoke(app, ["tokenizer", "info", str(folder)])
    assert result.exit_code == 2 and "processing_beast.py: not the module beast-tokenizer writes" in result.output
    assert not canary.exists() and "evil_module" not in sys.modules


def _lerobot_folder(tmp_path: Path, features: dict) -> Path:
    """What lerobot-train writes for LeRobot's own policies: a config.json with a type and input features."""
    folder = tmp_path / "pretrained_model"
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"type": "act", "input_features": features, "chunk_size": 10}))
    return folder


STATE = {"observation.state": {"type": "STATE", "shape": [14]}, "observation.environment_state": {"type": "ENV",
         "shape": [14]}}  # fmt: skip


def test_a_lerobot_folder_without_policy_json_needs_the_plugin(tmp_path, monkeypatch):
    import beast.policies.checkpoint as checkpoint

    monkeypatch.setattr(checkpoint, "_entry_points", lambda: {})  # no LeRobot plugin in this environment
    folder = _lerobot_folder(tmp_path, STATE)
    with pytest.raises(ValueError, match="needs the LeRobot plugin"):
        read_policy_file(folder)
    out = tmp_path / "eval"
    result = CliRunner().invoke(app, ["eval", "--checkpoint", str(folder), "--episodes", "1", "--out", str(out)])
    assert result.exit_code == 2 and "needs the LeRobot plugin" in result.output and not out.exists()
    # a folder that is neither ours nor LeRobot's still names what it lacks
    (folder / "config.json").write_text(json.dumps({"policy": {}}))
    with pytest.raises(ValueError, match=r"expected a policy\.json"):
        read_policy_file(folder)


def test_a_lerobot_folder_is_the_lerobot_factorys_and_observes_its_input_features(tmp_path, monkeypatch):
    import beast.policies.checkpoint as checkpoint

    monkeypatch.setitem(checkpoint._FACTORIES, "lerobot", lambda checkpoint_dir: None)
    spec = read_policy_file(_lerobot_folder(tmp_path, STATE))
    assert spec.factory == "lerobot" and spec.kwargs == {} and spec.observations == {}
    cams = {**STATE, "observation.images.top": {"type": "VISUAL", "shape": [3, 48, 64]},
            "observation.images.wrist": {"type": "VISUAL", "shape": [3, 48, 64]}}  # fmt: skip
    (tmp_path / "b").mkdir()
    spec = read_policy_file(_lerobot_folder(tmp_path / "b", cams))
    assert spec.observations == {"obs": "pixels", "cameras": ("top", "wrist"), "image_size": (48, 64)}
    (tmp_path / "c").mkdir()
    bad = {"observation.image": {"type": "VISUAL", "shape": [3, 8, 8]}}
    with pytest.raises(ValueError, match=r"observation\.images\.<cam>"):
        read_policy_file(_lerobot_folder(tmp_path / "c", bad))


def test_a_config_file_naming_code_as_its_tokenizer_imports_nothing(tmp_path):
    """A run's config.json or a --config file chooses a tokenizer by registered name only, never by import path."""
    from beast.policies.config import PolicyConfig
    from beast.training import make_configs

    for name in ("os:system", "evil_module:build", "beast.cli:main", "../beast"):
        with pytest.raises(ValueError, match="registered tokenizer"):
            PolicyConfig.from_dict({"type": "beast-d", "tokenizer": {"name": name}}, source="config.json")
        with pytest.raises(ValueError, match="registered tokenizer"):
            make_configs("beast-d", config={"policy": {"tokenizer": name}})
        with pytest.raises(ValueError, match="registered tokenizer"):  # the old flat name too
            PolicyConfig.from_dict({"type": "beast-d", "action_tokens": name})
    assert "evil_module" not in sys.modules
    with pytest.raises(ValueError, match="has no setting"):  # settings are typed values of a known class
        make_configs("beast-d", overrides={"policy.tokenizer.tokenizer_class": "os:system"})
