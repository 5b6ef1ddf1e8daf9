"""Reconstruction error of ALOHA's grippers as binary `gripper_dims` versus as ordinary DoFs.

    .venv/bin/python benchmarks/aloha_gripper_encoding.py

Tokenizer fitted on the first 40 demonstrations of each task, evaluated on every 10th
100-step window of the other 10 (continuous round trip, raw units).
"""

from __future__ import annotations

import numpy as np

from beast import BeastTokenizer
from beast.data import load_episodes, sliding_chunks

ARM, GRIPPERS = [0, 1, 2, 3, 4, 5, 7, 8, 9, 10, 11, 12], [6, 13]

for task in ("transfer_cube", "insertion"):
    episodes = load_episodes(f"data/aloha_{task}.h5")
    held_out, train = sliding_chunks(episodes[40:], 100, 10), np.concatenate(episodes[:40])
    for n in (10, 15, 20):
        for grip in ((), (6, 13)):
            tok = BeastTokenizer(action_dim=14, seq_len=100, num_basis=n, gripper_dims=grip).fit(train)
            err = (tok.decode_continuous(tok.encode_continuous(held_out)) - held_out) ** 2
            print(
                f"{task} N={n} gripper_dims={grip}: arm MSE {err[..., ARM].mean():.2e}, "
                f"gripper MSE {err[..., GRIPPERS].mean():.2e}"
            )
