"""Data: built-in synthetic actions, episode files (.npy, .npz, ACT's HDF5) and chunking."""

from beast.data.episodes import load_episodes, sliding_chunks, synthetic_episodes
from beast.data.synthetic import smooth_chunks

__all__ = ["load_episodes", "sliding_chunks", "smooth_chunks", "synthetic_episodes"]
