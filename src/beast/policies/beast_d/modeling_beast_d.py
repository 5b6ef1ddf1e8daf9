"""BEAST-D: one transformer over [observation tokens, action tokens] with a 256-way head per action token.

Sequence (K observation tokens, L = N·D action tokens, token ``k * D + d`` = control point ``k``
of DoF ``d``)::

    parallel:        [lang, proprio, obj | cam_1..cam_C, q_0, ..., q_{L-1}]   bidirectional
    autoregressive:  [lang, proprio, obj | cam_1..cam_C, e(t_0), ..., e(t_{L-2})]   causal

Parallel decoding reads token ``i`` off query ``q_i`` (learned slot + DoF embeddings) in one
pass. The autoregressive variant reads token ``i`` off the position before it (the last
observation token predicts ``t_0``), trained with teacher forcing and decoded greedily with a
KV cache. With ``action_tokens="binning"`` the same network predicts T·D binning tokens, with
``"fast"`` FAST's variable-length tokens and ``eos`` (learned position embeddings instead of
slot + DoF; generation stops when every sequence has ended).

The language token is the learned or text-encoder embedding of the sample's instruction
(``batch["task"]``, else ``config.instruction``) among those known at construction.

Batches are the dicts of :class:`beast.data.ChunkDataset` (see :mod:`beast.policies.act.modeling_act`).
"""

from __future__ import annotations

import torch
from torch import nn

from beast.models.transformer import KVCache, Transformer, TransformerConfig, init_weights
from beast.policies.beast_d.configuration_beast_d import BeastDConfig
from beast.policies.observation import ObservationTokens
from beast.policies.tokens import DiscreteTokenizer, TokenPolicy

__all__ = ["BeastDPolicy"]


class BeastDPolicy(TokenPolicy, ObservationTokens):
    """BEAST-D (``decoding="parallel"``), BEAST-AR and Binning-AR, by :class:`BeastDConfig`.

    ``forward(batch) -> (loss, info)`` (see :class:`~beast.policies.tokens.TokenPolicy`);
    :meth:`predict_tokens` / :meth:`predict_action_chunk` for inference.
    """

    def __init__(self, config: BeastDConfig, tokenizer: DiscreteTokenizer | None = None) -> None:
        super().__init__(config, tokenizer)
        cfg = config
        d, D = cfg.d_model, cfg.action_dim
        n_obs = self.init_observation_tokens(cfg, d)
        L = cfg.num_action_tokens
        self.positional = cfg.tokens_spec.variable_length or L % D != 0  # else (slot, DoF) interleaved
        if self.positional:  # positions of a variable-length sequence
            self.position_embed = nn.Embedding(L, d)
        else:
            self.slot_embed = nn.Embedding(cfg.slots, d)
            self.dof_embed = nn.Embedding(D, d)
        if cfg.decoding == "autoregressive":
            self.token_embed = nn.Embedding(self.num_classes, d)
        self.head = nn.Linear(d, self.num_classes)
        self.apply(init_weights)
        self.init_language_weights()
        tcfg = TransformerConfig(d, cfg.n_layer, cfg.n_head, cfg.mlp_ratio, cfg.dropout, max_len=n_obs + L)
        self.transformer = Transformer(tcfg)  # initialises itself
        self.init_backbones()

    # ------------------------------------------------------------------ network
    def _structure(self) -> torch.Tensor:
        """(L, d_model) embedding of each action token's slot (control point or step) and DoF, or position (FAST)."""
        if self.positional:
            return self.position_embed.weight
        D = self.config.action_dim
        return self.slot_embed.weight.repeat_interleave(D, dim=0) + self.dof_embed.weight.repeat(self.config.slots, 1)

    def logits(self, batch: dict[str, torch.Tensor], tokens: torch.Tensor | None = None) -> torch.Tensor:
        """(B, L, num_classes) logits of every action token.

        Parallel decoding needs no ``tokens``; the autoregressive variant needs the target
        tokens (B, L) as teacher-forcing inputs (its logits at ``i`` see tokens ``< i``; FAST:
        L up to ``num_action_tokens``).
        """
        obs = self._observation_tokens(batch)
        B, K = obs.shape[:2]
        structure = self._structure()
        if self.config.decoding == "parallel":
            x = torch.cat([obs, structure.expand(B, -1, -1)], dim=1)
            return self.head(self.transformer(x, causal=False)[:, K:])
        if tokens is None:
            raise ValueError("`tokens` (B, L) expected for the autoregressive variant (teacher forcing)")
        inputs = self.token_embed(tokens[:, :-1]) + structure[: tokens.shape[1] - 1]
        x = torch.cat([obs, inputs], dim=1)
        return self.head(self.transformer(x, causal=True)[:, K - 1 :])

    # ------------------------------------------------------------------ inference
    def _autoregressive_tokens(self, batch: dict[str, torch.Tensor], use_cache: bool) -> torch.Tensor:
        obs = self._observation_tokens(batch)
        structure = self._structure()
        cache = KVCache() if use_cache else None
        seq = obs

        def next_logits(previous: torch.Tensor | None, i: int) -> torch.Tensor:
            nonlocal seq
            if previous is None:
                return self.head(self.transformer(obs, causal=True, cache=cache)[:, -1])
            step = (self.token_embed(previous) + structure[i - 1]).unsqueeze(1)  # (B, 1, d)
            if cache is not None:
                return self.head(self.transformer(step, causal=True, cache=cache)[:, -1])
            seq = torch.cat([seq, step], dim=1)
            return self.head(self.transformer(seq, causal=True)[:, -1])

        return self.greedy_tokens(next_logits)
