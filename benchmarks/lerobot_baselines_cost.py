"""What each success rate costs: training steps per second and latency per chunk, LeRobot's ACT and Diffusion
Policy against our ACT, on the same LeRobot export, one thread each, measured in one run.

Run it in the LeRobot environment (``make test-lerobot LEROBOT=0.4.4`` creates it; ``beast`` is installed there):

    .venv-lerobot/bin/python benchmarks/lerobot_baselines_cost.py [--data data/lerobot/aloha_transfer_cube]
        [--steps 100] [--out outputs/lerobot_baselines_cost]

Training: ``beast train --policy act --preset cpu`` and ``lerobot-train`` with the settings of
``benchmarks/lerobot_baselines.sh``, ``--steps`` steps of batch 16 each, one after the other, one thread
(steps per second from each trainer's own log, the first logged window left out). Latency: each trained
policy, one thread, one observation of the export, the median of 30 chunk predictions (ours: a new chunk
through ``predict_chunk``; LeRobot's: ``predict_action_chunk`` with its observation queue filled, as
``select_action`` calls it). Prints a Markdown table and writes ``cost.json``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

BIN = Path(sys.executable).parent
LEROBOT_SIZES = {  # as benchmarks/lerobot_baselines.sh
    "act": ["--policy.chunk_size=100", "--policy.n_action_steps=100", "--policy.dim_model=128", "--policy.n_heads=4",
            "--policy.dim_feedforward=512"],
    "diffusion": ["--policy.down_dims=[128,256,512]", "--policy.noise_scheduler_type=DDIM",
                  "--policy.num_inference_steps=10"],
}  # fmt: skip
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1"}


def train_ours(data: Path, out: Path, steps: int) -> float:
    cmd = [str(BIN / "beast"), "train", "--policy", "act", "--data", str(data), "--out", str(out), "--preset", "cpu",
           "--steps", str(steps), "--overwrite", "train.num_threads=1", "train.log_every=10",
           f"train.save_every={steps}", "train.warmup_steps=0"]  # fmt: skip
    subprocess.run(cmd, check=True, capture_output=True, env=ENV)
    with (out / "metrics.csv").open() as fh:
        rates = [float(r["steps_per_s"]) for r in csv.DictReader(fh)]
    return statistics.median(rates[1:] or rates)


def train_lerobot(policy: str, data: Path, out: Path, steps: int) -> float:
    import lerobot

    tracker = "trackio" if tuple(int(p) for p in lerobot.__version__.split(".")[:2]) >= (0, 7) else "wandb"
    cmd = [str(BIN / "lerobot-train"), f"--dataset.repo_id=local/{data.name}", f"--dataset.root={data}",
           f"--policy.type={policy}", "--policy.device=cpu", "--policy.push_to_hub=false", *LEROBOT_SIZES[policy],
           f"--steps={steps}", "--batch_size=16", "--num_workers=0", f"--save_freq={steps}", "--log_freq=10",
           f"--{tracker}.enable=false", f"--output_dir={out}"]  # fmt: skip
    if out.exists():
        import shutil

        shutil.rmtree(out)
    proc = subprocess.run(cmd, check=True, capture_output=True, text=True, env=ENV)
    windows = re.findall(r"updt_s:([0-9.]+) data_s:([0-9.]+)", proc.stdout + proc.stderr)
    seconds = [float(u) + float(d) for u, d in windows]
    return 1 / statistics.median(seconds[1:] or seconds)


def latency_ours(run: Path, data: Path) -> float:
    from beast.data import load_demonstrations
    from beast.policies.checkpoint import load_policy

    policy = load_policy(run)
    ep = load_demonstrations(data)[0]
    obs = {"qpos": ep.qpos[0], "env_state": ep.env_state[0], "images": {}}
    times = []
    for _ in range(31):
        policy.reset()
        start = time.perf_counter()
        policy.predict_chunk(obs)
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times[1:])


def latency_lerobot(ckpt: Path, data: Path) -> float:
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    kind = json.loads((ckpt / "config.json").read_text())["type"]
    policy = get_policy_class(kind).from_pretrained(str(ckpt))
    pre, _ = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    item = LeRobotDataset(f"local/{data.name}", root=data)[0]
    batch = pre({k: v for k, v in item.items() if k.startswith("observation.")})
    policy.eval()
    policy.reset()
    times = []
    with torch.no_grad():
        policy.select_action(dict(batch))  # fills an observation queue where the policy keeps one
        for _ in range(31):
            start = time.perf_counter()
            policy.predict_action_chunk(dict(batch))
            times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times[1:])


def parameters(run: Path) -> int:
    """Parameters in the newest ``model.safetensors`` under ``run``."""
    import math

    from safetensors import safe_open

    with safe_open(str(sorted(run.rglob("model.safetensors"))[-1]), "pt") as f:
        return sum(math.prod(f.get_slice(key).get_shape()) for key in f.keys())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=Path("data/lerobot/aloha_transfer_cube"))
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--out", type=Path, default=Path("outputs/lerobot_baselines_cost"))
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    ours = args.out / "ours_act"
    rows.append({"policy": "ACT (ours, CPU preset)", "trainer": "beast train",
                 "steps_per_s": train_ours(args.data, ours, args.steps), "latency_ms": latency_ours(ours, args.data),
                 "parameters": parameters(ours), "executed": "100 (whole chunks)"})  # fmt: skip
    for policy, executed in (("act", "100 (whole chunks)"), ("diffusion", "8 of 16")):
        run = args.out / f"lerobot_{policy}"
        rate = train_lerobot(policy, args.data, run, args.steps)
        ckpt = run / "checkpoints" / "last" / "pretrained_model"
        name = "LeRobot ACT" if policy == "act" else "LeRobot Diffusion Policy"
        rows.append({"policy": name, "trainer": "lerobot-train",
                     "steps_per_s": rate, "latency_ms": latency_lerobot(ckpt, args.data),
                     "parameters": parameters(ckpt), "executed": executed})  # fmt: skip
    print(f"{args.data}, batch 16, one thread, {args.steps} steps each (torch {torch.__version__}):\n")
    print("| policy | trainer | parameters | training steps/s | latency per chunk (ms) | actions executed per chunk |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['policy']} | {r['trainer']} | {r['parameters'] / 1e6:.1f} M | {r['steps_per_s']:.2f} | "
              f"{r['latency_ms']:.1f} | {r['executed']} |")  # fmt: skip
    (args.out / "cost.json").write_text(
        json.dumps({"data": str(args.data), "steps": args.steps, "rows": rows}, indent=1)
    )


if __name__ == "__main__":
    main()
