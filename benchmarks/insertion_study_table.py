"""Summarise `insertion_study.sh` output: one row per setting and protocol, Markdown, results.json, results.png.

.venv/bin/python benchmarks/insertion_study_table.py outputs/insertion_study [--data data/aloha_insertion.h5]

Each cell is one training seed's success over its evaluation episodes (95 % Wilson interval);
"mean" is the mean over the seeds that ran, with the Wilson interval of all their episodes
pooled (it describes the evaluation noise, not the spread between training seeds, which the
per-seed cells show). Two more tables: the fraction of episodes reaching each of the task's
reward stages, and the success on the central and the outer half of the evaluation object
poses (split at the median distance from the demonstrations' poses).
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from beast.envs.episode import wilson_interval
from beast.policies.pretrained import latest_checkpoint

# Row name -> what differs from BEAST-ACT's CPU preset with the paper's loss (N = 15, degree 4, uniform
# L1 on decoded actions); tail2 is BEAST-ACT's default since this study.
SETTINGS = {
    "act": "ACT (100 actions)",
    "beast-act": "BEAST-ACT, N = 15, uniform weight (paper)",
    "n5": "BEAST-ACT, N = 5 (suggest-n)",
    "n10": "BEAST-ACT, N = 10",
    "n20": "BEAST-ACT, N = 20",
    "n25": "BEAST-ACT, N = 25",
    "n30": "BEAST-ACT, N = 30",
    "degree3": "BEAST-ACT, degree 3",
    "cp": "BEAST-ACT, loss on control points",
    "both": "BEAST-ACT, both losses",
    "std": "BEAST-ACT, loss in ACT's std units",
    "tail2": "BEAST-ACT, weight 1 -> 2 along the chunk (default)",
    "long": "BEAST-ACT, 6000 steps",
    "novae": "BEAST-ACT, no CVAE",
    "kl30": "BEAST-ACT, KL weight 30",
}
# Insertion's reward stages (gym-aloha): 1 both grippers touch, 2 both objects lifted, 3 the peg
# touches the socket, 4 inserted (success).
STAGES = {1: "touch both", 2: "lift both", 3: "peg meets socket", 4: "inserted"}
PROTOCOLS = {"whole": "whole chunks", "replan50": "every 50", "c1": "whole chunks + C1", "replan50_c1": "every 50 + C1"}


def collect(root: Path) -> list[dict]:
    """One dict per (row, protocol) with the per-seed results found under ``root``."""
    runs: dict[tuple[str, str], list[dict]] = {}
    for path in sorted(root.glob("*_s*/eval_*/eval.json")):
        run = path.parent.parent
        match = re.fullmatch(r"(.+)_s(\d+)", run.name)
        protocol = path.parent.name.removeprefix("eval_")
        if match is None or protocol not in PROTOCOLS:
            continue
        row, seed = match.group(1), int(match.group(2))
        ev = json.loads(path.read_text())
        state = json.loads((latest_checkpoint(run) / "trainer_state.json").read_text())
        wins = round(ev["success_rate"] * ev["episodes"])
        runs.setdefault((row, protocol), []).append(
            dict(
                seed=seed,
                wins=wins,
                episodes=ev["episodes"],
                success=ev["success_rate"],
                ci=ev["success_rate_95ci"],
                boundary_jump=ev["boundary_jump"],
                stages={int(k): v for k, v in ev["reward_stages_reached"].items()},
                steps=state["step"],
                eval_seeds=[ev["per_episode"][0]["seed"], ev["per_episode"][-1]["seed"]],
                per_episode={e["seed"]: bool(e["success"]) for e in ev["per_episode"]},
            )
        )
    order = {name: i for i, name in enumerate([*SETTINGS, *PROTOCOLS])}
    rows = []
    for (row, protocol), seeds in sorted(
        runs.items(), key=lambda kv: (order.get(kv[0][1], 99), order.get(kv[0][0], 99))
    ):
        seeds.sort(key=lambda s: s["seed"])
        wins, episodes = sum(s["wins"] for s in seeds), sum(s["episodes"] for s in seeds)
        rows.append(
            dict(
                row=row,
                name=SETTINGS.get(row, row),
                protocol=protocol,
                seeds=seeds,
                mean=sum(s["success"] for s in seeds) / len(seeds),
                pooled_ci=list(wilson_interval(wins, episodes)),
                # Fraction of episodes reaching each reward stage, mean over seeds.
                stages={k: sum(s["stages"][k] for s in seeds) / len(seeds) for k in STAGES},
            )
        )
    return rows


def markdown(rows: list[dict]) -> str:
    seeds = sorted({s["seed"] for r in rows for s in r["seeds"]})
    head = (
        "| protocol | setting | "
        + " | ".join(f"training seed {k} (95% CI)" for k in seeds)
        + " | mean over seeds (pooled 95% CI) |\n|"
        + "---|" * (len(seeds) + 3)
    )
    lines = [head]
    for r in rows:
        by_seed = {s["seed"]: s for s in r["seeds"]}
        cells = [
            f"{100 * by_seed[k]['success']:.0f}% ({100 * by_seed[k]['ci'][0]:.0f}–{100 * by_seed[k]['ci'][1]:.0f})"
            if k in by_seed
            else "–"
            for k in seeds
        ]
        lo, hi = r["pooled_ci"]
        lines.append(
            f"| {PROTOCOLS[r['protocol']]} | {r['name']} | "
            + " | ".join(cells)
            + f" | **{100 * r['mean']:.0f}%** ({100 * lo:.0f}–{100 * hi:.0f}) |"
        )
    return "\n".join(lines)


def pose_split(rows: list[dict], data: Path) -> dict[str, list[int]]:
    """Evaluation seeds split at the median distance of their object poses from the demonstrations'.

    The distance: peg and socket x-y (4 numbers, from the seed as the environment draws them)
    from the mean over the demonstrations, in the demonstrations' standard deviations. Adds
    ``central`` and ``outer`` (success, mean over seeds) to every row.
    """
    import h5py
    import numpy as np

    from beast.envs.aloha import sample_object_pose

    xy = [0, 1, 7, 8]  # peg x, y; socket x, y
    with h5py.File(data, "r") as f:
        demo = np.array([sample_object_pose("insertion", int(k)) for k in f.attrs["seeds"]])[:, xy]
    seeds = sorted({k for r in rows for s in r["seeds"] for k in s["per_episode"]})
    poses = np.array([sample_object_pose("insertion", k) for k in seeds])[:, xy]
    dist = np.sqrt((((poses - demo.mean(0)) / demo.std(0)) ** 2).sum(1))
    cut = np.median(dist)
    split = {
        "central": [k for k, d in zip(seeds, dist, strict=True) if d <= cut],
        "outer": [k for k, d in zip(seeds, dist, strict=True) if d > cut],
    }
    for r in rows:
        for half, keys in split.items():
            rates = [np.mean([s["per_episode"][k] for k in keys if k in s["per_episode"]]) for s in r["seeds"]]
            r[half] = float(np.mean(rates))
    return split


def pose_markdown(rows: list[dict]) -> str:
    lines = ["| protocol | setting | seeds | central half of the poses | outer half |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {PROTOCOLS[r['protocol']]} | {r['name']} | {len(r['seeds'])} | {100 * r['central']:.0f}% "
            f"| {100 * r['outer']:.0f}% |"
        )
    return "\n".join(lines)


def stages_markdown(rows: list[dict]) -> str:
    """Where the episodes stop: the fraction reaching each reward stage, mean over seeds."""
    lines = [
        "| protocol | setting | seeds | " + " | ".join(STAGES.values()) + " | inserted once met |",
        "|" + "---|" * (len(STAGES) + 4),
    ]
    for r in rows:
        st = r["stages"]
        once_met = f"{100 * st[4] / st[3]:.0f}%" if st[3] > 0 else "–"
        cells = " | ".join(f"{100 * st[k]:.0f}%" for k in STAGES)
        lines.append(f"| {PROTOCOLS[r['protocol']]} | {r['name']} | {len(r['seeds'])} | {cells} | {once_met} |")
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(6.0, 0.55 * len(rows) + 2), 4.5))
    for i, r in enumerate(rows):
        color = "tab:orange" if r["row"] == "act" else "tab:blue"
        hatch = None if r["protocol"] == "whole" else "//"
        lo, hi = r["pooled_ci"]
        ax.bar(
            i,
            100 * r["mean"],
            yerr=[[100 * (r["mean"] - lo)], [100 * (hi - r["mean"])]],
            capsize=3,
            color=color,
            hatch=hatch,
            alpha=0.8,
        )
        ax.scatter([i] * len(r["seeds"]), [100 * s["success"] for s in r["seeds"]], color="black", s=10, zorder=3)
    ax.set_xticks(
        range(len(rows)),
        [f"{r['name']}\n{PROTOCOLS[r['protocol']]}" for r in rows],
        rotation=60,
        ha="right",
        fontsize=7,
    )
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 100)
    ax.set_title(
        "ALOHA Insertion, state, CPU preset: mean over training seeds (dots: each seed; pooled 95% CI)", fontsize=8
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(root: Path, data: Path) -> None:
    rows = collect(root)
    if not rows:
        raise SystemExit(f"no evaluations under {root} (expected ROW_sSEED/eval_PROTOCOL/eval.json)")
    split = pose_split(rows, data)
    table, stages, poses = markdown(rows), stages_markdown(rows), pose_markdown(rows)
    print(table, stages, poses, sep="\n\n")
    for r in rows:  # JSON keys are strings
        for s in r["seeds"]:
            s["per_episode"] = {str(k): v for k, v in s["per_episode"].items()}
    (root / "results.json").write_text(
        json.dumps(
            {"rows": rows, "pose_split": split, "markdown": table, "stages_markdown": stages, "pose_markdown": poses},
            indent=2,
        )
        + "\n"
    )
    plot(rows, root / "results.png")
    print(f"wrote {root / 'results.json'} and {root / 'results.png'}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("root", nargs="?", type=Path, default=Path("outputs/insertion_study"))
    parser.add_argument(
        "--data", type=Path, default=Path("data/aloha_insertion.h5"), help="the demonstrations the runs trained on"
    )
    args = parser.parse_args()
    main(args.root, args.data)
