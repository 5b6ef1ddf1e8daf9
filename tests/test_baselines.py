"""Binning and FAST baselines: round trip, the shared interface, persistence, bad input, FAST decode policy."""

import json

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from beast import ActionTokenizer, BeastTokenizer, BinningTokenizer, FastTokenizer, NotFittedError, load_tokenizer
from beast.data import smooth_chunks


@pytest.fixture(scope="module")
def data():
    x = smooth_chunks(1500, 20, 3, seed=0) * np.array([3.0, 0.2, 1.0]) + np.array([0.0, 5.0, -1.0])
    return x[:1200], x[1200:]


@pytest.fixture(scope="module")
def fast(data):
    return FastTokenizer(action_dim=3, seq_len=20, vocab_size=512).fit(data[0])


@pytest.fixture(scope="module")
def binning(data):
    return BinningTokenizer(action_dim=3, seq_len=20).fit(data[0])


def _nmse(tok, x, y):
    return float(np.mean((tok.normalizer.normalize(x) - tok.normalizer.normalize(y)) ** 2))


# ---------------------------------------------------------------- interface
def test_all_three_follow_the_interface(fast, binning, data):
    beast = BeastTokenizer(3, 20, 8).fit(data[0])
    for tok in (beast, binning, fast):
        assert isinstance(tok, ActionTokenizer)
        assert (tok.action_dim, tok.seq_len) == (3, 20)
    assert beast.fixed_num_tokens == 24 and binning.fixed_num_tokens == 60 and fast.fixed_num_tokens is None
    x = data[1][:4]
    np.testing.assert_array_equal(beast.token_lengths(beast(x)), [24] * 4)
    np.testing.assert_array_equal(binning.token_lengths(binning(x)), [60] * 4)
    assert list(fast.token_lengths(fast(x))) == [len(t) for t in fast.encode(x)]


def test_load_tokenizer_dispatches_on_the_class_tag(tmp_path, fast, binning, data):
    for tok in (fast, binning, BeastTokenizer(3, 20, 8).fit(data[0])):
        tok.save_pretrained(tmp_path / type(tok).__name__)
        loaded = load_tokenizer(tmp_path / type(tok).__name__)
        assert type(loaded) is type(tok)
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "tokenizer_config.json").write_text(json.dumps({"tokenizer_class": "Nope"}))
    with pytest.raises(ValueError, match="tokenizer_class"):
        load_tokenizer(tmp_path / "x")


# ---------------------------------------------------------------- binning
def test_binning_round_trip_is_within_half_a_bin(binning, data):
    x = data[1]
    y = binning.normalizer.normalize(x)
    inside = np.abs(y) <= 1
    err = np.abs(binning.normalizer.normalize(binning.decode(binning.encode(x))) - y)
    assert err[inside].max() <= 1 / 256 + 1e-12  # half of a 2/256 bin
    assert (err[~inside] > 1 / 256).all()  # out of range: clipped to the end bins, as OpenVLA


def test_binning_layout_and_single_step():
    tok = BinningTokenizer(2, seq_len=1, normalize=False)
    tokens = tok.encode(np.array([[-1.0, 1.0]]))
    np.testing.assert_array_equal(tokens, [0, 255])
    np.testing.assert_allclose(tok.decode(tokens), [[-1 + 1 / 256, 1 - 1 / 256]])
    chunk = BinningTokenizer(2, seq_len=3, normalize=False)
    x = np.array([[-1.0, 0.0], [0.5, 0.9], [0.0, -0.5]])
    np.testing.assert_array_equal(chunk.encode(x).reshape(3, 2), tok.encode(x[:, None]))  # token t * D + d


def test_binning_torch(binning, data):
    x = torch.tensor(data[1][:5], dtype=torch.float32)
    tokens = binning.encode(x)
    assert tokens.dtype == torch.int64
    np.testing.assert_array_equal(tokens.numpy(), binning.encode(data[1][:5].astype(np.float32)))
    assert binning.decode(tokens).dtype == torch.float32


def test_binning_save_load_and_errors(tmp_path, binning, data):
    binning.save_pretrained(tmp_path)
    loaded = BinningTokenizer.from_pretrained(tmp_path)
    np.testing.assert_array_equal(loaded.encode(data[1]), binning.encode(data[1]))
    with pytest.raises(NotFittedError):
        BinningTokenizer(3, 20).encode(data[1])
    with pytest.raises(ValueError, match=r"`tokens` expected ints in \[0, 256\)"):
        binning.decode(np.full(60, 256))
    with pytest.raises(TypeError, match="integer"):
        binning.decode(np.zeros(60))
    with pytest.raises(ValueError, match=r"expected shape \(\.\.\., 20, 3\)"):
        binning.encode(np.zeros((20, 4)))
    with pytest.raises(ValueError, match="vocab_size"):
        BinningTokenizer(3, 20, vocab_size=1)


# ---------------------------------------------------------------- FAST
def test_fast_round_trip_and_compression(fast, data):
    x = data[1]
    tokens = fast.encode(x)
    assert isinstance(tokens, list) and all(t.ndim == 1 and t.dtype == np.int64 for t in tokens)
    lengths = fast.token_lengths(tokens)
    assert lengths.mean() < 60 / 1.5  # compresses against T * D = 60 coefficients
    assert _nmse(fast, fast.decode(tokens), x) < 1e-3
    single = fast.encode(x[0])
    np.testing.assert_array_equal(single, tokens[0])
    assert fast.decode(single).shape == (20, 3)


def test_fast_matches_the_published_algorithm(fast, data):
    """DCT-II (ortho) per DoF, times scale, rounded, frequency-major: checked by hand here."""
    from scipy.fft import dct

    x = data[1][:3]
    y = fast.normalizer.normalize(x)
    expected = np.rint(dct(y, type=2, norm="ortho", axis=1) * 10).astype(int)  # (B, T, D)
    for row, tokens in zip(expected, fast.encode(x), strict=True):
        symbols = np.concatenate(
            [fast._symbol_flat[fast._symbol_start[i] :][: fast._symbol_lengths[i]] for i in tokens]
        )
        np.testing.assert_array_equal(symbols, row.reshape(-1))  # k = 0 of every DoF first


def test_every_in_range_encoding_decodes(fast):
    """Even rare symbols decode: the whole fitted alphabet is in the vocabulary."""
    low, high = fast.coefficient_range
    rng = np.random.default_rng(0)
    coeffs = rng.integers(low, high + 1, size=(200, 60))
    from beast.baselines.fast import _to_strings

    ids = [np.asarray(e.ids) for e in fast._bpe.encode_batch(_to_strings(coeffs - low))]
    out, valid = fast.decode(ids, on_error="mask")
    assert valid.all() and np.isfinite(out).all()


def test_out_of_range_coefficients_are_clipped_and_reported(fast, data):
    tokens, clipped = fast.encode(data[1][:50] * 4, return_clipped=True)
    assert clipped.sum() > 0
    out, valid = fast.decode(tokens, on_error="mask")
    assert valid.all() and np.isfinite(out).all()
    _, clean = fast.encode(data[1][:50], return_clipped=True)
    assert clean.sum() == 0


def test_fast_decode_policy_on_bad_sequences(fast, data):
    tokens = fast.encode(data[1][:6])
    broken = [t.copy() for t in tokens]
    broken[1] = broken[1][:-1]  # too few coefficients
    broken[4] = np.append(broken[4], 7)  # too many
    broken[5][0] = fast.vocab_size + 3  # id outside the vocabulary
    with pytest.raises(ValueError, match=r"3 of 6 rows invalid \(row 1: .*; row 4: .*; row 5: id outside"):
        fast.decode(broken)
    out, valid = fast.decode(broken, on_error="mask")
    np.testing.assert_array_equal(valid, [True, False, True, True, False, False])
    assert np.isnan(out[~valid]).all() and np.isfinite(out[valid]).all()
    np.testing.assert_allclose(out[valid], fast.decode([tokens[i] for i in (0, 2, 3)]))
    single, ok = fast.decode(broken[1], on_error="mask")
    assert not ok and np.isnan(single).all()
    with pytest.raises(ValueError, match="on_error"):
        fast.decode(tokens, on_error="zeros")


@given(seed=st.integers(0, 2**16))
def test_fast_random_sequences_never_give_silent_garbage(fast, seed):
    rng = np.random.default_rng(seed)
    seqs = [rng.integers(0, fast.vocab_size, rng.integers(1, 80)) for _ in range(8)]
    out, valid = fast.decode(seqs, on_error="mask")
    assert np.isnan(out[~valid]).all()
    # Valid rows stay within the range the fitted alphabet can express.
    low, high = fast.coefficient_range
    bound = np.sqrt(60) * max(abs(low), abs(high)) / 10  # |idct| <= sqrt(T D) max|coef| / scale
    assert (np.abs(fast.normalizer.normalize(out[valid])) <= bound + 1e-9).all()


def test_fast_padded_ids_and_torch(fast, data):
    tokens = fast.encode(data[1][:5])
    ids, lengths = FastTokenizer.pad(tokens)
    np.testing.assert_allclose(fast.decode(ids, lengths=lengths), fast.decode(tokens))
    t_tokens = fast.encode(torch.tensor(data[1][:5]))
    assert all(isinstance(t, torch.Tensor) for t in t_tokens)
    out = fast.decode(t_tokens, dtype=torch.float64)
    assert isinstance(out, torch.Tensor)
    np.testing.assert_allclose(out.numpy(), fast.decode(tokens))
    with pytest.raises(ValueError, match="lengths"):
        fast.decode(ids, lengths=lengths[:2])


def test_fast_save_load(tmp_path, fast, data):
    fast.save_pretrained(tmp_path)
    assert (tmp_path / "bpe_tokenizer.json").is_file()
    loaded = FastTokenizer.from_pretrained(tmp_path)
    x = data[1][:100]
    for a, b in zip(loaded.encode(x), fast.encode(x), strict=True):
        np.testing.assert_array_equal(a, b)
    assert loaded.vocab_size == fast.vocab_size
    (tmp_path / "bpe_tokenizer.json").write_text("{broken")
    with pytest.raises(ValueError, match="missing or corrupt"):
        FastTokenizer.from_pretrained(tmp_path)


def test_fast_bad_input(fast, data):
    with pytest.raises(NotFittedError):
        FastTokenizer(3, 20).encode(data[1])
    x = data[1][:2].copy()
    x[0, 3, 1] = np.inf
    with pytest.raises(ValueError, match=r"1 NaN or inf \(first at index \(0, 3, 1\)\)"):
        fast.encode(x)
    with pytest.raises(TypeError, match="integer"):
        fast.decode([np.zeros(5)])
    with pytest.raises(ValueError, match="vocab_size` expected >= "):
        FastTokenizer(3, 20, vocab_size=20).fit(data[0])
    with pytest.raises(ValueError, match="scale"):
        FastTokenizer(3, 20, scale=0)


def test_fast_decode_is_the_same_for_small_and_large_batches(fast, data):
    """Small batches use a matmul for the inverse DCT, large ones scipy's FFT: the same to rounding."""
    tokens = fast.encode(data[1][:40])
    together = fast.decode(tokens)  # 40 chunks: the FFT path
    alone = np.stack([fast.decode(t) for t in tokens])  # one at a time: the matmul path
    np.testing.assert_allclose(alone, together, rtol=0, atol=1e-12)
