"""What `beast train --resume` reads to fingerprint its data: the same time whatever the dataset's size.

Writes two synthetic LeRobot v3 folders whose sizes differ 8x (state-only episodes, so writing
them is quick), then times, interleaved, :func:`beast.data.fingerprint.data_fingerprint` on each
and, for scale, a SHA-256 of every byte of each (what an unbounded fingerprint would read). The
files are in the page cache after writing, so the times are those of a warm cache.

Run: ``.venv/bin/python benchmarks/data_fingerprint.py [--episodes 100] [--out DIR]``
"""

from __future__ import annotations

import argparse
import hashlib
import tempfile
from pathlib import Path

import numpy as np

from beast.data.fingerprint import data_fingerprint
from beast.data.lerobot import write_lerobot_v3
from beast.experiments.timing import median_seconds


def _dataset(root: Path, episodes: int, steps: int = 500) -> Path:
    rng = np.random.default_rng(0)
    eps = ({"action": rng.normal(size=(steps, 14)), "qpos": rng.normal(size=(steps, 14)),
            "env_state": rng.normal(size=(steps, 39))} for _ in range(episodes))  # fmt: skip
    return write_lerobot_v3(root, eps, fps=50, task="synthetic")


def _hash_everything(root: Path) -> str:
    digest = hashlib.sha256()
    for f in sorted(p for p in root.rglob("*") if p.is_file()):
        digest.update(f.read_bytes())
    return digest.hexdigest()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=100, help="episodes of the smaller dataset (the larger has 9x)")
    parser.add_argument("--out", type=Path, default=None, help="where to write the datasets [a temporary folder]")
    args = parser.parse_args()
    base = args.out or Path(tempfile.mkdtemp())
    # 9x the episodes: about 8x the bytes (the metadata does not grow with them)
    small, large = _dataset(base / "small", args.episodes), _dataset(base / "large", 9 * args.episodes)
    size = {p: sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) for p in (small, large)}
    calls = {
        "fingerprint small": lambda: data_fingerprint(small),
        "fingerprint large": lambda: data_fingerprint(large),
        "read all small": lambda: _hash_everything(small),
        "read all large": lambda: _hash_everything(large),
    }
    seconds = median_seconds(calls, 15)
    print(f"datasets: {size[small] / 1e6:.1f} MB and {size[large] / 1e6:.1f} MB ({size[large] / size[small]:.1f}x)")
    print("| what | small (ms) | large (ms) | large / small |")
    print("|---|---|---|---|")
    for what in ("fingerprint", "read all"):
        a, b = seconds[f"{what} small"], seconds[f"{what} large"]
        print(f"| {what} | {1e3 * a:.2f} | {1e3 * b:.2f} | {b / a:.2f} |")


if __name__ == "__main__":
    main()
