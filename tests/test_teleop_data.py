"""Human-teleoperation data: the robomimic-layout reader, the errors that matter, BEAST's running-sum fit.

The data here are small generated stand-ins in the layouts robomimic, robosuite and LIBERO write,
never the demonstrations themselves.
"""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from beast import BeastTokenizer
from beast.bspline import design_matrix
from beast.cli import main
from beast.data import load_demonstrations, load_episodes, read_action_space
from beast.data.robomimic import is_robomimic, robomimic_metadata
from beast.experiments.compare import chunk_errors, heldout_errors
from beast.normalization import RangeNormalizer


def teleop_actions(rng: np.random.Generator, steps: int, arms: int = 1) -> np.ndarray:
    """SpaceMouse-like deltas: a smooth motion plus jitter and pauses, and a -1/+1 gripper per arm."""
    t = np.arange(steps)[:, None]
    parts = []
    for _ in range(arms):
        smooth = 0.4 * np.sin(2 * np.pi * t / rng.uniform(40, 90, 6) + rng.uniform(0, 6, 6))
        jitter = 0.08 * rng.normal(size=(steps, 6))
        pause = (rng.random((steps, 1)) < 0.15).astype(float)
        grip = np.where(t < rng.integers(steps // 4, 3 * steps // 4), -1.0, 1.0)
        parts += [np.clip((smooth + jitter) * (1 - pause), -1, 1), grip]
    return np.concatenate(parts, axis=1)


def write_robomimic(path, episodes, *, obs: bool = True, libero: bool = False, controller: str = "OSC_POSE") -> None:
    env = {"env_name": "Lift", "env_kwargs": {"control_freq": 20, "robots": ["Panda"],
           "controller_configs": {"type": controller, "control_delta": True}}}  # fmt: skip
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_args"] = json.dumps(env)
        if libero:
            data.attrs["problem_info"] = json.dumps({"language_instruction": "put the bowl on the plate"})
        for i, actions in enumerate(episodes):
            g = data.create_group(f"demo_{i}")
            g.create_dataset("actions", data=actions)
            g.create_dataset("states", data=np.zeros((len(actions), 9)))
            if obs:
                o = g.create_group("obs")
                names = ("joint_states", "gripper_states") if libero else ("robot0_joint_pos", "robot0_gripper_qpos")
                o.create_dataset(names[0], data=np.ones((len(actions), 7)))
                o.create_dataset(names[1], data=np.zeros((len(actions), 2)))
                o.create_dataset("object", data=np.full((len(actions), 3), 0.5))
                image = "agentview_rgb" if libero else "agentview_image"
                o.create_dataset(image, data=np.zeros((len(actions), 8, 8, 3), dtype=np.uint8))


@pytest.fixture(scope="module")
def teleop_files(tmp_path_factory):
    rng = np.random.default_rng(0)
    folder = tmp_path_factory.mktemp("teleop")
    episodes = [teleop_actions(rng, int(rng.integers(90, 140))) for _ in range(6)]
    write_robomimic(folder / "robomimic.hdf5", episodes)
    write_robomimic(folder / "raw.hdf5", episodes, obs=False)
    write_robomimic(folder / "libero.hdf5", episodes, libero=True)
    return folder, episodes


def test_robomimic_reader_gives_actions_state_cameras_and_the_action_space(teleop_files):
    folder, episodes = teleop_files
    path = folder / "robomimic.hdf5"
    assert is_robomimic(path) and not is_robomimic(folder / "missing.hdf5")
    eps = load_demonstrations(path, cameras=["agentview"], images="memory")
    assert len(eps) == 6 and np.allclose(eps[3].action, episodes[3])
    assert eps[0].qpos.shape == (len(episodes[0]), 9) and eps[0].env_state.shape == (len(episodes[0]), 3)
    assert eps[0].images["agentview"].shape == (len(episodes[0]), 8, 8, 3)
    space = read_action_space(path)
    assert space.kind == "delta" and space.gripper_dims == (6,) and space.gripper_start == (-1.0,)
    assert robomimic_metadata(path)["fps"] == 20 and robomimic_metadata(path)["robot_type"] == "Panda"
    # LIBERO's names and instruction
    libero = load_demonstrations(folder / "libero.hdf5", cameras=["agentview"])
    assert libero[0].task == "put the bowl on the plate" and libero[0].qpos.shape[1] == 9


def test_demonstrations_without_proprioception_serve_the_tokenizer_commands_only(teleop_files):
    folder, episodes = teleop_files
    raw = folder / "raw.hdf5"
    assert [len(e) for e in load_episodes(raw)] == [len(e) for e in episodes]
    with pytest.raises(ValueError, match=r"no proprioception in obs/.*tokenizer commands"):
        load_demonstrations(raw)
    with pytest.raises(ValueError, match=r"cameras \['wrist'\] are not in"):
        load_demonstrations(folder / "robomimic.hdf5", cameras=["wrist"])


def test_absolute_controllers_and_undeclared_files(tmp_path):
    rng = np.random.default_rng(1)
    write_robomimic(tmp_path / "vel.hdf5", [teleop_actions(rng, 50)], controller="JOINT_VELOCITY")
    assert read_action_space(tmp_path / "vel.hdf5").kind == "absolute"


def test_to_lerobot_converts_robomimic_files(teleop_files, tmp_path):
    from beast.data.lerobot import hdf5_to_lerobot_v3

    folder, episodes = teleop_files
    root = hdf5_to_lerobot_v3(folder / "robomimic.hdf5", tmp_path / "lerobot")
    back = load_demonstrations(root)
    assert len(back) == 6 and np.allclose(back[2].action, episodes[2], atol=1e-6)
    assert read_action_space(root).kind == "delta"


def test_chunk_errors_by_hand():
    rng = np.random.default_rng(2)
    true = rng.normal(size=(5, 10, 3))
    norm = RangeNormalizer(np.array([-2.0, -1.0, -1.0]), np.array([2.0, 1.0, 1.0]))
    same = chunk_errors(true, true.copy(), norm, kind="delta")
    assert same["mse"] == 0 and same["integrated_mse"] == 0 and same["jerk_ratio"] == pytest.approx(1)
    shifted = true.copy()
    shifted[..., 0] += 0.2  # a constant bias: the drift grows linearly over the chunk
    err = chunk_errors(true, shifted, norm, kind="delta")
    t = np.arange(1, 11)
    assert err["per_dof"]["mse"][0] == pytest.approx((0.2 / 2) ** 2)
    assert err["per_dof"]["integrated_mse"][0] == pytest.approx(np.mean((0.1 * t / 10) ** 2))
    assert err["per_dof"]["integrated_mse_raw"][0] == pytest.approx(np.mean((0.2 * t / 10) ** 2))
    assert np.isnan(chunk_errors(true, shifted, norm, kind="absolute")["integrated_mse"])
    with pytest.raises(ValueError, match="equal shapes"):
        chunk_errors(true, true[:, :5], norm)


def test_gripper_switch_count_and_timing():
    grip = -np.ones((4, 10, 1))
    grip[:, 6:] = 1  # one switch at step 6
    decoded = grip.copy()
    decoded[0, 6] = -1  # chunk 0 switches one step late
    decoded[1] = -1  # chunk 1 never switches
    norm = RangeNormalizer(np.array([-1.0]), np.array([1.0]))
    err = chunk_errors(grip, decoded, norm, gripper_dims=(0,))
    assert err["gripper_switch_count_errors"] == pytest.approx(0.25)
    assert err["gripper_switch_timing_steps"] == pytest.approx(1 / 3)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 6), st.integers(3, 4), st.integers(0, 10_000))
def test_integrate_reproduces_chunks_whose_path_is_a_spline(extra, degree, seed):
    """With ridge 0, a chunk whose running sum is a spline of N + 1 points starting at 0 comes back exactly."""
    rng = np.random.default_rng(seed)
    N = degree + extra - 1
    T = N + 4 + int(rng.integers(0, 10))
    u = np.arange(T + 1) / T
    points = np.concatenate([np.zeros((8, 1, 2)), rng.normal(size=(8, N, 2))], axis=1)
    steps = np.diff(design_matrix(u, N + 1, degree) @ points, axis=1) + rng.normal(size=(1, 1, 2))
    tok = BeastTokenizer(2, T, N, degree=degree, ridge=0.0, integrate=True).fit(steps)
    assert tok.num_tokens == 2 * N and len(tok.knots) == N + 1 + degree + 1
    np.testing.assert_allclose(tok.decode_continuous(tok.encode_continuous(steps)), steps, atol=1e-8)
    # quantised: within half a bin of each control point, as for the plain tokenizer
    plain = BeastTokenizer(2, T, max(N, degree + 1), degree=degree).fit(steps)
    assert np.abs(tok.decode(tok.encode(steps)) - steps).max() < 0.2 * np.abs(steps).max() + 1e-9
    assert plain.num_tokens >= tok.num_tokens


def test_integrate_keeps_the_path_of_jittery_deltas_better_at_the_same_tokens():
    rng = np.random.default_rng(3)
    eps = [teleop_actions(rng, 200, arms=2) for _ in range(12)]
    from beast.data import sliding_chunks

    train, test = sliding_chunks(eps[:9], 20, 2), sliding_chunks(eps[9:], 20, 2)
    grip = (6, 13)
    kw = dict(degree=3, gripper_dims=grip)
    rows = {}
    for tok in (BeastTokenizer(14, 20, 4, **kw), BeastTokenizer(14, 20, 4, integrate=True, **kw)):
        (row,) = heldout_errors(tok.fit(train), train, test, kind="delta", gripper_dims=grip, others=())
        rows[row["name"]] = row
    plain, summed = rows["BEAST N=4"], rows["BEAST N=4 running sum"]
    assert plain["tokens_mean"] == summed["tokens_mean"] == 56
    assert summed["integrated_mse"] < plain["integrated_mse"]
    assert summed["gripper_switch_count_errors"] == 0 and summed["decode_failures"] == 0


def test_integrate_refuses_what_does_not_apply():
    x = np.random.default_rng(4).normal(size=(16, 10, 2))
    tok = BeastTokenizer(2, 10, 4, degree=4, integrate=True).fit(x)  # degree <= N is enough
    tokens = tok.encode(x)
    for call, match in (
        (lambda: tok.encode(x, x[:, 0]), "init_action"),
        (lambda: tok.decode(tokens, x[:, 0]), "init_action"),
        (lambda: tok.decode(tokens, times=np.linspace(0, 1, 5)), "times"),
        (lambda: tok.decode(tokens, derivative=1, duration=1.0), "derivative"),
        (lambda: tok.continue_actions(x, x[:, 0]), "continue_actions"),
    ):
        with pytest.raises(ValueError, match=match):
            call()
    with pytest.raises(ValueError, match="`num_basis` expected >= degree = 4"):
        BeastTokenizer(2, 10, 3, degree=4, integrate=True)
    back = BeastTokenizer.from_dict(tok.to_dict())
    assert back.config.integrate and np.array_equal(back.encode(x), tokens)
    import torch

    t = torch.tensor(x, dtype=torch.float32)
    out = tok.decode(tok.encode(t))
    assert isinstance(out, torch.Tensor) and out.dtype == torch.float32
    np.testing.assert_allclose(out.numpy(), tok.decode(tokens), atol=1e-5)


def test_cli_compare_and_fit_on_a_robomimic_file(teleop_files, tmp_path, capsys):
    folder, _ = teleop_files
    data = folder / "robomimic.hdf5"
    out = tmp_path / "compare"
    args = ["compare", "--data", str(data), "--seq-len", "20", "--num-basis", "5", "--stride", "4",
            "--timing-repeats", "1", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    said = " ".join(capsys.readouterr().out.split())
    assert "declares delta actions with gripper DoFs [6]" in said
    payload = json.loads((out / "compare.json").read_text())
    rows = {r["name"]: r for r in payload["rows"]}
    assert {"BEAST N=5", "BEAST N=5 running sum", "FAST"} <= set(rows)
    assert payload["settings"]["action_kind"] == "delta" and payload["settings"]["gripper_dims"] == [6]
    assert rows["BEAST N=5"]["integrated_mse"] > 0 and len(rows["FAST"]["per_dof"]["integrated_mse"]) == 7
    assert rows["BEAST N=5"]["per_dof"]["integrated_mse"][6] is None  # the gripper is not integrated
    assert (out / "compare_dofs.png").stat().st_size > 5000 and "## Per DoF" in (out / "compare.md").read_text()
    fit = tmp_path / "fit"
    assert main(["tokenizer", "fit", str(data), "--seq-len", "20", "--num-basis", "4", "--degree", "3",
                 "--integrate", "--out", str(fit)]) == 0  # fmt: skip
    said = " ".join(capsys.readouterr().out.split())
    assert "integrated MSE: of the running sum" in said and "FAST" in said
    report = json.loads((fit / "fit_report.json").read_text())
    assert report["action_kind"] == "delta" and report["gripper_dims"] == [6] and report["integrate"]
    assert [r["name"] for r in report["heldout"]["rows"]] == ["BEAST N=4 running sum", "FAST"]
    assert BeastTokenizer.from_pretrained(fit).config.integrate
    assert main(["compare", "--data", str(data), "--action-kind", "sideways", "--out", str(tmp_path / "x")]) == 2
    assert "`--action-kind` expected 'absolute' or 'delta'" in capsys.readouterr().err


def test_a_dof_that_is_almost_always_zero_is_not_blown_up():
    """Keystroke DoFs: zero at the 1st and 99th percentiles, a rare press of 3.75 (robosuite's Lift data)."""
    rng = np.random.default_rng(5)
    x = np.zeros((400, 20, 2))
    x[..., 0] = rng.normal(size=(400, 20)) * 0.1
    pressed = rng.random(400) < 0.005
    x[pressed, 5:12, 1] = 3.75
    tok = BeastTokenizer(2, 20, 10).fit(x)
    assert np.isfinite(tok.normalizer.scale).all() and tok.normalizer.scale[1] == 1.0  # zero range: scale 1
    decoded = tok.decode(tok.encode(x))
    assert np.abs(decoded[~pressed, :, 1]).max() < 0.1  # the zeros stay near zero
    assert decoded[pressed, 5:12, 1].mean() > 3  # and a press comes back (a spline rounds its edges)


def test_suggest_num_basis_by_the_integrated_error_asks_for_fewer_points_on_jittery_deltas():
    from beast import suggest_num_basis
    from beast.data import sliding_chunks

    rng = np.random.default_rng(6)
    chunks = sliding_chunks([teleop_actions(rng, 300)[:, :6] for _ in range(4)], 20, 2)
    per_step, table = suggest_num_basis(chunks, degree=3, threshold=1e-2)
    integrated, drift = suggest_num_basis(chunks, degree=3, metric="integrated", integrate=True)
    assert min(drift) == 3 and min(table) == 4  # integrate=True starts at N = degree
    assert integrated < per_step and drift[integrated] < 1e-4
    with pytest.raises(ValueError, match="metric"):
        suggest_num_basis(chunks, metric="position")
