"""How well a checkpoint reproduces its own demonstrations' chunks, open loop, at the start and mid-episode.

For each recorded episode of an HDF5 dataset (the training demonstrations), the policy is reset
and given the recorded observation of step ``t``; the actions it then returns for that
observation (a whole chunk from our policies, or one per call from a LeRobot policy's queue until
``--steps`` have come) are compared with the recorded actions ``t .. t + steps - 1``: the mean
absolute error per DoF (raw units: radians for ALOHA's joints) and its maximum over the chunk's
first step. A policy that fits its data but fails in closed loop shows small errors here; one whose
first chunk is wrong shows it at ``t = 0``. Any checkpoint ``beast eval`` takes (ours, or a
LeRobot ``pretrained_model`` folder in the environment with the plugin)::

    .venv/bin/python benchmarks/chunk_open_loop.py outputs/act_why/act_constant_lr_transfer_cube \\
        data/aloha_transfer_cube.h5
    .venv-lerobot/bin/python benchmarks/chunk_open_loop.py \\
        outputs/lerobot_baselines/act-ours_transfer_cube_seed0/checkpoints/last/pretrained_model \\
        data/aloha_transfer_cube.h5

Prints one line per start step and writes nothing.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from beast.data import load_demonstrations
from beast.envs.builtin import load_policy


def chunk_actions(policy, obs: dict, steps: int) -> np.ndarray:
    """The first ``steps`` actions a freshly reset policy returns for one observation."""
    policy.reset()
    out: list[np.ndarray] = []
    while len(out) < steps:
        out.extend(np.asarray(policy.predict_chunk(obs), dtype=np.float64))
    return np.stack(out[:steps])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("data", type=Path, help="the HDF5 demonstrations (ours)")
    parser.add_argument("--starts", type=int, nargs="+", default=[0, 100, 200])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    policy = load_policy(args.checkpoint)
    demos = load_demonstrations(args.data)[: args.episodes]
    for t in args.starts:
        errors, first = [], []
        for demo in demos:
            if t + args.steps > len(demo):
                continue
            obs = {"qpos": demo.qpos[t], "env_state": demo.env_state[t]}
            pred = chunk_actions(policy, obs, args.steps)
            errors.append(np.abs(pred - demo.action[t : t + args.steps]).mean(0))
            first.append(np.abs(pred[0] - demo.action[t]).max())
        e = np.mean(errors, 0)
        print(f"t = {t}: {len(errors)} episodes, mean |error| {e.mean():.4f} (per DoF {np.round(e, 3).tolist()}), "
              f"first step max |error| {np.mean(first):.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
