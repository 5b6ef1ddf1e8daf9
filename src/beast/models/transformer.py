"""A plain pre-LayerNorm transformer over embeddings, causal or bidirectional, with a KV cache.

It takes and returns embeddings, so each model decides its own inputs (context, token,
query embeddings) and heads; positions are learned. In the style of nanoGPT.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
from collections.abc import Iterator
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["DecoderLayer", "EncoderLayer", "KVCache", "Transformer", "TransformerConfig", "explicit_attention"]

_EXPLICIT = contextvars.ContextVar("beast_explicit_attention", default=False)


@contextlib.contextmanager
def explicit_attention() -> Iterator[None]:
    """Inside it, attention is two matrix products and a softmax instead of ``F.scaled_dot_product_attention``.

    The same function (equal to it within float rounding, tested); what ``train.amp=bf16`` uses on a
    CPU, where PyTorch's fused kernels run bf16 attention 2-3 times slower than these three
    operations (docs/results/inference.md, training table).
    """
    token = _EXPLICIT.set(True)
    try:
        yield
    finally:
        _EXPLICIT.reset(token)


class EncoderLayer(nn.TransformerEncoderLayer):
    """``torch.nn.TransformerEncoderLayer`` (same parameters, names and results) whose attention follows
    :func:`explicit_attention`: inside it, ``nn.MultiheadAttention``'s explicit path (products and a
    softmax) instead of the fused kernel."""

    def _sa_block(self, x: torch.Tensor, attn_mask: torch.Tensor | None, key_padding_mask: torch.Tensor | None,
                  is_causal: bool = False) -> torch.Tensor:  # fmt: skip
        out = self.self_attn(x, x, x, attn_mask=attn_mask, key_padding_mask=key_padding_mask,
                             need_weights=_EXPLICIT.get(), is_causal=is_causal)[0]  # fmt: skip
        return self.dropout1(out)


class DecoderLayer(nn.TransformerDecoderLayer):
    """``torch.nn.TransformerDecoderLayer`` whose self- and cross-attention follow :func:`explicit_attention`."""

    def _sa_block(self, x: torch.Tensor, attn_mask: torch.Tensor | None, key_padding_mask: torch.Tensor | None,
                  is_causal: bool = False) -> torch.Tensor:  # fmt: skip
        out = self.self_attn(x, x, x, attn_mask=attn_mask, key_padding_mask=key_padding_mask,
                             need_weights=_EXPLICIT.get(), is_causal=is_causal)[0]  # fmt: skip
        return self.dropout1(out)

    def _mha_block(self, x: torch.Tensor, mem: torch.Tensor, attn_mask: torch.Tensor | None,
                   key_padding_mask: torch.Tensor | None, is_causal: bool = False) -> torch.Tensor:  # fmt: skip
        out = self.multihead_attn(x, mem, mem, attn_mask=attn_mask, key_padding_mask=key_padding_mask,
                                  need_weights=_EXPLICIT.get(), is_causal=is_causal)[0]  # fmt: skip
        return self.dropout2(out)


def _attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, mask: torch.Tensor | None, is_causal: bool,
               dropout_p: float) -> torch.Tensor:  # fmt: skip
    """Softmax attention of (B, H, S, hd) queries over (B, H, Sk, hd) keys; ``mask`` (S, Sk) True = attend."""
    scores = (q @ k.transpose(-2, -1)) * (q.shape[-1] ** -0.5)  # (B, H, S, Sk)
    if is_causal:
        mask = torch.ones(q.shape[-2], k.shape[-2], dtype=torch.bool, device=q.device).tril()
    if mask is not None:
        scores = scores.masked_fill(~mask, float("-inf"))
    weights = scores.softmax(dim=-1)
    if dropout_p > 0:
        weights = F.dropout(weights, dropout_p)
    return weights @ v


@dataclass
class TransformerConfig:
    """Args:
    d_model: embedding width.
    n_layer: transformer blocks.
    n_head: attention heads; must divide ``d_model``.
    mlp_ratio: hidden width of the MLP over ``d_model``.
    dropout: dropout on attention weights and residual branches.
    max_len: longest sequence (learned positions).
    """

    d_model: int = 64
    n_layer: int = 4
    n_head: int = 4
    mlp_ratio: int = 4
    dropout: float = 0.0
    max_len: int = 128

    def __post_init__(self) -> None:
        if self.d_model % self.n_head:
            raise ValueError(f"`d_model` ({self.d_model}) expected a multiple of `n_head` ({self.n_head})")


class KVCache:
    """Keys and values of every layer for the positions seen so far (incremental decoding)."""

    def __init__(self) -> None:
        self.keys: list[torch.Tensor] = []
        self.values: list[torch.Tensor] = []

    def __len__(self) -> int:
        """Cached positions (of the first layer: during a forward pass later layers lag behind)."""
        return self.length(0)

    def length(self, layer: int) -> int:
        return self.keys[layer].shape[2] if layer < len(self.keys) else 0

    def fork(self) -> KVCache:
        """A cache holding these positions; what is appended to it leaves this one as it is."""
        other = KVCache()
        other.keys, other.values = list(self.keys), list(self.values)
        return other

    def update(self, layer: int, k: torch.Tensor, v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Append (B, H, S, hd) keys and values for ``layer``; return all of them so far."""
        if layer == len(self.keys):
            self.keys.append(k)
            self.values.append(v)
        else:
            self.keys[layer] = torch.cat([self.keys[layer], k], dim=2)
            self.values[layer] = torch.cat([self.values[layer], v], dim=2)
        return self.keys[layer], self.values[layer]


class SelfAttention(nn.Module):
    def __init__(self, cfg: TransformerConfig) -> None:
        super().__init__()
        self.n_head = cfg.n_head
        self.qkv = nn.Linear(cfg.d_model, 3 * cfg.d_model)
        self.proj = nn.Linear(cfg.d_model, cfg.d_model)
        self.dropout = cfg.dropout
        self.resid_dropout = nn.Dropout(cfg.dropout)

    def forward(self, x: torch.Tensor, causal: bool, cache: KVCache | None, layer: int) -> torch.Tensor:
        B, S, C = x.shape
        q, k, v = self.qkv(x).split(C, dim=2)
        q, k, v = (t.view(B, S, self.n_head, C // self.n_head).transpose(1, 2) for t in (q, k, v))  # (B, H, S, hd)
        past = cache.length(layer) if cache is not None else 0
        if cache is not None:
            k, v = cache.update(layer, k, v)  # (B, H, past + S, hd)
        mask, is_causal = None, False
        if causal and S > 1:
            if past == 0:
                is_causal = True
            else:  # new queries see every cached position and the new ones up to themselves
                mask = torch.ones(S, past + S, dtype=torch.bool, device=x.device).tril(diagonal=past)
        dropout_p = self.dropout if self.training else 0.0
        if _EXPLICIT.get():
            y = _attention(q, k, v, mask, is_causal, dropout_p)
        else:
            y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, is_causal=is_causal, dropout_p=dropout_p)
        y = y.transpose(1, 2).reshape(B, S, C)  # (B, S, C)
        return self.resid_dropout(self.proj(y))


class Block(nn.Module):
    def __init__(self, cfg: TransformerConfig) -> None:
        super().__init__()
        self.ln1 = nn.LayerNorm(cfg.d_model)
        self.attn = SelfAttention(cfg)
        self.ln2 = nn.LayerNorm(cfg.d_model)
        self.mlp = nn.Sequential(
            nn.Linear(cfg.d_model, cfg.mlp_ratio * cfg.d_model),
            nn.GELU(),
            nn.Linear(cfg.mlp_ratio * cfg.d_model, cfg.d_model),
            nn.Dropout(cfg.dropout),
        )

    def forward(self, x: torch.Tensor, causal: bool, cache: KVCache | None, layer: int) -> torch.Tensor:
        x = x + self.attn(self.ln1(x), causal, cache, layer)
        return x + self.mlp(self.ln2(x))


class Transformer(nn.Module):
    """Embeddings (B, S, d_model) in, contextualised embeddings (B, S, d_model) out.

    ``causal=True`` masks attention to earlier positions (autoregressive models);
    ``causal=False`` is fully bidirectional (parallel decoding). With a ``cache``, the input
    continues the cached sequence: positions and attention pick up where it stopped.
    """

    def __init__(self, cfg: TransformerConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.pos = nn.Embedding(cfg.max_len, cfg.d_model)
        self.drop = nn.Dropout(cfg.dropout)
        self.blocks = nn.ModuleList(Block(cfg) for _ in range(cfg.n_layer))
        self.ln_f = nn.LayerNorm(cfg.d_model)
        self.apply(init_weights)
        for name, p in self.named_parameters():  # GPT-2: scale residual projections by depth
            if name.endswith(("attn.proj.weight", "mlp.2.weight")):
                nn.init.normal_(p, mean=0.0, std=0.02 / math.sqrt(2 * cfg.n_layer))

    def forward(self, x: torch.Tensor, *, causal: bool = True, cache: KVCache | None = None) -> torch.Tensor:
        S = x.shape[1]
        start = len(cache) if cache is not None else 0
        if start + S > self.cfg.max_len:
            raise ValueError(f"sequence of {start + S} positions exceeds max_len = {self.cfg.max_len}")
        x = self.drop(x + self.pos(torch.arange(start, start + S, device=x.device)))
        for i, block in enumerate(self.blocks):
            x = block(x, causal, cache, i)
        return self.ln_f(x)


def init_weights(module: nn.Module) -> None:
    """Normal(0, 0.02) weights and zero biases for linear and embedding layers (GPT-2)."""
    if isinstance(module, (nn.Linear, nn.Embedding)):
        nn.init.normal_(module.weight, mean=0.0, std=0.02)
        if isinstance(module, nn.Linear) and module.bias is not None:
            nn.init.zeros_(module.bias)
