"""The toy experiment (§5.1) and the transformer it uses."""

import json

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from beast.cli import app
from beast.experiments.toy import AutoregressiveModel, ParallelModel, make_toy_data
from beast.models import KVCache, Transformer, TransformerConfig


def test_kv_cache_matches_full_recompute():
    torch.manual_seed(0)
    model = Transformer(TransformerConfig(d_model=32, n_layer=2, n_head=4)).eval()
    x = torch.randn(3, 9, 32)
    full = model(x)
    cache = KVCache()
    parts = [model(x[:, :4], cache=cache), model(x[:, 4:5], cache=cache), model(x[:, 5:], cache=cache)]
    torch.testing.assert_close(torch.cat(parts, 1), full, atol=1e-5, rtol=1e-5)
    assert len(cache) == 9


def test_causal_and_bidirectional_attention():
    torch.manual_seed(0)
    model = Transformer(TransformerConfig(d_model=32, n_layer=2, n_head=4)).eval()
    x = torch.randn(2, 6, 32)
    later = x.clone()
    later[:, -1] = torch.randn(2, 32)  # change only the last input (not by a constant: LayerNorm removes that)
    assert torch.equal(model(x, causal=True)[:, :-1], model(later, causal=True)[:, :-1])
    assert (model(x, causal=False)[:, :-1] - model(later, causal=False)[:, :-1]).abs().max() > 1e-4
    with pytest.raises(ValueError, match="max_len"):
        model(torch.randn(1, 200, 32))


def test_greedy_generation_with_cache_equals_without():
    torch.manual_seed(0)
    model = AutoregressiveModel(TransformerConfig(d_model=32, n_layer=2, n_head=4), vocab_size=16, length=6).eval()
    ctx = torch.rand(4, 3) * 2 - 1
    cached = model.generate(ctx)
    tokens = torch.zeros(4, 0, dtype=torch.long)
    with torch.no_grad():
        for _ in range(6):  # recompute the whole sequence at every step
            bos = torch.full((4, 1), 16)
            x = torch.cat([model.prefix(ctx), model.tokens(torch.cat([bos, tokens], 1))], 1)
            nxt = model.head(model.transformer(x, causal=True)[:, -1]).argmax(-1)
            tokens = torch.cat([tokens, nxt[:, None]], 1)
    torch.testing.assert_close(cached, tokens)
    assert ParallelModel(TransformerConfig(d_model=32, n_layer=1, n_head=4), 16, 6).generate(ctx).shape == (4, 6)


def test_toy_targets_pass_through_their_context_points():
    context, targets = make_toy_data(20, 3, 100, np.random.default_rng(0))
    assert context.shape == (20, 7) and targets.shape == (20, 3, 100)
    for k in range(3):
        np.testing.assert_allclose(targets[:, k, 49], context[:, 2 * k + 1], atol=1e-12)  # u = 0.5
        np.testing.assert_allclose(targets[:, k, -1], context[:, 2 * k + 2], atol=1e-12)  # u = 1


@pytest.mark.slow
def test_toy_quick_run(tmp_path):
    result = CliRunner().invoke(app, ["toy", "--quick", "--seed", "1", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    rows = {r["name"]: r for r in json.loads((tmp_path / "results.json").read_text())["rows"]}
    assert list(rows) == ["BEAST", "BEAST (PD)", "Binning+AC", "Binning"]
    assert [rows[n]["tokens_per_sequence"] for n in rows] == [5, 5, 100, 100]
    assert [rows[n]["forward_passes"] for n in rows] == [5, 1, 100, 100]
    for r in rows.values():
        assert np.isfinite(r["mse_mean"]) and r["mse_std"] >= 0 and r["train_seconds"] > 0
    # Robust even after 150 steps: BEAST chunks start from the executed action, binned chunks do not.
    for beast in ("BEAST", "BEAST (PD)"):
        assert rows[beast]["boundary_jump"] < min(rows["Binning+AC"]["boundary_jump"], rows["Binning"]["boundary_jump"])
    assert (tmp_path / "toy.png").stat().st_size > 10_000
