"""Summarise `aloha_policies.sh` output folders: Markdown table, results.json and results.png.

.venv/bin/python benchmarks/aloha_table.py outputs/aloha_policies
.venv/bin/python benchmarks/aloha_table.py outputs/aloha_flow outputs/aloha_flow_seed1   # one folder per training seed

With several folders (the same runs with other training seeds) it also prints the success of
each row per seed and the mean over seeds, and writes results.json / results.png in the first.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from beast.policies.pretrained import latest_checkpoint

# Figure 4 of the paper: success over 500 episodes, top camera, ACT's training budget.
PAPER = {("act", "transfer_cube"): 0.83, ("beast-act", "transfer_cube"): 0.83, ("act", "insertion"): 0.21,
         ("beast-act", "insertion"): 0.23}  # fmt: skip
NAMES = {"act": "ACT", "beast-act": "BEAST-ACT", "beast-d": "BEAST-D (PD)", "beast-d-ar": "BEAST-D (AR)",
         "binning-ar": "Binning-AR", "flow": "Flow", "beast-flow": "BEAST-Flow"}  # fmt: skip
COLORS = {"act": "tab:orange", "beast-act": "tab:blue", "beast-d": "tab:green", "beast-d-ar": "tab:olive",
          "binning-ar": "tab:gray", "flow": "tab:red", "beast-flow": "tab:purple"}  # fmt: skip
# (name suffix, eval folder, actions executed per prediction)
VARIANTS = (
    ("", "eval", "100"),
    (" + C1", "eval_c1", "100"),
    ("", "eval_replan50", "50"),
    (" + C1", "eval_replan50_c1", "50"),
    (" + temporal ensembling", "eval_te", "1 (TE)"),
)


def collect(root: Path) -> list[dict]:
    rows = []
    for task in ("transfer_cube", "insertion"):
        for policy in NAMES:
            run = root / f"{policy}_{task}"
            for variant, folder, replan in VARIANTS:
                path = run / folder / "eval.json"
                if not path.is_file():
                    continue
                ev = json.loads(path.read_text())
                state = json.loads((latest_checkpoint(run) / "trainer_state.json").read_text())
                cfg = json.loads((run / "config.json").read_text())
                rows.append(
                    dict(
                        task=task,
                        policy=policy,
                        name=NAMES[policy] + variant,
                        replan=replan,
                        outputs=_outputs(cfg["policy"]),
                        steps=state["step"],
                        train_minutes=state["train_seconds"] / 60,
                        success=ev["success_rate"],
                        ci=ev["success_rate_95ci"],
                        stages=ev["reward_stages_reached"],
                        jerk=ev["mean_squared_jerk"],
                        boundary_jump=ev["boundary_jump"],
                        step_change=ev["step_change"],
                        latency_ms=ev["policy_latency_ms"],
                        episodes=ev["episodes"],
                        paper=PAPER.get((policy, task)) if folder == "eval" else None,
                    )
                )
    return rows


def _outputs(cfg: dict) -> str:
    """What one prediction outputs: actions, continuous control points or discrete tokens."""
    if cfg["type"] == "act":
        return f"{cfg['chunk_size']} actions"
    if cfg["type"] == "beast-act":
        return f"{cfg['num_basis']} points"
    if cfg["type"] == "flow":
        return f"{cfg['chunk_size']} actions x {cfg['num_flow_steps']} steps"
    if cfg["type"] == "beast-flow":
        generated = cfg["num_basis"] - (not cfg["gripper_dims"])
        return f"{generated} points x {cfg['num_flow_steps']} steps"
    slots = cfg["num_basis"] if cfg["action_tokens"] == "beast" else cfg["chunk_size"]
    return f"{slots * cfg['action_dim']} tokens"


def _mrad(value: float) -> str:
    return "–" if math.isnan(value) else f"{1e3 * value:.1f}"  # no in-chunk steps when replanning every step


def markdown(rows: list[dict]) -> str:
    head = (
        "| task | policy | outputs | executed per prediction | success (95% CI) | paper | reward stages 1/2/3/4 | "
        "squared jerk | boundary jump / step (mrad) | latency per call (ms) | train (min) |\n|" + "---|" * 11
    )
    lines = [head]
    for r in rows:
        stages = "/".join(f"{100 * r['stages'][k]:.0f}" for k in ("1", "2", "3", "4"))
        paper = f"{100 * r['paper']:.0f}%" if r["paper"] is not None else "–"
        lines.append(
            f"| {r['task']} | {r['name']} | {r['outputs']} | {r['replan']} | {100 * r['success']:.0f}% "
            f"({100 * r['ci'][0]:.0f}–{100 * r['ci'][1]:.0f}) | {paper} | {stages} | {r['jerk']:.3g} | "
            f"{_mrad(r['boundary_jump'])} / {_mrad(r['step_change'])} | {r['latency_ms']:.1f} | "
            f"{r['train_minutes']:.1f} |"
        )
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(13, 8.4))
    for ax, task in zip(axes, ("transfer_cube", "insertion"), strict=True):
        sub = [r for r in rows if r["task"] == task]
        x = range(len(sub))
        err = [[100 * (r["success"] - r["ci"][0]) for r in sub], [100 * (r["ci"][1] - r["success"]) for r in sub]]
        colors = [COLORS[r["policy"]] for r in sub]
        ax.bar(x, [100 * r["success"] for r in sub], yerr=err, capsize=4, color=colors)
        paper = [(i, 100 * r["paper"]) for i, r in enumerate(sub) if r["paper"] is not None]
        if paper:
            ax.scatter(*zip(*paper, strict=True), color="tab:red", marker="_", s=600, label="paper (500 episodes)")
        labels = [f"{r['name']}\nevery {r['replan']}".replace(" + temporal ensembling", " + TE") for r in sub]
        ax.set_xticks(list(x), [label.replace(" + ", "\n+ ") for label in labels], fontsize=7)
        ax.set_ylim(0, 105)
        ax.set_title(task)
        ax.set_ylabel("success rate (%)")
    if any(r["paper"] is not None for r in rows):
        axes[1].legend(loc="upper left", fontsize=8)
    shown = [p for p in NAMES if any(r["policy"] == p for r in rows)]
    names = ", ".join(f"{NAMES[p]} {COLORS[p].removeprefix('tab:')}" for p in shown)
    title = f"ALOHA sim, state observations, CPU preset, 100 episodes (95% CI); {names}"
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def seed_table(rows_per_root: list[list[dict]]) -> str:
    """Success per training seed (folder) and the mean over seeds, for the rows every folder has."""
    keyed = [{(r["task"], r["name"], r["replan"]): r for r in rows} for rows in rows_per_root]
    head = (
        "| task | policy | executed per prediction | "
        + " | ".join(f"seed folder {i + 1} (95% CI)" for i in range(len(keyed)))
        + " | mean | boundary jump (mrad, mean) | train (min, mean) |\n|"
        + "---|" * (len(keyed) + 6)
    )
    lines = [head]
    for key in keyed[0]:
        if not all(key in k for k in keyed):
            continue
        rs = [k[key] for k in keyed]
        cells = " | ".join(f"{100 * r['success']:.0f}% ({100 * r['ci'][0]:.0f}–{100 * r['ci'][1]:.0f})" for r in rs)
        mean = sum(r["success"] for r in rs) / len(rs)
        jump = sum(r["boundary_jump"] for r in rs) / len(rs)
        minutes = sum(r["train_minutes"] for r in rs) / len(rs)
        lines.append(
            f"| {key[0]} | {key[1]} | {key[2]} | {cells} | {100 * mean:.0f}% | {_mrad(jump)} | {minutes:.1f} |"
        )
    return "\n".join(lines)


def main(roots: list[Path]) -> None:
    rows_per_root = [collect(root) for root in roots]
    tables = [markdown(rows) for rows in rows_per_root]
    for root, table in zip(roots, tables, strict=True):
        print(f"{root}:\n{table}\n")
    result = {"rows": rows_per_root[0], "markdown": tables[0]}
    if len(roots) > 1:
        result["seeds"] = {"folders": [str(r) for r in roots], "markdown": seed_table(rows_per_root)}
        print(result["seeds"]["markdown"])
    (roots[0] / "results.json").write_text(json.dumps(result, indent=2) + "\n")
    plot(rows_per_root[0], roots[0] / "results.png")
    print(f"wrote {roots[0] / 'results.json'} and {roots[0] / 'results.png'}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "roots", nargs="*", type=Path, default=[Path("outputs/aloha_policies")], help="aloha_policies.sh outputs"
    )
    main(parser.parse_args().roots)
