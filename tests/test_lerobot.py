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


@pytest.mark.slow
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
    # the recorded instruction travels as the episodes' task, in HDF5 and in LeRobot
    from beast.data import load_demonstrations
    from beast.envs.aloha import INSTRUCTIONS

    assert {ep["task"] for ep in episodes} == {INSTRUCTIONS["insertion"]}
    assert load_demonstrations(h5)[0].task == INSTRUCTIONS["insertion"]
    bad = CliRunner().invoke(app, ["to-lerobot", str(h5), str(tmp_path / "lr")])
    assert bad.exit_code == 2 and "is not empty" in bad.output


def _write_image_feature(root, frames):
    """Add ``observation.images.image`` as PNG bytes in the data file (how LIBERO's LeRobot datasets store images)."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq
    from PIL import Image

    data_file = root / "data/chunk-000/file-000.parquet"
    cells = []
    for frame in frames:
        buf = io.BytesIO()
        Image.fromarray(frame).save(buf, format="PNG")
        cells.append({"bytes": buf.getvalue(), "path": None})
    pq.write_table(pq.read_table(data_file).append_column("observation.images.image", pa.array(cells)), data_file)
    info = json.loads((root / "meta/info.json").read_text())
    info["features"]["observation.images.image"] = {"dtype": "image", "shape": list(frames.shape[1:])}
    (root / "meta/info.json").write_text(json.dumps(info))


def test_multi_task_dataset_with_image_features_trains_a_language_conditioned_policy(tmp_path):
    """Per-episode tasks reach the batches and BEAST-D's task table; image features decode (LIBERO's layout)."""

    from beast.data import ChunkDataset, load_demonstrations
    from beast.data.lerobot import write_lerobot_v3
    from beast.policies import load_trained_policy
    from beast.training import make_configs, train

    rng = np.random.default_rng(0)
    tasks = ["open the drawer", "put the bowl on the plate", "open the drawer"]
    episodes = [
        {"action": np.cumsum(rng.normal(0, 0.01, (24, 7)), 0), "qpos": rng.normal(size=(24, 8)), "task": t}
        for t in tasks
    ]
    root = write_lerobot_v3(tmp_path / "libero_like", episodes, fps=10, task="unused", robot_type="panda")
    frames = rng.integers(0, 255, (72, 16, 16, 3), dtype=np.uint8)
    _write_image_feature(root, frames)
    assert [ep["task"] for ep in read_lerobot_v3(root)] == tasks
    demos = load_demonstrations(root, cameras=("image",))
    np.testing.assert_array_equal(demos[1].images["image"], frames[24:48])  # PNG is lossless
    ds = ChunkDataset(demos, 8, cameras=("image",))
    assert ds.tasks == ("open the drawer", "put the bowl on the plate")
    assert ds.batch(np.array([0, 30]))["task"] == ["open the drawer", "put the bowl on the plate"]

    overrides = {"policy.d_model": 32, "policy.n_layer": 1, "policy.n_head": 2, "policy.chunk_size": 8,
                 "policy.num_basis": 5, "policy.obs": "pixels", "policy.cameras": ["image"],
                 "policy.fix_first_point": False, "train.steps": 2, "train.batch_size": 4}  # fmt: skip
    pcfg, tcfg = make_configs("beast-d", overrides=overrides)
    train("beast-d", root, tmp_path / "run", policy_config=pcfg, train_config=tcfg, progress=False)
    controller = load_trained_policy(tmp_path / "run")
    assert controller.model.config.tasks == ds.tasks and controller.model.config.action_dim == 7
    obs = {"qpos": episodes[0]["qpos"][0], "images": {"image": frames[0]}, "task": "put the bowl on the plate"}
    assert controller.predict_chunk(obs).shape == (8, 7)
    with pytest.raises(ValueError, match="expected one of the 2"):
        controller.model.predict_action_chunk({**controller._batch(obs), "task": ["stack the blocks"]})
