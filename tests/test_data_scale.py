"""The data path at scale: lazy frame sources, the step sampler, DataLoader workers, augmentation, the v3 writer."""

import json
import pickle

import numpy as np
import pytest
import torch

from beast.data import ChunkDataset, cache_images, load_demonstrations
from beast.data.frames import EncodedFrames, HDF5Frames, VideoFrames, to_memory
from beast.data.loader import StepBatchSampler, make_loader, random_shift

pytest.importorskip("pyarrow")
pytest.importorskip("av")


def _smooth_frames(steps, h, w, seed):
    """Frames that compress like camera images (smooth moving patterns), (steps, h, w, 3) uint8."""
    yy, xx = np.mgrid[:h, :w]
    phase = np.random.default_rng(seed).uniform(0, 6, 3)
    t = np.arange(steps)[:, None, None, None]
    pattern = np.sin(xx[None, ..., None] / 5 + t / 7 + phase) + np.cos(yy[None, ..., None] / 4 - t / 9 + phase)
    return (pattern * 60 + 128).clip(0, 255).astype(np.uint8)


def _episodes(n=3, steps=30, hw=(16, 24), cams=("top", "wrist")):
    rng = np.random.default_rng(1)
    return [
        {
            "action": np.cumsum(rng.normal(0, 0.05, (steps + e, 4)), 0),
            "qpos": rng.normal(size=(steps + e, 4)),
            "images": {c: _smooth_frames(steps + e, *hw, seed=10 * e + k) for k, c in enumerate(cams)},
            "task": f"task {e % 2}",
        }
        for e in range(n)
    ]


@pytest.fixture(scope="module")
def lerobot_root(tmp_path_factory):
    from beast.data.lerobot import write_lerobot_v3

    root = tmp_path_factory.mktemp("v3") / "ds"
    return write_lerobot_v3(root, _episodes(), fps=10, task="unused")


# ---------------------------------------------------------------- frame sources
def test_lazy_video_frames_equal_the_decoded_video_in_any_order(lerobot_root):
    eager = load_demonstrations(lerobot_root, cameras=("top", "wrist"), images="memory")
    lazy = load_demonstrations(lerobot_root, cameras=("top", "wrist"))
    assert isinstance(lazy[1].images["top"], VideoFrames) and isinstance(eager[1].images["top"], np.ndarray)
    order = np.random.default_rng(0).permutation(len(lazy[2].images["wrist"]))
    for t in order:  # random access through seeks and forward decoding
        np.testing.assert_array_equal(lazy[2].images["wrist"][t], eager[2].images["wrist"][t])
    for e in range(3):
        np.testing.assert_array_equal(to_memory(lazy[e].images["top"]), eager[e].images["top"])
    originals = _episodes()
    assert np.abs(eager[1].images["top"].astype(float) - originals[1]["images"]["top"]).mean() < 10  # lossy H.264
    with pytest.raises(IndexError, match="outside the episode's 31 frames"):
        lazy[1].images["top"][31]


def test_frame_sources_pickle_without_open_files_and_read_in_a_fresh_process(lerobot_root, tmp_path):
    from beast.data.hdf5 import write_episodes

    lazy = load_demonstrations(lerobot_root, cameras=("top",))
    lazy[0].images["top"][3]  # opens a decoder in this process
    copy = pickle.loads(pickle.dumps(lazy[0].images["top"]))
    np.testing.assert_array_equal(copy[3], lazy[0].images["top"][3])
    eps = _episodes(2, 12, (8, 8), ("top",))
    for ep in eps:
        ep.update(qvel=ep["qpos"] * 0, env_state=ep["qpos"][:, :2])
    h5 = write_episodes(tmp_path / "d.h5", eps, {"fps": 10})
    from_h5 = load_demonstrations(h5, cameras=("top",))
    assert isinstance(from_h5[1].images["top"], HDF5Frames)
    np.testing.assert_array_equal(from_h5[1].images["top"][5], eps[1]["images"]["top"][5])  # HDF5 is lossless
    again = pickle.loads(pickle.dumps(from_h5[1].images["top"]))
    assert again._file is None
    np.testing.assert_array_equal(to_memory(again), eps[1]["images"]["top"])


def test_encoded_frames_decode_one_at_a_time():
    import io

    from PIL import Image

    frames = np.random.default_rng(0).integers(0, 255, (5, 6, 8, 3), dtype=np.uint8)
    cells = []
    for f in frames:
        buf = io.BytesIO()
        Image.fromarray(f).save(buf, format="PNG")
        cells.append(buf.getvalue())
    source = EncodedFrames(cells)
    assert source.shape == (5, 6, 8, 3)
    np.testing.assert_array_equal(source[4], frames[4])
    np.testing.assert_array_equal(to_memory(source), frames)
    with pytest.raises(ValueError, match="image 1 is not a readable PNG"):
        EncodedFrames([cells[0], b"not an image"])[1]


def test_cache_images_respects_its_limit(lerobot_root):
    lazy = load_demonstrations(lerobot_root, cameras=("top",))
    assert not cache_images(lazy, max_gb=1e-6) and isinstance(lazy[0].images["top"], VideoFrames)
    assert cache_images(lazy, max_gb=1.0) and isinstance(lazy[0].images["top"], np.ndarray)


# ---------------------------------------------------------------- sampler
@pytest.mark.parametrize(("n", "world", "batch"), [(10, 1, 3), (11, 2, 4), (7, 3, 2), (5, 4, 8)])
def test_every_sample_once_per_epoch_across_ranks(n, world, batch):
    samplers = [StepBatchSampler(n, batch, seed=3, start=0, stop=40, rank=r, world_size=world) for r in range(world)]
    shard = samplers[0].shard
    for epoch in range(3):
        seen = []
        for s in samplers:
            stream = np.concatenate([rows for _, rows in s])  # one rank's samples, step after step
            seen.append(stream[epoch * shard : (epoch + 1) * shard])
        seen = np.concatenate(seen)
        assert set(seen.tolist()) == set(range(n))  # every sample; the padding repeats at most world - 1
        assert len(seen) - n < world


def test_sampler_is_a_function_of_the_step():
    a = StepBatchSampler(50, 8, seed=1, start=0, stop=30)
    b = StepBatchSampler(50, 8, seed=1, start=17, stop=30)
    tail = dict(iter(b))
    for step, rows in a:
        if step >= 17:
            np.testing.assert_array_equal(rows, tail[step])
    assert not np.array_equal(a.rows(0), StepBatchSampler(50, 8, seed=2, start=0, stop=1).rows(0))
    with pytest.raises(ValueError, match="`rank` expected in"):
        StepBatchSampler(5, 2, seed=0, start=0, stop=1, rank=2, world_size=2)


# ---------------------------------------------------------------- loader and augmentation
def test_random_shift_moves_whole_images_within_the_pad():
    rng = np.random.default_rng(0)
    images = rng.integers(0, 255, (3, 2, 3, 10, 12), dtype=np.uint8)
    assert random_shift(images, 0, rng) is images
    out = random_shift(images, 2, np.random.default_rng(5))
    assert out.shape == images.shape and out.dtype == np.uint8
    padded = np.pad(images, ((0, 0), (0, 0), (0, 0), (2, 2), (2, 2)), mode="edge")
    for b in range(3):
        for c in range(2):
            windows = [padded[b, c, :, y : y + 10, x : x + 12] for y in range(5) for x in range(5)]
            assert any(np.array_equal(out[b, c], w) for w in windows)
    np.testing.assert_array_equal(out, random_shift(images, 2, np.random.default_rng(5)))


def test_workers_give_the_same_batches_as_the_main_process(lerobot_root):
    demos = load_demonstrations(lerobot_root, cameras=("top", "wrist"))
    ds = ChunkDataset(demos, 6, cameras=("top", "wrist"))

    def batches(workers):
        sampler = StepBatchSampler(len(ds), 5, seed=0, start=2, stop=8)
        return list(make_loader(ds, sampler, seed=0, num_workers=workers, shift=2))

    alone, pooled = batches(0), batches(2)
    assert len(alone) == len(pooled) == 6
    for a, b in zip(alone, pooled, strict=True):
        assert a.keys() == b.keys() and a["images"].shape == (5, 2, 3, 16, 24)
        for k in a:
            if isinstance(a[k], torch.Tensor):
                assert torch.equal(a[k], b[k]), k
            else:
                assert a[k] == b[k]


# ---------------------------------------------------------------- training with workers
def test_pixel_training_with_workers_resumes_exactly(lerobot_root, tmp_path):
    from beast.policies.pretrained import from_pretrained
    from beast.training import make_configs, train

    overrides = {
        "policy.hidden_dim": 32, "policy.n_heads": 4, "policy.dim_feedforward": 64, "policy.n_encoder_layers": 1,
        "policy.n_decoder_layers": 1, "policy.n_vae_encoder_layers": 1, "policy.chunk_size": 8,
        "policy.num_basis": 5, "policy.obs": "pixels", "policy.cameras": ["top", "wrist"],
        "policy.image_size": [16, 24],
        "train.batch_size": 3, "train.steps": 4, "train.save_every": 2, "train.num_workers": 2,
        "train.image_cache": "lazy", "train.random_shift": 2, "train.log_every": 1,
    }  # fmt: skip
    pcfg, tcfg = make_configs("beast-act", overrides=overrides)
    straight, stopped = tmp_path / "straight", tmp_path / "stopped"
    train("beast-act", lerobot_root, straight, policy_config=pcfg, train_config=tcfg, progress=False)
    train("beast-act", lerobot_root, stopped, policy_config=pcfg, train_config=tcfg, steps=2, progress=False)
    train("beast-act", lerobot_root, stopped, resume=True, steps=4, progress=False)
    a, b = from_pretrained(straight), from_pretrained(stopped)
    for (name, p), q in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        assert torch.equal(p, q), name


# ---------------------------------------------------------------- the writer
def test_writer_rolls_video_files_and_writes_image_stats(tmp_path):
    from beast.data.lerobot import LeRobotV3Writer, read_lerobot_v3

    episodes = _episodes(4, 20, (16, 16), ("top",))
    with LeRobotV3Writer(tmp_path / "ds", fps=10, task="t", video_file_mb=1e-3, data_file_mb=1e-3) as writer:
        for ep in episodes:
            writer.add_episode(ep)
    root = tmp_path / "ds"
    videos = sorted((root / "videos").rglob("*.mp4"))
    data = sorted((root / "data").rglob("*.parquet"))
    assert len(videos) == 4 and len(data) == 4  # every episode passed the tiny limits
    back = read_lerobot_v3(root)
    for ep, orig in zip(back, episodes, strict=True):
        np.testing.assert_allclose(ep["action"], orig["action"], rtol=1e-6, atol=1e-6)
        assert ep["images"]["top"].shape == orig["images"]["top"].shape
        assert np.abs(ep["images"]["top"].astype(float) - orig["images"]["top"]).mean() < 10
    stats = json.loads((root / "meta/stats.json").read_text())
    image = stats["observation.images.top"]
    assert np.array(image["mean"]).shape == (3, 1, 1) and 0 <= np.min(image["min"]) <= np.max(image["max"]) <= 1
    pixels = np.concatenate([ep["images"]["top"][:, ::2, ::2].reshape(-1, 3) for ep in episodes]) / 255
    np.testing.assert_allclose(np.array(image["mean"]).ravel(), pixels.mean(0), rtol=1e-9)
    np.testing.assert_allclose(np.array(image["std"]).ravel(), pixels.std(0), rtol=1e-9)
    actions = np.concatenate([ep["action"] for ep in episodes])
    np.testing.assert_allclose(stats["action"]["std"], actions.std(0), rtol=1e-9)


def test_a_failing_writer_leaves_no_folder(tmp_path):
    from beast.data.lerobot import LeRobotV3Writer

    episodes = _episodes(2, 10, (8, 8), ("top",))
    episodes[1]["images"]["top"] = episodes[1]["images"]["top"][:5]  # fewer frames than actions
    with pytest.raises(ValueError, match=r"expected 11 frames like `action`, got 5"):
        with LeRobotV3Writer(tmp_path / "ds", fps=10, task="t") as writer:
            for ep in episodes:
                writer.add_episode(ep)
    assert not (tmp_path / "ds").exists()


def test_streaming_stats_equal_the_concatenated_ones():
    from beast.action_space import ActionSpace
    from beast.data import Episode

    rng = np.random.default_rng(4)
    episodes = [Episode(rng.normal(size=(n, 3)) * 7 + 1e3, rng.normal(size=(n, 2))) for n in (1, 9, 33, 2)]
    stats = ChunkDataset(episodes, 4, action_space=ActionSpace(kind="delta")).stats()
    for key in ("action", "qpos"):
        x = np.concatenate([getattr(ep, key) for ep in episodes]).astype(np.float64)
        np.testing.assert_allclose(stats[key]["mean"], x.mean(0), rtol=1e-12)
        np.testing.assert_allclose(stats[key]["std"], x.std(0), rtol=1e-12)


# ---------------------------------------------------------------- what a dataset lacks
def test_training_names_what_the_data_lacks_and_the_setting_that_fits(lerobot_root, tmp_path):
    from beast.training import make_configs, train

    pcfg, tcfg = make_configs("beast-act", overrides={"train.steps": 1})  # obs='state' needs the object pose
    fits = r"observation.environment_state.*policy.obs=pixels policy.cameras=\[\"top\", \"wrist\"\]"
    with pytest.raises(ValueError, match=fits):
        train("beast-act", lerobot_root, tmp_path / "a", policy_config=pcfg, train_config=tcfg, progress=False)
    pcfg, tcfg = make_configs("beast-act", overrides={"policy.obs": "pixels", "policy.cameras": ["front"]})
    with pytest.raises(ValueError, match=r"includes \['front'\], which it lacks .*some of \[\"top\", \"wrist\"\]"):
        train("beast-act", lerobot_root, tmp_path / "b", policy_config=pcfg, train_config=tcfg, progress=False)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_tasks_are_stored_as_lerobot_stores_them(lerobot_root):
    """LeRobot reads an item's task as the pandas index label of its task_index row."""
    import pyarrow.parquet as pq

    table = pq.read_table(lerobot_root / "meta/tasks.parquet")
    assert table.column_names == ["task_index", "__index_level_0__"]
    assert json.loads(table.schema.metadata[b"pandas"])["index_columns"] == ["__index_level_0__"]
    assert table.column("__index_level_0__").to_pylist() == ["task 0", "task 1"]
    import pandas

    frame = pandas.read_parquet(lerobot_root / "meta/tasks.parquet")
    assert list(frame.index) == ["task 0", "task 1"] and list(frame["task_index"]) == [0, 1]
