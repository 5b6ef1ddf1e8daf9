"""Teacher-forced chunk errors of trained ACT and BEAST-ACT runs on fresh scripted demonstrations.

    .venv/bin/python benchmarks/chunk_errors.py insertion [RUNS_DIR]
    .venv/bin/python benchmarks/chunk_errors.py insertion --runs RUN [RUN ...]   # any run folders

Records 10 demonstrations with seeds 5000-5009 (unseen in training), predicts the chunk at the
start steps 0/100/200/300 from the demonstrated observations (the action before the chunk as
``init_action``), and prints the mean absolute error of the arm joints in mrad: per start step,
and per range of steps within each of those chunks.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch

from beast.data import ChunkDataset, load_demonstrations
from beast.envs.aloha import ARM_JOINTS
from beast.envs.recording import record_demonstrations
from beast.policies.pretrained import from_pretrained

ARM = list(ARM_JOINTS)
RANGES = ((0, 10), (10, 40), (40, 70), (70, 100))


def main(task: str, runs: list[Path]) -> None:
    torch.set_num_threads(1)
    path = Path(tempfile.mkdtemp()) / f"fresh_{task}.h5"
    record_demonstrations("aloha", [task], 10, path, seed=5000, progress=False)
    data = ChunkDataset(load_demonstrations(path), 100)
    for run in runs:
        model = from_pretrained(run)
        starts, along = {}, {}
        for t in (0, 100, 200, 300):
            batch = data.batch(np.flatnonzero(data.index[:, 1] == t))
            err = (model.predict_action_chunk(batch, init_action=batch["prev_action"]) - batch["action"]).abs()
            starts[t] = round(1e3 * float(err[..., ARM].mean()), 1)
            along[t] = [round(1e3 * float(err[:, a:b][..., ARM].mean()), 1) for a, b in RANGES]
        print(f"{task} {run}: at chunk starts {starts} mrad; along each chunk, steps {RANGES}: {along} mrad")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("task", nargs="?", default="insertion", help="transfer_cube or insertion")
    parser.add_argument(
        "root", nargs="?", type=Path, default=Path("outputs/aloha_policies"), help="aloha_policies.sh output"
    )
    parser.add_argument("--runs", nargs="+", type=Path, help="run folders (instead of ROOT's act and beast-act)")
    args = parser.parse_args()
    main(args.task, args.runs or [args.root / f"{policy}_{args.task}" for policy in ("act", "beast-act")])
