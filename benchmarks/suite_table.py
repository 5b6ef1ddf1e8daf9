"""Summarise `suite_policies.sh` output: a Markdown table (success per task and average), results.json, results.png.

.venv/bin/python benchmarks/suite_table.py outputs/metaworld_mt10
.venv/bin/python benchmarks/suite_table.py outputs/metaworld_mt50_pixels   # MT50: groups, then one row per task
.venv/bin/python benchmarks/suite_table.py outputs/metaworld_mt10 outputs/metaworld_mt10_seed1  # one per seed
.venv/bin/python benchmarks/suite_table.py outputs/libero_libero_object   # LIBERO: tasks by their index in the suite

With several folders (the same runs with other training seeds), each task's cell is the mean over
the seeds that ran, and the average column gives every seed's average and their mean; results.json
and results.png go to the first folder.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from beast.envs.episode import wilson_interval
from beast.policies.pretrained import latest_checkpoint

NAMES = {"beast-d": "BEAST-D (PD)", "beast-d-ar": "BEAST-D (AR)", "beast-act": "BEAST-ACT", "act": "ACT",
         "beast-flow": "BEAST-Flow", "flow": "Flow", "scripted": "experts (oracle)"}  # fmt: skip


def collect(roots: list[Path]) -> list[dict]:
    """One row per policy that has an ``<root>/<policy>/eval/eval.json`` in any of ``roots``."""
    rows = []
    for name in NAMES:
        runs = [root / name for root in roots if (root / name / "eval" / "eval.json").is_file()]
        if not runs:
            continue
        evals = [json.loads((run / "eval" / "eval.json").read_text()) for run in runs]
        tasks = list(evals[0]["per_task"])
        row = dict(
            name=NAMES[name],
            run=name,
            seeds=[str(run.parent) for run in runs],
            averages=[ev["average"] for ev in evals],
            # every seed's episodes pooled: the 95 % interval of the success rate over all of them
            ci=list(
                wilson_interval(
                    sum(round(ev["success_rate"] * ev["episodes"]) for ev in evals), sum(ev["episodes"] for ev in evals)
                )
            ),
            groups={g: float(np.mean([ev["groups"][g] for ev in evals])) for g in evals[0]["groups"]},
            per_task={t: float(np.mean([ev["per_task"][t]["success_rate"] for ev in evals])) for t in tasks},
            latency_ms=float(np.mean([ev["policy_latency_ms"] for ev in evals])),
            benchmark=evals[0]["benchmark"],
            episodes_per_task=evals[0]["episodes_per_task"],
        )
        if name != "scripted":
            states = [json.loads((latest_checkpoint(run) / "trainer_state.json").read_text()) for run in runs]
            policy = json.loads((runs[0] / "config.json").read_text())["policy"]
            size = "x".join(map(str, policy["image_size"]))
            row["obs"] = policy["obs"] if policy["obs"] == "state" else f"{policy['obs']} ({size})"
            row.update(steps=states[0]["step"], train_minutes=float(np.mean([s["train_seconds"] / 60 for s in states])))
        rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    tasks = list(rows[0]["per_task"])
    if len(tasks) > 10:
        return _long_markdown(rows)
    long = max(len(t) for t in tasks) > 24  # LIBERO's task names: columns by index, a legend below
    names = " | ".join(str(k) if long else t.removesuffix("-v3") for k, t in enumerate(tasks))
    head = f"| policy | {names} | average | 95 % CI | training seeds | latency (ms) | train (min) |"
    lines = [head, "|" + "---|" * (len(tasks) + 6)]
    for r in rows:
        cells = [f"{100 * r['per_task'][t]:.0f}" for t in tasks]
        mean = 100 * float(np.mean(r["averages"]))
        each = " / ".join(f"{100 * a:.0f}" for a in r["averages"])
        average = f"**{mean:.0f} %**" + (f" ({each})" if len(r["averages"]) > 1 else "")
        train = f"{r['train_minutes']:.0f}" if "train_minutes" in r else "–"
        ci = "–".join(f"{100 * c:.0f}" for c in r["ci"])
        tail = f"{average} | {ci} | {len(r['averages'])} | {r['latency_ms']:.1f} | {train}"
        lines.append(f"| {r['name']} | " + " | ".join(cells) + f" | {tail} |")
    if long:
        lines += ["", "| task | name |", "|---|---|", *(f"| {k} | {t} |" for k, t in enumerate(tasks))]
    return "\n".join(lines)


def _long_markdown(rows: list[dict]) -> str:
    """Many tasks (MT50): the difficulty groups and the average per policy, then a row per task."""
    order = ("easy", "medium", "hard", "very_hard")  # the JSON's keys come back sorted
    groups = sorted(rows[0]["groups"], key=lambda g: order.index(g) if g in order else len(order))
    lines = [f"| policy | {' | '.join(groups)} | average | 95 % CI | training seeds | latency (ms) | train (min) |",
             "|" + "---|" * (len(groups) + 6)]  # fmt: skip
    for r in rows:
        train = f"{r['train_minutes']:.0f}" if "train_minutes" in r else "–"
        cells = " | ".join(f"{100 * r['groups'][g]:.0f}" for g in groups)
        ci = "–".join(f"{100 * c:.1f}" for c in r["ci"])
        lines.append(f"| {r['name']} | {cells} | **{100 * float(np.mean(r['averages'])):.1f} %** | {ci} | "
                     f"{len(r['averages'])} | {r['latency_ms']:.1f} | {train} |")  # fmt: skip
    lines += ["", "| task | " + " | ".join(r["name"] for r in rows) + " |", "|" + "---|" * (len(rows) + 1)]
    for t in rows[0]["per_task"]:
        lines.append(f"| {t.removesuffix('-v3')} | " + " | ".join(f"{100 * r['per_task'][t]:.0f}" for r in rows) + " |")
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(rows[0]["per_task"])
    fig, ax = plt.subplots(figsize=(max(11, 0.3 * len(tasks)), 4.5))
    width = 0.8 / len(rows)
    for i, r in enumerate(rows):
        xs = [k + (i - (len(rows) - 1) / 2) * width for k in range(len(tasks) + 1)]
        ys = [100 * r["per_task"][t] for t in tasks] + [100 * float(np.mean(r["averages"]))]
        ax.bar(xs, ys, width, label=r["name"])
    labels = [t.removesuffix("-v3") if len(t) <= 24 else str(k) for k, t in enumerate(tasks)] + ["average"]
    ax.set_xticks(range(len(tasks) + 1), labels, rotation=30 if len(tasks) <= 10 else 90, ha="right", fontsize=8)
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 105)
    obs, episodes = rows[0].get("obs", "state"), rows[0]["episodes_per_task"]
    suite = f"{rows[0]['benchmark']}, {len(tasks)} tasks"
    ax.set_title(f"{suite}, {obs} observations, {episodes} episodes per task, {len(rows[0]['seeds'])} seed(s)")
    ax.legend(fontsize=8, ncol=len(rows), loc="lower center", bbox_to_anchor=(0.5, 1.08), frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", type=Path, nargs="+", help="output folders of suite_policies.sh, one per seed")
    roots = parser.parse_args().roots
    rows = collect(roots)
    if not rows:
        raise SystemExit(f"no <policy>/eval/eval.json under {', '.join(map(str, roots))}")
    print(markdown(rows))
    (roots[0] / "results.json").write_text(json.dumps(rows, indent=1))
    plot(rows, roots[0] / "results.png")
    print(f"wrote {roots[0] / 'results.json'} and {roots[0] / 'results.png'}")


if __name__ == "__main__":
    main()
