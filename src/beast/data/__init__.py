"""Data: built-in synthetic actions, episodes from files (ACT's HDF5, LeRobot v3, .npy/.npz) and training chunks."""

from beast.data.chunks import ChunkDataset
from beast.data.episodes import (
    Episode,
    cache_images,
    load_demonstrations,
    load_episodes,
    read_action_space,
    sliding_chunks,
    synthetic_episodes,
)
from beast.data.synthetic import smooth_chunks

__all__ = [
    "ChunkDataset",
    "Episode",
    "cache_images",
    "load_demonstrations",
    "load_episodes",
    "read_action_space",
    "sliding_chunks",
    "smooth_chunks",
    "synthetic_episodes",
]
