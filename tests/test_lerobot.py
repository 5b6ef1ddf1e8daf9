"""HDF5 -> LeRobot v3 -> arrays round trip (needs [sim]: pyarrow, PyAV, h5py)."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

pytest.importorskip("pyarrow")
pytest.importorskip("av")
scripted = pytest.importorskip("beast.envs.scripted", reason="needs the [sim] extra")

from beast.cli import app  # noqa: E402
from beast.data import load_episodes  # noqa: E402
from beast.data.lerobot import read_lerobot_v3  # noqa: E402


def test_hdf5_to_lerobot_v3_round_trip(tmp_path):
    h5 = tmp_path / "demos.h5"
    args = ["record-demos", "--task", "insertion", "--episodes", "2", "--obs", "pixels", "--image-size", "32x48"]
    assert CliRunner().invoke(app, [*args, "--out", str(h5)]).exit_code == 0
    result = CliRunner().invoke(app, ["to-lerobot", str(h5), str(tmp_path / "lr")])
    assert result.exit_code == 0, result.output
    info = json.loads((tmp_path / "lr" / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["total_episodes"] == 2 and info["total_frames"] == 800
    assert info["features"]["observation.images.top"]["dtype"] == "video"
    for sub in ("meta/tasks.parquet", "meta/episodes/chunk-000/file-000.parquet", "data/chunk-000/file-000.parquet"):
        assert (tmp_path / "lr" / sub).is_file()

    import h5py

    episodes = read_lerobot_v3(tmp_path / "lr")
    with h5py.File(h5) as f:
        for i, ep in enumerate(episodes):
            g = f[f"episode_{i}"]
            np.testing.assert_allclose(ep["action"], g["action"][()], rtol=1e-6, atol=1e-6)  # stored as float32
            np.testing.assert_allclose(ep["qpos"], g["observations/qpos"][()], rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(ep["env_state"], g["observations/env_state"][()], rtol=1e-6, atol=1e-6)
            video, raw = ep["images"]["top"], g["observations/images/top"][()]
            assert video.shape == raw.shape == (400, 32, 48, 3)
            assert np.abs(video.astype(float) - raw).mean() < 8  # H.264 is lossy
    actions = load_episodes(tmp_path / "lr")
    assert len(actions) == 2 and actions[0].shape == (400, 14)
    bad = CliRunner().invoke(app, ["to-lerobot", str(h5), str(tmp_path / "lr")])
    assert bad.exit_code == 2 and "already holds a dataset" in bad.output
