"""Per-task success of one evaluation per suite, with 95 % intervals: a Markdown table (the experts' page).

.venv/bin/python benchmarks/expert_table.py outputs/libero_expert/libero_spatial outputs/libero_expert/libero_object

Each folder holds a ``beast eval`` output (``eval.json``); one table per folder, a task a row, with
the wall time the evaluation took if its log (``<folder>.log``, the progress bar's last line) is there.
``--merge`` makes one table of all the folders (evaluations of single tasks, as for the LIBERO-Goal
tasks the expert covers: a suite's evaluation needs every task's expert)::

    .venv/bin/python benchmarks/expert_table.py --merge outputs/libero_expert/libero_goal_10/*/
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from beast.envs.episode import wilson_interval


def table(folders: list[Path]) -> str:
    """The Markdown table of ``eval.json`` in ``folders``: task, successes, rate, 95 % interval, mean steps."""
    evals = [json.loads((folder / "eval.json").read_text()) for folder in folders]
    n = evals[0]["episodes_per_task"]
    seeds = {tuple(ev["seeds"]) for ev in evals}
    if len(seeds) > 1 or any(ev["episodes_per_task"] != n for ev in evals):
        raise SystemExit(f"the folders evaluated different episodes: seeds {sorted(seeds)}")
    (first, last), tasks = seeds.pop(), [t for ev in evals for t in ev["per_task"]]
    lines = [f"{evals[0]['benchmark']}: {len(tasks)} tasks, {n} episodes each (seeds {first}–{last})",
             "", "| # | task | successes | rate | 95 % CI | mean steps |", "|---|---|---|---|---|---|"]  # fmt: skip
    wins_all = 0
    for k, (task, r) in enumerate((t, r) for ev in evals for t, r in ev["per_task"].items()):
        low, high = r["success_rate_95ci"]
        wins = round(r["success_rate"] * n)
        wins_all += wins
        rate = f"{100 * r['success_rate']:.0f} % | {100 * low:.0f}–{100 * high:.0f}"
        lines.append(f"| {k} | {task} | {wins}/{n} | {rate} | {r['mean_steps']:.0f} |")
    episodes = n * len(tasks)
    low, high = wilson_interval(wins_all, episodes)
    lines.append(f"| | **all** | {wins_all}/{episodes} | **{100 * wins_all / episodes:.1f} %** | "
                 f"{100 * low:.1f}–{100 * high:.1f} | |")  # fmt: skip
    seconds = 0
    for folder in folders:
        log = folder.with_suffix(".log")
        times = re.findall(r"\[(\d+):(\d\d):(\d\d) <", log.read_text()) if log.is_file() else []
        if times:
            h, m, sec = map(int, times[-1])
            seconds += 3600 * h + 60 * m + sec
    if seconds:
        lines += ["", f"wall time {seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d} (h:mm:ss)"]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", type=Path, nargs="+", help="`beast eval --out` folders")
    parser.add_argument("--merge", action="store_true", help="one table of all the folders")
    args = parser.parse_args()
    for folder in args.folders:
        if not (folder / "eval.json").is_file():
            raise SystemExit(f"no eval.json in {folder}")
    for group in [args.folders] if args.merge else [[f] for f in args.folders]:
        print(table(group), end="\n\n")


if __name__ == "__main__":
    main()
