"""Data sources: built-in synthetic action chunks (real datasets arrive with the ALOHA work)."""

from beast.data.synthetic import smooth_chunks

__all__ = ["smooth_chunks"]
