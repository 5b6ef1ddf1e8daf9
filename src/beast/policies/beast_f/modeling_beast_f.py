"""BEAST-F: Florence-2's encoder reads the cameras, the joints and the prompt; its decoder emits the action tokens.

Encoder input (embeddings): ``[DaViT tokens of camera 1..C, proprio token, prompt tokens]``.
Decoder, with ``L`` action tokens (BEAST: N·D, token ``k * D + d`` = control point ``k`` of DoF
``d``; binning: T·D):

* parallel: ``L`` learnable action embeddings (initialised to the embedding of the middle bin's
  id, as the official code's constant inputs) with a 4-D all-zero *additive* self-attention
  mask, i.e. every position attends to every other (bidirectional), one pass;
* autoregressive: ``[decoder start, e(t_0), ..., e(t_{L-2})]`` with the causal mask, teacher
  forcing; greedy decoding with the decoder's KV cache.

Logits are the language-model head restricted to the ``vocab_size`` action ids (see
:class:`BeastFConfig`); cross-entropy on those. The tokens map to ids through
:meth:`beast.BeastTokenizer.to_vlm_ids` / ``from_vlm_ids`` with ``offset`` = ``action_id_offset``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from beast.baselines import BinningTokenizer
from beast.models.florence import FLORENCE_IMAGE_MEAN, FLORENCE_IMAGE_STD, load_florence
from beast.policies.beast_f.configuration_beast_f import BeastFConfig
from beast.policies.tokens import TokenPolicy
from beast.tokenizer import BeastTokenizer

__all__ = ["BeastFPolicy"]

PROMPT_MAX_TOKENS = 77  # as the official code


class BeastFPolicy(TokenPolicy):
    """BEAST-F (``decoding="parallel"``) and its autoregressive / binning variants, by :class:`BeastFConfig`.

    ``forward(batch) -> (loss, info)`` (see :class:`~beast.policies.tokens.TokenPolicy`);
    :meth:`predict_tokens` and :meth:`predict_action_chunk` for inference. Batches as
    :class:`beast.data.ChunkDataset`'s, with ``images`` (B, C, 3, H, W).
    """

    def __init__(self, config: BeastFConfig, tokenizer: BeastTokenizer | BinningTokenizer | None = None) -> None:
        super().__init__(config, tokenizer)
        cfg = config
        self.vlm, text_tokenizer = load_florence(cfg.vlm)
        lm = self.vlm.model.language_model
        H = lm.config.d_model
        self.lm_vocab_size = self.vlm.lm_head.out_features
        offset = cfg.action_id_offset
        if offset is None:
            loc = text_tokenizer.convert_tokens_to_ids("<loc_0>")
            if loc is None or loc == text_tokenizer.unk_token_id:
                raise ValueError(f"`action_id_offset` needed: the tokenizer of {cfg.vlm!r} has no <loc_0> token")
            offset = loc
        if not 0 <= offset <= self.lm_vocab_size - cfg.vocab_size:
            raise ValueError(
                f"`action_id_offset` expected in [0, {self.lm_vocab_size - cfg.vocab_size}] "
                f"(language-model vocabulary {self.lm_vocab_size}), got {offset}"
            )
        self.action_id_offset = offset
        self.register_buffer("action_ids", torch.arange(offset, offset + cfg.vocab_size), persistent=False)
        prompt = text_tokenizer(cfg.prompt, truncation=True, max_length=PROMPT_MAX_TOKENS, return_tensors="pt")
        self.register_buffer("prompt_ids", prompt["input_ids"], persistent=False)  # (1, P)
        self.register_buffer("image_mean", torch.tensor(FLORENCE_IMAGE_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("image_std", torch.tensor(FLORENCE_IMAGE_STD).view(1, 3, 1, 1), persistent=False)
        if cfg.use_proprio:
            self.proprio = nn.Linear(cfg.state_dim, H)
        self.camera_embed = nn.Parameter(torch.zeros(len(cfg.cameras), H))
        if cfg.decoding == "parallel":
            middle = lm.decoder.embed_tokens(torch.tensor([offset + cfg.vocab_size // 2]))  # (1, H)
            self.action_queries = nn.Parameter(middle.detach().repeat(cfg.num_action_tokens, 1))
        if cfg.freeze_vision:
            self.vlm.model.vision_tower.requires_grad_(False)
        self.start_id = lm.config.decoder_start_token_id

    # ------------------------------------------------------------------ network
    def encode(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Encoder states (B, S, H) of the images, the joints and the prompt."""
        cfg, lm = self.config, self.vlm.model.language_model
        images = batch["images"]
        if images.dtype == torch.uint8:
            images = images.float() / 255.0
        B, C = images.shape[:2]
        pixels = images.flatten(0, 1)
        if tuple(pixels.shape[-2:]) != cfg.vlm_image_size:
            pixels = F.interpolate(pixels, size=cfg.vlm_image_size, mode="bilinear", align_corners=False)
        pixels = (pixels - self.image_mean) / self.image_std
        feats = self.vlm.get_image_features(pixels).pooler_output  # (B*C, n, H)
        feats = feats.view(B, C, feats.shape[1], -1) + self.camera_embed[:, None, :]
        parts = [feats.flatten(1, 2)]
        if cfg.use_proprio:
            parts.append(self.proprio(self.qpos_norm(batch["qpos"])).unsqueeze(1))
        parts.append(lm.encoder.embed_tokens(self.prompt_ids).expand(B, -1, -1))
        embeds = torch.cat([p.to(feats.dtype) for p in parts], dim=1)
        return lm.encoder(inputs_embeds=embeds).last_hidden_state

    def _action_logits(self, hidden: torch.Tensor) -> torch.Tensor:
        """(..., vocab_size) logits of the action ids only."""
        return F.linear(hidden, self.vlm.lm_head.weight[self.action_ids])

    def logits(self, batch: dict[str, torch.Tensor], tokens: torch.Tensor | None = None) -> torch.Tensor:
        """(B, L, vocab_size) logits of every action token (autoregressive: teacher-forced on ``tokens``)."""
        decoder = self.vlm.model.language_model.decoder
        memory = self.encode(batch)
        B = memory.shape[0]
        if self.config.decoding == "parallel":
            L = self.config.num_action_tokens
            bidirectional = memory.new_zeros(B, 1, L, L)  # additive mask: 0 everywhere = attend everywhere
            inputs = self.action_queries.to(memory.dtype).expand(B, -1, -1)
            hidden = decoder(inputs_embeds=inputs, encoder_hidden_states=memory, attention_mask=bidirectional)
            return self._action_logits(hidden.last_hidden_state)
        if tokens is None:
            raise ValueError("`tokens` (B, L) expected for the autoregressive variant (teacher forcing)")
        ids = torch.cat([tokens.new_full((B, 1), self.start_id), tokens[:, :-1] + self.action_id_offset], dim=1)
        hidden = decoder(input_ids=ids, encoder_hidden_states=memory).last_hidden_state
        return self._action_logits(hidden)

    # ------------------------------------------------------------------ inference
    @torch.no_grad()
    def predict_tokens(self, batch: dict[str, torch.Tensor], *, use_cache: bool = True) -> torch.Tensor:
        """(B, L) greedy action tokens: one bidirectional decoder pass, or L causal steps (KV cache or not)."""
        if self.config.decoding == "parallel":
            return self.logits(batch).argmax(-1)
        decoder = self.vlm.model.language_model.decoder
        memory = self.encode(batch)
        B, L = memory.shape[0], self.config.num_action_tokens
        ids = torch.full((B, 1), self.start_id, dtype=torch.long, device=memory.device)
        cache, out = None, []
        for _ in range(L):
            if use_cache:
                step = decoder(input_ids=ids[:, -1:], encoder_hidden_states=memory, cache=cache, use_cache=True)
                cache = step.cache
            else:
                step = decoder(input_ids=ids, encoder_hidden_states=memory, use_cache=False)
            tok = self._action_logits(step.last_hidden_state[:, -1]).argmax(-1)  # (B,)
            out.append(tok)
            ids = torch.cat([ids, (tok + self.action_id_offset)[:, None]], dim=1)
        return torch.stack(out, dim=1)

    def to_vlm_ids(self, tokens: torch.Tensor) -> torch.Tensor:
        """Action tokens (..., L) in [0, vocab_size) to the language model's ids."""
        return self.tokenizer.to_vlm_ids(tokens, self.lm_vocab_size, offset=self.action_id_offset)

    def from_vlm_ids(self, ids: torch.Tensor) -> torch.Tensor:
        """Language-model ids (..., L) back to action tokens; ids outside the action range raise ``ValueError``."""
        return self.tokenizer.from_vlm_ids(ids, self.lm_vocab_size, offset=self.action_id_offset)
