"""The Markdown table of a study's results file (beast study): per arm, the final success with intervals.

    .venv/bin/python benchmarks/study_table.py docs/results/data/libero_study.json

Per arm: parameters, the seeds finished, the mean final success over the seeds with a t interval
across them (the claim), the episodes pooled with their Wilson interval (beside it, not instead),
whether each seed converged by the study's rule, and the curve (success on the curve set at each
point, the mean over the seeds that reached it). Runs still going show their curve so far.
"""

from __future__ import annotations

import json
import statistics
import sys

from beast.envs.episode import wilson_interval
from beast.experiments.study import summary


def _mean_at(runs: list[dict], step: int) -> float:
    return 100 * statistics.mean(p["success"] for r in runs for p in r["curve"] if p["step"] == step)


def main(path: str) -> int:
    data = json.loads(open(path).read())
    runs = data["runs"]
    print(
        "| arm | parameters (M) | seeds | final success (mean) | 95 % CI across seeds | pooled episodes "
        "(95 % CI) | converged | curve (mean success at each point) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    finished = {row["arm"]: row for row in summary(runs)}
    for arm in dict.fromkeys(r["arm"] for r in runs):
        mine = [r for r in runs if r["arm"] == arm]
        steps = sorted({p["step"] for r in mine for p in r["curve"]})
        curve = ", ".join(f"{s / 1000:g}k: {_mean_at(mine, s):.0f}" for s in steps)
        row = finished.get(arm)
        if row is None:
            print(f"| {arm} | | 0 of {len(mine)} | running | | | | {curve} |")
            continue
        finals = [r["final"] for r in mine if r.get("final")]
        wins = sum(round(f["success"] * f["episodes"]) for f in finals)
        n = sum(f["episodes"] for f in finals)
        low, high = wilson_interval(wins, n)
        seed_ci = "" if row["seed_ci95"] is None else "{:.0f}–{:.0f} %".format(*(100 * v for v in row["seed_ci95"]))
        rates = " / ".join(f"{100 * v:.0f}" for v in row["rates"])
        params = f"{row['params'] / 1e6:.2f}" if row.get("params") else ""
        converged = " / ".join("yes" if c else "no" for c in row["converged"])
        print(
            f"| {arm} | {params} | {row['seeds']} | **{100 * row['mean']:.0f} %** ({rates}) | {seed_ci} | "
            f"{wins}/{n} ({100 * low:.0f}–{100 * high:.0f} %) | {converged} | {curve} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "docs/results/data/libero_study.json"))
