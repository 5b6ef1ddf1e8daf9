"""Training steps/s of this checkout against an older commit's code, interleaved in one run.

Each round runs ``beast train`` once per (policy, code) in turn: the old commit's ``src``
(extracted with ``git archive`` and put first on ``PYTHONPATH`` in this same environment), then
this checkout with each set of KEY=VALUE changes (``--variant``). Each run's steps per second is
read from its ``metrics.csv`` (the rows after the first, which holds the start-up); the table
gives each candidate's median over the rounds and its ratio to the old code. Writes
``train_speed.json`` into ``--out``.

    .venv/bin/python benchmarks/train_speed_vs_old.py --data data/aloha_transfer_cube.h5 \
        --policies act --old d226d6d --steps 150 --rounds 3 --out outputs/train_speed_aloha \
        --variant fp32= --variant bf16="train.amp=bf16 train.fused_adamw=true"
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import os
import platform
import shlex
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def provenance() -> dict[str, str]:
    """What a result file records about its run: the command, this checkout's commit, the date, the machine."""
    git = ["git", "-C", str(ROOT)]
    commit = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run([*git, "status", "--porcelain", "--", "src"], capture_output=True, text=True)  # timed code
    return {"command": shlex.join([Path(sys.argv[0]).as_posix(), *sys.argv[1:]]),
            "commit": commit + ("+uncommitted src changes" if dirty.stdout.strip() else ""),
            "date": datetime.date.today().isoformat(),
            "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores, {platform.system()}"}  # fmt: skip


def extract_src(commit: str, into: Path) -> Path:
    """``commit``'s ``src`` folder under ``into`` (``git archive``); returns it."""
    archive = into / "src.tar"
    with archive.open("wb") as f:
        subprocess.run(["git", "-C", str(ROOT), "archive", commit, "src"], stdout=f, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into, filter="data")
    return into / "src"


def steps_per_s(run: Path) -> float:
    with (run / "metrics.csv").open() as f:
        rows = [float(r["steps_per_s"]) for r in csv.DictReader(f)]
    rows = rows[1:] or rows  # the first row holds the start-up (the first batches, the allocator)
    return statistics.median(rows)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--policies", default="act")
    parser.add_argument("--old", default="d226d6d", help="the commit to compare with")
    parser.add_argument("--preset", default="cpu")
    parser.add_argument("--steps", type=int, default=150)
    parser.add_argument("--log-every", type=int, default=25)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--variant", action="append", default=[], help='NAME="KEY=VALUE ..." (this checkout)')
    parser.add_argument("--common", default="", help="KEY=VALUE ... for both codes (policy.chunk_size=20)")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    variants = dict(v.split("=", 1) for v in args.variant) or {"new": ""}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    beast = [sys.executable, "-m", "beast.cli"]
    samples: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        old_src = extract_src(args.old, Path(tmp))
        for r in range(args.rounds):
            for policy in args.policies.split(","):
                codes = {f"{policy} old ({args.old})": (old_src, "")}
                codes |= {f"{policy} {name}": (ROOT / "src", changes) for name, changes in variants.items()}
                for label, (src, changes) in codes.items():
                    run = Path(tmp) / f"run{r}_{abs(hash(label))}"
                    cmd = [*beast, "train", "--policy", policy, "--data", args.data, "--out", str(run),
                           "--preset", args.preset, "--steps", str(args.steps), f"train.log_every={args.log_every}",
                           f"train.save_every={args.steps}", f"train.num_threads={args.threads}",
                           *shlex.split(args.common), *shlex.split(changes)]  # fmt: skip
                    env = {**os.environ, "PYTHONPATH": str(src)}
                    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                    samples.setdefault(label, []).append(steps_per_s(run))
                    print(f"round {r + 1}: {label}: {samples[label][-1]:.2f} steps/s", flush=True)
    rows = []
    for label, values in samples.items():
        policy = label.split()[0]
        old = statistics.median(samples[f"{policy} old ({args.old})"])
        rows.append({"candidate": label, "steps_per_s": statistics.median(values), "rounds": values,
                     "ratio_to_old": statistics.median(values) / old})  # fmt: skip
    result = {"data": args.data, "old": args.old, "preset": args.preset, "steps": args.steps, "common": args.common,
              "threads": args.threads, "variants": variants, "rows": rows, **provenance()}  # fmt: skip
    (out / "train_speed.json").write_text(json.dumps(result, indent=2))
    print("| candidate | steps/s (median) | ratio to old |\n|---|---|---|")
    for row in rows:
        print(f"| {row['candidate']} | {row['steps_per_s']:.2f} | {row['ratio_to_old']:.2f}x |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
