import json

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from beast.cli import app
from beast.data import load_episodes, sliding_chunks, synthetic_episodes
from beast.experiments.compare import CompareSettings, run_compare


def test_sliding_chunks_never_cross_episodes():
    eps = [np.arange(10.0)[:, None], 100 + np.arange(7.0)[:, None], np.zeros((3, 1))]
    chunks = sliding_chunks(eps, 4, stride=2)
    assert chunks.shape == (4 + 2, 4, 1)  # starts 0, 2, 4, 6 and 0, 2; the 3-step episode gives none
    np.testing.assert_array_equal(chunks[:, :, 0].min(1), [0, 2, 4, 6, 100, 102])
    assert (np.diff(chunks[:, :, 0], axis=1) == 1).all()
    with pytest.raises(ValueError, match="stride"):
        sliding_chunks(eps, 4, stride=0)


def test_load_episodes_from_every_format(tmp_path):
    eps = synthetic_episodes(3, 30, 2, chunk_len=10)
    np.save(tmp_path / "a.npy", np.stack(eps))
    np.savez(tmp_path / "b.npz", episode_10=eps[2], episode_2=eps[1], episode_1=eps[0])
    np.savez(tmp_path / "c.npz", actions=np.stack(eps), other=np.zeros(3))
    folder = tmp_path / "act"
    folder.mkdir()
    for i, ep in enumerate(eps):
        with h5py.File(folder / f"episode_{i}.hdf5", "w") as f:
            f["action"] = ep
            f["observations/qpos"] = ep
    with h5py.File(tmp_path / "many.h5", "w") as f:
        for i, ep in enumerate(eps):
            f[f"episode_{i}/action"] = ep
    for loaded in (
        load_episodes(tmp_path / "a.npy"),
        load_episodes(tmp_path / "b.npz"),  # natural order: 1, 2, 10
        load_episodes(tmp_path / "c.npz", key="actions"),
        load_episodes(folder),
        load_episodes(tmp_path / "many.h5"),
    ):
        assert len(loaded) == 3
        for a, b in zip(loaded, eps, strict=True):
            np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="no array 'x'"):
        load_episodes(tmp_path / "c.npz", key="x")
    (tmp_path / "a.txt").write_text("1")
    with pytest.raises(ValueError, match=r"expected \.npy"):
        load_episodes(tmp_path / "a.txt")
    with pytest.raises(ValueError, match="existing file"):
        load_episodes(tmp_path / "missing.npy")


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    settings = CompareSettings(
        seq_len=20, num_basis=[8], stride=4, tokenizer_settings={"fast": {"vocab_size": 512}}, timing_repeats=2
    )
    payload = run_compare(synthetic_episodes(10, 121, 3, chunk_len=20), out, settings)
    return out, payload


def test_compare_writes_its_three_files(small_run):
    out, payload = small_run
    assert json.loads((out / "compare.json").read_text()) == payload
    assert (out / "compare.png").stat().st_size > 10_000
    md = (out / "compare.md").read_text()
    assert "| BEAST N=8 |" in md and "| FAST |" in md and "| Binning+AC |" in md


def test_compare_numbers_are_consistent(small_run):
    _, payload = small_run
    rows = {r["name"]: r for r in payload["rows"]}
    assert set(rows) == {"BEAST N=8", "BEAST N=8 + init_action", "Binning+AC", "FAST"}
    assert rows["BEAST N=8"]["tokens_min"] == rows["BEAST N=8"]["tokens_max"] == 24
    assert rows["Binning+AC"]["tokens_mean"] == 60 and rows["Binning+AC"]["compression_vs_binning"] == 1
    assert rows["FAST"]["tokens_min"] <= rows["FAST"]["tokens_mean"] <= rows["FAST"]["tokens_max"]
    for name in ("BEAST N=8", "BEAST N=8 + init_action", "Binning+AC"):
        assert rows[name]["substitution_failures"] == 0  # every sequence decodes
    assert rows["FAST"]["substitution_failures"] > 0.3
    for r in rows.values():
        assert r["decode_failures_clean"] == 0
        assert r["mse"] < 0.01 and r["jerk_ratio"] > 0
        assert r["encode_us_b1"] > 0 and r["decode_us_b256"] > 0


def test_cli_compare_on_a_user_file(tmp_path):
    np.save(tmp_path / "eps.npy", np.stack(synthetic_episodes(6, 81, 2, chunk_len=20)))
    result = CliRunner().invoke(
        app,
        [
            "compare",
            "--data",
            str(tmp_path / "eps.npy"),
            "--seq-len",
            "20",
            "--num-basis",
            "6",
            "--stride",
            "10",
            "--timing-repeats",
            "1",
            "--out",
            str(tmp_path / "out"),
        ],
    )
    assert result.exit_code == 0, result.output
    assert (tmp_path / "out" / "compare.md").is_file()
    bad = CliRunner().invoke(app, ["compare", "--data", str(tmp_path / "nothing.npy"), "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "existing file" in bad.output
