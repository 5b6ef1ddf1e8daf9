"""The transformer's explicit attention (what CPU bf16 training uses) is PyTorch's attention, to rounding."""

from __future__ import annotations

import pytest
import torch

from beast.models.transformer import KVCache, Transformer, TransformerConfig, explicit_attention
from beast.training.step import autocast_for


def _model(seed: int = 0) -> Transformer:
    torch.manual_seed(seed)
    return Transformer(TransformerConfig(d_model=32, n_layer=2, n_head=4, max_len=40)).double()


@pytest.mark.parametrize("causal", [True, False])
def test_explicit_attention_equals_sdpa_outputs_and_gradients(causal):
    model = _model()
    x = torch.randn(3, 17, 32, dtype=torch.float64, requires_grad=True)
    ref = model(x, causal=causal)
    (gx_ref,) = torch.autograd.grad(ref.square().sum(), x)
    with explicit_attention():
        out = model(x, causal=causal)
        (gx,) = torch.autograd.grad(out.square().sum(), x)
    torch.testing.assert_close(out, ref, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(gx, gx_ref, rtol=1e-10, atol=1e-12)


def test_explicit_attention_continues_a_kv_cache_as_sdpa_does():
    model = _model(1)
    x = torch.randn(2, 12, 32, dtype=torch.float64)
    outs = []
    for explicit in (False, True):
        cache = KVCache()
        with explicit_attention() if explicit else torch.no_grad():
            first = model(x[:, :5], cache=cache)
            rest = model(x[:, 5:], cache=cache)  # several new positions over a cache: the mask path
        outs.append(torch.cat([first, rest], dim=1))
    torch.testing.assert_close(outs[1], outs[0], rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(outs[0], model(x), rtol=1e-10, atol=1e-12)  # the cache changes nothing


def test_cpu_bf16_training_uses_it_and_stays_close_to_fp32(monkeypatch):
    model = _model(2).float()
    x = torch.randn(4, 30, 32)
    ref = model(x, causal=False)
    context, scale = autocast_for("bf16", torch.device("cpu"))

    def refuse(*args, **kwargs):
        raise AssertionError("the fused kernel was called under CPU bf16")

    monkeypatch.setattr(torch.nn.functional, "scaled_dot_product_attention", refuse)
    with context:
        out = model(x, causal=False)
    assert not scale and out.dtype == torch.float32  # the final LayerNorm runs in fp32 under autocast
    assert (out - ref).abs().max() < 0.05 * ref.abs().max()
    with pytest.raises(AssertionError, match="fused kernel"):
        model(x)  # outside the context: PyTorch's attention as before
