"""Summarise `lerobot_baselines.sh`: success per policy, task, execution and training seed, pooled 95 % intervals.

.venv/bin/python benchmarks/lerobot_baselines_table.py outputs/lerobot_baselines

Prints one Markdown table (a row per policy, task and execution mode: each seed's success, the pooled
rate over the seeds with its Wilson interval, mean latency per step (the policy is called every step; a
chunk's cost: lerobot_baselines_cost.py) and training minutes) and
writes ``results.json`` beside the runs. Runs still training or evaluating are listed as missing.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from beast._io import write_json_atomic
from beast.envs.episode import wilson_interval

NAMES = {
    "act": "LeRobot ACT",
    "act-lr1e-4": "LeRobot ACT, lr 1e-4",
    "act-ours": "LeRobot ACT, lr 1e-4, 4 decoder layers, no dropout",
    "act-env-norm": "LeRobot ACT, lr 1e-4, object pose standardised",
    "diffusion": "LeRobot Diffusion Policy",
    "diffusion-env-norm": "LeRobot Diffusion Policy, object pose normalised",
}
MODES = {"whole": "whole chunks", "every50": "replan every 50"}


LOG_FREQ = 50  # lerobot_baselines.sh's --log_freq: each logged line times one window of this many steps


def training_minutes(log: Path) -> float | None:
    """Minutes of training from lerobot-train's log: its ``updt_s + data_s`` per step, over each logged window."""
    if not log.is_file():
        return None
    found = re.findall(r"updt_s:([0-9.]+) data_s:([0-9.]+)", log.read_text())
    if not found:
        return None
    return sum(float(u) + float(d) for u, d in found) * LOG_FREQ / 60


def main(root: Path) -> None:
    rows = []
    for policy in NAMES:
        for task in ("transfer_cube", "insertion"):
            for mode in MODES:
                runs = sorted(root.glob(f"{policy}_{task}_seed*"))
                evals = {}
                for run in runs:
                    path = run / f"eval_{mode}" / "eval.json"
                    if path.is_file():
                        evals[run.name.rsplit("seed", 1)[1]] = json.loads(path.read_text())
                if not evals:
                    continue
                wins = sum(round(e["success_rate"] * e["episodes"]) for e in evals.values())
                trials = sum(e["episodes"] for e in evals.values())
                low, high = wilson_interval(wins, trials)
                minutes = [training_minutes(root / "logs" / f"{policy}_{task}_seed{s}.train.log") for s in evals]
                rows.append({
                    "policy": NAMES[policy], "task": task, "mode": MODES[mode],
                    "per_seed": {s: e["success_rate"] for s, e in evals.items()},
                    "pooled": wins / trials, "ci95": [low, high], "episodes": trials,
                    "latency_ms": sum(e["policy_latency_ms"] for e in evals.values()) / len(evals),
                    "train_minutes": [m for m in minutes if m is not None],
                })  # fmt: skip
    print(
        "| policy | task | execution | success per training seed | pooled | 95 % CI | latency per step (ms) "
        "| train (min) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        seeds = ", ".join(f"seed {s}: {v:.0%}" for s, v in sorted(r["per_seed"].items()))
        train = ", ".join(f"{m:.0f}" for m in r["train_minutes"]) or "-"
        print(f"| {r['policy']} | {r['task']} | {r['mode']} | {seeds} | **{r['pooled']:.0%}** | "
              f"{r['ci95'][0]:.0%}–{r['ci95'][1]:.0%} | {r['latency_ms']:.1f} | {train} |")  # fmt: skip
    missing = [p.name for p in sorted(root.glob("*_seed*")) if not any(p.glob("eval_*/eval.json"))]
    if missing:
        print(f"\nnot evaluated yet: {', '.join(missing)}")
    write_json_atomic(root / "results.json", {"rows": rows, "missing": missing})


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("root", type=Path)
    main(parser.parse_args().root)
