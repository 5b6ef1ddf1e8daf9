"""BEAST-F: Florence-2's encoder reads the cameras, the joints and the prompt; its decoder emits the action tokens.

Encoder input (embeddings): ``[DaViT tokens of camera 1..C, proprio token, prompt tokens]``.
Decoder, with ``L`` action tokens (BEAST: N·D, token ``k * D + d`` = control point ``k`` of DoF
``d``; binning: T·D):

* parallel: ``L`` learnable action embeddings (initialised to the embedding of the middle bin's
  id, as the official code's constant inputs) with a 4-D all-zero *additive* self-attention
  mask, i.e. every position attends to every other (bidirectional), one pass;
* autoregressive: ``[decoder start, e(t_0), ..., e(t_{L-2})]`` with the causal mask, teacher
  forcing; greedy decoding with the decoder's KV cache.

Logits are the language-model head restricted to the ids of the output classes: token ``v``
is id ``action_id_offset + v`` (:meth:`beast.BeastTokenizer.to_vlm_ids`), FAST's ``eos`` is the
language model's ``</s>``; cross-entropy on those. The prompt of each sample holds its
``batch["task"]`` (else ``config.instruction``); prompts of different lengths are padded and
masked in the encoder and in the decoder's cross-attention.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from beast.models.florence import FLORENCE_IMAGE_MEAN, FLORENCE_IMAGE_STD, load_florence
from beast.policies.base import images_to_float
from beast.policies.beast_f.configuration_beast_f import BeastFConfig
from beast.policies.tokens import DiscreteTokenizer, TokenPolicy

__all__ = ["BeastFPolicy"]


class BeastFPolicy(TokenPolicy):
    """BEAST-F (``decoding="parallel"``) and its autoregressive / binning variants, by :class:`BeastFConfig`.

    ``forward(batch) -> (loss, info)`` (see :class:`~beast.policies.tokens.TokenPolicy`);
    :meth:`predict_tokens` and :meth:`predict_action_chunk` for inference. Batches as
    :class:`beast.data.ChunkDataset`'s, with ``images`` (B, C, 3, H, W).
    """

    def __init__(self, config: BeastFConfig, tokenizer: DiscreteTokenizer | None = None) -> None:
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
        values = self.tokenizer.vocab_size
        if not 0 <= offset <= self.lm_vocab_size - values:
            raise ValueError(
                f"`action_id_offset` expected in [0, {self.lm_vocab_size - values}] "
                f"(language-model vocabulary {self.lm_vocab_size}, {values} token values), got {offset}"
            )
        self.action_id_offset = offset
        ids = torch.arange(offset, offset + values)
        if self.eos is not None:
            ids = torch.cat([ids, torch.tensor([lm.config.eos_token_id])])
        self.register_buffer("class_ids", ids, persistent=False)  # language-model id of each output class
        self.text_tokenizer = text_tokenizer
        self._prompt_ids: dict[str, torch.Tensor] = {}
        self.register_buffer("image_mean", torch.tensor(FLORENCE_IMAGE_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("image_std", torch.tensor(FLORENCE_IMAGE_STD).view(1, 3, 1, 1), persistent=False)
        if cfg.use_proprio:
            self.proprio = nn.Linear(cfg.state_dim, H)
        self.camera_embed = nn.Parameter(torch.zeros(len(cfg.cameras), H))
        if cfg.decoding == "parallel":
            middle = lm.decoder.embed_tokens(torch.tensor([offset + self.tokenizer.vocab_size // 2]))  # (1, H)
            self.action_queries = nn.Parameter(middle.detach().repeat(cfg.num_action_tokens, 1))
        if cfg.freeze_vision:
            self.vlm.model.vision_tower.requires_grad_(False)
        self.start_id = lm.config.decoder_start_token_id

    # ------------------------------------------------------------------ network
    def _prompts(self, batch: dict[str, Any], size: int) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Prompt ids (B, P), right-padded, and their mask (``None`` when every prompt is the same)."""
        texts = self.instructions(batch, size)
        for text in set(texts) - set(self._prompt_ids):
            enc = self.text_tokenizer(
                self.config.prompt(text), truncation=True, max_length=self.config.max_prompt_tokens, return_tensors="pt"
            )
            self._prompt_ids[text] = enc["input_ids"][0]
        rows = [self._prompt_ids[t] for t in texts]
        device = self.class_ids.device
        if len(set(texts)) == 1:
            return rows[0].to(device).expand(size, -1), None
        ids = nn.utils.rnn.pad_sequence(rows, batch_first=True, padding_value=self.text_tokenizer.pad_token_id)
        mask = nn.utils.rnn.pad_sequence([torch.ones_like(r) for r in rows], batch_first=True)
        return ids.to(device), mask.to(device)

    def encode(self, batch: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Encoder states (B, S, H) of the images, the joints and the prompt, and their mask (B, S) or ``None``."""
        cfg, lm = self.config, self.vlm.model.language_model
        images = images_to_float(batch["images"])
        B, C = images.shape[:2]
        pixels = images.flatten(0, 1)
        if tuple(pixels.shape[-2:]) != cfg.vlm_image_size:
            pixels = F.interpolate(pixels, size=cfg.vlm_image_size, mode="bilinear", align_corners=False)
        pixels = (pixels - self.image_mean) / self.image_std
        feats = self.vlm.get_image_features(pixels)  # (B*C, n, H): projected DaViT tokens
        if not isinstance(feats, torch.Tensor):  # transformers 5 wraps them in an output object
            feats = feats.pooler_output
        feats = feats.view(B, C, feats.shape[1], -1) + self.camera_embed[:, None, :]
        parts = [feats.flatten(1, 2)]
        if cfg.use_proprio:
            parts.append(self.proprio(self.qpos_norm(batch["qpos"])).unsqueeze(1))
        prompt_ids, prompt_mask = self._prompts(batch, B)
        parts.append(lm.encoder.embed_tokens(prompt_ids))
        embeds = torch.cat([p.to(feats.dtype) for p in parts], dim=1)
        mask = None
        if prompt_mask is not None:
            mask = torch.cat([prompt_mask.new_ones(B, embeds.shape[1] - prompt_mask.shape[1]), prompt_mask], dim=1)
        return lm.encoder(inputs_embeds=embeds, attention_mask=mask).last_hidden_state, mask

    def _action_logits(self, hidden: torch.Tensor) -> torch.Tensor:
        """(..., num_classes) logits of the output classes' ids only."""
        return F.linear(hidden, self.vlm.lm_head.weight[self.class_ids])

    def logits(self, batch: dict[str, Any], tokens: torch.Tensor | None = None) -> torch.Tensor:
        """(B, L, num_classes) logits of every action token (autoregressive: teacher-forced on ``tokens``)."""
        decoder = self.vlm.model.language_model.decoder
        memory, memory_mask = self.encode(batch)
        B = memory.shape[0]
        if self.config.decoding == "parallel":
            L = self.config.num_action_tokens
            bidirectional = memory.new_zeros(B, 1, L, L)  # additive mask: 0 everywhere = attend everywhere
            inputs = self.action_queries.to(memory.dtype).expand(B, -1, -1)
            hidden = decoder(
                inputs_embeds=inputs, encoder_hidden_states=memory, encoder_attention_mask=memory_mask,
                attention_mask=bidirectional,
            )  # fmt: skip
            return self._action_logits(hidden.last_hidden_state)
        if tokens is None:
            raise ValueError("`tokens` (B, L) expected for the autoregressive variant (teacher forcing)")
        ids = torch.cat([tokens.new_full((B, 1), self.start_id), self.class_ids[tokens[:, :-1]]], dim=1)
        hidden = decoder(input_ids=ids, encoder_hidden_states=memory, encoder_attention_mask=memory_mask)
        return self._action_logits(hidden.last_hidden_state)

    # ------------------------------------------------------------------ inference
    def _autoregressive_tokens(self, batch: dict[str, torch.Tensor], use_cache: bool) -> torch.Tensor:
        decoder = self.vlm.model.language_model.decoder
        memory, memory_mask = self.encode(batch)
        ids = torch.full((memory.shape[0], 1), self.start_id, dtype=torch.long, device=memory.device)
        cache = None
        context = {"encoder_hidden_states": memory, "encoder_attention_mask": memory_mask}

        def next_logits(previous: torch.Tensor | None, i: int) -> torch.Tensor:
            nonlocal ids, cache
            if previous is not None:
                ids = torch.cat([ids, self.class_ids[previous][:, None]], dim=1)
            if use_cache:
                step = decoder(input_ids=ids[:, -1:], cache=cache, use_cache=True, **context)
                cache = step.cache
            else:
                step = decoder(input_ids=ids, use_cache=False, **context)
            return self._action_logits(step.last_hidden_state[:, -1])

        return self.greedy_tokens(next_logits)

    def to_vlm_ids(self, tokens: torch.Tensor) -> torch.Tensor:
        """Action tokens (..., L) in [0, vocab_size) to the language model's ids (fixed-length tokenizers)."""
        self._require_fixed_length("to_vlm_ids")
        return self.tokenizer.to_vlm_ids(tokens, self.lm_vocab_size, offset=self.action_id_offset)

    def from_vlm_ids(self, ids: torch.Tensor) -> torch.Tensor:
        """Language-model ids (..., L) back to action tokens; ids outside the action range raise ``ValueError``."""
        self._require_fixed_length("from_vlm_ids")
        return self.tokenizer.from_vlm_ids(ids, self.lm_vocab_size, offset=self.action_id_offset)

    def _require_fixed_length(self, name: str) -> None:
        if self.eos is not None:
            raise TypeError(f"`{name}` maps fixed-length tokens; FAST classes map through `class_ids`")
