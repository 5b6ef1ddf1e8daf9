"""Configuration of BEAST-F: Florence-2 predicting discrete BEAST tokens (the paper's VLA)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from beast._config import bounded
from beast.policies.tokens import ActionTokensConfig

__all__ = ["BeastFConfig"]


@dataclass
class BeastFConfig(ActionTokensConfig):
    """BEAST-F (the paper's Figure 6) and its autoregressive and binning variants on the same Florence-2.

    Observations, output and inference fields: see :class:`~beast.policies.config.PolicyConfig`;
    ``obs`` must be ``"pixels"``. Each camera image is resized to ``vlm_image_size`` and
    encoded by Florence-2's DaViT into (H/32)(W/32) + 1 tokens.

    Model
        vlm: hub id or local folder of Florence-2 weights (``florence-community/Florence-2-base``,
            ``-large``), or ``"tiny"`` (random, 2.1 M parameters; tests and CPU runs).
        vlm_image_size: (H, W) fed to DaViT (the official code: 224x224 on CALVIN).
        freeze_vision: keep the DaViT weights fixed (the paper fine-tunes everything).
    Encoder input
        ``[image tokens of every camera, proprio token, prompt tokens]``. The prompt follows the
        official code: ``"Agent Type: {agent}, Action Space: {prompt_action_space},  Task Instruction:
        {instruction}"`` (``prompt_action_space``: the words of the prompt; the actions themselves
        are described by ``action_space``), with the sample's ``task`` from the batch as the instruction when it
        has one, else ``instruction``.
        agent, prompt_action_space: the words of the prompt's agent type and action space.
        max_prompt_tokens: longer prompts are cut (77 as the official code, for Florence-2's BPE;
            the tiny model's byte-level tokenizer spends one token per character).
        use_proprio: add the joint positions as one token (a linear map of the standardised
            ``qpos``): the paper's "Pr"; the official code never feeds it.
    Action tokens (see :class:`~beast.policies.tokens.ActionTokensConfig`)
        decoding: ``"parallel"`` (N·D learnable action embeddings as decoder inputs, a fully
            bidirectional decoder self-attention mask, one pass) or ``"autoregressive"``
            (causal decoder, teacher forcing, greedy decoding with the KV cache).
        action_id_offset: first of the ``vocab_size`` consecutive language-model ids that stand
            for the action tokens; default the id of ``<loc_0>``, so the bins are Florence-2's
            ``<loc_0>``..``<loc_255>`` location tokens (docs/policies.md, BEAST-F). Logits are restricted
            to these ids (and ``</s>`` for FAST's ``eos``).
        tokenizer: FAST starts at ``vocab_size`` 1000 here (:attr:`tokenizer_defaults`), so that
            its BPE ids fit Florence-2's 1000 ``<loc>`` tokens; more is refused.
    """

    tokenizer_defaults: ClassVar[Mapping[str, Mapping[str, Any]]] = {
        "beast": {"num_basis": 15}, "fast": {"vocab_size": 1000}
    }  # fmt: skip

    obs: Literal["state", "pixels"] = "pixels"
    vlm: str = "florence-community/Florence-2-base"
    vlm_image_size: tuple[int, int] = bounded((224, 224), ge=32)
    freeze_vision: bool = False
    use_proprio: bool = True
    agent: str = "2-arm ALOHA"
    prompt_action_space: str = "Joint Position"
    max_prompt_tokens: int = bounded(77, ge=1)
    action_id_offset: int | None = bounded(None, ge=0)

    type: str = field(default="beast-f", init=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.obs != "pixels":
            raise ValueError(f"`obs` expected 'pixels' (BEAST-F reads camera images), got {self.obs!r}")
        if self.tokenizer.name == "fast" and self.tokenizer.settings["vocab_size"] > 1000:
            raise ValueError("`tokenizer.vocab_size` expected <= 1000 with FAST (Florence-2 has 1000 <loc> tokens), "
                             f"got {self.tokenizer.settings['vocab_size']}")  # fmt: skip

    @classmethod
    def upgrade(cls, data: dict[str, Any], *, warn: bool = False) -> dict[str, Any]:
        """Also BEAST-F's configs saved when ``prompt_action_space`` was called ``action_space`` (a string)."""
        if isinstance(data.get("action_space"), str):
            data["prompt_action_space"] = data.pop("action_space")
        return super().upgrade(data, warn=warn)

    def prompt(self, instruction: str) -> str:
        """The encoder's text for one instruction (the official code's format)."""
        return f"Agent Type: {self.agent}, Action Space: {self.prompt_action_space},  Task Instruction: {instruction}"
