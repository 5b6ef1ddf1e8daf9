"""Teacher-forced chunk errors of trained runs on scripted demonstrations: ours, or LeRobot's own policies.

    .venv/bin/python benchmarks/chunk_errors.py insertion [RUNS_DIR]
    .venv/bin/python benchmarks/chunk_errors.py insertion --runs RUN [RUN ...]   # any run folders
    .venv-lerobot/bin/python benchmarks/chunk_errors.py transfer_cube --data data/aloha_transfer_cube.h5 \
        --runs outputs/lerobot_baselines/act_transfer_cube_seed0/checkpoints/last/pretrained_model

Records 10 demonstrations with seeds 5000-5009 (unseen in training; or takes the first 10 episodes of
``--data``, for instance the training demonstrations), predicts the chunk at the start steps
0/100/200/300 from the demonstrated observations (the action before the chunk as ``init_action``),
and prints the mean absolute error of the arm joints in mrad: per start step, and per range of steps
within each of those chunks. A LeRobot ``pretrained_model`` folder (in the environment with the
plugin) runs as ``beast eval`` runs it: reset, then its own queue for the chunk's observation.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch

from beast.data import ChunkDataset, load_demonstrations
from beast.envs.aloha import ARM_JOINTS
from beast.envs.builtin import load_policy
from beast.envs.recording import record_demonstrations
from beast.policies.pretrained import from_pretrained

ARM = list(ARM_JOINTS)
RANGES = ((0, 10), (10, 40), (40, 70), (70, 100))


def lerobot_chunks(policy, batch: dict) -> torch.Tensor:
    """The chunks (B, 100, D) a LeRobot policy returns for each sample's observation, through its own queue."""
    out = []
    for qpos, env_state in zip(batch["qpos"].numpy(), batch["env_state"].numpy(), strict=True):
        policy.reset()
        actions: list = []
        while len(actions) < batch["action"].shape[1]:
            actions.extend(policy.predict_chunk({"qpos": qpos, "env_state": env_state}))
        out.append(np.stack(actions[: batch["action"].shape[1]]))
    return torch.as_tensor(np.stack(out), dtype=batch["action"].dtype)


def main(task: str, runs: list[Path], data_path: Path | None = None) -> None:
    torch.set_num_threads(1)
    path = data_path
    if path is None:
        path = Path(tempfile.mkdtemp()) / f"fresh_{task}.h5"
        record_demonstrations("aloha", [task], 10, path, seed=5000, progress=False)
    data = ChunkDataset(load_demonstrations(path)[:10], 100)
    for run in runs:
        lerobot = not (run / "policy.json").is_file()  # a LeRobot pretrained_model folder
        model = load_policy(run) if lerobot else from_pretrained(run)
        starts, along = {}, {}
        for t in (0, 100, 200, 300):
            batch = data.batch(np.flatnonzero(data.index[:, 1] == t))
            if lerobot:
                pred = lerobot_chunks(model, batch)
            else:
                pred = model.predict_action_chunk(batch, init_action=batch["prev_action"])
            err = (pred - batch["action"]).abs()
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
    parser.add_argument("--data", type=Path, help="demonstrations to measure on (default: 10 fresh ones)")
    args = parser.parse_args()
    main(args.task, args.runs or [args.root / f"{policy}_{args.task}" for policy in ("act", "beast-act")], args.data)
