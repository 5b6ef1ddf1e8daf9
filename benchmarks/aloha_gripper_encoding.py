"""Reconstruction error of ALOHA's grippers as binary `gripper_dims` versus as ordinary DoFs.

    .venv/bin/python benchmarks/aloha_gripper_encoding.py

Tokenizer fitted on the first 40 demonstrations of each task, evaluated on every 10th
100-step window of the other 10 (continuous round trip, raw units).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from beast import BeastTokenizer
from beast.data import load_episodes, sliding_chunks
from beast.envs.aloha import ARM_JOINTS, GRIPPER_JOINTS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data-dir", type=Path, default=Path("data"), help="folder with aloha_<task>.h5")
    args = parser.parse_args()
    arm, grippers = list(ARM_JOINTS), list(GRIPPER_JOINTS)
    for task in ("transfer_cube", "insertion"):
        episodes = load_episodes(args.data_dir / f"aloha_{task}.h5")
        held_out, train = sliding_chunks(episodes[40:], 100, 10), np.concatenate(episodes[:40])
        for n in (10, 15, 20):
            for grip in ((), GRIPPER_JOINTS):
                tok = BeastTokenizer(action_dim=14, seq_len=100, num_basis=n, gripper_dims=grip).fit(train)
                err = (tok.decode_continuous(tok.encode_continuous(held_out)) - held_out) ** 2
                print(
                    f"{task} N={n} gripper_dims={grip}: arm MSE {err[..., arm].mean():.2e}, "
                    f"gripper MSE {err[..., grippers].mean():.2e}"
                )


if __name__ == "__main__":
    main()
