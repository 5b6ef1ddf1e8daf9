"""``PI0BeastPolicy``: LeRobot's pi0-FAST (its PaliGemma model, loss and decoding loop) with BEAST tokens.

What differs from :class:`~lerobot.policies.pi0_fast.modeling_pi0_fast.PI0FastPolicy`:

* the action tokenizer is a :class:`~beast.processing.BeastProcessor` fitted on the dataset
  (``config.tokenizer_json``), not FAST loaded by name;
* decoding reads the ``num_basis * D`` action ids after ``"Action: "`` and decodes them with
  :meth:`BeastProcessor.decode`, with the first control point at the last executed action (a
  chunk whose ids are not all action ids is never executed: the robot holds still instead);
* ``decoding="parallel"``: the action ids are masked in the input, the action block attends
  bidirectionally and each of its positions predicts its own id, so a chunk costs one backbone
  pass (``forward`` trains the same way), and the argmax is taken over the BEAST ids only;
* ``predict_action_chunk`` returns the whole chunk (``chunk_size`` steps) and continues from the
  action at ``n_action_steps - 1`` of the chunk it returned last, as LeRobot's chunk runners
  execute it (``select_action`` serves ``n_action_steps`` of each chunk).
"""

from __future__ import annotations

import json
from types import SimpleNamespace
from typing import Any

import torch
from lerobot.policies.common.vla_utils import prepare_attention_masks_4d
from lerobot.policies.pi0_fast.modeling_pi0_fast import PI0FastPolicy, PI0FastPytorch
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import (
    ACTION,
    ACTION_CODE_TOKEN_MASK,
    ACTION_TOKEN_MASK,
    ACTION_TOKENS,
    OBS_LANGUAGE_ATTENTION_MASK,
    OBS_LANGUAGE_TOKENS,
    OBS_STATE,
)
from lerobot.utils.hub import split_hub_reference
from torch import Tensor
from transformers import AutoTokenizer

from beast import BeastTokenizer
from beast.policies import ChunkExecutor
from beast.policies.base import ChunkCapabilities
from beast.policies.executor import request_chunk
from beast.processing import BeastProcessor
from lerobot_policy_beast._base import (
    dataset_action_space,
    fit_on_dataset,
    leftover_batch,
    start_action_map,
    start_from_state,
)
from lerobot_policy_beast.configuration_pi0_beast import PI0BeastConfig

__all__ = ["PI0BeastPolicy", "beast_processor"]


def beast_processor(config: PI0BeastConfig) -> BeastProcessor:
    """The fitted BEAST processor a ``pi0_beast`` config carries (``tokenizer_json``)."""
    if config.tokenizer_json is None:
        raise ValueError(
            "pi0_beast fits its BEAST tokenizer on the training dataset when the policy is built: build the policy "
            "first (lerobot-train and make_policy do) or load a trained one (--policy.path)"
        )
    return BeastProcessor(BeastTokenizer.from_dict(json.loads(config.tokenizer_json)))


class PI0BeastPolicy(PI0FastPolicy):
    """pi0-FAST decoding BEAST tokens (see the module docstring); ``lerobot-train --policy.type=pi0_beast``."""

    config_class = PI0BeastConfig
    name = "pi0_beast"

    def __init__(
        self,
        config: PI0BeastConfig,
        dataset_stats: dict[str, dict[str, Any]] | None = None,
        dataset_meta: Any = None,
        **kwargs: Any,
    ) -> None:
        PreTrainedPolicy.__init__(self, config)  # pi0-FAST's own __init__ loads FAST by name
        config.validate_features()
        self.config = config
        D = config.output_features[ACTION].shape[0]
        state_dim = config.input_features[OBS_STATE].shape[0]
        self.action_space = dataset_action_space(config, dataset_meta)
        if config.tokenizer_json is None:
            tokenizer = BeastTokenizer(
                D, config.chunk_size, config.num_basis, degree=config.degree, vocab_size=config.beast_vocab_size,
                gripper_dims=tuple(config.gripper_dims),
            )  # fmt: skip
            config.tokenizer_json = fit_on_dataset(tokenizer, config.type, dataset_meta, dataset_stats)
        self.action_tokenizer = beast_processor(config)
        if self.action_tokenizer.action_dim != D or self.action_tokenizer.time_horizon != config.chunk_size:
            raise ValueError(
                f"`tokenizer_json` expected a tokenizer of chunks ({config.chunk_size}, {D}), got "
                f"({self.action_tokenizer.time_horizon}, {self.action_tokenizer.action_dim})"
            )
        if config.start_action_map is None and dataset_stats is not None and OBS_STATE in dataset_stats:
            config.start_action_map = start_action_map(self.action_space, dataset_stats, state_dim, D).tolist()
        self._start_map = torch.as_tensor(config.start_action_map or [[0.0] * D] * 2, dtype=torch.float32)
        self._pose_index = self.action_space.pose_index(D)
        repo_id, revision = split_hub_reference(config.text_tokenizer_name)
        self._paligemma_tokenizer = AutoTokenizer.from_pretrained(
            repo_id, trust_remote_code=config.trust_remote_code, add_eos_token=True, add_bos_token=False,
            revision=revision,
        )  # fmt: skip
        tok = self._paligemma_tokenizer
        self._prefix_ids = tok.encode("Action: ", add_special_tokens=False)
        self._end_ids = tok.encode("|")
        L = self.action_tokenizer.num_tokens
        needed = 1 + len(self._prefix_ids) + L + len(self._end_ids)
        if needed > config.max_action_tokens:
            raise ValueError(
                f"`max_action_tokens` expected >= {needed} (bos, 'Action: ', num_basis * D = {L} ids, '|'), "
                f"got {config.max_action_tokens}"
            )
        # PaliGemma ids of BEAST tokens 0 .. V - 1, as LeRobot's ActionTokenizerProcessorStep maps them
        self._id_top = tok.vocab_size - 1 - config.fast_skip_tokens
        self._id_low = self._id_top - (self.action_tokenizer.vocab_size - 1)
        if self._id_low <= max(self._prefix_ids + self._end_ids + [tok.bos_token_id]):
            raise ValueError(
                f"the text tokenizer's vocabulary ({tok.vocab_size}) is too small for "
                f"{self.action_tokenizer.vocab_size} BEAST ids above `fast_skip_tokens`={config.fast_skip_tokens}"
            )
        self.init_rtc_processor()
        self.model = PI0FastPytorch(config, rtc_processor=self.rtc_processor, paligemma_tokenizer=tok)
        if config.gradient_checkpointing:
            self.model.gradient_checkpointing_enable()
        self.model.to(config.device)
        self.reset()

    def reset(self) -> None:
        """Call at the start of every episode: the next chunk starts from the robot's pose."""
        super().reset()
        self.executor = ChunkExecutor(_DecodedChunks(self), replan_every=self.config.n_action_steps,
                                      start_action=self._start)  # fmt: skip

    @property
    def _action_queue(self) -> Any:
        """The actions computed and not yet served (the core executor's), where LeRobot 0.7's queue tools look."""
        return self.executor.queued_actions

    @_action_queue.setter
    def _action_queue(self, value: Any) -> None:  # pi0-FAST's reset sets its own; the executor keeps the queue
        pass

    def supports_rtc(self) -> bool:
        """True: real-time chunking's leftover is continued by BEAST's correction (:meth:`predict_action_chunk`)."""
        return True

    def _check_kwargs(self, kwargs: dict[str, Any]) -> None:
        unknown = sorted(set(kwargs) - {"noise", "temperature", "execution_horizon"})
        if unknown:
            raise TypeError(f"pi0_beast got unexpected keyword arguments {unknown}")

    # ------------------------------------------------------------------ training
    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """pi0-FAST's next-token loss (``autoregressive``), or each action id from its masked position (parallel)."""
        if self.config.decoding == "autoregressive":
            return super().forward(batch)
        images, img_masks = self._preprocess_images(batch)
        tokens, mask, codes = batch[ACTION_TOKENS], batch[ACTION_TOKEN_MASK], batch[ACTION_CODE_TOKEN_MASK]
        hidden = self._action_block_hidden(
            images, img_masks, batch[OBS_LANGUAGE_TOKENS], batch[OBS_LANGUAGE_ATTENTION_MASK], tokens, mask, codes
        )
        logits = self.model.paligemma_with_expert.paligemma.lm_head(hidden[codes])  # (n codes, vocab)
        loss = torch.nn.functional.cross_entropy(logits.float(), tokens[codes])
        return loss, {"loss": loss.item(), "ce_loss": loss.item()}

    def _action_block_hidden(
        self, images: list[Tensor], img_masks: list[Tensor], lang: Tensor, lang_mask: Tensor, tokens: Tensor,
        mask: Tensor, codes: Tensor,
    ) -> Tensor:  # fmt: skip
        """(B, A, width): the backbone's output over the action block, its action ids masked, attending both ways."""
        pad_id = self._paligemma_tokenizer.pad_token_id or 0
        masked = torch.where(codes, torch.full_like(tokens, pad_id), tokens)
        model = self.model
        embs, pad, att, _, n = model.embed_prefix_fast(images, img_masks, lang, lang_mask, masked, mask)
        att = att.clone()
        att[:, -n:, -n:] = pad[:, -n:, None] & pad[:, None, -n:]  # bidirectional within the action block
        q_proj = model.paligemma_with_expert.paligemma.model.language_model.layers[0].self_attn.q_proj
        embs = embs.to(q_proj.weight.dtype)
        (out, _), _ = model.paligemma_with_expert.forward(
            attention_mask=prepare_attention_masks_4d(att, dtype=embs.dtype),
            position_ids=torch.cumsum(pad, dim=1) - 1,
            past_key_values=None,
            inputs_embeds=[embs, None],
            use_cache=False,
            adarms_cond=[None, None],
        )
        return out[:, -n:]

    # ------------------------------------------------------------------ inference
    def _template(self, batch_size: int, device: torch.device) -> tuple[Tensor, Tensor, Tensor]:
        """A chunk's action block, ids unknown: tokens, mask, code mask (B, A), laid out as the processor does."""
        L = self.action_tokenizer.num_tokens
        head = [self._paligemma_tokenizer.bos_token_id, *self._prefix_ids]
        row = torch.tensor([*head, *([0] * L), *self._end_ids], device=device)
        codes = torch.zeros(len(row), dtype=torch.bool, device=device)
        codes[len(head) : len(head) + L] = True
        tokens = row.expand(batch_size, -1).clone()
        return tokens, torch.ones_like(tokens, dtype=torch.bool), codes.expand(batch_size, -1).clone()

    def _action_ids(self, batch: dict[str, Tensor], temperature: float) -> tuple[Tensor, Tensor]:
        """(B, N·D) PaliGemma ids of the chunk's action tokens, and (B,) whether each row is well formed."""
        images, img_masks = self._preprocess_images(batch)
        lang, lang_mask = batch[OBS_LANGUAGE_TOKENS], batch[OBS_LANGUAGE_ATTENTION_MASK]
        L, B = self.action_tokenizer.num_tokens, len(lang)
        if self.config.decoding == "parallel":
            tokens, mask, codes = self._template(B, lang.device)
            hidden = self._action_block_hidden(images, img_masks, lang, lang_mask, tokens, mask, codes)
            head = self.model.paligemma_with_expert.paligemma.lm_head
            logits = head(hidden[codes].reshape(B, L, -1))[..., self._id_low : self._id_top + 1]
            return logits.argmax(-1) + self._id_low, torch.ones(B, dtype=torch.bool, device=lang.device)
        P = len(self._prefix_ids)
        sample = self.model.sample_actions_fast_kv_cache if self.config.use_kv_cache else self.model.sample_actions_fast
        generated = sample(images, img_masks, lang, lang_mask, max_decoding_steps=P + L + 1, temperature=temperature)
        prefix = torch.tensor(self._prefix_ids, device=generated.device)
        ids = generated[:, P : P + L]
        ok = (generated[:, :P] == prefix).all(1) & ((ids >= self._id_low) & (ids <= self._id_top)).all(1)
        return ids, ok

    def _start(self, batch: dict[str, Tensor]) -> Tensor:
        return start_from_state(self._start_map, self._pose_index, batch[OBS_STATE].float())

    @torch.no_grad()
    def predict_action_chunk(
        self,
        batch: dict[str, Tensor],
        inference_delay: int = 0,
        prev_chunk_left_over: Tensor | None = None,
        **kwargs: Any,
    ) -> Tensor:
        """Standardised action chunks (B, chunk_size, D), each continuing from the last executed action.

        The previous chunk's action at ``n_action_steps - 1`` (what LeRobot's chunk runners and
        :meth:`select_action` execute of it), or the start action after :meth:`reset`. With
        real-time chunking (``prev_chunk_left_over`` (H, D) or (B, H, D), the first
        ``inference_delay`` of which run while this chunk is computed) the chunk starts from the
        leftover and passes through its ``inference_delay``-th action with its velocity (BEAST's
        correction, :meth:`beast.BeastTokenizer.continue_actions`). ``kwargs``: ``temperature``
        (default the config's), ``noise`` (unused), ``execution_horizon`` (the leftover is used as given).
        """
        self._check_kwargs(kwargs)
        self.eval()
        self._temperature = kwargs.get("temperature") or self.config.temperature
        if prev_chunk_left_over is None or not prev_chunk_left_over.numel():
            chunks = self.executor.predict_chunks(batch)
            self.executor.commit(chunks[:, : self.config.n_action_steps])
            return chunks.to(torch.float32)
        start = self._start(batch)
        leftover = leftover_batch(prev_chunk_left_over, inference_delay, len(start), self.config.chunk_size,
                                  start.device)  # fmt: skip
        chunks, _ = request_chunk(
            self.executor.model, batch, leftover[:, 0], committed=leftover[:, : int(inference_delay)],
            strategy="beast", motionless=start,
        )  # fmt: skip
        return chunks.to(torch.float32)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        """One action (B, D) per call; a new chunk every ``n_action_steps`` calls, continuing from the last served."""
        self._check_kwargs(kwargs)
        self.eval()
        self._temperature = kwargs.get("temperature") or self.config.temperature
        return self.executor.select_action_batch(batch).to(torch.float32)


class _DecodedChunks:
    """pi0_beast as the core chunk request sees a model: action ids from the backbone, decoded as BEAST chunks.

    ``predict_action_chunk(batch, init_action, return_valid=True)`` gives standardised chunks
    (B, T, D) whose first control point is ``init_action``, and which rows are well-formed BEAST
    sequences (the prefix ``"Action: "`` and only action ids); the hold of a row that is not, the
    continuation at a switch and the queue are :mod:`beast.policies.executor`'s, as for every policy.
    Velocities are per control step (``control_hz = 1``): the correction does not depend on the rate.
    """

    def __init__(self, policy: PI0BeastPolicy) -> None:
        self.policy = policy
        self.tokenizer = policy.action_tokenizer.tokenizer
        self.config = SimpleNamespace(
            chunk_size=policy.config.chunk_size, control_hz=1.0, action_space=policy.action_space,
            action_dim=policy.action_tokenizer.action_dim,
        )  # fmt: skip
        # BEAST splines: the executor's `beast` correction continues them; no guidance, not trained for delay
        self.capabilities = ChunkCapabilities(continuation=True)

    def eval(self) -> _DecodedChunks:
        return self

    def parameters(self) -> Any:
        return self.policy.parameters()

    def predict_action_chunk(self, batch: dict[str, Tensor], init_action: Tensor, return_valid: bool = True) -> Any:
        policy = self.policy
        ids, ok = policy._action_ids(batch, getattr(policy, "_temperature", None) or policy.config.temperature)
        tokens = (policy._id_top - ids).cpu().numpy()  # BEAST tokens, as ActionTokenizerProcessorStep mapped them
        actions, valid = policy.action_tokenizer.decode(
            tokens, init_action=init_action.double().cpu().numpy(), return_valid=True
        )
        chunks = torch.as_tensor(actions, dtype=torch.float64, device=init_action.device)
        return chunks, torch.as_tensor(valid, device=init_action.device) & ok.to(init_action.device)
