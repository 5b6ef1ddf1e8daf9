"""Scripted ALOHA demonstrations, their HDF5 files, and using them in `beast compare` (needs [sim])."""

import numpy as np
import pytest
from typer.testing import CliRunner

scripted = pytest.importorskip("beast.envs.scripted", reason="needs the [sim] extra")
h5py = pytest.importorskip("h5py")

from beast.cli import app  # noqa: E402
from beast.data import load_episodes  # noqa: E402


@pytest.mark.parametrize("task", ["transfer_cube", "insertion"])
def test_scripted_episode_succeeds_in_the_joint_space_replay(task):
    demo = scripted.record_episode(task, seed=12)  # one that succeeds on MuJoCo 3.3 and 4 (Insertion: 91 % / 100 %)
    assert demo.success and demo.rewards.max() == 4
    assert demo.action.shape == demo.qpos.shape == (400, 14)
    assert ((demo.action[:, [6, 13]] >= 0) & (demo.action[:, [6, 13]] <= 1)).all()  # normalised grippers
    np.testing.assert_allclose(demo.env_state[0, :3], demo.object_pose[:3], atol=1e-3)


def test_waypoint_noise_changes_the_trajectory_but_keeps_the_task():
    pose = scripted.sample_object_pose("transfer_cube", 2)
    clean, _ = scripted.scripted_joint_trajectory("transfer_cube", pose)
    noisy, best = scripted.scripted_joint_trajectory("transfer_cube", pose, 0.01, np.random.default_rng(0))
    assert not np.allclose(clean, noisy) and best == 4


@pytest.mark.slow
def test_record_demos_writes_act_layout_reproducibly(tmp_path):
    args = ["record-demos", "--task", "transfer_cube", "--episodes", "2", "--obs", "pixels", "--image-size", "24x32"]
    for name in ("a.h5", "b.h5"):
        result = CliRunner().invoke(app, [*args, "--out", str(tmp_path / name)])
        assert result.exit_code == 0, result.output
    assert (tmp_path / "a.h5").read_bytes() == (tmp_path / "b.h5").read_bytes()
    with h5py.File(tmp_path / "a.h5") as f:
        assert f.attrs["task"] == "transfer_cube" and f.attrs["num_episodes"] == 2 and f.attrs["fps"] == 50
        ep = f["episode_0"]
        assert ep["action"].shape == (400, 14)
        assert ep["observations/qpos"].shape == ep["observations/qvel"].shape == (400, 14)
        assert ep["observations/env_state"].shape == (400, 7)
        assert ep["observations/images/top"].shape == (400, 24, 32, 3)
    episodes = load_episodes(tmp_path / "a.h5")
    assert len(episodes) == 2 and episodes[0].shape == (400, 14)
    result = CliRunner().invoke(
        app,
        [
            "compare",
            "--data",
            str(tmp_path / "a.h5"),
            "--seq-len",
            "50",
            "--num-basis",
            "10",
            "--stride",
            "25",
            "--timing-repeats",
            "1",
            "--out",
            str(tmp_path / "cmp"),
        ],
    )
    assert result.exit_code == 0, result.output
    assert (tmp_path / "cmp" / "compare.json").is_file()
