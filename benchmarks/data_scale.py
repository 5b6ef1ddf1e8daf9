"""Training data at dataset scale: memory, loader throughput and time to the first batch, beside LeRobot's loader.

Writes synthetic LeRobot v3 datasets of 25, 100 and 400 episodes (400 frames at 50 fps, a 14-D
state and action, two 128x128 cameras) with the package's own writer (``LeRobotV3Writer``: H.264,
a keyframe every 2 frames), once, into ``--root``. Then, for each:

* peak resident memory of ``beast train --policy beast-act policy.obs=pixels`` (the ``cpu``
  preset, both cameras, ``train.image_cache=lazy``, 2 workers) for ``--train-steps`` steps:
  the training process and its largest worker (``getrusage``);
* samples per second of the loader alone (``make_loader``, batches of 32 chunks of 50 actions
  with both cameras' frames at the chunk start) with 0, 1 and 2 workers, each in a fresh process,
  and the seconds from the start of loading (metadata, parquet) to the first batch;
* with ``--lerobot-python`` (a virtual environment with ``lerobot==0.4.4``): the same figures for
  LeRobot's ``LeRobotDataset`` (``delta_timestamps`` for the 50 actions) under a torch
  ``DataLoader(shuffle=True)``, with its default video backend and with PyAV.

Prints a table and writes ``data_scale.json`` and ``data_scale.png`` into ``--root``.

Run: ``.venv/bin/python benchmarks/data_scale.py [--lerobot-python /path/to/venv/bin/python]``
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

SIZES = (25, 100, 400)
STEPS, SIDE, FPS, DIM, CHUNK, BATCH = 400, 128, 50, 14, 50, 32
CAMERAS = ("top", "wrist")


def _episodes(count: int, seed: int = 0):
    """Smooth joint trajectories and two cameras of moving textures (they compress like camera images)."""
    from beast.data import smooth_chunks

    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[: 2 * SIDE, : 2 * SIDE]
    for e in range(count):
        action = smooth_chunks(1, STEPS, DIM, seed=seed * 100_000 + e, span=STEPS / CHUNK)[0]
        images = {}
        for cam in CAMERAS:
            phase = rng.uniform(0, 6, 3)
            wave = np.sin(xx[..., None] / 7 + phase) * np.cos(yy[..., None] / 9 - phase)
            texture = (wave * 90 + 128).astype(np.uint8)
            dx, dy = (np.cumsum(rng.normal(0, 0.7, (2, STEPS)), axis=1) % SIDE).astype(int)
            images[cam] = np.stack([texture[y : y + SIDE, x : x + SIDE] for x, y in zip(dx, dy, strict=True)])
        yield {"action": action, "qpos": np.concatenate([action[:1], action[:-1]]), "images": images,
               "task": "move the arms"}  # fmt: skip


def make_dataset(root: Path, count: int) -> Path:
    """The synthetic dataset of ``count`` episodes under ``root`` (written once, reused after)."""
    from beast.data.lerobot import write_lerobot_v3

    folder = root / f"episodes_{count}"
    if not (folder / "meta" / "info.json").is_file():
        shutil.rmtree(folder, ignore_errors=True)  # an interrupted write
        start = time.perf_counter()
        write_lerobot_v3(folder, _episodes(count), fps=FPS, task="move the arms")
        print(f"wrote {folder} in {time.perf_counter() - start:.0f} s", flush=True)
    return folder


OURS = """
import json, sys, time
start = time.perf_counter()
from beast.data import ChunkDataset, load_demonstrations
from beast.data.loader import StepBatchSampler, make_loader
root = sys.argv[1]
workers, batches, chunk, batch = (int(v) for v in sys.argv[2:6])
imported = time.perf_counter()
dataset = ChunkDataset(load_demonstrations(root, cameras=("top", "wrist")), chunk, cameras=("top", "wrist"))
sampler = StepBatchSampler(len(dataset), batch, seed=0, start=0, stop=batches + 1)
loader = iter(make_loader(dataset, sampler, seed=0, num_workers=workers))
first = next(loader)
ready = time.perf_counter()
for b in loader:
    pass
done = time.perf_counter()
print(json.dumps({"first_batch_s": ready - imported, "samples_per_s": batches * batch / (done - ready),
                  "import_s": imported - start}))
"""

LEROBOT = """
import json, sys, time
start = time.perf_counter()
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
root, workers, batches, chunk, batch, backend = sys.argv[1:7]
workers, batches, chunk, batch = int(workers), int(batches), int(chunk), int(batch)
imported = time.perf_counter()
fps = 50
kwargs = {} if backend == "default" else {"video_backend": backend}
deltas = {"action": [i / fps for i in range(chunk)]}
dataset = LeRobotDataset("local/bench", root=root, delta_timestamps=deltas, **kwargs)
loader = iter(torch.utils.data.DataLoader(dataset, batch_size=batch, shuffle=True, num_workers=workers,
                                          generator=torch.Generator().manual_seed(0)))
first = next(loader)
ready = time.perf_counter()
for _ in range(batches):
    next(loader)
done = time.perf_counter()
print(json.dumps({"first_batch_s": ready - imported, "samples_per_s": batches * batch / (done - ready),
                  "import_s": imported - start, "backend": dataset.video_backend}))
"""

TRAIN = """
import json, os, resource, sys, threading, time
from beast.cli import main

def pss_mb(pid):
    try:
        with open(f"/proc/{pid}/smaps_rollup") as fh:
            return next(int(l.split()[1]) for l in fh if l.startswith("Pss:")) / 1024
    except (OSError, StopIteration):
        return 0.0

def children(pid):
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(p) for p in fh.read().split()]
    except OSError:
        return []

peak = {"total_pss_mb": 0.0}
def watch():  # the proportional set size of this process and its workers (shared pages counted once)
    while True:
        peak["total_pss_mb"] = max(peak["total_pss_mb"], pss_mb(os.getpid()) + sum(map(pss_mb, children(os.getpid()))))
        time.sleep(0.2)

threading.Thread(target=watch, daemon=True).start()
code = main(sys.argv[1:])
print(json.dumps({"code": code, **peak,
                  "main_peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "worker_peak_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}))
"""


def _run(python: str, script: str, *args: object, timeout: float = 1800) -> dict:
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "HF_HUB_OFFLINE": "1"}
    proc = subprocess.run(
        [python, "-c", textwrap.dedent(script), *map(str, args)],
        capture_output=True, text=True, timeout=timeout, env=env,
    )  # fmt: skip
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode != 0 or not lines:
        return {"error": (proc.stderr or proc.stdout).strip().splitlines()[-1:]}
    return json.loads(lines[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--root", type=Path, default=Path("benchmarks/.data_scale"), help="where the datasets live")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES), help="episodes per dataset")
    parser.add_argument("--batches", type=int, default=40, help="batches timed after the first")
    parser.add_argument("--train-steps", type=int, default=24, help="training steps of the memory run")
    parser.add_argument("--lerobot-python", help="python of a virtual environment with lerobot 0.4.4")
    args = parser.parse_args()
    args.root.mkdir(parents=True, exist_ok=True)
    results = []
    for count in args.sizes:
        folder = make_dataset(args.root, count)
        row: dict = {"episodes": count, "frames": count * STEPS}
        for workers in (0, 1, 2):
            row[f"ours_{workers}"] = _run(sys.executable, OURS, folder, workers, args.batches, CHUNK, BATCH)
            if args.lerobot_python:
                for backend in ("default", "pyav"):
                    row[f"lerobot_{backend}_{workers}"] = _run(
                        args.lerobot_python, LEROBOT, folder, workers, args.batches, CHUNK, BATCH, backend
                    )
        with tempfile.TemporaryDirectory() as out:
            overrides = ["policy.obs=pixels", 'policy.cameras=["top", "wrist"]', f"train.steps={args.train_steps}",
                         "train.image_cache=lazy", "train.num_workers=2", "train.log_every=8",
                         f"train.save_every={args.train_steps}"]  # fmt: skip
            start = time.perf_counter()
            row["train"] = _run(
                sys.executable, TRAIN, "train", "--policy", "beast-act", "--preset", "cpu", "--data", folder,
                "--out", Path(out) / "run", *overrides,
            )  # fmt: skip
            row["train"]["wall_s"] = time.perf_counter() - start
        results.append(row)
        print(json.dumps(row), flush=True)

    def fmt(entry: dict, key: str, spec: str) -> str:
        return format(entry[key], spec) if key in entry else "error"

    print()
    print(
        "| episodes | frames | train peak PSS MB (all) | peak RSS MB (main / worker) "
        "| ours 0 / 1 / 2 workers (samples/s) | 2 vs 0 "
        "| ours first batch (s) | LeRobot default 0 / 1 / 2 | LeRobot PyAV 0 / 1 / 2 | LeRobot first batch (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for row in results:
        ours = " / ".join(fmt(row[f"ours_{w}"], "samples_per_s", ".0f") for w in (0, 1, 2))
        ratio = row["ours_2"].get("samples_per_s", float("nan")) / row["ours_0"].get("samples_per_s", float("nan"))
        lr = {b: " / ".join(fmt(row.get(f"lerobot_{b}_{w}", {}), "samples_per_s", ".0f") for w in (0, 1, 2))
              for b in ("default", "pyav")}  # fmt: skip
        lr_first = fmt(row.get("lerobot_default_0", {}), "first_batch_s", ".1f")
        train = row["train"]
        peak = f"{fmt(train, 'main_peak_mb', '.0f')} / {fmt(train, 'worker_peak_mb', '.0f')}"
        pss = fmt(train, "total_pss_mb", ".0f")
        print(
            f"| {row['episodes']} | {row['frames']} | {pss} | {peak} | {ours} | {ratio:.2f}x "
            f"| {fmt(row['ours_0'], 'first_batch_s', '.2f')} | {lr['default']} | {lr['pyav']} | {lr_first} |"
        )
    from beast._io import write_json_atomic

    write_json_atomic(args.root / "data_scale.json", {"results": results})
    try:
        from beast._plotting import pyplot

        plt = pyplot("the data-scale figure")
        fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
        counts = [r["episodes"] for r in results]
        a.plot(counts, [r["train"].get("total_pss_mb", np.nan) for r in results], marker="o", label="all (PSS)")
        a.plot(counts, [r["train"].get("main_peak_mb", np.nan) for r in results], marker="o", label="training process")
        a.plot(counts, [r["train"].get("worker_peak_mb", np.nan) for r in results], marker="o", label="largest worker")
        a.set_xscale("log")
        a.set_xlabel("episodes")
        a.set_ylabel("peak RSS (MB)")
        a.legend()
        for w in (0, 1, 2):
            b.plot(counts, [r[f"ours_{w}"].get("samples_per_s", np.nan) for r in results], marker="o",
                   label=f"ours, {w} workers")  # fmt: skip
            if args.lerobot_python:
                b.plot(counts, [r.get(f"lerobot_default_{w}", {}).get("samples_per_s", np.nan) for r in results],
                       marker="x", linestyle="--", label=f"LeRobot, {w} workers")  # fmt: skip
        b.set_xscale("log")
        b.set_xlabel("episodes")
        b.set_ylabel("samples / s")
        b.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(args.root / "data_scale.png", dpi=110)
    except Exception as exc:  # matplotlib missing: the table and JSON stand
        print(f"no figure: {exc}")


if __name__ == "__main__":
    main()
