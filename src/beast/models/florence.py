"""Florence-2 through the classes native to ``transformers`` (extra ``[vlm]``), real or tiny and random.

``load_florence(name)`` returns the model and its text tokenizer:

* a hub id (``florence-community/Florence-2-base``, ``-large``) or a local folder saved with
  ``save_pretrained``: the real weights (``Florence2ForConditionalGeneration``) and its
  tokenizer (BART's, with Florence-2's ``<loc_0>``..``<loc_999>`` tokens);
* ``"tiny"``: a 2.1 M-parameter random configuration (DaViT depths 1/1/1/1, BART 128 wide with 2 + 2
  layers) and a byte-level tokenizer that has ``<loc_0>``..``<loc_999>`` too, for tests and CPU
  runs. Nothing is downloaded.
* ``"random-base"``, ``"random-large"``: Florence-2-base / -large's architecture (0.23 B /
  0.77 B parameters, the 51,289-id vocabulary) with random weights and the byte-level tokenizer:
  for speed measurements without hub access, never for results.
"""

from __future__ import annotations

from typing import Any

from beast.errors import MissingDependencyError, require

__all__ = ["FLORENCE_IMAGE_MEAN", "FLORENCE_IMAGE_STD", "RANDOM_SIZES", "TINY", "load_florence", "random_florence"]

TINY = "tiny"
# Florence-2's image processor normalisation (ImageNet statistics).
FLORENCE_IMAGE_MEAN = (0.485, 0.456, 0.406)
FLORENCE_IMAGE_STD = (0.229, 0.224, 0.225)
_TINY_LOC_TOKENS = 1000  # as the real tokenizer: room for FAST's BPE vocabulary


def _require_transformers() -> Any:
    transformers = require("transformers", "BEAST-F (Florence-2)")
    if not hasattr(transformers, "Florence2ForConditionalGeneration"):
        raise MissingDependencyError(
            f"BEAST-F needs the native Florence-2 classes of transformers >= 5 (installed {transformers.__version__})"
        )
    return transformers


def _byte_tokenizer() -> Any:
    """BART-style specials, the 256 byte symbols and ``<loc_0>``..``<loc_999>``: a real tokenizer with no merges."""
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers, processors
    from transformers import PreTrainedTokenizerFast

    specials = ["<s>", "<pad>", "</s>", "<unk>"]
    symbols = specials + sorted(pre_tokenizers.ByteLevel.alphabet())  # alphabet() has no fixed order
    raw = Tokenizer(models.BPE({s: i for i, s in enumerate(symbols)}, merges=[], unk_token="<unk>"))
    raw.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    raw.decoder = decoders.ByteLevel()
    raw.post_processor = processors.TemplateProcessing(single="<s> $A </s>", special_tokens=[("<s>", 0), ("</s>", 2)])
    tok = PreTrainedTokenizerFast(
        tokenizer_object=raw, bos_token="<s>", eos_token="</s>", pad_token="<pad>", unk_token="<unk>"
    )
    tok.add_tokens([f"<loc_{i}>" for i in range(_TINY_LOC_TOKENS)], special_tokens=True)
    tok.add_tokens(["<image>"], special_tokens=True)
    return tok


# Architectures: (DaViT embed dims, heads = groups, depths, projection; BART width, layers, heads, ffn; vocabulary).
RANDOM_SIZES: dict[str, tuple] = {
    TINY: ((32, 64, 96, 128), (2, 2, 4, 4), (1, 1, 1, 1), 128, 128, 2, 4, 256, None),
    "random-base": ((128, 256, 512, 1024), (4, 8, 16, 32), (1, 1, 9, 1), 768, 768, 6, 12, 3072, 51289),
    "random-large": ((256, 512, 1024, 2048), (8, 16, 32, 64), (1, 1, 9, 1), 1024, 1024, 12, 16, 4096, 51289),
}


def random_florence(size: str = TINY, seed: int = 0) -> tuple[Any, Any]:
    """A randomly initialised Florence-2 of one of :data:`RANDOM_SIZES` and the byte-level tokenizer.

    Seeds torch's global generator with ``seed`` (:func:`load_florence` restores it afterwards).
    """
    import torch

    tf = _require_transformers()
    if size not in RANDOM_SIZES:
        raise ValueError(f"`size` expected one of {sorted(RANDOM_SIZES)}, got {size!r}")
    dims, heads, depths, projection, width, layers, n_head, ffn, vocab = RANDOM_SIZES[size]
    tokenizer = _byte_tokenizer()
    vision = tf.Florence2VisionConfig(
        depths=list(depths), embed_dim=list(dims), num_heads=list(heads), num_groups=list(heads),
        window_size=7 if size == TINY else 12, projection_dim=projection,
    )  # fmt: skip
    text = tf.BartConfig(
        d_model=width, encoder_layers=layers, decoder_layers=layers, encoder_ffn_dim=ffn, decoder_ffn_dim=ffn,
        encoder_attention_heads=n_head, decoder_attention_heads=n_head, vocab_size=vocab or len(tokenizer),
        max_position_embeddings=1024, pad_token_id=1, bos_token_id=0, eos_token_id=2, decoder_start_token_id=2,
        dropout=0.0 if size == TINY else 0.1,
    )  # fmt: skip
    config = tf.Florence2Config(
        vision_config=vision, text_config=text, image_token_id=tokenizer.convert_tokens_to_ids("<image>")
    )
    torch.manual_seed(seed)
    return tf.Florence2ForConditionalGeneration(config), tokenizer


def load_florence(name: str) -> tuple[Any, Any]:
    """(model, text tokenizer) of a hub id, a local folder or a random size; see the module docstring.

    The caller's torch random state is left as it was (first imports of transformers draw from it).
    """
    import torch

    with torch.random.fork_rng():
        return _load_florence(name)


def _load_florence(name: str) -> tuple[Any, Any]:
    if name in RANDOM_SIZES:
        return random_florence(name)
    tf = _require_transformers()
    try:
        model = tf.Florence2ForConditionalGeneration.from_pretrained(name)
        tokenizer = tf.AutoTokenizer.from_pretrained(name)
    except OSError as exc:
        raise ValueError(
            f"`vlm` {name!r}: could not load Florence-2 weights and tokenizer (a hub id such as "
            f"'florence-community/Florence-2-base' needs hub access; or a folder saved with save_pretrained): {exc}"
        ) from None
    return model, tokenizer
