"""One configuration tree: a policy's tokenizer with its own settings, KEY=VALUE and --print-config on every command."""

from __future__ import annotations

import json
import warnings

import pytest

pytest.importorskip("h5py")

from beast._config import RenamedFieldWarning
from beast.cli import main
from beast.policies.config import PolicyConfig
from beast.tokenizer_registry import TokenizerChoice
from beast.training import make_configs

TINY = ["policy.d_model=32", "policy.n_layer=1", "policy.n_head=4", "policy.chunk_size=10", "train.steps=2",
        "train.batch_size=2", "train.log_every=1"]  # fmt: skip


@pytest.mark.parametrize(
    ("extra", "name", "setting"),
    [
        (
            ["policy.tokenizer=fast", "policy.decoding=autoregressive", "policy.tokenizer.scale=4"],
            "fast",
            ("scale", 4.0),
        ),
        (["policy.tokenizer.num_basis=6"], "beast", ("num_basis", 6)),
        (["policy.tokenizer=binning", "policy.tokenizer.vocab_size=32"], "binning", ("vocab_size", 32)),
    ],
)
def test_beast_d_trains_on_any_tokenizer_with_its_settings(extra, name, setting, demos_h5, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--policy", "beast-d", "--data", str(demos_h5), "--out", str(out), *TINY, *extra]) == 0
    saved = json.loads((out / "config.json").read_text())["policy"]["tokenizer"]
    assert saved["name"] == name and saved[setting[0]] == setting[1]
    tokenizer = json.loads((out / "tokenizer" / "tokenizer_config.json").read_text())
    assert tokenizer["config"][setting[0]] == setting[1]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["policy.tokenizer.bogus=1"], "`policy.tokenizer.bogus`: tokenizer 'beast' has no setting 'bogus'"),
        (["policy.tokenizer=fast", "policy.tokenizer.num_basis=6"], "tokenizer 'fast' has no setting 'num_basis'"),
        (["policy.tokenizer=nope"], "registered tokenizer"),
        (["policy.tokenizer.num_basis=x"], "`tokenizer.num_basis` expected an int"),
        (["policy.tokenizer.num_basis=200"], "`tokenizer.num_basis` expected <= chunk_size"),
        (["policy.decoding.x=1"], "has no settings of its own"),
        (["policy.tokenizer=fast"], "`decoding` expected 'autoregressive'"),
    ],
)
def test_bad_tokenizer_settings_name_the_dotted_path(args, words, demos_h5, tmp_path, capsys):
    argv = ["train", "--policy", "beast-d", "--data", str(demos_h5), "--out", str(tmp_path / "run"), *args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "run").exists()


def test_old_names_still_work_with_a_warning_and_old_runs_load():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        old_names = {"policy.action_tokens": "fast", "policy.fast_scale": 3.0, "policy.num_basis": 6,
                     "policy.decoding": "autoregressive"}  # fmt: skip
        cfg, _ = make_configs("beast-d", overrides=old_names)
    assert cfg.tokenizer.name == "fast" and cfg.tokenizer.settings["scale"] == 3.0  # num_basis: not FAST's, ignored
    assert {str(w.message).split("`")[1] for w in caught if w.category is RenamedFieldWarning} >= {
        "policy.action_tokens", "policy.fast_scale"}  # fmt: skip
    saved = {"type": "beast-d", "action_tokens": "beast", "num_basis": 7, "degree": 3, "gripper_dims": [],
             "vocab_size": 128, "fast_vocab_size": 1024, "fast_scale": 10.0, "chunk_size": 20}  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error", RenamedFieldWarning)  # a saved run loads silently
        old = PolicyConfig.from_dict(saved)
    assert old.tokenizer == TokenizerChoice.parse({"name": "beast", "num_basis": 7, "degree": 3, "vocab_size": 128})
    assert PolicyConfig.from_dict(old.to_dict()) == old


def test_compare_and_eval_take_key_values_and_print_their_config(capsys):
    assert main(["compare", "--print-config", "stride=3", "fast.scale=5", "binning.vocab_size=64", "--tokenizer",
                 "fast", "--tokenizer", "binning"]) == 0  # fmt: skip
    shown = json.loads(capsys.readouterr().out)["settings"]
    assert shown["stride"] == 3 and shown["tokenizer_settings"] == {"fast": {"scale": 5}, "binning": {"vocab_size": 64}}
    for argv, words in ((["compare", "fast.bogus=1"], "`fast.bogus`"), (["compare", "bogus=1"], "`bogus`"),
                        (["compare", "binning.vocab_size=x"], "`binning.vocab_size`"),
                        (["compare", "--tokenizer", "fast", "binning.vocab_size=64"], "not compared"),
                        (["eval", "protocol.strategy=wild"], "`protocol.strategy`"),
                        (["eval", "bogus=1"], "unknown field 'bogus' of protocol")):  # fmt: skip
        assert main(argv) == 2
        assert words in capsys.readouterr().err
    assert main(["eval", "--print-config", "--episodes", "3", "protocol.replan_every=10"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["episodes"] == 3 and shown["protocol"]["replan_every"] == 10


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "--policy", "beast-d", "--data", "x.h5", "--out", "run", "policy.tokenizer.num_basis=6"],
        ["eval", "--episodes", "2"],
        ["compare", "--seq-len", "20"],
        ["record-demos", "--episodes", "2"],
        ["bench-inference", "--policies", "act", "repeats=3"],
        ["bench-train", "--data", "x.h5", "--policies", "act,beast-d", "warmup=1", "policy.chunk_size=20"],
        ["demo"],
        ["toy"],
        ["suggest-n", "x.npy"],
        ["tokenizer", "fit", "x.npy", "--out", "tok"],
        ["tokenizer", "info", "tok"],
        ["render-demos", "x.h5", "--out", "y.h5"],
        ["libero-lerobot-config", "cfg"],
        ["to-lerobot", "x.h5", "y"],
        ["pipeline"],
    ],
    ids=lambda a: " ".join(a[:2]) if a[0] == "tokenizer" else a[0],
)
def test_every_command_prints_its_config(argv, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--print-config"]) == 0
    tree = json.loads(capsys.readouterr().out)
    assert isinstance(tree, dict) and tree
    assert list(tmp_path.iterdir()) == []  # nothing run, nothing written
    if argv[0] == "train":
        assert tree["policy"]["tokenizer"]["num_basis"] == 6 and "lr" in tree["train"]


def test_old_eval_names_still_work_with_a_warning(capsys):
    assert main(["eval", "--print-config", "--steps-per-replan", "7", "protocol.steps_per_replan=6"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["protocol"]["replan_every"] == 6  # KEY=VALUE over the option
    assert "`--steps-per-replan` is now `--replan-every`" in captured.err
    assert "`protocol.steps_per_replan` is now `protocol.replan_every`" in captured.err
    assert main(["eval", "protocol.temporal_ensemble=0.5"]) == 2  # a trained policy's setting: refused, renamed
    err = capsys.readouterr().err
    assert "`protocol.temporal_ensemble` is now `protocol.temporal_ensemble_coeff`" in err and "--checkpoint" in err
    assert main(["eval", "--steps-per-replan", "7", "--replan-every", "7"]) == 2
    assert "give `--replan-every` only" in capsys.readouterr().err


def test_study_prints_its_config_and_curve_steps(tmp_path, capsys):
    study = tmp_path / "study.json"
    study.write_text(json.dumps({"suite": "aloha/transfer_cube", "data": "x.h5", "steps": 30, "eval_every": 10,
                                 "arms": {"a": {"policy": "act"}}}))  # fmt: skip
    assert main(["study", str(study), "--print-config"]) == 0
    tree = json.loads(capsys.readouterr().out)
    assert tree["curve_steps"] == [10, 20, 30] and tree["settings"]["arms"]["a"]["policy"] == "act"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.json"]
