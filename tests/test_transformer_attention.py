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


def test_act_layers_give_nn_results_with_explicit_attention():
    from torch import nn

    from beast.models.transformer import DecoderLayer, EncoderLayer

    torch.manual_seed(3)
    enc, dec = EncoderLayer(16, 4, 32, 0.0, batch_first=True), DecoderLayer(16, 4, 32, 0.0, batch_first=True)
    torch.manual_seed(3)  # the same initialisation as torch's own layers: the same parameters and names
    ref_enc, ref_dec = (nn.TransformerEncoderLayer(16, 4, 32, 0.0, batch_first=True),
                        nn.TransformerDecoderLayer(16, 4, 32, 0.0, batch_first=True))  # fmt: skip
    assert all(torch.equal(a, b) for a, b in zip(enc.state_dict().values(), ref_enc.state_dict().values(), strict=True))
    assert list(dec.state_dict()) == list(ref_dec.state_dict())
    ref_dec.load_state_dict(dec.state_dict())
    x, mem = torch.randn(2, 9, 16), torch.randn(2, 5, 16)
    pad = torch.tensor([[False] * 9, [False] * 6 + [True] * 3])  # padded keys, as ACT's CVAE encoder has
    with explicit_attention():
        out_enc, out_dec = enc(x, src_key_padding_mask=pad), dec(x, mem)
    torch.testing.assert_close(out_enc, ref_enc(x, src_key_padding_mask=pad), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(out_dec, ref_dec(x, mem), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("policy", ["act", "beast-act"])
def test_act_loss_and_gradients_are_the_same_with_explicit_attention(policy, demos_h5):
    import numpy as np

    from beast.data import ChunkDataset, load_demonstrations
    from beast.policies import build_policy, fit_tokenizer
    from beast.training import make_configs

    ds = ChunkDataset(load_demonstrations(demos_h5), 16)
    extra = {"policy.tokenizer.num_basis": 6} if policy == "beast-act" else {}
    cfg, _ = make_configs(policy, overrides={"policy.chunk_size": 16, "policy.hidden_dim": 32, "policy.n_heads": 4,
                                             "policy.dim_feedforward": 64, "policy.dropout": 0.0, **extra})  # fmt: skip
    cfg = cfg.updated(env_state_dim=ds.env_state_dim)
    torch.manual_seed(0)
    model = build_policy(cfg, fit_tokenizer(cfg, ds.all_actions()))
    model.set_normalization(ds.stats())
    batch = ds.batch(np.arange(0, len(ds), 5))
    results = []
    for explicit in (False, True):
        torch.manual_seed(1)  # the CVAE's sample
        model.zero_grad()
        with explicit_attention() if explicit else torch.enable_grad():
            loss, _ = model(batch)
        loss.backward()
        results.append((loss.detach(), [p.grad.clone() for p in model.parameters() if p.grad is not None]))
    torch.testing.assert_close(results[1][0], results[0][0], rtol=1e-5, atol=1e-6)
    for a, b in zip(results[1][1], results[0][1], strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)
