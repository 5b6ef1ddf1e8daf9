"""Damaged and unusual demonstration files, tokenizer folders and checkpoints: one clear line, never a wrong result.

The robomimic / robosuite / LIBERO layout, the ACT layout and array files are written here with one
thing wrong each (lengths, dimensions, dtypes, NaN / inf, attributes of the wrong type, links that
loop); each data command must then exit 2 with one ``error:`` line that names the file and the
dataset, and write nothing. A hypothesis test writes random robomimic-layout files and checks the
same of every outcome, or, when a file is valid, that the shapes read are the shapes written.
A binary gripper DoF that never switched in the fitting data decodes to its one value exactly.
"""

from __future__ import annotations

import json
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("h5py")

import h5py

from beast import BeastTokenizer
from beast.cli import main
from beast.data import load_demonstrations, load_episodes
from beast.tokenizer import GripperDataWarning

ENV = {"env_name": "Lift", "env_kwargs": {"control_freq": 20, "robots": ["Panda"],
       "controller_configs": {"type": "OSC_POSE", "control_delta": True}}}  # fmt: skip


def _actions(rng: np.random.Generator, steps: int) -> np.ndarray:
    grip = np.where(np.arange(steps)[:, None] < steps // 2, -1.0, 1.0)
    return np.concatenate([rng.uniform(-1, 1, (steps, 6)), grip], axis=1)


def write_demos(path, *, demos=2, steps=60, actions=None, env=ENV, libero=False, rows=None, images=None, edit=None):
    """A robomimic-layout file (LIBERO's key names with ``libero``); ``rows``: {obs key: rows} to get wrong."""
    rng = np.random.default_rng(0)
    rows = rows or {}
    joint, grip = ("joint_states", "gripper_states") if libero else ("robot0_joint_pos", "robot0_gripper_qpos")
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_args"] = env if isinstance(env, (str, int)) else json.dumps(env)
        if libero:
            data.attrs["problem_info"] = json.dumps({"language_instruction": "put the bowl on the plate"})
        for i in range(demos):
            g = data.create_group(f"demo_{i}")
            a = _actions(rng, steps) if actions is None else actions
            g.create_dataset("actions", data=a)
            o = g.create_group("obs")
            n = len(a) if np.ndim(a) else 0
            o.create_dataset(joint, data=np.ones((rows.get(joint, n), 7)))
            o.create_dataset(grip, data=np.zeros((rows.get(grip, n), 2)))
            if images is not None:
                o.create_dataset("agentview_rgb", data=np.zeros((images, 8, 8, 3), dtype=np.uint8))
            if edit is not None:
                edit(g)
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad_data")
    f = {"root": root}
    f["twice"] = write_demos(root / "twice.hdf5", rows={"robot0_joint_pos": 120})
    f["obs50"] = write_demos(root / "obs50.hdf5", rows={"robot0_joint_pos": 50})
    f["libero_grip50"] = write_demos(root / "grip50.hdf5", libero=True, rows={"gripper_states": 50})
    f["one_d"] = write_demos(root / "one_d.hdf5", actions=np.zeros(60))
    f["zero_steps"] = write_demos(root / "zero.hdf5", actions=np.zeros((0, 7)))
    inf = np.zeros((60, 7))
    inf[5, 2] = np.inf
    f["inf"] = write_demos(root / "inf.hdf5", actions=inf)
    nan = np.zeros((60, 7))
    nan[7, 1] = np.nan
    f["nan"] = write_demos(root / "nan.hdf5", actions=nan)
    f["strings"] = write_demos(root / "strings.hdf5", actions=np.array([[b"open"] * 7] * 60))
    f["kwargs_list"] = write_demos(root / "kwargs_list.hdf5", env={"env_name": "Lift", "env_kwargs": [1, 2]})
    f["env_args_int"] = write_demos(root / "env_args_int.hdf5", env=5)
    f["env_args_list"] = write_demos(root / "env_args_list.hdf5", env="[1, 2]")
    f["short_frames"] = write_demos(root / "short_frames.hdf5", libero=True, images=50)
    f["states_short"] = write_demos(
        root / "states_short.hdf5", edit=lambda g: g.create_dataset("states", data=np.zeros((9, 4)))
    )
    f["obs_nan"] = write_demos(
        root / "obs_nan.hdf5", edit=lambda g: g["obs"]["robot0_joint_pos"].__setitem__((3, 2), np.nan)
    )
    f["instruction_list"] = root / "instruction_list.hdf5"
    write_demos(f["instruction_list"], libero=True)
    with h5py.File(f["instruction_list"], "a") as h5:
        h5["data"].attrs["problem_info"] = json.dumps({"language_instruction": ["a", "b"]})
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, (4, 60, 7))
    x[2, 4, 1] = np.nan
    np.save(root / "nan.npy", x)
    f["nan_npy"] = root / "nan.npy"
    np.save(root / "one.npy", rng.uniform(-1, 1, (60, 7)))
    f["one_npy"] = root / "one.npy"
    np.savez(root / "empty.npz")
    f["empty_npz"] = root / "empty.npz"
    f["loop"] = root / "loop"
    os.symlink(f["loop"], f["loop"])
    # ACT layout, with 50 frames for 60 actions (pixel training)
    from beast.data.hdf5 import write_episodes

    a = _actions(rng, 60)
    ep = {"action": a, "qpos": a, "env_state": np.zeros((60, 3)), "images": {"top": np.zeros((50, 8, 8, 3), np.uint8)}}
    f["act_short_frames"] = write_episodes(root / "act_short_frames.h5", [ep], {"task": "x"})
    ep = {"action": a, "qpos": a[:40], "env_state": np.zeros((60, 3)), "images": {}}
    f["act_short_qpos"] = write_episodes(root / "act_short_qpos.h5", [ep], {"task": "x"})
    return f


T = "{root}/target"
TRAIN = ["train", "--policy", "act", "--out", T, "train.steps=1", "train.batch_size=2"]

# (id, arguments, words the one error line must contain)
CASES = [
    ("robomimic-obs-twice-the-rows", [*TRAIN, "--data", "{twice}"], "demo_0/obs/robot0_joint_pos"),
    ("robomimic-obs-50-of-60", ["suggest-n", "{obs50}", "--seq-len", "10"], "robot0_joint_pos"),
    ("libero-gripper-states-short", [*TRAIN, "--data", "{libero_grip50}"], "gripper_states"),
    ("one-d-actions-suggest", ["suggest-n", "{one_d}", "--seq-len", "10"], "demo_0/actions"),
    ("zero-step-demo", ["tokenizer", "fit", "{zero_steps}", "--out", T, "--seq-len", "10"], "demo_0/actions"),
    ("inf-actions-act", [*TRAIN, "--data", "{inf}"], "finite"),
    ("nan-actions-compare-h5", ["compare", "--data", "{nan}", "--seq-len", "10", "--out", T], "demo_0/actions"),
    ("nan-actions-compare-npy", ["compare", "--data", "{nan_npy}", "--seq-len", "10", "--out", T], "nan.npy"),
    ("nan-actions-suggest-npy", ["suggest-n", "{nan_npy}"], "nan.npy"),
    ("nan-actions-fit-npy", ["tokenizer", "fit", "{nan_npy}", "--out", T, "--seq-len", "10"], "nan.npy"),
    ("strings-as-actions", ["suggest-n", "{strings}", "--seq-len", "10"], "dtype"),
    ("env-kwargs-a-list", ["suggest-n", "{kwargs_list}", "--seq-len", "10"], "env_kwargs"),
    ("env-args-an-int", ["compare", "--data", "{env_args_int}", "--seq-len", "10", "--out", T], "env_args"),
    ("env-args-a-list", ["to-lerobot", "{env_args_list}", T], "env_args"),
    ("instruction-a-list", [*TRAIN, "--data", "{instruction_list}"], "language_instruction"),
    (
        "pixels-50-frames-60-actions",
        [*TRAIN, "--data", "{short_frames}", "policy.obs=pixels", 'policy.cameras=["agentview"]'],
        "agentview_rgb",
    ),
    ("act-layout-short-frames", [*TRAIN, "--data", "{act_short_frames}", "policy.obs=pixels"], "images/top"),
    ("act-layout-short-qpos", [*TRAIN, "--data", "{act_short_qpos}"], "observations/qpos"),
    ("states-short", ["to-lerobot", "{states_short}", T], "demo_0/states"),
    ("obs-nan", [*TRAIN, "--data", "{obs_nan}"], "robot0_joint_pos"),
    (
        "compare-one-episode",
        [
            "compare",
            "--data",
            "{one_npy}",
            "--seq-len",
            "10",
            "--num-basis",
            "5",
            "--out",
            T,
            "--timing-repeats",
            "1",
            "--tokenizer",
            "binning",
        ],
        None,
    ),
    ("compare-key-on-hdf5", ["compare", "--data", "{obs50}", "--key", "a", "--seq-len", "10", "--out", T], "`key`"),
    ("compare-empty-npz", ["compare", "--data", "{empty_npz}", "--seq-len", "10", "--out", T], "holds none"),
    ("eval-checkpoint-link-loop", ["eval", "--checkpoint", "{loop}", "--out", T], "symbolic link loop"),
    ("suggest-link-loop", ["suggest-n", "{loop}"], "loop"),
    ("render-demos-huge", ["render-demos", "{twice}", "--out", T + ".h5", "--image-size", "20000x20000"], "4096"),
    (
        "record-demos-huge",
        ["record-demos", "--obs", "pixels", "--image-size", "20000x20000", "--out", T + ".h5"],
        "4096",
    ),
    ("eval-episodes-huge", ["eval", "--episodes", "100000000000000000000", "--out", T], "episodes"),
    ("eval-seed-too-large", ["eval", "--seed", "4294967290", "--episodes", "3", "--out", T], "seed"),
    ("record-episodes-huge", ["record-demos", "--episodes", "100000000000000000000", "--out", T + ".h5"], "episodes"),
    ("train-pixels-huge", [*TRAIN, "--data", "{twice}", "policy.obs=pixels", "policy.image_size=[9000,9000]"], "4096"),
]


def one_error_line(code: int, out: str, err: str, words: str | None) -> None:
    assert code == 2, out + err
    assert "Traceback" not in out + err
    lines = [line for line in err.strip().splitlines() if not line.startswith("warning: ")]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    if words is not None:
        assert words.lower() in lines[0].lower(), err


@pytest.mark.parametrize(("args", "words"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_damaged_files_give_one_line_naming_the_file(args, words, files, capsys):
    argv = [a.format(**{k: str(v) for k, v in files.items()}) for a in args]
    before = sorted(p.name for p in files["root"].iterdir())
    code = main(argv)
    captured = capsys.readouterr()
    if words is None:  # a valid file with one episode: a result, not an error
        assert code == 0, captured.err
        assert "Traceback" not in captured.out + captured.err
        for p in files["root"].glob("target*"):
            import shutil

            shutil.rmtree(p) if p.is_dir() else p.unlink()
        return
    one_error_line(code, captured.out, captured.err, words)
    assert sorted(p.name for p in files["root"].iterdir()) == before  # nothing written


def test_readers_name_the_file_demo_and_dataset(files):
    with pytest.raises(ValueError, match=r"twice\.hdf5: /data/demo_0/obs/robot0_joint_pos: expected one row per "
                       r"action \(60\), got 120 rows"):  # fmt: skip
        load_demonstrations(files["twice"])
    with pytest.raises(ValueError, match=r"grip50\.hdf5: /data/demo_0/obs/gripper_states"):
        load_demonstrations(files["libero_grip50"])
    with pytest.raises(ValueError, match=r"inf\.hdf5: /data/demo_0/actions: expected finite values, got inf at step 5"):
        load_episodes(files["inf"])
    with pytest.raises(ValueError, match=r"nan\.npy: expected finite values, got nan at episode 2, step 4, DoF 1"):
        load_episodes(files["nan_npy"])
    with pytest.raises(ValueError, match=r"expected one frame per action \(60\), got 50"):
        load_demonstrations(files["short_frames"], cameras=["agentview"])


# ---------------------------------------------------------------------- a gripper that never switched
def _const_gripper(value: float, batch: int, seed: int = 0) -> np.ndarray:
    x = np.random.default_rng(seed).uniform(-1, 1, (batch, 20, 7))
    x[..., 6] = value
    return x


@pytest.mark.parametrize("value", [-1.0, 1.0, 0.0, 0.37])
@pytest.mark.parametrize("encoding", ["switches", "segments"])
def test_a_constant_gripper_decodes_to_its_value_and_warns(value, encoding):
    x = _const_gripper(value, 40)
    with pytest.warns(GripperDataWarning, match="never switched"):
        tok = BeastTokenizer(7, 20, 5, gripper_dims=(6,), gripper_encoding=encoding).fit(x)
    for batch in (1, 3, 40):
        assert np.array_equal(tok.decode(tok.encode(x[:batch]))[..., 6], np.full((batch, 20), value))


def test_compare_on_a_constant_gripper_reports_no_gripper_error(tmp_path, capsys):
    x = np.random.default_rng(0).uniform(-1, 1, (10, 100, 7))
    x[..., 6] = -1.0
    np.savez(tmp_path / "const.npz", actions=x)
    argv = ["compare", "--data", str(tmp_path / "const.npz"), "--gripper-dim", "6", "--seq-len", "20", "--num-basis",
            "5", "--out", str(tmp_path / "out"), "--timing-repeats", "1", "--tokenizer", "binning"]  # fmt: skip
    assert main(argv) == 0
    assert "never switched" in capsys.readouterr().err
    rows = json.loads((tmp_path / "out" / "compare.json").read_text())["rows"]
    beast = next(r for r in rows if r["name"].startswith("BEAST"))
    assert beast["per_dof"]["mse"][6] == 0.0


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    level=st.sampled_from([-1.0, 1.0, 0.0, 0.25, 5.0]),
    other=st.one_of(st.none(), st.sampled_from([-1.0, 1.0, 3.0])),
    batch=st.sampled_from([1, 2, 5, 7, 21, 64, 300]),
    encoding=st.sampled_from(["switches", "segments"]),
    backend=st.sampled_from(["float64", "float32", "torch"]),
    seed=st.integers(0, 2**16),
)
def test_constant_and_two_valued_grippers_round_trip_at_every_batch_size(level, other, batch, encoding, backend, seed):
    """A gripper that is constant, or takes two values with at most N - 1 switches a chunk, comes back exactly."""
    rng = np.random.default_rng(seed)
    x = _const_gripper(level, batch, seed)
    if other is not None and other != level:  # two-valued: one switch at a random step of some chunks
        switch = rng.integers(1, 20, batch)
        moves = rng.random(batch) < 0.6
        x[..., 6] = np.where(moves[:, None] & (np.arange(20)[None, :] >= switch[:, None]), other, level)
        x[0, 10:, 6] = other  # the fitting data always hold both values
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GripperDataWarning)
        tok = BeastTokenizer(7, 20, 5, gripper_dims=(6,), gripper_encoding=encoding).fit(x)
    expected = x[..., 6]
    if backend == "torch":
        import torch

        decoded = tok.decode(tok.encode(torch.as_tensor(x))).numpy()[..., 6]
    else:
        arr = x.astype(backend)
        decoded = tok.decode(tok.encode(arr))[..., 6]
        expected = expected.astype(backend)
    if encoding == "segments" and other is not None and other != level:
        return  # segments quantise the level: exact for constants only (checked below)
    np.testing.assert_array_equal(decoded, expected)
    if other is None or other == level:
        np.testing.assert_array_equal(tok.decode_continuous(tok.encode_continuous(x))[..., 6], x[..., 6])


# ---------------------------------------------------------------------- random robomimic-layout files
_DTYPES = ["float64", "float32", "int32", "bool", "S4"]


@st.composite
def robomimic_files(draw):
    """A description of a robomimic-layout file: valid, with each field damaged one time in ten (any kind)."""

    def pick(good, *bad):
        return draw(st.sampled_from(bad)) if draw(st.integers(0, 9)) == 0 else good

    demos = draw(st.integers(0, 3))
    spec = {"env": pick("ok", "kwargs_list", "int", "not_json", "list", "none"),
            "task": pick(draw(st.sampled_from([None, "pick"])), ["a"], 3), "demos": []}  # fmt: skip
    for _ in range(demos):
        steps = pick(draw(st.sampled_from([2, 5, 30])), 0, 1)
        dim = draw(st.sampled_from([1, 7]))
        spec["demos"].append({
            "actions_shape": pick((steps, dim), (steps,), (steps, dim, 2), ()),
            "actions_dtype": pick(draw(st.sampled_from(["float64", "float32"])), "S4", "int32", "bool"),
            "bad_value": pick(None, np.nan, np.inf, -np.inf),
            "obs": pick("ok", "missing", "group_only"),
            "joint_rows": pick(steps, steps * 2, max(steps - 1, 0), steps + 1),
            "joint_dtype": pick("float64", "S4", "int32"),
            "joint_shape_extra": pick((7,), (), (2, 3)),
            "states_rows": pick(draw(st.sampled_from([None, steps])), steps + 3, 0),
            "camera_rows": pick(draw(st.sampled_from([None, steps])), max(steps - 2, 0), steps + 1),
            "actions_group": pick(False, True),
        })  # fmt: skip
    return spec


def _write_random(path, spec) -> None:
    env = {"ok": json.dumps(ENV), "kwargs_list": json.dumps({"env_kwargs": [1]}), "int": 7, "not_json": "{x",
           "list": "[1]", "none": None}[spec["env"]]  # fmt: skip
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        if env is not None:
            data.attrs["env_args"] = env
        if spec["task"] is not None:
            data.attrs["problem_info"] = json.dumps({"language_instruction": spec["task"]})
        for i, d in enumerate(spec["demos"]):
            g = data.create_group(f"demo_{i}")
            values = np.linspace(-1, 1, int(np.prod(d["actions_shape"]))).reshape(d["actions_shape"])
            values = values.astype(d["actions_dtype"])
            if d["bad_value"] is not None and values.size and values.dtype.kind == "f":
                values.flat[values.size // 2] = d["bad_value"]
            if d["actions_group"]:
                g.create_group("actions")
            else:
                g.create_dataset("actions", data=values)
            if d["states_rows"] is not None:
                g.create_dataset("states", data=np.zeros((d["states_rows"], 4)))
            if d["obs"] == "missing":
                continue
            o = g.create_group("obs")
            if d["obs"] == "group_only":
                o.create_group("robot0_joint_pos")
                continue
            o.create_dataset("robot0_joint_pos", data=np.ones((d["joint_rows"], *d["joint_shape_extra"]),
                                                              dtype=d["joint_dtype"]))  # fmt: skip
            if d["camera_rows"] is not None:
                o.create_dataset("agentview_image", data=np.zeros((d["camera_rows"], 4, 4, 3), np.uint8))


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(spec=robomimic_files())
def test_random_robomimic_files_give_a_result_or_one_error_line(spec, tmp_path_factory, capsys):
    from hypothesis import event

    root = tmp_path_factory.mktemp("random")
    path = root / "demos.hdf5"
    _write_random(path, spec)
    valid = True
    # The readers: the shapes written, or one ValueError
    try:
        demos = load_demonstrations(path, cameras=())
    except ValueError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
        valid = False
    else:
        assert len(demos) == len(spec["demos"])
        for ep, d in zip(demos, spec["demos"], strict=True):
            steps = d["actions_shape"][0]
            assert ep.action.shape == d["actions_shape"] and steps >= 1
            assert np.isfinite(ep.action).all()
            assert ep.qpos.shape == (steps, int(np.prod(d["joint_shape_extra"])))
            assert d["joint_rows"] == steps
    event(f"load_demonstrations: {'a result' if valid else 'an error'}")
    try:
        actions = load_episodes(path)
    except ValueError as exc:
        assert str(path) in str(exc)
    else:
        assert [a.shape for a in actions] == [d["actions_shape"] for d in spec["demos"]]
    # The commands: exit 0, or exit 2 with one error line and nothing written
    for argv in (["suggest-n", str(path), "--seq-len", "2", "--degree", "1"],
                 ["tokenizer", "fit", str(path), "--out", str(root / "tok"), "--seq-len", "2", "--num-basis", "2",
                  "--degree", "1", "--no-compare"],
                 ["to-lerobot", str(path), str(root / "lerobot")]):  # fmt: skip
        before = sorted(p.name for p in root.iterdir())
        code = main(argv)
        captured = capsys.readouterr()
        assert "Traceback" not in captured.out + captured.err
        event(f"{argv[0]}: exit {code}")
        if code != 0:
            one_error_line(code, captured.out, captured.err, None)
            assert sorted(p.name for p in root.iterdir()) == before, argv


# ---------------------------------------------------------------------- LeRobot folders, checkpoints, processors
def test_lerobot_dataset_with_nan_actions_names_the_episode(demos_h5, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from beast.data.lerobot import hdf5_to_lerobot_v3

    root = hdf5_to_lerobot_v3(demos_h5, tmp_path / "lerobot")
    data_file = sorted((root / "data").rglob("*.parquet"))[0]
    table = pq.read_table(data_file)
    actions = np.array(table.column("action").to_pylist(), dtype=np.float32)
    actions[45, 3] = np.nan  # episode 1 (40 steps each)
    column = pa.array(list(actions), type=table.schema.field("action").type)
    pq.write_table(table.set_column(table.schema.get_field_index("action"), "action", column), data_file)
    with pytest.raises(ValueError, match=r"lerobot: episode 1 `action`: expected finite values, got nan at step 5"):
        load_episodes(root)


def test_damaged_checkpoint_and_processor_folders_are_named(tmp_path, capsys):
    lerobot = tmp_path / "pretrained_model"
    lerobot.mkdir()
    (lerobot / "config.json").write_text("{not json")
    (lerobot / "model.safetensors").write_bytes(b"")
    one_error_line(main(["eval", "--checkpoint", str(lerobot), "--out", str(tmp_path / "e")]), *_out(capsys),
                   "config.json: expected")  # fmt: skip
    plugin = tmp_path / "plugin_saved"
    plugin.mkdir()
    (plugin / "policy.json").write_text(json.dumps({"factory": "lerobot"}))
    from beast.policies.checkpoint import policy_factory_names

    if "lerobot" not in policy_factory_names():  # the plugin is not installed here (it is in make test-lerobot)
        one_error_line(main(["eval", "--checkpoint", str(plugin), "--out", str(tmp_path / "e")]), *_out(capsys),
                       "pip install -e plugins/lerobot")  # fmt: skip
    from beast.processing import BeastProcessor

    tok = BeastTokenizer(3, 20, 6).fit(np.random.default_rng(0).normal(size=(50, 20, 3)))
    folder = tmp_path / "proc"
    BeastProcessor(tok).save_pretrained(folder)
    assert main(["tokenizer", "info", str(folder)]) == 0
    assert "AutoProcessor.from_pretrained" in capsys.readouterr().out
    (folder / "processor_config.json").write_text("{damaged")
    one_error_line(main(["tokenizer", "info", str(folder)]), *_out(capsys), "processor_config.json: not a JSON")
    (folder / "processor_config.json").unlink()
    assert main(["tokenizer", "info", str(folder)]) == 0
    assert "no processor_config.json" in capsys.readouterr().out
    assert not (tmp_path / "e").exists()


def _out(capsys) -> tuple[str, str]:
    captured = capsys.readouterr()
    return captured.out, captured.err
