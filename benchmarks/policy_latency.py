"""Inference latency per chunk of trained runs, side by side in one process (batch 1, CPU).

    .venv/bin/python benchmarks/policy_latency.py outputs/aloha_policies/act_transfer_cube \
        outputs/aloha_policies/beast-act_transfer_cube

Times ``predict_action_chunk`` on the first observations of the run's own demonstrations
(median of 200 calls after 20 warm-up calls, interleaved round by round so that machine noise
hits every run alike) and prints ms per chunk, actions per second and the inference delay that
latency implies at 50 Hz (control steps, rounded up). ``--rtc-delay D`` also times the flow runs'
guided sampling (real-time chunking's inpainting of D committed actions, ``strategy="rtc"``) and
the BEAST correction of a decoded chunk (``continue_actions``, ``strategy="beast"``).
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import time
from pathlib import Path

import numpy as np
import torch

from beast import BeastTokenizer
from beast.data import ChunkDataset, load_demonstrations
from beast.policies.pretrained import from_pretrained


def main(runs: list[str], calls: int = 200, threads: int = 1, rtc_delay: int = 0) -> None:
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
    calls_of = []  # (label, run index, call)
    for k, model in enumerate(models):
        calls_of.append(("", k, lambda m=model, b=batches[k]: m.predict_action_chunk(b)))
        if rtc_delay and "guide" in inspect.signature(model.predict_action_chunk).parameters:
            with torch.no_grad():
                leftover = model.predict_action_chunk(batches[k])
            calls_of.append((f" + rtc (D = {rtc_delay})", k, lambda m=model, b=batches[k], g=(leftover, rtc_delay):
                             m.predict_action_chunk(b, guide=g)))  # fmt: skip
        if rtc_delay and isinstance(getattr(model, "tokenizer", None), BeastTokenizer):
            with torch.no_grad():
                chunk = model.predict_action_chunk(batches[k])
            hz = model.config.control_hz
            calls_of.append((f" + beast correction (D = {rtc_delay})", k, lambda m=model, b=batches[k], c=chunk, hz=hz:
                             m.tokenizer.continue_actions(m.predict_action_chunk(b), c[:, rtc_delay],
                                                          init_velocity=(c[:, rtc_delay] - c[:, rtc_delay - 1]) * hz,
                                                          init_step=rtc_delay,
                                                          duration=m.config.chunk_size / hz)))  # fmt: skip
    times = [[] for _ in calls_of]
    with torch.no_grad():
        for i in range(calls + 20):
            for j, (_, _, call) in enumerate(calls_of):
                start = time.perf_counter()
                call()
                if i >= 20:
                    times[j].append(time.perf_counter() - start)
    print(f"| run | outputs | ms per chunk (median) | actions/s | delay at 50 Hz (steps) | threads {threads} |")
    print("|---|---|---|---|---|---|")
    for (label, k, _), t in zip(calls_of, times, strict=True):
        model, ms = models[k], 1e3 * float(np.median(t))
        outputs = getattr(model.config, "num_basis", model.config.chunk_size)
        print(f"| {Path(runs[k]).name}{label} | {outputs} | {ms:.2f} | {model.config.chunk_size / ms * 1e3:.0f} | "
              f"{math.ceil(ms * 50 / 1000 - 1e-9)} | |")  # fmt: skip


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="+", help="run folders of beast train")
    parser.add_argument("--calls", type=int, default=200, help="timed calls per run")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument("--rtc-delay", type=int, default=0, help="also time rtc sampling and the beast correction")
    args = parser.parse_args()
    main(args.runs, args.calls, args.threads, args.rtc_delay)
