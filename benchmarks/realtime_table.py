"""Summarise `realtime.sh` output: the Insertion headline, the delay sweep, results.json and realtime.png.

    .venv/bin/python benchmarks/realtime_table.py outputs/realtime/eval [--out docs/images/realtime.png]

Every folder OUT/TASK_POLICY_sSEED/LABEL/eval.json is one evaluation (LABEL: ``whole`` / ``every50``
for the headline, ``dD_STRATEGY`` for the sweep). A sweep cell is the mean over the training seeds
that ran (their count in brackets when under two); the success cell carries the pooled 95 % Wilson
interval of all their episodes, which describes the evaluation noise, not the spread between
seeds. ``jump``: the mean absolute change of the joints from the last action before a switch to the
first after it (raw units, rad); ``step``: the same between consecutive actions in general, for
scale; ``jerk``: mean squared third difference at 50 Hz.
"""

from __future__ import annotations

import argparse
import json
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from beast.envs.episode import wilson_interval

NAMES = {"act": "ACT", "beast-act": "BEAST-ACT", "flow": "Flow", "beast-flow": "BEAST-Flow", "beast-d": "BEAST-D",
         "beast-act-uniform": "BEAST-ACT, uniform loss weight (paper)",
         "beast-act-delay": "BEAST-ACT trained for delay"}  # fmt: skip
ORDER = ["beast-act", "beast-act-uniform", "beast-act-delay", "act", "beast-flow", "flow", "beast-d"]
STRATEGIES = ["naive", "ensemble", "beast", "rtc"]


def load(root: Path) -> dict[tuple[str, str, int, str], dict]:
    results = {}
    for path in sorted(root.glob("*/*/eval.json")):
        m = re.fullmatch(r"(insertion|transfer_cube)_(.+)_s(\d+)", path.parent.parent.name)
        if m:
            results[(m.group(1), m.group(2), int(m.group(3)), path.parent.name)] = json.loads(path.read_text())
    return results


def pooled(evals: list[dict]) -> tuple[float, float, float, int]:
    wins = sum(round(e["success_rate"] * e["episodes"]) for e in evals)
    n = sum(e["episodes"] for e in evals)
    low, high = wilson_interval(wins, n)
    return float(np.mean([e["success_rate"] for e in evals])), low, high, n


def headline(results: dict) -> tuple[list[str], dict]:
    lines, out = [], {}
    for protocol, title in (("whole", "whole chunks"), ("every50", "replanning every 50")):
        for policy in ORDER:
            seeds = sorted(s for (t, p, s, label) in results if t == "insertion" and p == policy and label == protocol)
            if not seeds:
                continue
            evals = [results[("insertion", policy, s, protocol)] for s in seeds]
            rates = [e["success_rate"] for e in evals]
            mean, low, high, n = pooled(evals)
            cells = ", ".join(f"s{s} {r:.0%}" for s, r in zip(seeds, rates, strict=True))
            spread = f"{np.std(rates, ddof=1):.0%}" if len(rates) > 1 else "–"
            ci = f"({low:.0%}–{high:.0%})"
            lines.append(f"| {title} | {NAMES[policy]} | {len(seeds)} | {cells} | **{mean:.0%}** {ci} | {spread} |")
            out[f"{protocol}/{policy}"] = {"seeds": seeds, "success": rates, "mean": mean, "pooled_ci": [low, high],
                                           "std_over_seeds": float(np.std(rates, ddof=1)) if len(rates) > 1 else None,
                                           "episodes": n}  # fmt: skip
    head = ["| protocol | policy | seeds | success per training seed | mean (pooled 95% CI) | std over seeds |",
            "|---|---|---|---|---|---|"]  # fmt: skip
    return (head + lines) if lines else [], out


def sweep(results: dict) -> tuple[list[str], dict, list[int]]:
    """Two Markdown tables (success with the pooled interval; jump at the switch beside the step), and the numbers."""
    cells: dict[tuple[str, str, str, int], list[dict]] = defaultdict(list)
    for (task, policy, _seed, label), ev in results.items():
        m = re.fullmatch(r"d(\d+)_(\w+)", label)
        if m:
            cells[(task, policy, m.group(2), int(m.group(1)))].append(ev)
    delays = sorted({d for (_, _, _, d) in cells})
    columns = " | ".join(f"D = {d}" for d in delays)
    success = [f"| task | policy (seeds) | strategy | {columns} |", "|---|---|---|" + "---|" * len(delays)]
    jumps = [f"| task | policy (seeds) | strategy | {columns} | step |", "|---|---|---|" + "---|" * (len(delays) + 1)]
    out = {}
    for task in ("transfer_cube", "insertion"):
        for policy in ORDER:
            for strategy in STRATEGIES:
                row_s, row_j, steps, seeds = [], [], [], set()
                for d in delays:
                    evals = cells.get((task, policy, strategy, d))
                    if not evals:
                        row_s.append("–")
                        row_j.append("–")
                        continue
                    mean, low, high, n = pooled(evals)
                    jump = float(np.mean([e["boundary_jump"] for e in evals]))
                    step = float(np.mean([e["step_change"] for e in evals]))
                    seeds.add(len(evals))
                    steps.append(step)
                    row_s.append(f"{mean:.0%} ({low:.0%}–{high:.0%})")
                    row_j.append(f"{1e3 * jump:.1f}")
                    out[f"{task}/{policy}/{strategy}/{d}"] = {
                        "success": mean, "pooled_ci": [low, high], "episodes": n, "seeds": len(evals),
                        "boundary_jump": jump, "step_change": step,
                        "mean_squared_jerk": float(np.mean([e["mean_squared_jerk"] for e in evals])),
                        "latency_ms": float(np.mean([e["policy_latency_ms"] for e in evals])),
                    }  # fmt: skip
                if steps:
                    who = f"{NAMES[policy]} ({'/'.join(str(k) for k in sorted(seeds))})"
                    success.append(f"| {task} | {who} | {strategy} | {' | '.join(row_s)} |")
                    jumps.append(f"| {task} | {who} | {strategy} | {' | '.join(row_j)} | {1e3 * np.mean(steps):.1f} |")
    caption = "Jump at the switch (mrad; `step`: between any two consecutive actions):"
    return [*success, "", caption, "", *jumps], out, delays


def plot(data: dict, delays: list[int], path: Path) -> None:
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = [t for t in ("transfer_cube", "insertion") if any(k.startswith(t + "/") for k in data)]
    fig, axes = plt.subplots(2, len(tasks), figsize=(6 * len(tasks), 8.5), squeeze=False)
    styles = {"naive": ":", "ensemble": "-.", "beast": "-", "rtc": "--"}
    colours = dict(zip(ORDER, ["C0", "C5", "C6", "C1", "C2", "C3", "C4"], strict=True))
    for j, task in enumerate(tasks):
        for policy in ORDER:
            for strategy in STRATEGIES:
                pts = [(d, data.get(f"{task}/{policy}/{strategy}/{d}")) for d in delays]
                pts = [(d, v) for d, v in pts if v]
                if not pts:
                    continue
                x = [d for d, _ in pts]
                kw = {"color": colours[policy], "linestyle": styles[strategy], "marker": "o", "markersize": 3,
                      "label": f"{NAMES[policy]} {strategy}"}  # fmt: skip
                axes[0, j].plot(x, [100 * v["success"] for _, v in pts], **kw)
                axes[1, j].plot(x, [1e3 * v["boundary_jump"] for _, v in pts], **kw)
        axes[0, j].set_title(f"ALOHA {task}, state, replanning every 50")
        axes[0, j].set_ylabel("success (%)")
        axes[1, j].set_ylabel("jump at the switch (mrad)")
        axes[1, j].set_xlabel("inference delay D (control steps at 50 Hz)")
        axes[1, j].set_yscale("log")
        axes[1, j].yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        axes[1, j].yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        axes[1, j].set_yticks([2, 4, 8, 16, 32])
        for ax in axes[:, j]:
            ax.set_xticks(delays)
            ax.grid(alpha=0.3)
    handles = {}
    for ax in axes.flat:  # one legend for the figure, below the panels
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=4, fontsize=8, frameon=False)
    rows = -(-len(handles) // 4)
    fig.tight_layout(rect=(0, 0.03 + 0.025 * rows, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path, help="OUT of realtime.sh")
    parser.add_argument("--out", type=Path, default=None, help="the figure (default ROOT/realtime.png)")
    args = parser.parse_args()
    results = load(args.root)
    head, head_json = headline(results)
    lines, sweep_json, delays = sweep(results)
    print("\n".join(head) + "\n\n" + "\n".join(lines))
    (args.root / "results.json").write_text(json.dumps({"headline": head_json, "sweep": sweep_json}, indent=1))
    if sweep_json:
        plot(sweep_json, delays, args.out or args.root / "realtime.png")


if __name__ == "__main__":
    main()
