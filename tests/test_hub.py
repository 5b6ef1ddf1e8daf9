"""The Hub, without a network: repo ids read from a cache in huggingface_hub's layout, uploads fail clearly."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from beast import BeastTokenizer
from beast.data import smooth_chunks
from beast.hub import is_repo_id, tokenizer_card
from beast.processing import BeastProcessor

pytest.importorskip("huggingface_hub")
import huggingface_hub.constants as hub_constants

COMMIT = "0123456789abcdef0123456789abcdef01234567"


def _cached_repo(cache: Path, repo_id: str, folder: Path, revision: str = "main") -> Path:
    """A repo as huggingface_hub stores it: snapshots/<commit>/ files and refs/<revision> naming the commit."""
    root = cache / f"models--{repo_id.replace('/', '--')}"
    snapshot = root / "snapshots" / COMMIT
    shutil.copytree(folder, snapshot)
    (root / "refs").mkdir(parents=True)
    (root / "refs" / revision).write_text(COMMIT)
    return snapshot


@pytest.fixture
def offline(tmp_path, monkeypatch) -> Path:
    cache = tmp_path / "hub-cache"
    cache.mkdir()
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setattr(hub_constants, "HF_HUB_OFFLINE", True)
    monkeypatch.setattr(hub_constants, "HF_HUB_CACHE", str(cache))
    return cache


@pytest.fixture(scope="module")
def tokenizer() -> BeastTokenizer:
    return BeastTokenizer(4, 20, 8).fit(smooth_chunks(100, 20, 4))


def test_tokenizers_and_processors_load_by_repo_id_from_the_cache(tokenizer, offline, tmp_path):
    BeastProcessor(tokenizer).save_pretrained(tmp_path / "saved")
    _cached_repo(offline, "org/beast-aloha", tmp_path / "saved")
    _cached_repo(offline, "org/beast-v2", tmp_path / "saved", revision="v2")
    chunk = smooth_chunks(2, 20, 4, seed=3)
    for loaded in (BeastTokenizer.from_pretrained("org/beast-aloha"),
                   BeastTokenizer.from_pretrained("org/beast-v2", revision="v2"),
                   BeastProcessor.from_pretrained("org/beast-aloha").tokenizer):  # fmt: skip
        np.testing.assert_array_equal(loaded.encode(chunk), tokenizer.encode(chunk))
    with pytest.raises(ValueError, match=r"org/missing.*not in the local cache and the Hub is not reachable"):
        BeastTokenizer.from_pretrained("org/missing")
    assert is_repo_id("org/name") and not is_repo_id(str(tmp_path / "saved")) and not is_repo_id("name")


def test_auto_processor_loads_a_repo_id_offline(tokenizer, offline, tmp_path):
    transformers = pytest.importorskip("transformers")
    BeastProcessor(tokenizer).save_pretrained(tmp_path / "saved")
    _cached_repo(offline, "org/beast-aloha", tmp_path / "saved")
    loaded = transformers.AutoProcessor.from_pretrained("org/beast-aloha", trust_remote_code=True)
    chunk = smooth_chunks(1, 20, 4, seed=4)
    assert loaded(chunk) == BeastProcessor(tokenizer)(chunk)


def test_a_run_folder_loads_by_repo_id(demos_h5, offline, tmp_path):
    from beast.cli import main
    from beast.policies import from_pretrained

    run = tmp_path / "run"
    assert main(["train", "--policy", "act", "--data", str(demos_h5), "--out", str(run), "--steps", "1",
                 "train.batch_size=2", "policy.chunk_size=10", "policy.hidden_dim=16", "policy.n_heads=2",
                 "policy.dim_feedforward=32", "policy.n_encoder_layers=1", "policy.n_decoder_layers=1",
                 "policy.n_vae_encoder_layers=1"]) == 0  # fmt: skip
    _cached_repo(offline, "org/act-run", run)
    model = from_pretrained("org/act-run")
    assert model.config.chunk_size == 10


def test_pushing_without_a_network_or_a_token_is_one_clear_error(tokenizer, offline, tmp_path, monkeypatch):
    from beast.policies import push_to_hub

    with pytest.raises(ValueError, match=r"push_to_hub\('org/beast'\): .*(not reachable|token)"):
        tokenizer.push_to_hub("org/beast")
    with pytest.raises(ValueError, match="`repo_id` expected 'org/name'"):
        tokenizer.push_to_hub("no-slash")
    with pytest.raises(ValueError, match="expected a beast train run"):
        push_to_hub(tmp_path, "org/run")
    monkeypatch.setattr(hub_constants, "HF_HUB_OFFLINE", False)
    monkeypatch.delenv("HF_HUB_OFFLINE")
    monkeypatch.setenv("HF_TOKEN", "")
    monkeypatch.setattr(hub_constants, "ENDPOINT", "http://127.0.0.1:9")  # loopback, closed: refused at once
    with pytest.raises(ValueError, match=r"push_to_hub\('org/beast'\): "):
        tokenizer.push_to_hub("org/beast")


def test_the_model_card_says_what_the_tokenizer_was_fitted_on(tokenizer):
    card = tokenizer_card(tokenizer, {"data": "data/aloha_insertion.h5", "chunks": 1234, "mse": 9.1e-06})
    for words in ("| chunk length T | 20 |", "| control points per DoF N | 8 |", "data/aloha_insertion.h5",
                  "| chunks fitted | 1234 |", "9.1e-06", "library_name: beast-tokenizer"):  # fmt: skip
        assert words in card
    assert "not recorded" in tokenizer_card(tokenizer)
