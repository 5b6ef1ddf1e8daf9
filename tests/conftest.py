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


def _tiny_demonstrations(num_episodes: int = 4, steps: int = 40, image_hw: tuple[int, int] = (32, 32)) -> list[dict]:
    """ALOHA-shaped episodes (14-D joints, 7-D object pose, a top camera) with smooth random motion."""
    rng = np.random.default_rng(0)
    episodes = []
    for i in range(num_episodes):
        action = smooth_chunks(1, steps, 14, seed=i)[0] * 0.5
        qpos = np.concatenate([action[:1], action[:-1]])  # the joints follow the commands one step late
        env_state = np.repeat(rng.uniform(-0.1, 0.1, (1, 7)), steps, axis=0)
        images = {"top": rng.integers(0, 255, (steps, *image_hw, 3), dtype=np.uint8)}
        episodes.append(dict(action=action, qpos=qpos, qvel=np.zeros_like(qpos), env_state=env_state, images=images))
    return episodes


@pytest.fixture(scope="session")
def demos_h5(tmp_path_factory):
    """A tiny ACT-layout HDF5 file of 4 episodes x 40 steps."""
    from beast.data.hdf5 import write_episodes

    path = tmp_path_factory.mktemp("demos") / "tiny.h5"
    from beast.action_space import ActionSpace

    space = ActionSpace(kind="absolute", gripper_dims=(6, 13)).to_json()  # what beast record-demos stores for ALOHA
    return write_episodes(path, _tiny_demonstrations(), {"task": "transfer_cube", "fps": 50, "action_space": space})
