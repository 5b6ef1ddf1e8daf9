"""A resume checks what it resumes: the data's dimensions and fingerprint, which options may change, the weights."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from beast.cli import main
from beast.data.fingerprint import data_fingerprint, fingerprint_changes
from beast.data.hdf5 import write_episodes

TINY = ["--policy", "act", "train.batch_size=2", "policy.chunk_size=10", "policy.hidden_dim=16", "policy.n_heads=2",
        "policy.dim_feedforward=32", "policy.n_encoder_layers=1", "policy.n_decoder_layers=1",
        "policy.n_vae_encoder_layers=1"]  # fmt: skip


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(Path(src).read_bytes())
    return dst


@pytest.fixture
def run(demos_h5, tmp_path):
    data = _copy(demos_h5, tmp_path / "demos.h5")
    out = tmp_path / "run"
    assert main(["train", "--data", str(data), "--out", str(out), "--steps", "2", *TINY]) == 0
    return data, out


def test_resume_refuses_data_of_other_dimensions_naming_both(run, tmp_path, capsys):
    _, out = run
    rng = np.random.default_rng(0)
    other = write_episodes(tmp_path / "mw.h5", [dict(action=rng.normal(size=(30, 4)), qpos=rng.normal(size=(30, 4)),
                                                      env_state=rng.normal(size=(30, 39)))] * 2,
                           {"action_space": '{"kind": "delta"}'})  # fmt: skip
    capsys.readouterr()
    assert main(["train", "--policy", "act", "--data", str(other), "--out", str(out), "--resume", "--steps", "4",
                 "--allow-data-change"]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "has state_dim 4, env_state_dim 39, action_dim 4; the run was trained on state_dim 14, env_state_dim 7, " \
           "action_dim 14" in " ".join(err.split())  # fmt: skip
    assert "Traceback" not in err


def test_resume_refuses_data_changed_in_place_unless_told(run, capsys):
    data, out = run
    before = json.loads((out / "config.json").read_text())["data_fingerprint"]
    assert before["bytes"] == data.stat().st_size and before["files"] == 1
    data.write_bytes(data.read_bytes())  # rewritten in place (as a re-recording would): a new modification time
    os.utime(data, ns=(time.time_ns(), time.time_ns() + 10**9))
    capsys.readouterr()
    base = ["train", "--policy", "act", "--data", str(data), "--out", str(out), "--resume", "--steps", "4"]
    assert main(base) == 2
    err = capsys.readouterr().err
    assert (
        "is not the data" in err and "file names, sizes or modification times" in err and "--allow-data-change" in err
    )
    assert main([*base, "--allow-data-change"]) == 0
    after = json.loads((out / "config.json").read_text())["data_fingerprint"]
    assert after["listing_sha256"] != before["listing_sha256"] and after["sample_sha256"] == before["sample_sha256"]
    assert main([*base, "--steps", "5"]) == 0  # the new fingerprint is the run's now


def test_resume_refuses_options_that_would_change_the_run_and_applies_the_rest(run, capsys):
    data, out = run
    base = ["train", "--policy", "act", "--data", str(data), "--out", str(out), "--resume"]
    for extra, words in ((["--preset", "paper"], "this command changes"),
                         (["policy.hidden_dim=32"], "policy.hidden_dim (saved 16, given 32)"),
                         (["train.lr=1e-3"], "train.lr (saved 1e-05, given 0.001)"),
                         (["--overwrite"], "give one of them")):  # fmt: skip
        capsys.readouterr()
        assert main([*base, *extra]) == 2, extra
        assert words in " ".join(capsys.readouterr().err.split())
    capsys.readouterr()
    assert main([*base, "--steps", "3", "train.log_every=1", "train.save_every=1"]) == 0
    assert "changed on resume: train.log_every=1, train.save_every=1" in " ".join(capsys.readouterr().out.split())
    saved = json.loads((out / "config.json").read_text())["train"]
    assert saved["log_every"] == 1 and saved["steps"] == 3 and saved["lr"] != 1e-3


def test_a_weights_file_missing_a_tensor_names_it(run):
    from safetensors.torch import load_file, save_file

    from beast.policies import load_trained_policy
    from beast.policies.pretrained import latest_checkpoint

    _, out = run
    path = latest_checkpoint(out) / "model.safetensors"
    original = load_file(path)
    tensors = dict(original)
    dropped = sorted(tensors)[0]
    del tensors[dropped]
    save_file(tensors, path)
    with pytest.raises(ValueError, match=r"model.safetensors: the weights do not fit the model: missing \[") as info:
        load_trained_policy(out, use_ema=False)
    assert dropped in str(info.value)
    tensors = dict(original)
    key = sorted(tensors)[-1]
    tensors[key] = torch.zeros(3, 3)
    save_file(tensors, path)
    with pytest.raises(ValueError, match=rf"mis-shaped \['{key} \(3, 3\) \(model "):
        load_trained_policy(out, use_ema=False)


def test_the_fingerprint_reads_a_bounded_amount_and_sees_changes(tmp_path):
    folder = tmp_path / "ds"
    (folder / "meta").mkdir(parents=True)
    (folder / "meta" / "info.json").write_text('{"fps": 50}')
    for i in range(40):
        (folder / f"part_{i:03d}.bin").write_bytes(os.urandom(300_000))
    first = data_fingerprint(folder)
    assert first == data_fingerprint(folder) and first["files"] == 41
    raw = bytearray((folder / "part_000.bin").read_bytes())
    raw[0] ^= 1  # a sampled block of a sampled file, same size and time
    stat = (folder / "part_000.bin").stat()
    (folder / "part_000.bin").write_bytes(bytes(raw))
    os.utime(folder / "part_000.bin", ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert fingerprint_changes(first, data_fingerprint(folder)) == ["the sampled contents"]
    (folder / "part_999.bin").write_bytes(b"x")
    assert "41 -> 42 files" in fingerprint_changes(first, data_fingerprint(folder))


def test_the_command_that_made_a_run_resumes_it_with_resume_appended(demos_h5, tmp_path, capsys):
    """The habit users bring: the same command, preset and overrides included, with --resume appended."""
    out = tmp_path / "run"
    command = ["train", "--data", str(demos_h5), "--out", str(out), "--steps", "2", "--preset", "cpu", *TINY]
    assert main(command) == 0
    capsys.readouterr()
    assert main([*command, "--resume"]) == 0  # nothing changes: accepted, already at step 2
    assert "already at step 2" in " ".join(capsys.readouterr().out.split())
    assert main([*command[:5], "--steps", "3", *command[7:], "--resume"]) == 0  # more steps: a change that may be
    assert json.loads((out / "config.json").read_text())["train"]["steps"] == 3
    capsys.readouterr()
    assert main([*command, "--resume", "policy.hidden_dim=32"]) == 2  # a real change: named with both values
    err = " ".join(capsys.readouterr().err.split())
    assert "policy.hidden_dim (saved 16, given 32)" in err and "Traceback" not in err
    assert main([*command[:5], "--policy", "beast-act", "--resume"]) == 2
    assert "not the run's policy 'act'" in capsys.readouterr().err


def test_stop_at_then_resume_is_the_run_that_never_stopped(demos_h5, tmp_path):
    """train.stop_at=K ends with a checkpoint at K on the schedule of train.steps; --resume then goes on exactly."""
    from safetensors.torch import load_file

    from beast.policies.run_folder import latest_checkpoint

    whole, parts = tmp_path / "whole", tmp_path / "parts"
    assert main(["train", "--data", str(demos_h5), "--out", str(whole), "--steps", "6", *TINY]) == 0
    assert main(["train", "--data", str(demos_h5), "--out", str(parts), "--steps", "6", "train.stop_at=3", *TINY]) == 0
    assert latest_checkpoint(parts).name == "step_0000003"
    assert (
        main(["train", "--policy", "act", "--data", str(demos_h5), "--out", str(parts), "--resume", "train.stop_at=6"])
        == 0
    )
    a = load_file(latest_checkpoint(whole) / "model.safetensors")
    b = load_file(latest_checkpoint(parts) / "model.safetensors")
    assert latest_checkpoint(parts).name == "step_0000006" and all(torch.equal(a[k], b[k]) for k in a)
