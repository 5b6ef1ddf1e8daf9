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
from beast.policies.base import decoded_action_l1, gripper_points_l1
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
        self.head = nn.Linear(d, 1 if cfg.decoding == "regression" else self.num_classes)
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
        if self.config.decoding in ("parallel", "regression"):
            x = torch.cat([obs, structure.expand(B, -1, -1)], dim=1)
            return self.head(self.transformer(x, causal=False)[:, K:])
        if tokens is None:
            raise ValueError("`tokens` (B, L) expected for the autoregressive variant (teacher forcing)")
        inputs = self.token_embed(tokens[:, :-1]) + structure[: tokens.shape[1] - 1]
        x = torch.cat([obs, inputs], dim=1)
        return self.head(self.transformer(x, causal=True)[:, K - 1 :])

    # ------------------------------------------------------------------ regression
    def _continuous_targets(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """(B, L) the tokenizer's continuous representation of the demonstrated chunks (normalised)."""
        tok, cfg = self.tokenizer, self.config
        with torch.no_grad(), torch.autocast(batch["action"].device.type, enabled=False):
            if cfg.tokenizer.name == "beast":
                init = batch["prev_action"] if cfg.fix_first_point else None
                return tok.encode_continuous(batch["action"], init_action=init).flatten(1).float()
            return tok.normalizer.normalize(batch["action"]).flatten(1).float()

    def _continuous_chunk(
        self, values: torch.Tensor, init_action: torch.Tensor | None, init_velocity: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Raw chunks (B, T, D) float32 from predicted values (B, L)."""
        cfg, tok = self.config, self.tokenizer
        with torch.autocast(values.device.type, enabled=False):
            values = values.float().unflatten(1, (-1, cfg.action_dim))
            if cfg.tokenizer.name == "binning":
                return tok.normalizer.unnormalize(values)
            fixed = cfg.fix_first_point
            return tok.decode_continuous(
                values, init_action=init_action if fixed else None, init_velocity=init_velocity if fixed else None,
                duration=cfg.chunk_size / cfg.control_hz if init_velocity is not None and fixed else None,
            )  # fmt: skip

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """Token cross-entropy (see :class:`TokenPolicy`), or with ``decoding="regression"`` the L1 losses above."""
        cfg = self.config
        if cfg.decoding != "regression":
            return super().forward(batch)
        pred = self.logits(batch).squeeze(-1).float()  # (B, L)
        target = self._continuous_targets(batch)
        valid = (~batch["action_is_pad"]).unsqueeze(-1).float()  # (B, T, 1)
        if cfg.tokenizer.name == "binning":  # per-step values: L1 on the real steps
            err = (pred - target).abs().unflatten(1, (cfg.chunk_size, cfg.action_dim))
            loss = (err * valid).sum() / (valid.sum() * cfg.action_dim)
            info = {"l1_actions": float(loss.detach())}
        else:
            points = pred.unflatten(1, (-1, cfg.action_dim))
            loss = decoded_action_l1(self.tokenizer, points, batch, valid)
            info = {"l1_actions": float(loss.detach())}
            grippers = gripper_points_l1(points, target.unflatten(1, (-1, cfg.action_dim)), cfg.gripper_dims,
                                         cfg.action_dim)  # fmt: skip
            if grippers is not None:
                info["l1_gripper_points"] = float(grippers.detach())
                loss = loss + grippers
        with torch.no_grad():
            chunk = self._continuous_chunk(pred, batch["prev_action"])
            err = (self.action_norm(chunk) - self.action_norm(batch["action"])).abs()
            info["l1"] = float((err * valid).sum() / (valid.sum() * chunk.shape[-1]))
        return loss, info

    @torch.no_grad()
    def predict_action_chunk(
        self,
        batch: dict[str, torch.Tensor],
        init_action: torch.Tensor | None = None,
        init_velocity: torch.Tensor | None = None,
        *,
        return_valid: bool = False,
    ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """Raw chunks (B, T, D) float32 (see :meth:`TokenPolicy.predict_action_chunk`); regression reads values."""
        if self.config.decoding != "regression":
            return super().predict_action_chunk(batch, init_action, init_velocity, return_valid=return_valid)
        if init_action is None:
            init_action = self.start_action(batch)
        chunk = self._continuous_chunk(self.logits(batch).squeeze(-1), init_action, init_velocity)
        valid = torch.ones(len(chunk), dtype=torch.bool, device=chunk.device)
        return (chunk, valid) if return_valid else chunk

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
