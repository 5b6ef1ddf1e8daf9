import os

import numpy as np
import pytest
from hypothesis import settings

from beast import BeastTokenizer
from beast.data import smooth_chunks

settings.register_profile("default", max_examples=40, deadline=None)
# CI explores the same examples every run, so a red CI always reproduces.
settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True)
settings.register_profile("thorough", max_examples=1000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "default"))


@pytest.fixture(scope="session")
def chunks() -> np.ndarray:
    """(300, 20, 4) smooth chunks with a binary gripper in DoF 3; raw units scaled away from [-1, 1]."""
    x = smooth_chunks(300, 20, 4, seed=3, gripper_dims=(3,))
    return x * np.array([2.0, 0.5, 10.0, 1.0]) + np.array([1.0, -3.0, 0.0, 0.0])


@pytest.fixture(scope="session")
def tokenizer(chunks) -> BeastTokenizer:
    return BeastTokenizer(action_dim=4, seq_len=20, num_basis=8, gripper_dims=(3,)).fit(chunks)
