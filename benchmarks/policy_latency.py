"""Inference latency per chunk of trained runs, side by side in one process (batch 1, CPU).

    .venv/bin/python benchmarks/policy_latency.py outputs/aloha_policies/act_transfer_cube \
        outputs/aloha_policies/beast-act_transfer_cube

Times ``predict_action_chunk`` on the first observations of the run's own demonstrations
(median of 200 calls after 20 warm-up calls, interleaved round by round so that machine noise
hits every run alike) and prints ms per chunk and actions per second.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from beast.data import ChunkDataset, load_demonstrations
from beast.policies.pretrained import from_pretrained


def main(runs: list[str], calls: int = 200, threads: int = 1) -> None:
    torch.set_num_threads(threads)
    models, batches = [], []
    for run in runs:
        model = from_pretrained(run)
        cfg = json.loads((Path(run) / "config.json").read_text())
        cameras = model.config.cameras if model.config.obs == "pixels" else ()
        episodes = load_demonstrations(cfg["data"], cameras=cameras)[:1]
        data = ChunkDataset(episodes, model.config.chunk_size, cameras=cameras)
        models.append(model)
        batches.append(data.batch(np.arange(1)))
    times = [[] for _ in runs]
    with torch.no_grad():
        for i in range(calls + 20):
            for k, (model, batch) in enumerate(zip(models, batches, strict=True)):
                start = time.perf_counter()
                model.predict_action_chunk(batch)
                if i >= 20:
                    times[k].append(time.perf_counter() - start)
    print(f"| run | outputs | ms per chunk (median) | actions/s | threads {threads} |\n|---|---|---|---|---|")
    for run, model, t in zip(runs, models, times, strict=True):
        ms = 1e3 * float(np.median(t))
        outputs = getattr(model.config, "num_basis", model.config.chunk_size)
        print(f"| {Path(run).name} | {outputs} | {ms:.2f} | {model.config.chunk_size / ms * 1e3:.0f} | |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="+", help="run folders of beast train")
    parser.add_argument("--calls", type=int, default=200, help="timed calls per run")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    args = parser.parse_args()
    main(args.runs, args.calls, args.threads)
