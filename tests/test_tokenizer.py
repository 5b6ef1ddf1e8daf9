"""BeastTokenizer: shapes, dtypes, round trip, continuity, derivatives, persistence, errors."""

import json

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from beast import BeastConfig, BeastTokenizer, NotFittedError
from beast.bspline import design_matrix


def _normalized_error(tok, actions, decoded):
    return tok.normalizer.normalize(decoded) - tok.normalizer.normalize(actions)


# ---------------------------------------------------------------- shapes and types
@pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
def test_shapes_for_any_leading_batch(tokenizer, chunks, batch):
    x = chunks[: int(np.prod(batch, dtype=int))].reshape(*batch, 20, 4)
    tokens = tokenizer.encode(x)
    assert tokens.shape == (*batch, tokenizer.num_tokens) == (*batch, 32)
    assert tokens.dtype == np.int64
    assert tokenizer.decode(tokens).shape == (*batch, 20, 4)
    assert tokenizer.decode(tokens, times=np.linspace(0, 1, 7)).shape == (*batch, 7, 4)
    ctrl = tokenizer.encode_continuous(x)
    assert ctrl.shape == (*batch, 8, 4)
    assert tokenizer.decode_continuous(ctrl).shape == (*batch, 20, 4)
    np.testing.assert_array_equal(tokenizer(x), tokens)


def test_token_layout_is_interleaved(tokenizer, chunks):
    tokens = tokenizer.encode(chunks[:3])
    ctrl = tokenizer.encode_continuous(chunks[:3])
    low, high = tokenizer.control_bounds
    k, d = 5, 2
    expected = np.rint((ctrl[:, k, d] - low[k, d]) / (high[k, d] - low[k, d]) * 255)
    np.testing.assert_array_equal(tokens[:, k * 4 + d], expected)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_numpy_dtypes(tokenizer, chunks, dtype):
    x = chunks[:4].astype(dtype)
    assert tokenizer.encode_continuous(x).dtype == dtype
    assert tokenizer.decode_continuous(tokenizer.encode_continuous(x)).dtype == dtype
    assert tokenizer.decode(tokenizer.encode(x)).dtype == np.float64
    assert tokenizer.decode(tokenizer.encode(x), dtype=np.float32).dtype == np.float32


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_torch_in_torch_out(tokenizer, chunks, dtype):
    x = torch.tensor(chunks[:6], dtype=dtype)
    tokens = tokenizer.encode(x)
    assert isinstance(tokens, torch.Tensor) and tokens.dtype == torch.int64 and tokens.device == x.device
    ctrl = tokenizer.encode_continuous(x, init_action=x[:, 0])
    assert ctrl.dtype == dtype
    out = tokenizer.decode_continuous(ctrl, init_action=x[:, 0])
    assert isinstance(out, torch.Tensor) and out.dtype == dtype
    assert tokenizer.decode(tokens).dtype == torch.get_default_dtype()
    assert tokenizer.decode(tokens, dtype=torch.float64).dtype == torch.float64


def test_torch_and_numpy_agree(tokenizer, chunks):
    x = chunks[:50]
    np.testing.assert_array_equal(tokenizer.encode(torch.from_numpy(x)).numpy(), tokenizer.encode(x))
    tokens = tokenizer.encode(x)
    np.testing.assert_allclose(
        tokenizer.decode(torch.from_numpy(tokens), dtype=torch.float64).numpy(), tokenizer.decode(tokens), atol=1e-12
    )


def test_small_cpu_tensor_calls_match_the_torch_operations(tokenizer, chunks, monkeypatch):
    """Small CPU calls run on NumPy views: same types, the torch path's values up to float rounding."""
    from beast import _arrays

    x = torch.tensor(chunks[:3], dtype=torch.float32)
    tokens = tokenizer.encode(x)
    ctrl = tokenizer.encode_continuous(x, init_action=x[:, 0])
    decoded = tokenizer.decode(tokens.to(torch.int32), init_action=x[:, 0])
    again = tokenizer.decode_continuous(ctrl, init_action=x[:, 0], times=np.linspace(0, 1, 5))
    x64 = x.double()
    exact = (
        tokenizer.encode_continuous(x64, init_action=x64[:, 0]),
        tokenizer.decode(tokens, init_action=x64[:, 0]),
        tokenizer.decode_continuous(ctrl.double(), init_action=x64[:, 0], times=np.linspace(0, 1, 5)),
    )
    monkeypatch.setattr(_arrays, "SMALL_CALL", 0)  # everything through torch's own operations
    np.testing.assert_array_equal(tokens.numpy(), tokenizer.encode(x).numpy())
    larges = (
        tokenizer.encode_continuous(x, init_action=x[:, 0]),
        tokenizer.decode(tokens.to(torch.int32), init_action=x[:, 0]),
        tokenizer.decode_continuous(ctrl, init_action=x[:, 0], times=np.linspace(0, 1, 5)),
    )
    for small, large, reference in zip((ctrl, decoded, again), larges, exact, strict=True):
        assert isinstance(small, torch.Tensor) and small.dtype == large.dtype == torch.float32
        assert small.shape == large.shape == reference.shape
        # Both are float32 solutions of the float64 one; how far torch's BLAS kernels round depends on
        # the CPU (up to 5.8e-6 measured on an AMD EPYC with MKL's AVX2 path), so each is held to it.
        tol = 2e-5 * max(1.0, float(reference.abs().max()))
        np.testing.assert_allclose(small.numpy(), reference.numpy(), rtol=0, atol=tol)
        np.testing.assert_allclose(large.numpy(), reference.numpy(), rtol=0, atol=tol)
    # tensors in autograd stay in torch, and gradients flow
    y = x.clone().requires_grad_()
    tokenizer.encode_continuous(y).sum().backward()
    assert y.grad is not None and torch.isfinite(y.grad).all()


def test_small_cpu_tensor_calls_keep_the_torch_errors(tokenizer, chunks):
    with pytest.raises(TypeError, match="`actions` expected a floating-point tensor"):
        tokenizer.encode(torch.zeros(20, 4, dtype=torch.int64))
    with pytest.raises(TypeError, match="`tokens` expected an integer tensor"):
        tokenizer.decode(torch.zeros(32))
    with pytest.raises(TypeError, match="float32 or float64"):
        tokenizer.encode(torch.zeros(20, 4, dtype=torch.float16))
    with pytest.raises(ValueError, match="`init_action` expected shape"):
        tokenizer.decode(torch.zeros(32, dtype=torch.int64), init_action=torch.zeros(3))


def test_lists_are_accepted(tokenizer, chunks):
    tokens = tokenizer.encode(chunks[0].tolist())
    np.testing.assert_array_equal(tokens, tokenizer.encode(chunks[0]))
    assert isinstance(tokenizer.decode(tokens.tolist()), np.ndarray)


# ---------------------------------------------------------------- math
def test_degree_zero_with_n_equal_t_is_action_chunking():
    """Paper Remark 1: continuous tokens of a degree-0 spline with N = T are the actions."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (10, 12, 3))
    tok = BeastTokenizer(3, 12, 12, degree=0, ridge=0.0, normalize=False)
    np.testing.assert_array_equal(tok.encode_continuous(x), x)
    np.testing.assert_array_equal(tok.decode_continuous(x), x)
    default_ridge = BeastTokenizer(3, 12, 12, degree=0, normalize=False)
    np.testing.assert_allclose(default_ridge.encode_continuous(x), x, rtol=2e-6)


@given(
    degree=st.integers(0, 5),
    extra=st.integers(0, 8),
    seed=st.integers(0, 2**16),
    vocab=st.sampled_from([16, 256, 1024]),
)
def test_round_trip_error_is_within_half_a_bin_for_representable_chunks(degree, extra, seed, vocab):
    """A spline of the tokenizer's own space decodes to within half a bin (partition of unity)."""
    num_basis, T = degree + 1 + extra, 30
    rng = np.random.default_rng(seed)
    ctrl = rng.uniform(-1, 1, (64, num_basis, 2))
    x = design_matrix(np.arange(1, T + 1) / T, num_basis, degree) @ ctrl  # (64, T, 2)
    tok = BeastTokenizer(2, T, num_basis, degree=degree, vocab_size=vocab, ridge=0.0).fit(x)
    low, high = tok.control_bounds
    half_bin = ((high - low) / (vocab - 1)).max() / 2
    err = _normalized_error(tok, x, tok.decode(tok.encode(x)))
    assert np.abs(err).max() <= half_bin + 1e-9
    cont = _normalized_error(tok, x, tok.decode_continuous(tok.encode_continuous(x)))
    assert np.abs(cont).max() < 1e-7


def test_reconstruction_on_smooth_data_is_accurate(tokenizer, chunks):
    err = _normalized_error(tokenizer, chunks, tokenizer.decode(tokenizer.encode(chunks)))
    assert np.mean(err[..., :3] ** 2) < 1e-4
    np.testing.assert_array_equal(err[..., 3], 0)  # binary gripper: exact


def test_times_and_resampling(tokenizer, chunks):
    np.testing.assert_allclose(tokenizer.times, np.arange(1, 21) / 20)
    tokens = tokenizer.encode(chunks[:3])
    np.testing.assert_array_equal(tokenizer.decode(tokens), tokenizer.decode(tokens, times=tokenizer.times))
    fine = tokenizer.decode(tokens, times=np.arange(1, 201) / 200)  # 10x the rate
    np.testing.assert_allclose(fine[:, 9::10], tokenizer.decode(tokens), atol=1e-12)


@given(seed=st.integers(0, 2**16), derivative=st.integers(1, 3))
def test_derivatives_match_finite_differences(tokenizer, chunks, seed, derivative):
    rng = np.random.default_rng(seed)
    tokens = tokenizer.encode(chunks[rng.integers(0, len(chunks), 2)])
    duration = 0.4
    h = 1e-3
    u = rng.uniform(0.1, 0.9, 20)
    # Central differences straddling a knot see the jump of the next-higher derivative.
    u = u[np.min(np.abs(u[:, None] - tokenizer.knots[None]), axis=1) > 2 * h][:5]

    def f(times, r):
        return tokenizer.decode(tokens, times=times, derivative=r, duration=duration)[..., :3]

    fd = (f(u + h, derivative - 1) - f(u - h, derivative - 1)) / (2 * h * duration)
    np.testing.assert_allclose(f(u, derivative), fd, rtol=1e-3, atol=1e-3 * np.abs(fd).max())
    gripper = tokenizer.decode(tokens, times=u, derivative=derivative, duration=duration)[..., 3]
    np.testing.assert_array_equal(gripper, 0)  # piecewise constant


# ---------------------------------------------------------------- continuity
@given(seed=st.integers(0, 2**16))
def test_continuity_is_exact_at_u0(tokenizer, chunks, seed):
    rng = np.random.default_rng(seed)
    x = chunks[rng.integers(0, len(chunks), 4)]
    init = x[:, 0] + rng.normal(0, 0.05, (4, 4))
    tokens = tokenizer.encode(x, init)
    start = tokenizer.decode(tokens, init, times=[0.0])[:, 0]
    np.testing.assert_array_equal(start[:, :3], init[:, :3])
    # Any model output, not only clean encodings, starts at init_action.
    random_tokens = rng.integers(0, 256, (4, tokenizer.num_tokens))
    np.testing.assert_array_equal(tokenizer.decode(random_tokens, init, times=[0.0])[:, 0, :3], init[:, :3])
    # Torch too, on float32.
    t_init = torch.tensor(init, dtype=torch.float32)
    t_start = tokenizer.decode(torch.from_numpy(tokens), t_init, times=[0.0], dtype=torch.float32)
    torch.testing.assert_close(t_start[:, 0, :3], t_init[:, :3], rtol=0, atol=0)


def test_init_action_constrains_only_joint_dims(tokenizer, chunks):
    x = chunks[:8]
    init = x[:, 0].copy()
    init[:, 3] = -init[:, 3]  # opposite gripper state: must not leak into the gripper
    with_init = tokenizer.decode(tokenizer.encode(x, init), init)
    np.testing.assert_array_equal(with_init[..., 3], tokenizer.decode(tokenizer.encode(x))[..., 3])
    err = _normalized_error(tokenizer, x, with_init)
    assert np.mean(err[..., :3] ** 2) < 1e-3


def test_init_action_broadcasts_a_single_vector(tokenizer, chunks):
    init = chunks[0, 0]
    a = tokenizer.encode(chunks[:3], init)
    b = tokenizer.encode(chunks[:3], np.broadcast_to(init, (3, 4)))
    np.testing.assert_array_equal(a, b)


def test_init_velocity_gives_c1_continuity(tokenizer, chunks):
    x = chunks[:5]
    init, vel, duration = x[:, 0], np.full((5, 4), 0.7), 0.4
    ctrl = tokenizer.encode_continuous(x, init, init_velocity=vel, duration=duration)
    v0 = tokenizer.decode_continuous(ctrl, init, init_velocity=vel, times=[0.0], derivative=1, duration=duration)
    np.testing.assert_allclose(v0[:, 0, :3], vel[:, :3], rtol=1e-10)
    tokens = tokenizer.encode(x, init, init_velocity=vel, duration=duration)
    v0 = tokenizer.decode(tokens, init, init_velocity=vel, times=[0.0], derivative=1, duration=duration)
    np.testing.assert_allclose(v0[:, 0, :3], vel[:, :3], rtol=1e-10)


# ---------------------------------------------------------------- continuing committed actions (real-time chunking)
@given(seed=st.integers(0, 2**16), step=st.integers(1, 19), velocity=st.booleans())
def test_a_chunk_continues_committed_actions_at_any_step_to_float_precision(tokenizer, chunks, seed, step, velocity):
    """C0 (and C1) at u = step / T for any model output, tokens or control points, NumPy and torch."""
    rng = np.random.default_rng(seed)
    tokens = rng.integers(0, 256, (3, tokenizer.num_tokens))
    pos = chunks[rng.integers(0, len(chunks), 3), step] + rng.normal(0, 0.1, (3, 4))
    vel = rng.normal(0, 2.0, (3, 4)) if velocity else None
    kw = {"init_velocity": vel, "init_step": step, "duration": 0.4}
    u = [step / 20]
    np.testing.assert_allclose(tokenizer.decode(tokens, pos, times=u, **kw)[:, 0, :3], pos[:, :3], rtol=0, atol=1e-12)
    if velocity:
        v = tokenizer.decode(tokens, pos, times=u, derivative=1, **kw)[:, 0, :3]
        np.testing.assert_allclose(v, vel[:, :3], rtol=0, atol=1e-10)
    # on an already decoded chunk: the same result; one chunk (T, D) as well as a batch; torch on its dtype
    decoded = tokenizer.decode(tokens)
    np.testing.assert_allclose(tokenizer.continue_actions(decoded, pos, **kw), tokenizer.decode(tokens, pos, **kw),
                               rtol=0, atol=1e-9)  # fmt: skip
    single = tokenizer.continue_actions(decoded[0], pos[0], **{**kw, "init_velocity": None if vel is None else vel[0]})
    np.testing.assert_allclose(single, tokenizer.continue_actions(decoded, pos, **kw)[0], rtol=0, atol=1e-12)
    t = tokenizer.continue_actions(torch.tensor(decoded, dtype=torch.float32), torch.tensor(pos, dtype=torch.float32),
                                   **{**kw, "init_velocity": None if vel is None else torch.tensor(vel)})  # fmt: skip
    assert t.dtype == torch.float32
    torch.testing.assert_close(t[:, step - 1, :3], torch.tensor(pos[:, :3], dtype=torch.float32), rtol=0, atol=1e-4)
    # the gripper is not a spline: untouched
    np.testing.assert_array_equal(tokenizer.decode(tokens, pos, **kw)[..., 3], decoded[..., 3])


def test_the_correction_is_the_least_change_to_the_control_points(tokenizer, chunks):
    """The change lies in the constraints' row space (orthogonal to scipy's null space): no smaller change exists."""
    from scipy.linalg import null_space

    x, step, duration = chunks[:6], 7, 0.4
    ctrl = tokenizer.encode_continuous(x)
    pos, vel = x[:, step - 1] + 0.2, np.full((6, 4), -1.5)
    before = tokenizer.normalizer.unnormalize(ctrl)
    corrected = tokenizer.continue_actions(tokenizer.decode_continuous(ctrl), pos, init_velocity=vel, init_step=step,
                                           duration=duration)  # fmt: skip
    after = np.linalg.pinv(design_matrix(tokenizer.times, 8, 4)) @ corrected
    u = np.array([step / 20])
    A = np.stack([design_matrix(u, 8, 4)[0], design_matrix(u, 8, 4, derivative=1)[0]])
    change = (after - before)[..., :3]  # (B, N, J)
    assert np.abs(np.einsum("nk,bnj->bkj", null_space(A), change)).max() < 1e-9
    np.testing.assert_allclose(np.einsum("kn,bnj->bkj", A, after[..., :3]),
                               np.stack([pos[:, :3], vel[:, :3] * duration], 1), atol=1e-10)  # fmt: skip


def test_continuing_checks_its_arguments(tokenizer, chunks):
    decoded = tokenizer.decode(tokenizer.encode(chunks[:2]))
    with pytest.raises(ValueError, match=r"`init_step` expected an int in \[0, seq_len = 20\), got 20"):
        tokenizer.continue_actions(decoded, chunks[:2, 0], init_step=20)
    with pytest.raises(ValueError, match="`init_step` needs `init_action`"):
        tokenizer.decode(tokenizer.encode(chunks[:2]), init_step=3)
    with pytest.raises(ValueError, match="`duration`"):
        tokenizer.continue_actions(decoded, chunks[:2, 0], init_velocity=np.zeros(4), init_step=3)
    with pytest.raises(ValueError, match=r"`actions` expected shape"):
        tokenizer.continue_actions(decoded[:, :10], chunks[:2, 0], init_step=3)


# ---------------------------------------------------------------- gripper encodings
def test_switch_encoding_is_exact_for_binary_signals():
    T, N = 40, 4
    g = np.ones((6, T, 1))
    g[1, 10:] = -1
    g[2, :25] = -1
    g[3, 5:15] = -1
    g[3, 30:] = -1  # three switches: N - 1 = 3 fit
    g[4] = -1
    g[5, 39:] = -1  # switch before the last step
    tok = BeastTokenizer(1, T, N, degree=3, gripper_dims=(0,)).fit(g)
    np.testing.assert_array_equal(tok.decode(tok.encode(g)), g)
    np.testing.assert_array_equal(tok.decode_continuous(tok.encode_continuous(g)), g)
    # Resampled at 4x, the switch stays between the same two steps.
    fine = tok.decode(tok.encode(g[1]), times=np.arange(1, 4 * T + 1) / (4 * T))
    assert (fine[:38, 0] == 1).all() and (fine[42:, 0] == -1).all()


def test_segments_encoding_is_the_official_degree_zero_basis():
    g = np.where(np.arange(20) < 7, 1.0, -1.0)[None, :, None]
    tok = BeastTokenizer(1, 20, 4, degree=3, gripper_dims=(0,), gripper_encoding="segments", ridge=0.0).fit(g)
    ctrl = tok.encode_continuous(g)
    np.testing.assert_allclose(ctrl[0, :, 0], [1.0, -0.2, -1.0, -1.0])  # steps 6, 7 of 6..10 are open


def test_negative_gripper_index_is_normalized():
    assert BeastTokenizer(7, 10, 5, gripper_dims=(-1,)).gripper_dims == (6,)


# ---------------------------------------------------------------- fitting and persistence
def test_fit_on_consecutive_actions(chunks):
    trajectory = chunks.reshape(-1, 4)[:2000]
    tok = BeastTokenizer(4, 20, 8, gripper_dims=(3,)).fit(trajectory)
    assert tok.is_fitted
    window = trajectory[100:120]
    err = _normalized_error(tok, window, tok.decode(tok.encode(window)))
    assert np.mean(err[:, :3] ** 2) < 1e-3


def test_quantile_normalization(chunks):
    tok = BeastTokenizer(4, 20, 8, gripper_dims=(3,)).fit(chunks)
    flat = chunks.reshape(-1, 4)
    np.testing.assert_allclose(tok.normalizer.low[:3], np.quantile(flat[:, :3], 0.01, axis=0))
    np.testing.assert_allclose(tok.normalizer.high[:3], np.quantile(flat[:, :3], 0.99, axis=0))
    assert (tok.normalizer.low[3], tok.normalizer.high[3]) == (-1.0, 1.0)  # gripper: min, max


def test_unit_bounds_option(chunks):
    tok = BeastTokenizer(4, 20, 8, bounds="unit").fit(chunks)
    low, high = tok.control_bounds
    np.testing.assert_array_equal(low, -1)
    np.testing.assert_array_equal(high, 1)


def test_save_and_load_round_trip(tmp_path, tokenizer, chunks):
    path = tokenizer.save_pretrained(tmp_path / "tok")
    text = path.read_text()
    data = json.loads(text)
    assert text.endswith("\n") and data["tokenizer_class"] == "BeastTokenizer" and data["format_version"] == 1
    assert list(data) == sorted(data)
    loaded = BeastTokenizer.from_pretrained(tmp_path / "tok")
    assert loaded.config == tokenizer.config
    np.testing.assert_array_equal(loaded.encode(chunks), tokenizer.encode(chunks))
    np.testing.assert_array_equal(loaded.decode(tokenizer.encode(chunks)), tokenizer.decode(tokenizer.encode(chunks)))
    assert BeastTokenizer.from_pretrained(path).is_fitted
    assert not list((tmp_path / "tok").glob("*.tmp"))


def test_config_dict_round_trip():
    cfg = BeastConfig(7, 50, 10, gripper_dims=(6,), bounds="unit")
    assert BeastConfig.from_dict(cfg.to_dict()) == cfg
    assert BeastConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


def test_from_pretrained_overrides(tmp_path, tokenizer):
    tokenizer.save_pretrained(tmp_path)
    assert BeastTokenizer.from_pretrained(tmp_path, ridge=1e-3).config.ridge == 1e-3
    with pytest.raises(ValueError, match="refit"):
        BeastTokenizer.from_pretrained(tmp_path, num_basis=6)


def test_unfitted_save_load(tmp_path):
    tok = BeastTokenizer(3, 10, 5)
    tok.save_pretrained(tmp_path)
    loaded = BeastTokenizer.from_pretrained(tmp_path)
    assert not loaded.is_fitted


def test_normalize_false_needs_no_fit():
    x = np.sin(np.linspace(0, 3, 10))[None, :, None] * 0.5
    tok = BeastTokenizer(1, 10, 5, normalize=False)
    assert not tok.is_fitted
    err = tok.decode(tok.encode(x)) - x
    assert np.abs(err).max() < 0.01


# ---------------------------------------------------------------- VLM ids
def test_vlm_ids_round_trip(tokenizer, chunks):
    tokens = tokenizer.encode(chunks[:4])
    ids = tokenizer.to_vlm_ids(tokens, 51289)
    assert ids.min() >= 51289 - 256 and ids.max() < 51289
    np.testing.assert_array_equal(tokenizer.from_vlm_ids(ids, 51289), tokens)
    t_ids = tokenizer.to_vlm_ids(torch.from_numpy(tokens), 51289, offset=1000)
    assert int(t_ids.min()) >= 1000
    torch.testing.assert_close(tokenizer.from_vlm_ids(t_ids, 51289, offset=1000), torch.from_numpy(tokens))
    with pytest.raises(ValueError, match=r"action ids in \[51033, 51289\)"):
        tokenizer.from_vlm_ids(ids - 300, 51289)
    with pytest.raises(ValueError, match="vlm_vocab_size"):
        tokenizer.to_vlm_ids(tokens, 100)


# ---------------------------------------------------------------- model output always decodes
@given(data=st.data())
def test_every_valid_token_sequence_decodes(tokenizer, data):
    tokens = np.array(data.draw(st.lists(st.integers(0, 255), min_size=32, max_size=32)))
    out = tokenizer.decode(tokens)
    assert out.shape == (20, 4) and np.isfinite(out).all()
    grip = out[:, 3]
    assert set(np.unique(grip)) <= {-1.0, 1.0}


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(num_basis=3, degree=4), "num_basis` expected >= degree"),
        (dict(num_basis=60), "num_basis` expected <= seq_len"),
        (dict(vocab_size=1), "vocab_size` expected an int >= 2"),
        (dict(ridge=-1.0), "ridge"),
        (dict(gripper_dims=(7,)), r"gripper_dims` expected indices in \[-7, 7\)"),
        (dict(gripper_dims=(1, 1)), "distinct"),
        (dict(bounds="minmax"), "bounds"),
        (dict(gripper_encoding="x"), "gripper_encoding"),
        (dict(low_quantile=0.9, high_quantile=0.1), "quantile"),
    ],
)
def test_impossible_configurations(kwargs, match):
    args = dict(action_dim=7, seq_len=50, num_basis=10) | kwargs
    with pytest.raises(ValueError, match=match):
        BeastTokenizer(**args)


def test_type_errors_in_config():
    with pytest.raises(TypeError, match="num_basis"):
        BeastTokenizer(7, 50, 10.0)
    with pytest.raises(TypeError, match="colour"):
        BeastTokenizer(7, 50, 10, colour="red")
    with pytest.raises(ValueError, match="unknown keys"):
        BeastConfig.from_dict({"action_dim": 7, "seq_len": 50, "num_basis": 10, "colour": "red"})


def test_nan_and_inf_are_reported_with_count_and_place(tokenizer, chunks):
    x = chunks[:3].copy()
    x[1, 4, 2] = np.nan
    x[2, 0, 0] = np.inf
    with pytest.raises(ValueError, match=r"2 NaN or inf \(first at index \(1, 4, 2\)\)"):
        tokenizer.encode(x)
    with pytest.raises(ValueError, match="NaN"):
        tokenizer.encode(torch.from_numpy(x))
    with pytest.raises(ValueError, match="NaN"):
        BeastTokenizer(4, 20, 8).fit(x)
    with pytest.raises(ValueError, match="`init_action` expected finite"):
        tokenizer.encode(chunks[:3], np.full(4, np.nan))


def test_wrong_shapes(tokenizer, chunks):
    with pytest.raises(ValueError, match=r"`actions` expected shape \(\.\.\., 20, 4\).*got \(3, 20, 5\)"):
        tokenizer.encode(np.zeros((3, 20, 5)))
    with pytest.raises(ValueError, match=r"got \(3, 19, 4\)"):
        tokenizer.encode(np.zeros((3, 19, 4)))
    with pytest.raises(ValueError, match=r"`init_action` expected shape \(3, 4\) or \(4,\), got \(3, 3\)"):
        tokenizer.encode(chunks[:3], np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"`tokens` expected shape \(\.\.\., 32\)"):
        tokenizer.decode(np.zeros((2, 31), dtype=int))
    with pytest.raises(ValueError, match="`control_points` expected shape"):
        tokenizer.decode_continuous(np.zeros((2, 7, 4)))
    with pytest.raises(ValueError, match=r"`actions` expected shape \(B, 20, 4\) with B >= 1, or \(S, 4\)"):
        BeastTokenizer(4, 20, 8).fit(np.zeros((5, 3)))


def test_bad_tokens(tokenizer):
    with pytest.raises(ValueError, match=r"`tokens` expected ints in \[0, 256\), got min -3, max 300 \(batch row 1\)"):
        tokenizer.decode(np.array([[0] * 32, [-3] + [300] + [0] * 30]))
    with pytest.raises(TypeError, match="integer"):
        tokenizer.decode(np.zeros(32))
    with pytest.raises(TypeError, match="integer"):
        tokenizer.decode(torch.zeros(32))


def test_bad_times_derivative_and_duration(tokenizer):
    tokens = np.zeros(32, dtype=int)
    with pytest.raises(ValueError, match=r"`times` expected finite values in \[0, 1\]"):
        tokenizer.decode(tokens, times=[0.5, 1.2])
    with pytest.raises(ValueError, match="duration"):
        tokenizer.decode(tokens, derivative=1)
    with pytest.raises(ValueError, match="derivative"):
        tokenizer.decode(tokens, derivative=-1, duration=1.0)
    with pytest.raises(ValueError, match="init_velocity` needs `init_action"):
        tokenizer.decode(tokens, init_velocity=np.zeros(4), duration=1.0)
    with pytest.raises(ValueError, match="degree >= 1"):
        BeastTokenizer(2, 10, 5, degree=0, normalize=False).encode(
            np.zeros((10, 2)), np.zeros(2), init_velocity=np.zeros(2), duration=1.0
        )


def test_unfitted_tokenizer_refuses(chunks):
    tok = BeastTokenizer(4, 20, 8)
    with pytest.raises(NotFittedError, match=r"call fit\(\) first"):
        tok.encode(chunks[0])
    with pytest.raises(NotFittedError):
        tok.decode(np.zeros(32, dtype=int))
    assert issubclass(NotFittedError, ValueError)


def test_non_numeric_input(tokenizer):
    with pytest.raises(TypeError, match="`actions` expected an array of numbers"):
        tokenizer.encode(np.array([["a"] * 4] * 20))
    with pytest.raises(TypeError, match="floating-point tensor"):
        tokenizer.encode(torch.zeros(20, 4, dtype=torch.int64))


def test_from_pretrained_missing_or_corrupt(tmp_path, tokenizer):
    with pytest.raises(ValueError, match="not found"):
        BeastTokenizer.from_pretrained(tmp_path / "nothing")
    (tmp_path / "tokenizer_config.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        BeastTokenizer.from_pretrained(tmp_path)
    data = tokenizer.to_dict()
    data["fitted"]["control_low"] = [[0.0]]
    (tmp_path / "tokenizer_config.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="fitted statistics expected"):
        BeastTokenizer.from_pretrained(tmp_path)
    (tmp_path / "tokenizer_config.json").write_text(json.dumps({"tokenizer_class": "FastTokenizer"}))
    with pytest.raises(ValueError, match="tokenizer_class"):
        BeastTokenizer.from_pretrained(tmp_path)
    del data["config"]
    data["fitted"] = None
    (tmp_path / "tokenizer_config.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="missing the key 'config'"):
        BeastTokenizer.from_pretrained(tmp_path)
