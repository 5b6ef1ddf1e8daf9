"""Outputs never destroy or mix with their inputs or each other: apart from inputs, one writer at a time."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import beast._io
from beast._io import check_output_apart, exclusive_output
from beast.cli import main

# The holder loads beast/_io.py alone (standard library only): no torch import, so it starts at once.
HOLD = f"""
import importlib.util, sys, time
spec = importlib.util.spec_from_file_location("beast_io", {beast._io.__file__!r})
io = importlib.util.module_from_spec(spec)
spec.loader.exec_module(io)
with io.exclusive_output(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(60)
"""


def _holder(path: Path) -> subprocess.Popen:
    """Another process that holds the write lock of ``path`` until killed."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_a_second_writer_is_refused_naming_the_holder_and_a_killed_holder_leaves_no_lock(tmp_path):
    target = tmp_path / "run"
    proc = _holder(target)
    try:
        with pytest.raises(ValueError, match=rf"is being written by another process \(pid {proc.pid}\)"):
            with exclusive_output(target):
                pass
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    with exclusive_output(target):  # the lock died with its process
        assert (tmp_path / ".run.lock").read_text().strip() == str(os.getpid())
    assert not (tmp_path / ".run.lock").exists()  # released and removed


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "--policy", "act", "--data", "{demos}", "--out", "{target}"],
        ["eval", "--policy", "scripted", "--episodes", "1", "--out", "{target}"],
        ["record-demos", "--task", "aloha/transfer_cube", "--episodes", "1", "--out", "{target}"],
        ["demo", "--out", "{target}"],
        ["to-lerobot", "{demos}", "{target}"],
    ],
    ids=lambda a: a[0],
)
def test_every_command_refuses_an_output_another_process_writes(argv, demos_h5, tmp_path, capsys):
    target = tmp_path / ("out.h5" if argv[0] == "record-demos" else "out")
    proc = _holder(target)
    try:
        code = main([a.format(demos=demos_h5, target=target) for a in argv])
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and f"(pid {proc.pid})" in err[0], err
    assert not target.exists()


@pytest.mark.slow
def test_two_beast_train_processes_on_one_run_folder(demos_h5, tmp_path):
    """The real case: the second `beast train` into a folder being trained is refused; the first finishes."""
    run = tmp_path / "run"
    args = [sys.executable, "-m", "beast.cli", "train", "--policy", "act", "--data", str(demos_h5), "--out", str(run),
            "--steps", "400", "train.batch_size=2", "policy.chunk_size=10", "policy.hidden_dim=16",
            "policy.n_heads=2", "policy.dim_feedforward=32", "policy.n_encoder_layers=1",
            "policy.n_decoder_layers=1", "policy.n_vae_encoder_layers=1", "train.log_every=400"]  # fmt: skip
    first = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (tmp_path / ".run.lock").exists() and time.time() < deadline:
        time.sleep(0.05)
    second = subprocess.run([*args[:-1], "train.log_every=100"], capture_output=True, text=True, timeout=120)
    assert first.wait(timeout=300) == 0, first.stderr.read()
    assert second.returncode == 2 and f"(pid {first.pid})" in second.stderr, second.stderr
    assert (run / "config.json").read_text().count('"log_every": 400') == 1  # the first run's config, unmixed


def test_an_output_that_holds_its_input_is_refused_before_anything_is_touched(demos_h5, tmp_path, capsys):
    folder = tmp_path / "data"
    folder.mkdir()
    demos = folder / "demos.h5"
    demos.write_bytes(Path(demos_h5).read_bytes())
    before = sorted(p.name for p in folder.iterdir())
    cases = [
        (["to-lerobot", str(demos), str(folder), "--overwrite"], "`OUT`"),
        (["train", "--policy", "act", "--data", str(demos), "--out", str(folder), "--overwrite"], "`--out`"),
        (["compare", "--data", str(demos), "--out", str(folder), "--overwrite"], "`--out`"),
        (
            [
                "eval",
                "--policy",
                "mean-replay",
                "--data",
                str(demos),
                "--out",
                str(folder),
                "--overwrite",
                "--episodes",
                "1",
            ],
            "`--out`",
        ),
    ]
    for argv, name in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert f"{name} {folder} contains the input" in err and "choose an output outside it" in err, err
        assert sorted(p.name for p in folder.iterdir()) == before and demos.stat().st_size > 0
    with pytest.raises(ValueError, match="lies inside the input `--data`"):
        check_output_apart(folder / "out", {"--data": folder})
    check_output_apart(folder / "eval", {"--checkpoint": folder}, may_be_inside=("--checkpoint",))  # RUN/eval is fine


def test_to_lerobot_says_a_folder_is_not_an_hdf5_file(tmp_path, capsys):
    (tmp_path / "ds" / "meta").mkdir(parents=True)
    assert main(["to-lerobot", str(tmp_path / "ds"), str(tmp_path / "out")]) == 2
    assert "which is a LeRobot dataset already" in capsys.readouterr().err


def test_the_command_line_says_overwrite_as_an_option(tmp_path, capsys):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "x").write_text("x")
    assert main(["demo", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "pass --overwrite to replace it" in err and "overwrite=True" not in err
