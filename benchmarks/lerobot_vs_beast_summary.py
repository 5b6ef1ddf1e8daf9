"""Summarise `lerobot_vs_beast_train.sh`: loss windows, success per seed and trainer, the loss figure.

.venv/bin/python benchmarks/lerobot_vs_beast_summary.py outputs/lerobot_vs_beast docs/images/lerobot_vs_beast_train.png
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
from pathlib import Path


def _beast_losses(run: Path) -> list[tuple[float, float]]:
    with (run / "metrics.csv").open() as fh:
        return [(float(r["step"]), float(r["loss"])) for r in csv.DictReader(fh)]


def _lerobot_losses(log: Path) -> list[tuple[float, float]]:
    return [(float(s), float(v)) for s, v in re.findall(r"step:(\d+) .*?loss:([0-9.]+)", log.read_text())]


def _window(rows: list[tuple[float, float]], lo: float, hi: float) -> float:
    values = [v for s, v in rows if lo < s <= hi]
    return sum(values) / len(values) if values else math.nan


def main(root: Path, figure: Path | None) -> None:
    seeds = sorted(int(p.name.removeprefix("beast_run_")) for p in root.glob("beast_run_*"))
    curves, summary = {}, {"seeds": {}}
    for seed in seeds:
        ours, theirs = _beast_losses(root / f"beast_run_{seed}"), _lerobot_losses(root / f"lerobot_train_{seed}.log")
        curves[seed] = (ours, theirs)
        last = max(s for s, _ in ours)
        row = {}
        for name, rows in (("beast", ours), ("lerobot", theirs)):
            ev = json.loads((root / f"eval_{name}_{seed}" / "eval.json").read_text())
            row[name] = {
                "loss_first_100": _window(rows, 0, 100),
                "loss_last_100": _window(rows, last - 100, last),
                "successes": round(ev["success_rate"] * ev["episodes"]),
                "episodes": ev["episodes"],
                "boundary_jump_mrad": 1e3 * ev["boundary_jump"],
            }
        summary["seeds"][seed] = row
    for name in ("beast", "lerobot"):
        wins = sum(summary["seeds"][s][name]["successes"] for s in seeds)
        total = sum(summary["seeds"][s][name]["episodes"] for s in seeds)
        summary[name] = {"successes": wins, "episodes": total}
    print(json.dumps(summary, indent=2))
    if figure is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4))
        shades = {"beast": ("tab:blue", "navy", "tab:cyan"), "lerobot": ("tab:orange", "tab:red", "gold")}
        for i, (seed, (ours, theirs)) in enumerate(curves.items()):
            ax.plot(*zip(*ours, strict=True), color=shades["beast"][i % 3], label=f"beast train, seed {seed}")
            ax.plot(*zip(*theirs, strict=True), color=shades["lerobot"][i % 3], ls="--",
                    label=f"lerobot-train, seed {seed}")  # fmt: skip
        ax.set_yscale("log")
        ax.set_xlabel("step")
        ax.set_ylabel("training loss (L1 of decoded actions + 10 KL)")
        ax.set_title("BEAST-ACT, 20 TransferCube demonstrations, top camera 96x128", fontsize=9)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(figure, dpi=110)
        plt.close(fig)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("root", type=Path, help="the OUT folder of lerobot_vs_beast_train.sh")
    parser.add_argument("figure", type=Path, nargs="?", help="where to draw the loss curves (PNG)")
    args = parser.parse_args()
    main(args.root, args.figure)
