"""Bad inputs, corrupt files and missing extras: one clear error, no traceback, nothing left behind.

Every command case runs ``beast.cli.main`` in-process and checks the exit code, that stderr is
exactly one line ``error: ...`` naming the problem, that no traceback was printed, and that the
command's output target does not exist afterwards (or is unchanged, when it existed before).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("h5py")

from beast.cli import main

NPY_TEXT = "this is not an array\n"


@pytest.fixture(scope="module")
def bad(tmp_path_factory, demos_h5):
    """Corrupt and mistyped files, and copies of a tiny trained run with one part broken each."""
    import h5py

    from beast.training import make_configs, train

    root = tmp_path_factory.mktemp("bad")
    f = {}
    f["truncated_h5"] = root / "truncated.h5"
    f["truncated_h5"].write_bytes(Path(demos_h5).read_bytes()[:5000])
    f["no_action_h5"] = root / "no_action.h5"
    with h5py.File(f["no_action_h5"], "w") as h5:
        h5.create_dataset("qpos", data=np.zeros((10, 14)))
        h5.create_dataset("episode_0", data=np.zeros(3))
    f["text_npy"] = root / "text.npy"
    f["text_npy"].write_text(NPY_TEXT)
    f["object_npy"] = root / "objects.npy"
    np.save(f["object_npy"], np.array([{"a": 1}], dtype=object), allow_pickle=True)
    f["two_npz"] = root / "two.npz"
    np.savez(f["two_npz"], a=np.zeros((4, 20, 2)), b=np.zeros((4, 20, 2)))
    f["bad_json"] = root / "bad.json"
    f["bad_json"].write_text("{not json")
    f["list_json"] = root / "list.json"
    f["list_json"].write_text("[1, 2]")
    f["not_empty"] = root / "not_empty"
    f["not_empty"].mkdir()
    (f["not_empty"] / "keep.txt").write_text("mine\n")
    f["existing_file"] = root / "existing.h5"
    f["existing_file"].write_text("old\n")

    overrides = {"policy.hidden_dim": 32, "policy.n_heads": 4, "policy.dim_feedforward": 64,
                 "policy.n_encoder_layers": 1, "policy.n_decoder_layers": 1, "policy.n_vae_encoder_layers": 1,
                 "policy.chunk_size": 16, "policy.num_basis": 6, "train.steps": 2, "train.batch_size": 2,
                 "train.log_every": 1}  # fmt: skip
    pcfg, tcfg = make_configs("beast-act", overrides=overrides)
    run = root / "run"
    train("beast-act", demos_h5, run, policy_config=pcfg, train_config=tcfg, progress=False)
    f["run"] = run
    step = "checkpoints/step_0000002"

    def broken(name, edit):
        copy = root / name
        shutil.copytree(run, copy)
        edit(copy)
        f[name] = copy

    broken("run_truncated_weights", lambda d: _truncate(d / step / "model.safetensors"))
    broken("run_truncated_optimizer", lambda d: _truncate(d / step / "optimizer.pt"))
    broken("run_no_weights", lambda d: (d / step / "model.safetensors").unlink())
    broken("run_list_config", lambda d: (d / "config.json").write_text("[1]"))
    broken("run_string_field", lambda d: _edit_json(d / "config.json", ["policy", "chunk_size"], "16"))
    broken("run_policy_json_list", lambda d: (d / "policy.json").write_text("[1]"))
    broken("run_null_policy", lambda d: _edit_json(d / "config.json", ["policy"], None))
    broken("run_bad_tokenizer", lambda d: _edit_json(d / "tokenizer/tokenizer_config.json", ["config"], None))
    return f


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: max(8, path.stat().st_size // 3)])


def _edit_json(path: Path, keys: list[str], value) -> None:
    data = json.loads(path.read_text())
    node = data
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value
    path.write_text(json.dumps(data))


T = "{tmp}/target"  # an output path that must not exist after the failed command

# (id, arguments ({...} are filled in), words the error line must contain, target that must not appear)
CASES = [
    ("record-unknown-task", ["record-demos", "--task", "nope", "--out", T + ".h5"], "task", T + ".h5"),
    ("record-obs-typo", ["record-demos", "--obs", "pixel", "--out", T + ".h5"], "obs", T + ".h5"),
    ("record-image-size-0", ["record-demos", "--image-size", "0x0", "--out", T + ".h5"], "image-size", T + ".h5"),
    ("record-image-size-text", ["record-demos", "--image-size", "big", "--out", T + ".h5"], "HxW", T + ".h5"),
    ("record-zero-episodes", ["record-demos", "--episodes", "0", "--out", T + ".h5"], "episodes", T + ".h5"),
    ("record-negative-episodes", ["record-demos", "--episodes", "-1", "--out", T + ".h5"], "episodes", T + ".h5"),
    ("record-negative-seed", ["record-demos", "--seed", "-1", "--out", T + ".h5"], "seed", T + ".h5"),
    ("record-negative-noise", ["record-demos", "--noise", "-1", "--out", T + ".h5"], "noise", T + ".h5"),
    (
        "record-unknown-camera",
        ["record-demos", "--obs", "pixels", "--camera", "nope", "--out", T + ".h5"],
        "cameras",
        T + ".h5",
    ),
    ("record-existing-file", ["record-demos", "--out", "{existing_file}"], "already exists", None),
    ("record-episodes-not-int", ["record-demos", "--episodes", "many", "--out", T + ".h5"], "episodes", T + ".h5"),
    ("suggest-text-npy", ["suggest-n", "{text_npy}"], "not a NumPy", None),
    ("suggest-object-npy", ["suggest-n", "{object_npy}"], "never unpickled", None),
    ("suggest-on-truncated-hdf5", ["suggest-n", "{truncated_h5}", "--seq-len", "10"], "HDF5", None),
    ("suggest-on-hdf5-without-seq-len", ["suggest-n", "{demos}"], "--seq-len", None),
    ("suggest-on-hdf5-too-long", ["suggest-n", "{demos}", "--seq-len", "100000"], "longest episode", None),
    ("eval-ensemble-without-checkpoint", ["eval", "--temporal-ensemble-coeff", "0.01", "--out", T], "--checkpoint", T),
    ("suggest-missing", ["suggest-n", "{tmp}/missing.npy"], "not found", None),
    ("suggest-npz-needs-key", ["suggest-n", "{two_npz}"], "--key", None),
    ("suggest-npz-unknown-key", ["suggest-n", "{two_npz}", "--key", "c"], "no array", None),
    ("compare-truncated-h5", ["compare", "--data", "{truncated_h5}", "--out", T], "not a readable HDF5", T),
    ("compare-h5-without-action", ["compare", "--data", "{no_action_h5}", "--out", T], "action", T),
    ("compare-not-empty-out", ["compare", "--out", "{not_empty}"], "not empty", None),
    ("compare-bad-num-basis", ["compare", "--num-basis", "2", "--out", T], "num_basis", T),
    ("train-truncated-h5", ["train", "--policy", "act", "--data", "{truncated_h5}", "--out", T], "HDF5", T),
    ("train-h5-without-action", ["train", "--policy", "act", "--data", "{no_action_h5}", "--out", T], "action", T),
    ("train-lr-text", ["train", "--policy", "act", "--data", "{demos}", "--out", T, "train.lr=abc"], "lr", T),
    (
        "train-batch-size-text",
        ["train", "--policy", "act", "--data", "{demos}", "--out", T, "train.batch_size=abc"],
        "batch_size",
        T,
    ),
    (
        "train-num-basis-text",
        ["train", "--policy", "beast-act", "--data", "{demos}", "--out", T, "policy.tokenizer.num_basis=abc"],
        "num_basis",
        T,
    ),
    ("train-obs-choice", ["train", "--policy", "act", "--data", "{demos}", "--out", T, "policy.obs=video"], "obs", T),
    (
        "train-bool-text",
        ["train", "--policy", "act", "--data", "{demos}", "--out", T, "policy.use_vae=maybe"],
        "use_vae",
        T,
    ),
    (
        "train-unknown-field",
        ["train", "--policy", "act", "--data", "{demos}", "--out", T, "policy.bogus=1"],
        "bogus",
        T,
    ),
    ("train-not-key-value", ["train", "--policy", "act", "--data", "{demos}", "--out", T, "lr"], "KEY=VALUE", T),
    (
        "train-unknown-preset",
        ["train", "--policy", "act", "--data", "{demos}", "--out", T, "--preset", "nope"],
        "preset",
        T,
    ),
    ("train-unknown-policy", ["train", "--policy", "pi0", "--data", "{demos}", "--out", T], "policy", T),
    (
        "train-config-not-json",
        ["train", "--policy", "act", "--data", "{demos}", "--out", T, "--config", "{bad_json}"],
        "--config",
        T,
    ),
    (
        "train-config-list",
        ["train", "--policy", "act", "--data", "{demos}", "--out", T, "--config", "{list_json}"],
        "config",
        T,
    ),
    ("train-no-gpu", ["train", "--policy", "act", "--data", "{demos}", "--out", T, "train.device=cuda:7"], "device", T),
    ("train-zero-steps", ["train", "--policy", "act", "--data", "{demos}", "--out", T, "--steps", "0"], "steps", T),
    (
        "train-into-a-run",
        ["train", "--policy", "beast-act", "--data", "{demos}", "--out", "{run}"],
        "already holds a run",
        None,
    ),
    (
        "train-into-non-empty",
        ["train", "--policy", "act", "--data", "{demos}", "--out", "{not_empty}"],
        "not empty",
        None,
    ),
    (
        "train-resume-nothing",
        ["train", "--policy", "act", "--data", "{demos}", "--out", T, "--resume"],
        "config.json",
        T,
    ),
    (
        "train-resume-truncated-optimizer",
        [
            "train",
            "--policy",
            "beast-act",
            "--data",
            "{demos}",
            "--out",
            "{run_truncated_optimizer}",
            "--resume",
            "--steps",
            "3",
        ],
        "optimizer",
        None,
    ),
    (
        "train-resume-truncated-weights",
        [
            "train",
            "--policy",
            "beast-act",
            "--data",
            "{demos}",
            "--out",
            "{run_truncated_weights}",
            "--resume",
            "--steps",
            "3",
        ],
        "safetensors",
        None,
    ),
    (
        "train-resume-other-policy",
        ["train", "--policy", "act", "--data", "{demos}", "--out", "{run}", "--resume"],
        "policy",
        None,
    ),
    ("eval-truncated-weights", ["eval", "--checkpoint", "{run_truncated_weights}", "--out", T], "safetensors", T),
    ("eval-deleted-weights", ["eval", "--checkpoint", "{run_no_weights}", "--out", T], "not found", T),
    ("eval-config-is-a-list", ["eval", "--checkpoint", "{run_list_config}", "--out", T], "JSON object", T),
    ("eval-config-field-is-a-string", ["eval", "--checkpoint", "{run_string_field}", "--out", T], "chunk_size", T),
    ("eval-config-policy-null", ["eval", "--checkpoint", "{run_null_policy}", "--out", T], "policy", T),
    (
        "eval-tokenizer-config-null",
        ["eval", "--checkpoint", "{run_bad_tokenizer}", "--out", T],
        "tokenizer_config.json",
        T,
    ),
    ("eval-policy-json-is-a-list", ["eval", "--checkpoint", "{run_policy_json_list}", "--out", T], "policy.json", T),
    ("eval-unknown-task", ["eval", "--task", "nope", "--out", T], "task", T),
    ("eval-zero-episodes", ["eval", "--episodes", "0", "--out", T], "episodes", T),
    ("eval-unknown-policy", ["eval", "--policy", "nope", "--out", T], "policy", T),
    ("eval-not-empty-out", ["eval", "--episodes", "1", "--out", "{not_empty}"], "not empty", None),
    ("to-lerobot-missing", ["to-lerobot", "{tmp}/missing.h5", T], "not found", T),
    ("to-lerobot-truncated", ["to-lerobot", "{truncated_h5}", T], "HDF5", T),
    ("to-lerobot-no-episodes", ["to-lerobot", "{no_action_h5}", T], "action", T),
    ("to-lerobot-not-empty", ["to-lerobot", "{demos}", "{not_empty}"], "not empty", None),
    ("bench-unknown-policy", ["bench-inference", "--policies", "pi0", "--out", T], "pi0", T),
    ("bench-unknown-device", ["bench-inference", "--device", "tpu", "--out", T], "device", T),
    ("bench-zero-threads", ["bench-inference", "--threads", "0", "--out", T], "threads", T),
    ("compare-zero-episodes", ["compare", "--episodes", "0", "--out", T], "--episodes", T),
    ("suggest-negative-degree", ["suggest-n", "{two_npz}", "--key", "a", "--degree", "-1"], "degree", None),
    ("eval-negative-video", ["eval", "--video", "-1", "--out", T], "videos", T),
    ("bench-no-gpu", ["bench-inference", "--device", "cuda:9", "--out", T], "device", T),
    ("bench-image-size", ["bench-inference", "--image-size", "0x0", "--out", T], "image-size", T),
    ("demo-num-basis-too-small", ["demo", "--num-basis", "3", "--out", T], "num_basis", T),
    ("demo-out-is-a-file", ["demo", "--out", "{existing_file}"], "folder", None),
    ("toy-zero-steps", ["toy", "--steps", "0", "--out", T], "steps", T),
    ("pipeline-one-demonstration", ["pipeline", "--demonstrations", "1", "--out", T], "demonstrations", T),
    ("unknown-option", ["eval", "--bogus"], "--bogus", None),
    ("unknown-command", ["fly"], "fly", None),
]


def _snapshot(path: Path) -> dict[str, bytes] | None:
    if not path.exists():
        return None
    if path.is_file():
        return {"": path.read_bytes()}
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def _fill(text: str, tmp: Path, bad: dict, demos: Path) -> str:
    return text.format(tmp=tmp, demos=demos, **{k: str(v) for k, v in bad.items()})


def _check_one_error_line(code: int, out: str, err: str, words: str) -> None:
    assert code != 0, out + err
    assert "Traceback" not in out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: "), err
    assert words.lower() in lines[0].lower(), err


@pytest.mark.parametrize(("args", "words", "target"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_command_errors(args, words, target, bad, demos_h5, tmp_path, capsys):
    argv = [_fill(a, tmp_path, bad, demos_h5) for a in args]
    before = {k: _snapshot(Path(v)) for k, v in bad.items() if isinstance(v, Path)}
    code = main(argv)
    captured = capsys.readouterr()
    _check_one_error_line(code, captured.out, captured.err, words)
    if target is not None:
        assert not Path(_fill(target, tmp_path, bad, demos_h5)).exists()
    for k, v in bad.items():  # the inputs (and the folders refused) are untouched
        assert _snapshot(Path(v)) == before[k], k
    leftovers = [p.name for p in tmp_path.iterdir()]
    assert leftovers == [], leftovers


def test_missing_extra_is_one_line_naming_the_extra(bad, demos_h5, tmp_path, capsys, monkeypatch):
    for name in [m for m in sys.modules if m == "transformers" or m.startswith("transformers.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "transformers", None)  # import transformers now fails
    base = ["train", "--data", str(demos_h5), "--out", str(tmp_path / "run")]
    for argv in ([*base, "--policy", "beast-d", "policy.language=clip", "policy.instruction=pick"],
                 [*base, "--policy", "beast-f"]):  # fmt: skip
        code = main(argv)
        captured = capsys.readouterr()
        _check_one_error_line(code, captured.out, captured.err, "beast-tokenizer[vlm]")
        assert not (tmp_path / "run").exists()


def test_debug_shows_the_traceback(tmp_path, capsys, monkeypatch):
    code = main(["--debug", "record-demos", "--task", "nope", "--out", str(tmp_path / "x.h5")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" in err and err.strip().splitlines()[-1].startswith("error: `task`")
    monkeypatch.setenv("BEAST_DEBUG", "1")
    assert main(["record-demos", "--task", "nope", "--out", str(tmp_path / "x.h5")]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_the_console_script_prints_one_line_on_stderr(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "beast.cli", "train", "--policy", "act", "--data", str(tmp_path / "none.h5"),
         "--out", str(tmp_path / "run"), "train.lr=abc"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr == "error: train config: `lr` expected a number, got str 'abc'\n"


def test_a_bug_keeps_its_traceback(monkeypatch):
    import beast.experiments.demo as demo

    def broken(*args, **kwargs):
        raise KeyError("a bug")

    monkeypatch.setattr(demo, "run_demo", broken)
    with pytest.raises(KeyError):
        main(["demo", "--out", "/nonexistent-dir-for-test/x"])


def test_overwrite_replaces_and_a_failure_restores(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--num-basis", "6"]) == 0
    first = (out / "demo.json").read_bytes()
    assert main(["demo", "--out", str(out)]) == 2  # refused: not empty
    assert "--overwrite" in capsys.readouterr().err
    assert main(["demo", "--out", str(out), "--overwrite", "--num-basis", "3"]) == 2  # fails: old results back
    assert (out / "demo.json").read_bytes() == first
    assert main(["demo", "--out", str(out), "--overwrite", "--num-basis", "8"]) == 0
    assert json.loads((out / "demo.json").read_text()) != json.loads(first)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo"]  # nothing aside


def test_files_get_the_usual_modes_and_stale_temporaries_go(tmp_path):
    import os

    from beast._io import write_json_atomic

    old = os.umask(0o022)
    try:
        stale = tmp_path / ".x.json.999999999.abc.tmp"  # left by a process that no longer runs
        stale.write_text("half")
        write_json_atomic(tmp_path / "x.json", {"a": float("nan"), "b": [1.0, float("inf")]})
        assert (tmp_path / "x.json").stat().st_mode & 0o777 == 0o644
        assert not stale.exists()
        assert json.loads((tmp_path / "x.json").read_text()) == {"a": None, "b": [1.0, None]}
    finally:
        os.umask(old)


def _saved_and_edited(tok, folder, edit):
    """Save ``tok`` to ``folder``, then apply ``edit`` to its tokenizer_config.json."""
    tok.save_pretrained(folder)
    path = folder / "tokenizer_config.json"
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    return folder


def _tokenizer_folder(tmp_path, edit):
    from beast import BeastTokenizer

    tok = BeastTokenizer(3, 20, 6).fit(np.random.default_rng(0).normal(size=(50, 20, 3)))
    return _saved_and_edited(tok, tmp_path / "tok", edit)


def _fast_folder(tmp_path, edit):
    from beast.baselines import FastTokenizer
    from beast.data import smooth_chunks

    tok = FastTokenizer(2, 10, vocab_size=64).fit(smooth_chunks(64, 10, 2))
    return _saved_and_edited(tok, tmp_path / "fast", edit)


def _api_cases():
    from beast import BeastTokenizer, suggest_num_basis
    from beast.baselines import BinningTokenizer, FastTokenizer
    from beast.data import load_episodes
    from beast.policies.config import PolicyConfig
    from beast.training import TrainConfig, make_configs

    tok = BeastTokenizer(2, 10, 5, normalize=False)
    tokens = tok.encode(np.zeros((10, 2)))

    def set_config(key, value):
        return lambda d: d["config"].__setitem__(key, value)

    return [
        ("gripper-dims-int", lambda tmp: BeastTokenizer(7, 50, 10, gripper_dims=6), TypeError, "gripper_dims"),
        ("ridge-text", lambda tmp: BeastTokenizer(7, 50, 10, ridge="abc"), TypeError, "ridge"),
        ("normalize-text", lambda tmp: BeastTokenizer(7, 50, 10, normalize="false"), TypeError, "normalize"),
        ("num-basis-float", lambda tmp: BeastTokenizer(7, 50, 10.0), TypeError, "num_basis"),
        ("bounds-choice", lambda tmp: BeastTokenizer(7, 50, 10, bounds="minmax"), ValueError, "bounds"),
        ("ridge-nan", lambda tmp: BeastTokenizer(7, 50, 10, ridge=float("nan")), ValueError, "ridge"),
        ("decode-times-words", lambda tmp: tok.decode(tokens, times=["soon"]), TypeError, "times"),
        ("decode-times-text-number", lambda tmp: tok.decode(tokens, times=["0.5"]), TypeError, "times"),
        ("decode-duration-text", lambda tmp: tok.decode(tokens, derivative=1, duration="1"), TypeError, "duration"),
        (
            "saved-normalize-text",
            lambda tmp: BeastTokenizer.from_pretrained(_tokenizer_folder(tmp, set_config("normalize", "false"))),
            TypeError,
            "tokenizer_config.json",
        ),
        (
            "saved-config-null",
            lambda tmp: BeastTokenizer.from_pretrained(_tokenizer_folder(tmp, lambda d: d.__setitem__("config", None))),
            TypeError,
            "config",
        ),
        (
            "saved-quantile-text",
            lambda tmp: BeastTokenizer.from_pretrained(_tokenizer_folder(tmp, set_config("low_quantile", "0.01"))),
            TypeError,
            "low_quantile",
        ),
        (
            "saved-unknown-key",
            lambda tmp: BeastTokenizer.from_pretrained(_tokenizer_folder(tmp, set_config("colour", 1))),
            ValueError,
            "colour",
        ),
        (
            "fast-min-above-max",
            lambda tmp: FastTokenizer.from_pretrained(
                _fast_folder(tmp, lambda d: d["fitted"].update(min_token=5, max_token=-5))
            ),
            ValueError,
            "min_token",
        ),
        (
            "fast-min-token-text",
            lambda tmp: FastTokenizer.from_pretrained(_fast_folder(tmp, lambda d: d["fitted"].update(min_token="0"))),
            TypeError,
            "min_token",
        ),
        ("vlm-vocab-text", lambda tmp: tok.to_vlm_ids(tokens, "big"), TypeError, "vlm_vocab_size"),
        ("vlm-offset-text", lambda tmp: tok.to_vlm_ids(tokens, 1000, offset="1"), TypeError, "offset"),
        (
            "suggest-threshold-text",
            lambda tmp: suggest_num_basis(np.zeros((8, 10, 2)), threshold="a"),
            TypeError,
            "threshold",
        ),
        ("binning-vocab-bool", lambda tmp: BinningTokenizer(3, vocab_size=True), TypeError, "vocab_size"),
        ("train-batch-size-text", lambda tmp: TrainConfig(batch_size="abc"), TypeError, "batch_size"),
        ("train-betas-one", lambda tmp: TrainConfig(betas=(0.9,)), TypeError, "betas"),
        ("train-device", lambda tmp: TrainConfig(device="gpu0"), ValueError, "device"),
        (
            "override-text-for-int",
            lambda tmp: make_configs("beast-act", overrides={"policy.num_basis": "abc"}),
            TypeError,
            "num_basis",
        ),
        ("policy-config-list", lambda tmp: PolicyConfig.from_dict([1]), TypeError, "mapping"),
        ("policy-config-type", lambda tmp: PolicyConfig.from_dict({"type": 3}), ValueError, "type"),
        (
            "episodes-text-npy",
            lambda tmp: (tmp / "t.npy").write_text(NPY_TEXT) and load_episodes(tmp / "t.npy"),
            ValueError,
            "not a NumPy",
        ),
    ]


@pytest.mark.parametrize("case", _api_cases(), ids=lambda c: c[0])
def test_python_api_errors(case, tmp_path):
    _, call, kind, words = case
    with pytest.raises(kind, match=words) as info:
        call(tmp_path)
    assert "allow_pickle" not in str(info.value)


def test_fast_encodes_an_empty_batch():
    from beast.baselines import FastTokenizer
    from beast.data import smooth_chunks

    tok = FastTokenizer(2, 10, vocab_size=64).fit(smooth_chunks(64, 10, 2))
    assert tok.encode(np.zeros((0, 10, 2))) == []


# Every config class with the smallest valid dict; each field in turn gets a random value of a random type.
def _config_classes():
    from beast import BeastConfig
    from beast.baselines.binning import BinningConfig
    from beast.baselines.fast import FastConfig
    from beast.experiments.compare import CompareSettings
    from beast.experiments.demo import DemoSettings
    from beast.experiments.toy import ToySettings
    from beast.policies import POLICIES
    from beast.training import TrainConfig

    classes = [(BeastConfig, {"action_dim": 3, "seq_len": 20, "num_basis": 6}),
               (BinningConfig, {"action_dim": 3}), (FastConfig, {"action_dim": 3, "seq_len": 20}),
               (TrainConfig, {}), (ToySettings, {}), (DemoSettings, {}), (CompareSettings, {})]  # fmt: skip
    classes += [(spec.config_class, {}) for spec in POLICIES.values()]
    return classes


def test_configs_reject_random_types_naming_the_field():
    import dataclasses

    from hypothesis import given
    from hypothesis import strategies as st

    values = st.one_of(
        st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
        st.text(max_size=8), st.lists(st.integers(-5, 50), max_size=4), st.lists(st.text(max_size=4), max_size=3),
        st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    )  # fmt: skip
    classes = _config_classes()

    @given(st.integers(0, len(classes) - 1), st.data(), values)
    def check(index, data, value):
        cls, base = classes[index]
        names = [f.name for f in dataclasses.fields(cls) if f.init]
        name = data.draw(st.sampled_from(names))
        payload = {**base, name: value}
        try:
            config = cls.from_dict(payload)
        except (TypeError, ValueError) as exc:
            assert name in str(exc), (name, value, str(exc))
            return
        round_trip = cls.from_dict({k: v for k, v in config.to_dict().items() if k != "type"})
        assert round_trip == config

    check()
    from beast.policies import POLICIES

    for spec in POLICIES.values():  # absolute actions beyond the state: the field that was set is named
        for name, value in (("action_dim", 15), ("state_dim", 3)):
            with pytest.raises(ValueError, match=f"`{name}` \\({value}\\)"):
                spec.config_class.from_dict({name: value})


def test_written_files_and_folders_are_readable_by_others(bad, demos_h5):
    import os

    old = os.umask(0o022)
    os.umask(old)
    if old != 0o022:
        pytest.skip("modes are checked under the usual umask 022")
    step = bad["run"] / "checkpoints" / "step_0000002"
    for path in (
        Path(demos_h5),
        bad["run"] / "config.json",
        step / "model.safetensors",
        step / "optimizer.pt",
        step / "trainer_state.json",
        bad["run"] / "tokenizer" / "tokenizer_config.json",
    ):
        assert path.stat().st_mode & 0o777 == 0o644, path
    for path in (bad["run"], step, bad["run"] / "tokenizer"):
        assert path.stat().st_mode & 0o777 == 0o755, path


@pytest.mark.parametrize("call", ["fit", "encode", "decode", "decode_continuous", "init_action", "binning", "fast"])
def test_tensors_on_the_meta_device_are_refused_naming_the_argument(call):
    import torch

    from beast import BeastTokenizer, BinningTokenizer, FastTokenizer
    from beast.data import smooth_chunks

    tok = BeastTokenizer(3, 10, 5).fit(smooth_chunks(20, 10, 3))
    meta = torch.empty(2, 10, 3, device="meta")
    calls = {
        "fit": (lambda: BeastTokenizer(3, 10, 5).fit(meta), "actions"),
        "encode": (lambda: tok.encode(meta), "actions"),
        "decode": (lambda: tok.decode(torch.zeros(2, 15, dtype=torch.long, device="meta")), "tokens"),
        "decode_continuous": (lambda: tok.decode_continuous(torch.zeros(2, 5, 3, device="meta")), "control_points"),
        "init_action": (
            lambda: tok.encode(torch.zeros(2, 10, 3), init_action=torch.zeros(2, 3, device="meta")),
            "init_action",
        ),
        "binning": (lambda: BinningTokenizer(3, 10).fit(meta), "actions"),
        "fast": (lambda: FastTokenizer(3, 10).fit(meta), "actions"),
    }
    fn, name = calls[call]
    with pytest.raises(ValueError, match=rf"`{name}` expected a tensor with data .* 'meta' device"):
        fn()
