"""BeastProcessor: FAST's processor interface on BEAST tokens, loadable by AutoProcessor, robust to model output."""

from __future__ import annotations

import importlib.util
import multiprocessing
from pathlib import Path

import numpy as np
import pytest
import torch

from beast import BeastTokenizer
from beast.baselines import FastTokenizer
from beast.data import smooth_chunks
from beast.processing import REMOTE_MODULE, BeastProcessor, FastProcessor

T, D = 20, 4


@pytest.fixture(scope="module")
def processor() -> BeastProcessor:
    return BeastProcessor.fit(smooth_chunks(300, T, D, seed=0, gripper_dims=(3,)), gripper_dims=(3,))


def test_fast_calls_one_chunk_a_batch_numpy_and_torch(processor):
    chunk = smooth_chunks(1, T, D, seed=5, gripper_dims=(3,))[0]
    one = processor(chunk)
    assert isinstance(one, list) and len(one) == 1 and len(one[0]) == processor.num_tokens == 10 * D
    assert all(isinstance(t, int) and 0 <= t < processor.vocab_size for t in one[0])
    batch = smooth_chunks(3, T, D, seed=6, gripper_dims=(3,))
    assert processor(torch.as_tensor(batch, dtype=torch.float32)) == processor(batch.astype(np.float32))
    actions = processor.decode(processor(batch), time_horizon=T, action_dim=D)
    assert actions.shape == (3, T, D) and np.abs(actions - batch).max() < 0.05
    assert (processor.time_horizon, processor.action_dim, processor.vocab_size) == (T, D, 256)


def test_decoding_resamples_continues_and_checks_the_dimension(processor):
    batch = smooth_chunks(2, T, D, seed=7, gripper_dims=(3,))
    tokens = processor(batch, init_action=batch[:, 0])
    dense = processor.decode(tokens, time_horizon=4 * T, init_action=batch[:, 0])
    np.testing.assert_allclose(dense[:, 3::4], processor.decode(tokens, init_action=batch[:, 0]), atol=1e-12)
    start = processor.decode(tokens, init_action=batch[:, 0], times=[0.0])[:, 0]
    np.testing.assert_array_equal(start[:, :3], batch[:, 0, :3])  # the joints continue exactly
    with pytest.raises(ValueError, match="`action_dim` expected 4"):
        processor.decode(tokens, action_dim=7)
    with pytest.raises(ValueError, match="`time_horizon` expected an int >= 1"):
        processor.decode(tokens, time_horizon=0)


def test_any_model_output_decodes_and_says_which_rows_were_repaired(processor):
    good = processor(smooth_chunks(1, T, D, seed=8, gripper_dims=(3,)))[0]
    garbage = [good, good[:7], [*good, 3, 3], [999, -5, *good[2:]], [1.5] * len(good), [], ["a"] * 3,
               [float("nan")] * len(good)]  # fmt: skip
    actions, valid = processor.decode(garbage, return_valid=True)
    assert actions.shape == (len(garbage), T, D) and np.isfinite(actions).all()
    assert valid.tolist() == [True] + [False] * (len(garbage) - 1)
    np.testing.assert_array_equal(processor.decode([good]), actions[:1])
    np.testing.assert_array_equal(processor.decode(good), actions[:1])  # one list, as FAST takes
    assert processor.decode(torch.tensor([good])).shape == (1, T, D)


def test_fit_returns_a_new_processor_with_frozen_statistics(processor):
    data = smooth_chunks(50, T, D, seed=9, gripper_dims=(3,)) * 3.0
    refit = processor.fit(data)  # on an instance: its settings (N, gripper) on new data
    assert refit is not processor and refit.tokenizer.config.gripper_dims == (3,)
    assert refit.tokenizer.config.num_basis == processor.tokenizer.config.num_basis
    chunk = data[:1]
    before = processor(chunk)
    for _ in range(3):
        processor(data)  # calls never move the statistics (the official code's do)
    assert processor(chunk) == before
    fresh = BeastProcessor.fit(data.reshape(-1, D), time_horizon=T, num_basis=8)  # on the class: defaults
    assert fresh.tokenizer.config.num_basis == 8 and fresh.tokenizer.config.gripper_dims == ()
    with pytest.raises(ValueError, match="`time_horizon` is required"):
        BeastProcessor.fit(data.reshape(-1, D))


def test_the_shipped_module_is_the_package_class(processor, tmp_path):
    files = processor.save_pretrained(tmp_path / "p")
    assert sorted(p.rsplit("/", 1)[1] for p in files) == ["processing_beast.py", "processor_config.json",
                                                          "tokenizer_config.json"]  # fmt: skip
    spec = importlib.util.spec_from_file_location("processing_beast", tmp_path / "p" / REMOTE_MODULE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.BeastProcessor is BeastProcessor
    again = BeastProcessor.from_pretrained(tmp_path / "p")
    assert again.tokenizer.to_dict() == processor.tokenizer.to_dict()


def test_auto_processor_loads_it_and_matches_the_tokenizer_on_1000_chunks(processor, tmp_path):
    transformers = pytest.importorskip("transformers")
    processor.save_pretrained(tmp_path / "p")
    loaded = transformers.AutoProcessor.from_pretrained(str(tmp_path / "p"), trust_remote_code=True)
    assert type(loaded).__name__ == "BeastProcessor"
    chunks = smooth_chunks(1000, T, D, seed=11, gripper_dims=(3,))
    tok = BeastTokenizer.from_pretrained(tmp_path / "p")
    tokens = loaded(chunks)
    np.testing.assert_array_equal(np.array(tokens), tok.encode(chunks))
    np.testing.assert_array_equal(loaded.decode(tokens, time_horizon=T, action_dim=D), tok.decode(np.array(tokens)))


PALIGEMMA_VOCAB = 257_152


def _openpi_worker(args):
    """What openpi's FASTTokenizer does in a data-loader worker: one chunk per call, ids onto PaliGemma's."""
    folder, chunks = args
    from transformers import AutoProcessor

    tok = AutoProcessor.from_pretrained(folder, trust_remote_code=True)
    out = []
    for chunk in chunks:
        tokens = tok(chunk[None])[0]
        ids = [PALIGEMMA_VOCAB - 1 - 128 - t for t in tokens]
        back = [PALIGEMMA_VOCAB - 1 - 128 - i for i in ids]
        out.append((tokens, tok.decode([back], time_horizon=T, action_dim=D)[0]))
    return out


def test_openpis_call_sequence_in_two_forked_workers(processor, tmp_path):
    pytest.importorskip("transformers")
    processor.save_pretrained(tmp_path / "p")
    chunks = smooth_chunks(8, T, D, seed=12, gripper_dims=(3,))
    with multiprocessing.get_context("fork").Pool(2) as pool:
        a, b = pool.map(_openpi_worker, [(str(tmp_path / "p"), chunks)] * 2)
    assert [t for t, _ in a] == [t for t, _ in b] == processor(chunks)  # identical tokens in every worker
    for (_, actions), chunk in zip(a, chunks, strict=True):
        assert actions.shape == (T, D) and np.abs(actions - chunk).max() < 0.05
    # a model's garbage, mapped back from PaliGemma ids as openpi does: every output decodes
    ids = [5, PALIGEMMA_VOCAB - 1, 0, 123_456]
    actions = processor.decode([[PALIGEMMA_VOCAB - 1 - 128 - i for i in ids]], time_horizon=T, action_dim=D)
    assert actions.shape == (1, T, D) and np.isfinite(actions).all()


def test_beast_tokenizer_fit_and_info_on_hdf5_and_lerobot_exports(demos_h5, tmp_path, capsys):
    import json

    from beast.cli import main
    from beast.data.lerobot import hdf5_to_lerobot_v3

    lerobot = hdf5_to_lerobot_v3(demos_h5, tmp_path / "lerobot")
    for data, name in ((demos_h5, "from_h5"), (lerobot, "from_lerobot")):
        out = tmp_path / name
        assert main(["tokenizer", "fit", str(data), "--out", str(out), "--seq-len", "20", "--num-basis", "8"]) == 0
        said = " ".join(capsys.readouterr().out.split())
        assert "fitted BEAST (T 20, D 14, N 8, 112 tokens per chunk, absolute actions" in said
        assert "reconstruction MSE" in said and "Held out (the last 1 of 4 episodes" in said and "FAST" in said
        report = json.loads((out / "fit_report.json").read_text())
        assert report["chunks"] > 0 and 0 <= report["mse"] < 1e-2 and report["data"] == str(data)
        assert "| control points per DoF N | 8 |" in (out / "README.md").read_text()
        assert BeastProcessor.from_pretrained(out).num_tokens == 112
        assert main(["tokenizer", "info", str(out)]) == 0
        info = " ".join(capsys.readouterr().out.split())
        assert "N 8 (112 tokens per chunk)" in info and "AutoProcessor.from_pretrained" in info
    tokens = [BeastProcessor.from_pretrained(tmp_path / n)(smooth_chunks(1, 20, 14, seed=1)) for n in ("from_h5",
              "from_lerobot")]  # fmt: skip
    assert tokens[0] == tokens[1]  # the same demonstrations, exported: the same tokenizer
    assert main(["tokenizer", "fit", str(demos_h5), "--out", str(tmp_path / "x"), "--num-basis", "ten",
                 "--seq-len", "20"]) == 2  # fmt: skip
    assert "`--num-basis` expected an int or 'auto'" in capsys.readouterr().err
    assert main(["tokenizer", "fit", str(demos_h5), "--out", str(tmp_path / "y")]) == 2
    assert "`--seq-len` expected the chunk length" in capsys.readouterr().err


# ------------------------------------------------------------------------- the FAST baseline behind FAST's interface
def test_fast_processor_decodes_the_way_code_reading_fasts_internals_does(tmp_path):
    """LeRobot's pi0-FAST decodes with bpe_tokenizer.decode, ord + min_token, / scale and an orthonormal inverse DCT."""
    from scipy.fft import idct

    from beast.processing import FastProcessor

    chunks = smooth_chunks(300, 10, 4, seed=3)
    proc = FastProcessor.fit(chunks, vocab_size=512)
    tokens = proc(chunks[:5])
    assert all(isinstance(t, list) and all(isinstance(i, int) for i in t) for t in tokens)
    ours = proc.decode(tokens, time_horizon=10, action_dim=4)
    assert np.abs(ours - chunks[:5]).max() < 0.1
    for row, chunk in zip(tokens, ours, strict=True):
        text = proc.bpe_tokenizer.decode(torch.tensor(row))
        coeffs = np.array([ord(ch) for ch in text]) + proc.min_token
        np.testing.assert_allclose(idct(coeffs.reshape(-1, 4) / proc.scale, axis=0, norm="ortho"), chunk, atol=1e-12)
    # damaged output: NaN rows and the mask, never silent zeros; the interface's own checks
    actions, valid = proc.decode([tokens[0][:-1], tokens[1]], return_valid=True)
    assert valid.tolist() == [False, True] and np.isnan(actions[0]).all()
    with pytest.raises(ValueError, match="`time_horizon` expected 10"):
        proc.decode(tokens, time_horizon=20)
    with pytest.raises(ValueError, match="normalize=False"):
        FastProcessor(FastTokenizer(4, 10, 512).fit(chunks))
    proc.save_pretrained(tmp_path / "fast")
    from transformers import AutoProcessor

    loaded = AutoProcessor.from_pretrained(tmp_path / "fast", trust_remote_code=True)
    assert type(loaded).__name__ == "FastProcessor" and loaded(chunks[:5]) == tokens
    assert proc.fit(chunks[:100]).vocab_size <= 512  # fit on a processor keeps its settings


def test_one_folder_one_behaviour_save_pretrained_is_what_auto_processor_loads_and_push_uploads(
    processor, tmp_path, monkeypatch
):
    """``BeastTokenizer.save_pretrained`` writes a processor folder; ``push_to_hub`` uploads those files and a card."""
    transformers = pytest.importorskip("transformers")
    tok = processor.tokenizer
    tok.save_pretrained(tmp_path / "tok")
    loaded = transformers.AutoProcessor.from_pretrained(str(tmp_path / "tok"), trust_remote_code=True)
    chunks = smooth_chunks(5, T, D, seed=12, gripper_dims=(3,))
    assert type(loaded).__name__ == "BeastProcessor" and loaded(chunks) == tok.encode(chunks).tolist()
    uploaded = {}

    def fake_push(folder, repo_id, **kwargs):
        uploaded.update({p.name: p.read_bytes() for p in Path(folder).iterdir()})
        return "https://example.invalid/commit"

    monkeypatch.setattr("beast.hub.push_folder", fake_push)
    tok.push_to_hub("org/tok")
    saved = {p.name: p.read_bytes() for p in (tmp_path / "tok").iterdir()}
    assert set(uploaded) == {*saved, "README.md"} and all(uploaded[n] == saved[n] for n in saved)
    fast = FastProcessor.fit(smooth_chunks(50, T, D, seed=1) / 3)
    fast.tokenizer.save_pretrained(tmp_path / "fast")
    assert type(transformers.AutoProcessor.from_pretrained(str(tmp_path / "fast"), trust_remote_code=True)).__name__ \
        == "FastProcessor"  # fmt: skip
    unfitted = BeastTokenizer(D, T, 5)
    unfitted.save_pretrained(tmp_path / "unfitted")  # nothing to process with: no processor files
    assert not (tmp_path / "unfitted" / "processor_config.json").exists()
