"""Neural network building blocks shared by the experiments and policies."""

from beast.models.transformer import KVCache, Transformer, TransformerConfig

__all__ = ["KVCache", "Transformer", "TransformerConfig"]
