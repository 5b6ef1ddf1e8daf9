"""A tiny, randomly initialised PaliGemma for LeRobot's pi0-FAST code on a CPU (no weights can be downloaded here).

``apply()`` shrinks what ``lerobot.policies.pi0_fast.modeling_pi0_fast`` builds, for ``pi0_fast`` and
``pi0_beast`` alike: a Gemma of ``WIDTH`` x ``DEPTH`` and a one-layer SigLIP with 56-pixel patches (16
image tokens), the vocabulary cut to ``VOCAB`` ids (what the stand-in text tokenizer of the tests
uses). Everything else (attention masks, training loss, decoding, processors) is LeRobot's code.
As a command, it runs a LeRobot console script under the patch::

    python tiny_paligemma.py lerobot-train --policy.type=pi0_beast ...
"""

from __future__ import annotations

import sys

WIDTH, DEPTH, HEADS, HEAD_DIM, VOCAB = 64, 2, 2, 32, 2048


def apply() -> None:
    import lerobot.policies.pi0_fast.modeling_pi0_fast as pi0_fast

    tiny = pi0_fast.GemmaConfig(width=WIDTH, depth=DEPTH, mlp_dim=2 * WIDTH, num_heads=HEADS, num_kv_heads=1,
                                head_dim=HEAD_DIM)  # fmt: skip
    pi0_fast.get_gemma_config = lambda variant: tiny
    full = pi0_fast.PaliGemmaForConditionalGenerationWithPiGemma

    class TinyPaliGemma(full):
        def __init__(self, config):
            vision = config.vision_config
            vision.hidden_size, vision.intermediate_size, vision.num_hidden_layers = 32, 64, 1
            vision.num_attention_heads, vision.patch_size, vision.image_size = 2, 56, 224
            vision.projection_dim = WIDTH
            config.text_config.vocab_size = config._vocab_size = VOCAB
            config.image_token_index = VOCAB - 1
            super().__init__(config)

    pi0_fast.PaliGemmaForConditionalGenerationWithPiGemma = TinyPaliGemma


if __name__ == "__main__":
    from importlib.metadata import entry_points

    apply()
    name, sys.argv = sys.argv[1], sys.argv[1:]
    (script,) = [e for e in entry_points(group="console_scripts") if e.name == name]
    sys.exit(script.load()())
