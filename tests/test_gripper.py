"""The switch codec of binary grippers (beast.gripper), on its own."""

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from beast.gripper import decode_switches, encode_switches


def _constants(T):
    return (np.arange(1, T) + 0.5) / T, np.arange(1, T + 1) / T


@given(st.integers(2, 60), st.integers(1, 12), st.data())
def test_signals_with_at_most_n_minus_1_switches_come_back_exactly(T, N, data):
    switches = data.draw(st.lists(st.integers(1, T - 1), unique=True, max_size=min(N - 1, T - 1)))
    first = data.draw(st.sampled_from([-1.0, 1.0]))
    signal = np.full(T, first)
    for k in sorted(switches):
        signal[k:] *= -1
    mids, times = _constants(T)
    values = encode_switches(signal[None, :, None], N, mids)
    assert values.shape == (1, N, 1) and np.all(np.abs(values) <= 1)
    np.testing.assert_array_equal(decode_switches(values, times)[0, :, 0], signal)


def test_numpy_and_torch_agree_and_any_values_decode_to_plus_minus_one():
    rng = np.random.default_rng(0)
    mids, times = _constants(20)
    signal = np.sign(rng.normal(size=(8, 20, 2)))
    ours = encode_switches(signal, 6, mids)
    theirs = encode_switches(torch.as_tensor(signal), 6, torch.as_tensor(mids))
    np.testing.assert_array_equal(theirs.numpy(), ours)
    values = rng.uniform(-1, 1, size=(8, 6, 2))
    noisy = decode_switches(values, times)
    assert set(np.unique(noisy)) <= {-1.0, 1.0}
    np.testing.assert_array_equal(decode_switches(torch.as_tensor(values), times).numpy(), noisy)


def _reference_decode(values, times):
    """The definition, slot by slot: flip the first state once per accepted switch time below each time."""
    level = np.where(values[:, :1] >= 0, 1.0, -1.0)
    tau = (values[:, 1:] + 1) / 2
    for b in range(tau.shape[0]):
        for g in range(tau.shape[2]):
            prev = -np.inf
            for k in range(tau.shape[1]):
                if not (prev <= tau[b, k, g] < 1):  # the first out-of-order or unused slot ends the switches
                    tau[b, k:, g] = 1.0
                    break
                prev = tau[b, k, g]
    count = (np.asarray(times)[None, :, None, None] > tau[:, None]).sum(2)
    return level * (1 - 2 * (count % 2))


@given(st.integers(1, 12), st.lists(st.floats(0, 1), min_size=1, max_size=30), st.integers(0, 2**31))
def test_decode_matches_the_definition_for_any_values_and_unsorted_times(N, times, seed):
    values = np.random.default_rng(seed).uniform(-1.2, 1.2, size=(4, N, 2))
    values[0, 1:] = np.round(values[0, 1:], 1)  # ties between switch times and requested times
    times = np.round(np.asarray(times), 1)
    np.testing.assert_array_equal(decode_switches(values, times), _reference_decode(values, times))


def test_a_wrong_token_in_an_unused_slot_changes_nothing():
    T, N = 50, 10
    mids, times = _constants(T)
    signal = np.full((1, T, 1), -1.0)
    signal[:, 20:] = 1.0  # one switch
    values = encode_switches(signal, N, mids)
    for slot in range(2, N):  # slots after the last switch hold +1; any value there is ignored
        wrong = values.copy()
        wrong[0, slot, 0] = -0.5
        np.testing.assert_array_equal(decode_switches(wrong, times), signal)


def test_the_torch_operations_agree_with_numpy():
    """CPU tensors run the codec as NumPy; tensors that need gradients (and GPU ones) run it in torch."""
    rng = np.random.default_rng(3)
    mids, times = _constants(30)
    signal = np.sign(rng.normal(size=(64, 30, 2)))
    for dtype in (torch.float32, torch.float64):
        s = torch.as_tensor(signal, dtype=dtype).requires_grad_()
        m = torch.as_tensor(mids, dtype=dtype)
        ours = encode_switches(signal.astype(s.detach().numpy().dtype), 8, mids.astype(m.numpy().dtype))
        np.testing.assert_array_equal(encode_switches(s, 8, m).detach().numpy(), ours)
        values = torch.as_tensor(rng.uniform(-1, 1, size=(64, 8, 2)), dtype=dtype).requires_grad_()
        for grid in (times, times[::-1], times[:3]):  # the uniform grid, unsorted, a few points
            expected = decode_switches(values.detach().numpy(), grid)
            np.testing.assert_array_equal(decode_switches(values, grid).detach().numpy(), expected)


def test_row_by_row_and_vectorised_paths_agree():
    """A few rows are encoded and decoded one at a time, many at once: the same values, bit for bit."""
    rng = np.random.default_rng(5)
    for T, N in ((50, 10), (20, 1), (7, 12)):
        mids, times = _constants(T)
        signal = np.sign(rng.normal(size=(40, T, 2)))
        signal[:10] = signal[:10, :1]  # rows without a switch
        together = encode_switches(signal, N, mids)
        alone = np.concatenate([encode_switches(signal[i : i + 1, :, :1], N, mids) for i in range(40)])
        np.testing.assert_array_equal(alone[..., 0], together[..., 0])
        values = rng.uniform(-1, 1, size=(40, N, 2))
        values[:10, 1:] = np.sort(values[:10, 1:], axis=1)  # ordered switch times too
        for grid in (times, np.linspace(0, 1, 7)):
            together = decode_switches(values, grid)
            alone = np.concatenate([decode_switches(values[i : i + 1, :, :1], grid) for i in range(40)])
            np.testing.assert_array_equal(alone[..., 0], together[..., 0])


def test_decoded_gripper_columns_are_the_unnormalised_states_bit_for_bit():
    """The tokenizer writes the raw closed / open values directly: the same numbers unnormalising -1 / +1 gives."""
    from beast import BeastTokenizer

    rng = np.random.default_rng(11)
    x = rng.normal(size=(64, 20, 4)).cumsum(1)
    x[..., 1] = np.where(rng.random((64, 20)) < 0.1, 1, 0).cumsum(1) % 2 * 0.07 + 0.013
    x[..., 3] = np.where(rng.random((64, 20)) < 0.2, 1, 0).cumsum(1) % 2 * -3.1 + 0.4
    tok = BeastTokenizer(4, 20, num_basis=6, gripper_dims=(1, 3)).fit(x)
    norm = tok.normalizer
    tokens = rng.integers(0, tok.vocab_size, size=(64, tok.num_tokens))
    for B in (1, 3, 64):  # the row-by-row, direct and run-length paths
        for backend in ("numpy", torch.float32, torch.float64):
            t = tokens[:B] if backend == "numpy" else torch.as_tensor(tokens[:B])
            out = tok.decode(t, dtype=None if backend == "numpy" else backend)
            out = out.numpy() if torch.is_tensor(out) else out
            grip = out[..., [1, 3]]
            lo, hi = (norm.unnormalize(np.full((1, 4), s, dtype=grip.dtype))[0, [1, 3]] for s in (-1.0, 1.0))
            assert np.all((grip == lo) | (grip == hi)), (B, backend)
            assert (grip == lo).any() and (grip == hi).any()


@settings(max_examples=60, deadline=None)
@given(
    st.integers(5, 140),  # up to 139 steps: masks of one to three 64-bit words
    st.integers(2, 12),
    st.sampled_from([1, 2, 3, 4, 5, 17, 21, 64]),
    st.integers(0, 2**31),
    st.sampled_from(["f8", "f4"]),
)
def test_gripper_ids_decode_through_the_id_tables_exactly_as_the_arrays_do(T, N, B, seed, dtype):
    """decode_switch_tokens (a few rows, plain Python) and decode_switch_ids (many rows, vectorised: bit
    masks) give the same values as dequantising the ids and decode_sorted, for any ids."""
    from beast import BeastTokenizer

    N = min(N, T)
    rng = np.random.default_rng(seed)
    grips = (0,) if seed % 2 else (1, 2)
    data = rng.normal(size=(64, T, 3))
    for g in grips:
        data[..., g] = np.where(rng.random((64, 1)) < rng.random((1, T)), 1.0, -1.0)
    tok = BeastTokenizer(3, T, max(N, 5) if T >= 5 else T, degree=min(4, T - 1), gripper_dims=grips).fit(data)
    tokens = rng.integers(0, 256, (B, tok.num_tokens))
    if seed % 3 == 0:  # real encodings: sorted switch times, unused slots at u = 1
        tokens = tok.encode(data[:B])
    to = (lambda a: a) if dtype == "f8" else (lambda a: torch.tensor(a))
    fast = np.asarray(tok.decode(to(tokens)))
    slow = np.asarray(_through_the_arrays(lambda: tok.decode(to(tokens))))
    assert fast.dtype == slow.dtype and np.array_equal(fast, slow)


@settings(max_examples=40, deadline=None)
@given(st.integers(5, 40), st.integers(5, 12), st.integers(1, 4), st.integers(0, 2**31), st.sampled_from(["f8", "f4"]))
def test_a_control_step_encodes_through_the_bin_tables_exactly_as_the_arrays_do(T, N, B, seed, dtype):
    """The plain-Python encode of a few rows gives the bins encode_switches + the affine map give."""
    from beast import BeastTokenizer

    N = min(N, T)
    rng = np.random.default_rng(seed)
    grips = (0,) if seed % 2 else (1, 2)
    B = 1 if B * len(grips) > 4 else B
    data = rng.normal(size=(64, T, 3))
    for g in grips:  # few switches, or a switch at most steps (more than N - 1: the rest are dropped)
        flips = rng.random((64, 1)) < rng.random((1, T)) if seed % 3 else rng.random((64, T)) < 0.5
        data[..., g] = np.where(flips, 0.04, -0.02)
    tok = BeastTokenizer(3, T, N, degree=min(4, N - 1), gripper_dims=grips).fit(data)
    x = data[:B] if dtype == "f8" else torch.tensor(data[:B], dtype=torch.float32)
    fast = np.asarray(tok.encode(x))
    assert np.array_equal(fast, np.asarray(_through_the_arrays(lambda: tok.encode(x))))


def _through_the_arrays(call):
    """``call()`` with a control step taking the array path (what the tables must reproduce).

    The tokenizer's own thresholds set to 0 (encoding), and decoding as at other times than the
    default ones (``times=`` given, the same values: the path of the dequantised gripper values).
    """
    import beast.tokenizer as tokenizer_module
    from beast.gripper import GripperColumns

    saved, decode = GripperColumns.TABLE_ROWS, tokenizer_module.BeastTokenizer.decode

    def through_values(self, tokens, *args, times=None, **kwargs):
        return decode(self, tokens, *args, times=self.times.copy() if times is None else times, **kwargs)

    try:
        GripperColumns.TABLE_ROWS, tokenizer_module.BeastTokenizer.decode = 0, through_values
        return call()
    finally:
        GripperColumns.TABLE_ROWS, tokenizer_module.BeastTokenizer.decode = saved, decode
