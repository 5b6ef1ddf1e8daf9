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

from typing import Any

import torch
from torch import nn

from beast.models.resnet import ResNet18, load_resnet_weights
from beast.models.transformer import KVCache, Transformer, TransformerConfig, init_weights
from beast.policies.base import images_to_float
from beast.policies.beast_d.configuration_beast_d import BeastDConfig
from beast.policies.tokens import DiscreteTokenizer, TokenPolicy

__all__ = ["BeastDPolicy"]


def _mlp(d_in: int, d: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(d_in, d), nn.GELU(), nn.Linear(d, d))


class BeastDPolicy(TokenPolicy):
    """BEAST-D (``decoding="parallel"``), BEAST-AR and Binning-AR, by :class:`BeastDConfig`.

    ``forward(batch) -> (loss, info)`` (see :class:`~beast.policies.tokens.TokenPolicy`);
    :meth:`predict_tokens` / :meth:`predict_action_chunk` for inference.
    """

    def __init__(self, config: BeastDConfig, tokenizer: DiscreteTokenizer | None = None) -> None:
        super().__init__(config, tokenizer)
        cfg = config
        d, D = cfg.d_model, cfg.action_dim
        names = list(cfg.tasks)
        if cfg.language != "task" and cfg.instruction and cfg.instruction not in names:
            names.append(cfg.instruction)
        self.instruction_names = tuple(names)  # row i of the language table; none: one shared row
        single = len(names) <= 1  # (d,) / (E,) as single-task checkpoints have always stored them
        if cfg.language == "task":
            self.task_embedding = nn.Parameter(torch.zeros(d) if single else torch.zeros(len(names), d))
        else:
            from beast.models.text import TextEncoder

            # Embedded once; the buffer travels with the checkpoint.
            text = TextEncoder(cfg.language, cfg.language_model)(names)
            self.register_buffer("instruction_embedding", text[0] if single else text)
            self.language_proj = nn.Linear(text.shape[-1], d)
        self.proprio = _mlp(cfg.state_dim, d)
        if cfg.obs == "state":
            self.env_proj = _mlp(cfg.env_state_dim, d)
            n_obs = 3
        else:
            self.image_proj = nn.Linear(ResNet18.widths[-1], d)
            n_obs = 2 + len(cfg.cameras)
        self.n_obs = n_obs
        L = cfg.num_action_tokens
        if cfg.action_tokens == "fast":  # positions of a variable-length sequence
            self.position_embed = nn.Embedding(L, d)
        else:
            self.slot_embed = nn.Embedding(cfg.slots, d)
            self.dof_embed = nn.Embedding(D, d)
        if cfg.decoding == "autoregressive":
            self.token_embed = nn.Embedding(self.num_classes, d)
        self.head = nn.Linear(d, self.num_classes)
        self.apply(init_weights)
        if cfg.language == "task":
            nn.init.normal_(self.task_embedding, std=0.02)
        tcfg = TransformerConfig(d, cfg.n_layer, cfg.n_head, cfg.mlp_ratio, cfg.dropout, max_len=n_obs + L)
        self.transformer = Transformer(tcfg)  # initialises itself
        if cfg.obs == "pixels":  # one FiLM-ResNet-18 per camera, conditioned on the language embedding
            self.backbone = nn.ModuleList(ResNet18(norm=cfg.backbone_norm, film_dim=d) for _ in cfg.cameras)
            if cfg.backbone_weights:
                for net in self.backbone:
                    load_resnet_weights(net, cfg.backbone_weights)

    # ------------------------------------------------------------------ network
    def _language(self, batch: dict[str, Any], size: int) -> torch.Tensor:
        """(B, d_model) embedding of each sample's instruction."""
        if self.config.language == "task":
            table = self.task_embedding.view(-1, self.config.d_model)
        else:
            table = self.language_proj(self.instruction_embedding.view(len(self.instruction_names), -1))
        if not self.instruction_names or ("task" not in batch and len(self.instruction_names) == 1):
            return table[0].expand(size, -1)
        rows = []
        for text in self.instructions(batch, size):
            if text not in self.instruction_names:
                raise ValueError(
                    f"instruction {text!r} (batch['task'] or config.instruction) expected one of the "
                    f"{len(self.instruction_names)} this policy was built with: {list(self.instruction_names)}"
                )
            rows.append(self.instruction_names.index(text))
        return table[torch.tensor(rows, device=table.device)]

    def _observation_tokens(self, batch: dict[str, Any]) -> torch.Tensor:
        """(B, K, d_model): language, proprio, then the object pose or one token per camera."""
        qpos = batch["qpos"]
        B = qpos.shape[0]
        lang = self._language(batch, B)
        tokens = [lang, self.proprio(self.qpos_norm(qpos))]
        if self.config.obs == "state":
            tokens.append(self.env_proj(self.env_norm(batch["env_state"])))
        else:
            images = images_to_float(batch["images"])
            for c, net in enumerate(self.backbone):
                feats = net(images[:, c], cond=lang).mean(dim=(-2, -1))  # (B, 512)
                tokens.append(self.image_proj(feats))
        return torch.stack(tokens, dim=1)

    def _structure(self) -> torch.Tensor:
        """(L, d_model) embedding of each action token's slot (control point or step) and DoF, or position (FAST)."""
        if self.config.action_tokens == "fast":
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
