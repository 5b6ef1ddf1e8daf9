"""What the policies that classify discrete action tokens share (BEAST-D, BEAST-F).

:class:`ActionTokensConfig` holds the tokenizer choice and the decoding mode,
:func:`make_tokenizer` builds the tokenizer, and :class:`TokenPolicy` implements the loss, the
metrics and the decoding to actions around a subclass's ``logits`` and ``predict_tokens``.

Classes of the output layer: the tokenizer's ``vocab_size`` token values, and for FAST one
more, ``eos``, which ends its variable-length sequences. FAST targets are ``[tokens, eos]``
right-padded with :data:`IGNORE` (skipped by the loss); predicted FAST sequences are padded
with ``-1`` after their ``eos``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import torch
import torch.nn.functional as F

from beast.policies.base import ChunkPolicy
from beast.policies.config import PolicyConfig, TokenizerFields
from beast.tokenizer_registry import TokenizerChoice, TokenizerSpec

__all__ = ["IGNORE", "ActionTokensConfig", "DiscreteTokenizer", "TokenPolicy", "make_tokenizer", "token_outputs"]

IGNORE = -100  # target of padded variable-length positions (cross-entropy's ignore_index)
DiscreteTokenizer = Any  # what a TokenPolicy classifies: any registered tokenizer (beast.tokenizer_registry)


@dataclass
class ActionTokensConfig(TokenizerFields, PolicyConfig):
    """Action tokens
    tokenizer: the action tokenizer, a registered one (:mod:`beast.tokenizer_registry`) with its
        own settings (:class:`~beast.tokenizer_registry.TokenizerChoice`): ``"beast"`` (N·D BEAST
        tokens; its settings are :class:`~beast.BeastConfig`'s: ``num_basis``, ``degree``,
        ``gripper_dims``, ``vocab_size``, ...), ``"binning"`` (T·D tokens of
        :class:`~beast.baselines.BinningTokenizer`, the paper's Binning baseline; ``vocab_size``),
        ``"fast"`` (variable-length DCT + BPE tokens of :class:`~beast.baselines.FastTokenizer`,
        ended by an ``eos`` class, autoregressive only; ``vocab_size``, ``scale``), or one registered
        since. ``policy.tokenizer=fast`` picks one, ``policy.tokenizer.num_basis=6`` sets a setting.
        This policy starts BEAST at ``num_basis`` 15 (:attr:`tokenizer_defaults`); no
        ``gripper_dims`` by default: ALOHA's grippers move in ramps (docs/tokenizer.md, grippers).
    decoding: ``"parallel"`` (one pass over learned action queries, bidirectional attention)
        or ``"autoregressive"`` (causal, teacher forcing, greedy decoding with a KV cache).
    fix_first_point: BEAST only: fix the first control point to the last executed action
        (targets are encoded with it, predictions decoded with it), so chunks join without a
        jump. The first chunk of an episode starts from the action space's start action (the
        pose for absolute actions, zero motion for deltas); off is the official LIBERO setting.
    Language
    instruction: what the policy is told when a batch carries no ``task`` strings (single-task
        data; BEAST-F's prompt, BEAST-D's ``clip``/``sentence`` embedding).
    """

    tokenizer: TokenizerChoice = "beast"  # type: ignore[assignment]  # a name or mapping, made a choice
    decoding: Literal["parallel", "autoregressive"] = "parallel"
    fix_first_point: bool = True
    instruction: str = ""

    def __post_init__(self) -> None:
        self.choose_tokenizer()
        super().__post_init__()
        spec = self.tokenizer.spec
        if spec.variable_length and self.decoding != "autoregressive":
            raise ValueError(f"`decoding` expected 'autoregressive' with tokenizer={self.tokenizer.name!r} "
                             "(its length varies)")  # fmt: skip
        self.check_tokenizer()

    @property
    def tokens_spec(self) -> TokenizerSpec:
        """The registered tokenizer :attr:`tokenizer` names."""
        return self.tokenizer.spec

    def language_from_data(self, tasks: tuple[str, ...]) -> dict[str, Any]:
        """``instruction`` from single-task data (see :meth:`PolicyConfig.language_from_data`)."""
        changes = dict(super().language_from_data(tasks))
        if len(tasks) == 1 and not self.instruction:
            changes["instruction"] = tasks[0]
        return changes

    @property
    def slots(self) -> int:
        """Token groups of D values (token ``k * D + d``: slot ``k``, DoF ``d``): N control points (BEAST), T
        steps (binning); for variable-length tokens, their bound over D."""
        return self.tokens_spec.num_tokens(self.action_dim, self.chunk_size, self.tokenizer.settings) // \
            self.action_dim  # fmt: skip

    @property
    def num_action_tokens(self) -> int:
        """Decoder positions per chunk: N·D (BEAST), T·D (binning), or a variable-length tokenizer's bound
        + 1 (``eos``; FAST: T·D + 1, since BPE never lengthens the T·D coefficients)."""
        spec = self.tokens_spec
        return spec.num_tokens(self.action_dim, self.chunk_size, self.tokenizer.settings) + spec.variable_length


def make_tokenizer(config: ActionTokensConfig) -> Any:
    """The (unfitted) tokenizer of a config: the registered one :attr:`~ActionTokensConfig.tokenizer` names."""
    return config.tokenizer.build(config.action_dim, config.chunk_size)


class TokenPolicy(ChunkPolicy):
    """Cross-entropy on action tokens and decoding to actions; subclasses provide the network.

    Subclasses call ``super().__init__(config, tokenizer)``, size their output layer with
    :attr:`num_classes` and implement ``logits(batch, tokens=None) -> (B, L, num_classes)``
    (teacher-forced on ``tokens`` when autoregressive; padded FAST positions hold ``eos``
    there) and ``_autoregressive_tokens(batch, use_cache) -> (B, L)`` (greedy, through
    :meth:`greedy_tokens`).

    Attributes
    ----------
    num_classes : int
        Output classes: the fitted tokenizer's ``vocab_size``, + 1 (``eos``) for FAST.
    eos : int or None
        FAST's end-of-sequence class (``vocab_size``); ``None`` for fixed-length tokens.

    A predicted FAST sequence that does not decode to T·D coefficients never becomes a made-up
    action: its chunk is NaN and the validity mask of :meth:`decode_tokens` /
    :meth:`predict_action_chunk` says so; the caller (:class:`~beast.policies.ChunkExecutor`)
    decides what to execute instead.
    """

    def __init__(self, config: ActionTokensConfig, tokenizer: DiscreteTokenizer | None) -> None:
        super().__init__(config)
        self.check_tokenizer(tokenizer, make_tokenizer(config))
        self.tokenizer = tokenizer
        self.spec = config.tokens_spec
        self.eos = tokenizer.vocab_size if self.spec.variable_length else None
        self.num_classes = tokenizer.vocab_size + (self.eos is not None)

    def logits(self, batch: dict[str, torch.Tensor], tokens: torch.Tensor | None = None) -> torch.Tensor:
        raise NotImplementedError

    @torch.no_grad()
    def predict_tokens(self, batch: dict[str, torch.Tensor], *, use_cache: bool = True) -> torch.Tensor:
        """(B, L) greedy tokens: one bidirectional pass, or L causal steps (with or without the KV cache).

        FAST: until every sequence has emitted ``eos`` (at most ``num_action_tokens``), ``-1``
        from each one's ``eos`` on.
        """
        if self.config.decoding == "parallel":
            return self.logits(batch).argmax(-1)
        return self._autoregressive_tokens(batch, use_cache)

    def _autoregressive_tokens(self, batch: dict[str, torch.Tensor], use_cache: bool) -> torch.Tensor:
        """Greedy tokens step by step (subclasses build ``next_logits`` for :meth:`greedy_tokens`)."""
        raise NotImplementedError

    def target_tokens(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """(B, L) int64 targets of the demonstrated chunks.

        BEAST: the first control point at the previous action (``fix_first_point``); FAST:
        ``[tokens, eos]`` padded with :data:`IGNORE` to the longest in the batch.
        """
        cfg = self.config
        if self.spec.continuity:
            init = batch["prev_action"] if cfg.fix_first_point else None
            return self.tokenizer.encode(batch["action"], init_action=init)
        if not self.spec.variable_length:
            return self.tokenizer.encode(batch["action"])
        rows = self.tokenizer.encode(batch["action"])
        out = torch.full((len(rows), max(len(r) for r in rows) + 1), IGNORE, dtype=torch.long)
        for i, r in enumerate(rows):
            out[i, : len(r)] = r.cpu()
            out[i, len(r)] = self.eos
        return out.to(batch["action"].device)

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """Training loss (mean cross-entropy per token, nats) and metrics as floats.

        ``accuracy``: of the argmax tokens (FAST: over its real positions, ``eos`` included);
        ``l1``: mean/std-unit L1 of the chunk decoded from them (padded steps masked;
        teacher-forced for the autoregressive variants; FAST: over the chunks that decode, with
        ``decodable`` their fraction).
        """
        tokens = self.target_tokens(batch)
        real = tokens != IGNORE
        logits = self.logits(batch, tokens.masked_fill(~real, self.eos or 0))
        loss = F.cross_entropy(logits.flatten(0, 1).float(), tokens.flatten(), ignore_index=IGNORE)
        info = {"ce": float(loss.detach())}
        with torch.no_grad():
            pred = logits.argmax(-1)
            info["accuracy"] = float((pred == tokens)[real].float().mean())
            if self.eos is not None:  # read each sequence up to its own predicted eos
                pred = self._cut_at_eos(pred)
            chunk, ok = self._decode(pred, batch["prev_action"])
            valid = (~batch["action_is_pad"] & ok[:, None]).unsqueeze(-1).to(chunk.dtype)
            err = (self.action_norm(chunk) - self.action_norm(batch["action"])).abs().nan_to_num()
            info["l1"] = float((err * valid).sum() / (valid.sum() * chunk.shape[-1]).clamp_min(1))
            if self.eos is not None:
                info["decodable"] = float(ok.float().mean())
        return loss, info

    def greedy_tokens(self, next_logits: Callable[[torch.Tensor | None, int], torch.Tensor]) -> torch.Tensor:
        """(B, L) greedy tokens from ``next_logits(previous_token, i)``, the (B, num_classes) logits of position ``i``.

        ``previous_token`` is ``None`` at ``i = 0``. Stops after ``num_action_tokens`` positions or,
        for FAST, once every sequence has emitted ``eos``; FAST rows hold ``-1`` from their ``eos`` on.
        """
        ended, out, token = None, [], None
        for i in range(self.config.num_action_tokens):
            token = next_logits(token, i).argmax(-1)  # (B,)
            out.append(token)
            if self.eos is not None:
                ended = (token == self.eos) if ended is None else ended | (token == self.eos)
                if ended.all():
                    break
        tokens = torch.stack(out, dim=1)
        return tokens if self.eos is None else self._cut_at_eos(tokens)

    def _cut_at_eos(self, tokens: torch.Tensor) -> torch.Tensor:
        """FAST sequences with ``-1`` from their first ``eos`` on."""
        after = (tokens == self.eos).int().cumsum(-1) > 0
        return tokens.masked_fill(after, -1)

    def _decode(
        self, tokens: torch.Tensor, init_action: torch.Tensor | None, init_velocity: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(chunks (B, T, D) float32, decodable (B,) bool); undecodable FAST rows are NaN."""
        cfg = self.config
        if self.spec.variable_length:
            lengths = (tokens >= 0).sum(-1).cpu().numpy()
            chunk, ok = self.tokenizer.decode(tokens, lengths=lengths, on_error="mask", dtype=torch.float32)
            return chunk, torch.as_tensor(ok, device=chunk.device)
        if not self.spec.continuity:  # no continuity constraint to apply
            chunk = self.tokenizer.decode(tokens, dtype=torch.float32)
        else:
            chunk = self.tokenizer.decode(
                tokens,
                init_action=init_action if cfg.fix_first_point else None,
                init_velocity=init_velocity if cfg.fix_first_point else None,
                duration=cfg.chunk_size / cfg.control_hz if init_velocity is not None else None,
                dtype=torch.float32,
            )
        return chunk, torch.ones(len(chunk), dtype=torch.bool, device=chunk.device)

    def decode_tokens(
        self, tokens: torch.Tensor, init_action: torch.Tensor | None, init_velocity: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw chunks (B, T, D) float32 from tokens (B, L), and which of them are valid, (B,) bool.

        BEAST fixes the first control point to ``init_action`` (B, D) and, with
        ``init_velocity``, the second (C1); binning and FAST ignore both. A FAST sequence that
        does not decode gives a NaN chunk and ``False``; every other chunk is valid.
        """
        return self._decode(tokens, init_action, init_velocity)

    @torch.no_grad()
    def predict_action_chunk(
        self,
        batch: dict[str, torch.Tensor],
        init_action: torch.Tensor | None = None,
        init_velocity: torch.Tensor | None = None,
        *,
        return_valid: bool = False,
    ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """Raw action chunks (B, T, D) float32; with ``return_valid`` also the validity mask (B,) bool.

        ``init_action`` (B, D): the last executed actions, where BEAST fixes the first control
        point (default: the episode's start action, :meth:`start_action`); ``init_velocity``
        (B, D) raw units per second also fixes the second (C1). Binning ignores both. A FAST
        output that does not decode is a NaN chunk, marked invalid (see :meth:`decode_tokens`).
        """
        tokens = self.predict_tokens(batch)
        if init_action is None:
            init_action = self.start_action(batch)
        chunk, valid = self.decode_tokens(tokens, init_action, init_velocity)
        return (chunk, valid) if return_valid else chunk


def token_outputs(config: ActionTokensConfig) -> tuple[str, int]:
    """What a token policy outputs per chunk, and its forward passes (1 parallel, one per token autoregressive)."""
    passes = config.num_action_tokens if config.decoding == "autoregressive" else 1
    what = "values" if config.decoding == "regression" else "tokens"
    return f"{config.num_action_tokens} {what}", passes
