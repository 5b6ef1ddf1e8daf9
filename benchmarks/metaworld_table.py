"""Summarise `metaworld_mt10.sh` output: a Markdown table (success per task and average), results.json, results.png.

.venv/bin/python benchmarks/metaworld_table.py outputs/metaworld_mt10
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from beast.policies.pretrained import latest_checkpoint

NAMES = {"beast-d": "BEAST-D (PD)", "beast-d-ar": "BEAST-D (AR)", "beast-act": "BEAST-ACT", "act": "ACT",
         "beast-flow": "BEAST-Flow", "flow": "Flow", "scripted": "experts (oracle)"}  # fmt: skip


def collect(root: Path) -> list[dict]:
    """One row per run folder of ``root`` with an ``eval/eval.json``."""
    rows = []
    for name in NAMES:
        path = root / name / "eval" / "eval.json"
        if not path.is_file():
            continue
        ev = json.loads(path.read_text())
        row = dict(name=NAMES[name], run=name, average=ev["average"], per_task=ev["per_task"])
        if name != "scripted":
            state = json.loads((latest_checkpoint(root / name) / "trainer_state.json").read_text())
            row.update(steps=state["step"], train_minutes=state["train_seconds"] / 60)
        rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    tasks = list(rows[0]["per_task"])
    short = [t.removesuffix("-v3") for t in tasks]
    head = "| policy | " + " | ".join(short) + " | average | train |"
    lines = [head, "|" + "---|" * (len(tasks) + 3)]
    for r in rows:
        cells = [f"{100 * r['per_task'][t]['success_rate']:.0f}" for t in tasks]
        train = f"{r['train_minutes']:.0f} min" if "train_minutes" in r else ""
        lines.append(f"| {r['name']} | " + " | ".join(cells) + f" | **{100 * r['average']:.0f} %** | {train} |")
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(rows[0]["per_task"])
    fig, ax = plt.subplots(figsize=(11, 4))
    width = 0.8 / len(rows)
    for i, r in enumerate(rows):
        xs = [k + (i - (len(rows) - 1) / 2) * width for k in range(len(tasks) + 1)]
        ys = [100 * r["per_task"][t]["success_rate"] for t in tasks] + [100 * r["average"]]
        ax.bar(xs, ys, width, label=r["name"])
    ax.set_xticks(range(len(tasks) + 1), [t.removesuffix("-v3") for t in tasks] + ["average"], rotation=30, ha="right")
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 105)
    ax.set_title("Meta-World MT10, state observations, 10 episodes per task")
    ax.legend(fontsize=8, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path)
    root = parser.parse_args().root
    rows = collect(root)
    if not rows:
        raise SystemExit(f"no <run>/eval/eval.json under {root}")
    print(markdown(rows))
    (root / "results.json").write_text(json.dumps(rows, indent=1))
    plot(rows, root / "results.png")
    print(f"wrote {root / 'results.json'} and {root / 'results.png'}")


if __name__ == "__main__":
    main()
