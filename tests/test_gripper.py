"""The switch codec of binary grippers (beast.gripper), on its own."""

import numpy as np
import torch
from hypothesis import given
from hypothesis import strategies as st

from beast.gripper import decode_switches, encode_switches


def _constants(T, N):
    return np.arange(1, N, dtype=np.float64), (np.arange(1, T) + 0.5) / T, np.arange(1, T + 1) / T


@given(st.integers(2, 60), st.integers(1, 12), st.data())
def test_signals_with_at_most_n_minus_1_switches_come_back_exactly(T, N, data):
    switches = data.draw(st.lists(st.integers(1, T - 1), unique=True, max_size=min(N - 1, T - 1)))
    first = data.draw(st.sampled_from([-1.0, 1.0]))
    signal = np.full(T, first)
    for k in sorted(switches):
        signal[k:] *= -1
    ranks, mids, times = _constants(T, N)
    values = encode_switches(signal[None, :, None], ranks, mids)
    assert values.shape == (1, N, 1) and np.all(np.abs(values) <= 1)
    np.testing.assert_array_equal(decode_switches(values, times)[0, :, 0], signal)


def test_numpy_and_torch_agree_and_any_values_decode_to_plus_minus_one():
    rng = np.random.default_rng(0)
    ranks, mids, times = _constants(20, 6)
    signal = np.sign(rng.normal(size=(8, 20, 2)))
    ours = encode_switches(signal, ranks, mids)
    theirs = encode_switches(*(torch.as_tensor(a) for a in (signal, ranks, mids)))
    np.testing.assert_allclose(theirs.numpy(), ours)
    noisy = decode_switches(rng.uniform(-1, 1, size=(8, 6, 2)), times)
    assert set(np.unique(noisy)) <= {-1.0, 1.0}
