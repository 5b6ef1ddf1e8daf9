"""Damaged LeRobot v3 folders: every defect named by its file and field, before any training step."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from beast.cli import main
from beast.data import load_demonstrations, read_action_space
from beast.data.lerobot import write_lerobot_v3
from beast.data.loader import unwrap_worker_error

pytest.importorskip("av")


def _episodes(n=2, steps=20, hw=(48, 64)):
    rng = np.random.default_rng(0)
    return [{"action": rng.normal(size=(steps, 4)), "qpos": rng.normal(size=(steps, 4)),
             "images": {"top": rng.integers(0, 255, (steps, *hw, 3), dtype=np.uint8)}} for _ in range(n)]  # fmt: skip


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    return write_lerobot_v3(tmp_path_factory.mktemp("ds") / "ds", _episodes(), fps=20, task="reach")


@pytest.fixture
def dataset(pristine, tmp_path) -> Path:
    return Path(shutil.copytree(pristine, tmp_path / "ds"))


def _edit_info(root: Path, change) -> Path:
    path = root / "meta" / "info.json"
    info = json.loads(path.read_text())
    info = change(info)
    path.write_text(json.dumps(info))
    return path


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda info: [info], "expected a JSON object, got a JSON list"),
        (lambda info: {k: v for k, v in info.items() if k != "fps"}, "`fps` expected a number of frames per second"),
        (lambda info: {**info, "fps": 0}, "`fps` expected a number of frames per second > 0, got 0"),
        (lambda info: {**info, "fps": "fifty"}, "`fps` expected a number of frames per second > 0, got 'fifty'"),
        (
            lambda info: {
                **info,
                "features": {
                    **info["features"],
                    "observation.images.top": {**info["features"]["observation.images.top"], "shape": ["h", "w", 3]},
                },
            },
            "`features.observation.images.top.shape` expected 3 positive ints, got ['h', 'w', 3]",
        ),
        (lambda info: {**info, "data_path": None}, "`data_path` expected a path template"),
        (lambda info: {**info, "codebase_version": "v2.1"}, "`codebase_version` expected 'v3.x', got 'v2.1'"),
    ],
    ids=["list", "no-fps", "fps-0", "fps-text", "image-shape", "data-path", "v2"],
)
def test_a_damaged_info_json_is_named_by_file_and_field(dataset, change, words):
    path = _edit_info(dataset, change)
    for read in (lambda: load_demonstrations(dataset, cameras=("top",)), lambda: read_action_space(dataset)):
        with pytest.raises(ValueError, match=r"info\.json") as info:
            read()
        assert str(path) in str(info.value) and words in str(info.value)


def test_meta_without_info_json_says_so(dataset):
    (dataset / "meta" / "info.json").unlink()
    with pytest.raises(ValueError, match=r"meta/ exists but meta/info.json does not"):
        load_demonstrations(dataset)


@pytest.mark.parametrize("damage", ["delete", "truncate"])
def test_a_missing_or_truncated_video_is_named_before_training_starts(dataset, damage, tmp_path, capsys):
    video = next((dataset / "videos").rglob("*.mp4"))
    if damage == "delete":
        video.unlink()
    else:
        video.write_bytes(video.read_bytes()[: video.stat().st_size // 2])
    args = ["train", "--policy", "act", "--data", str(dataset), "--out", str(tmp_path / "run"), "--steps", "2",
            "policy.obs=pixels", 'policy.cameras=["top"]', "train.num_workers=1", "train.image_cache=lazy"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(video) in err[0] and "DataLoader" not in err[0], err
    assert ("not found" if damage == "delete" else "not a readable video") in err[0]
    assert not (tmp_path / "run").exists()


def test_an_error_in_a_dataloader_worker_comes_back_as_the_worker_raised_it():
    wrapped = ValueError(
        "Caught ValueError in DataLoader worker process 0.\nOriginal Traceback (most recent call last):\n"
        '  File "x.py", line 1, in f\nValueError: videos/top/file-000.mp4: not a readable video (end of file)\n'
    )
    out = unwrap_worker_error(wrapped)
    assert type(out) is ValueError and str(out) == "videos/top/file-000.mp4: not a readable video (end of file)"
    other = ValueError("plain")
    assert unwrap_worker_error(other) is other


def test_random_shift_is_bounded_by_the_image_size(dataset, tmp_path, capsys):
    args = ["train", "--policy", "act", "--data", str(dataset), "--out", str(tmp_path / "run"), "--steps", "1",
            "policy.obs=pixels", 'policy.cameras=["top"]', "train.random_shift=100"]  # fmt: skip
    assert main(args) == 2
    assert "`train.random_shift` expected at most 12 pixels (a quarter of the 48x64 images" in capsys.readouterr().err


def test_a_video_deleted_while_workers_read_it_is_named_as_the_worker_saw_it(dataset):
    """The real worker path: PyTorch wraps the worker's error; what reaches the user is the original line."""
    from beast.data import ChunkDataset
    from beast.data.loader import StepBatchSampler, make_loader

    episodes = load_demonstrations(dataset, cameras=("top",))  # checked: the videos exist and open
    data = ChunkDataset(episodes, 5, cameras=("top",))
    loader = make_loader(data, StepBatchSampler(len(data), 4, 0, 0, 3), seed=0, num_workers=1)
    video = next((dataset / "videos").rglob("*.mp4"))
    video.unlink()  # gone while training
    with pytest.raises(ValueError) as info:
        list(loader)
    assert "DataLoader worker" in str(info.value)
    original = unwrap_worker_error(info.value)
    assert str(original) == f"{video}: video file not found"
