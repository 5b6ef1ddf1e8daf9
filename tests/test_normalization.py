import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from beast import RangeNormalizer


@given(arrays(np.float64, (50, 3), elements=st.floats(-1e3, 1e3)))
def test_unnormalize_inverts_normalize(x):
    norm = RangeNormalizer.fit(x)
    np.testing.assert_allclose(norm.unnormalize(norm.normalize(x)), x, rtol=1e-9, atol=1e-9)


def test_quantiles_map_to_unit_range_and_constants_to_zero():
    rng = np.random.default_rng(0)
    x = np.stack([rng.normal(size=1000), np.full(1000, 4.2)], 1)
    norm = RangeNormalizer.fit(x, 0.01, 0.99)
    y = norm.normalize(x)
    np.testing.assert_allclose(np.quantile(y[:, 0], [0.01, 0.99]), [-1, 1])
    np.testing.assert_array_equal(y[:, 1], 0)
    np.testing.assert_array_equal(norm.unnormalize(y)[:, 1], 4.2)


def test_per_dim_quantiles_and_subsets():
    x = np.arange(200, dtype=float).reshape(100, 2)
    norm = RangeNormalizer.fit(x, [0.0, 0.1], [1.0, 0.9])
    np.testing.assert_allclose(norm.low, [0.0, np.quantile(x[:, 1], 0.1)])
    np.testing.assert_allclose(norm.normalize(x[:, 1:], dims=[1]), norm.normalize(x)[:, 1:])


def test_torch_keeps_device_and_dtype():
    norm = RangeNormalizer(np.array([0.0, -2.0]), np.array([2.0, 2.0]))
    t = torch.tensor([[1.0, 0.0]], dtype=torch.float32)
    out = norm.normalize(t)
    assert out.dtype == torch.float32
    torch.testing.assert_close(out, torch.tensor([[0.0, 0.0]]))
    assert RangeNormalizer.from_dict(norm.to_dict()).to_dict() == norm.to_dict()


def test_invalid_bounds():
    with pytest.raises(ValueError, match="high"):
        RangeNormalizer(np.array([1.0]), np.array([0.0]))
    with pytest.raises(ValueError, match="samples"):
        RangeNormalizer.fit(np.zeros(5))
