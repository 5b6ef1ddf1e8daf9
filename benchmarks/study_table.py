"""The Markdown table of a study's results file (``beast study``): per arm, the final success with intervals.

    .venv/bin/python benchmarks/study_table.py docs/results/data/libero_study.json

The cells come from :func:`beast.experiments.study.summary_table` (what they mean is its docstring);
the results pages show the same table through the registry (``benchmarks/results_tables.py``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from beast.experiments.study import summary_table


def main(path: str) -> int:
    header, rows = summary_table(json.loads(Path(path).read_text())["runs"])
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for cells in rows:
        print("| " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "docs/results/data/libero_study.json"))
