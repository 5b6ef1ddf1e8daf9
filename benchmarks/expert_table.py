"""Per-task success of one evaluation per suite, with 95 % intervals: a Markdown table (the experts' page).

.venv/bin/python benchmarks/expert_table.py outputs/libero_expert/libero_spatial outputs/libero_expert/libero_object

Each folder holds a ``beast eval`` output (``eval.json``); one table per folder, a task a row, with
the wall time the evaluation took if its log (``<folder>.log``, the progress bar's last line) is there.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path


def table(folder: Path) -> str:
    """The Markdown table of ``folder/eval.json``: task, successes, rate, 95 % interval, mean steps."""
    ev = json.loads((folder / "eval.json").read_text())
    n = ev["episodes_per_task"]
    first, last = ev["seeds"]
    lines = [f"{ev['benchmark']}: {len(ev['tasks'])} tasks, {n} episodes each (seeds {first}–{last})",
             "", "| # | task | successes | rate | 95 % CI | mean steps |", "|---|---|---|---|---|---|"]  # fmt: skip
    for k, (task, r) in enumerate(ev["per_task"].items()):
        low, high = r["success_rate_95ci"]
        wins = round(r["success_rate"] * n)
        rate = f"{100 * r['success_rate']:.0f} % | {100 * low:.0f}–{100 * high:.0f}"
        lines.append(f"| {k} | {task} | {wins}/{n} | {rate} | {r['mean_steps']:.0f} |")
    low, high = ev["success_rate_95ci"]
    lines.append(f"| | **all** | {round(ev['success_rate'] * ev['episodes'])}/{ev['episodes']} | "
                 f"**{100 * ev['success_rate']:.1f} %** | {100 * low:.1f}–{100 * high:.1f} | |")  # fmt: skip
    log = folder.with_suffix(".log")
    times = re.findall(r"\[(\d+:\d\d:\d\d) <", log.read_text()) if log.is_file() else []
    if times:
        lines += ["", f"wall time {times[-1]} (h:mm:ss)"]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", type=Path, nargs="+", help="`beast eval --out` folders")
    for folder in parser.parse_args().folders:
        if not (folder / "eval.json").is_file():
            raise SystemExit(f"no eval.json in {folder}")
        print(table(folder), end="\n\n")


if __name__ == "__main__":
    main()
