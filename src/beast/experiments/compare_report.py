"""What ``beast compare`` writes and prints from its measurements: compare.md, the console table, compare_dofs.png.

:mod:`beast.experiments.compare` measures; this module only formats a finished payload (the
``compare.json`` dict) and draws the per-DoF errors.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from beast._plotting import pyplot

__all__ = ["COLUMNS", "markdown_report", "plot_dofs", "print_summary"]

COLUMNS = [
    ("tokenizer", "name", "{}"),
    ("tokens mean [min, max]", None, None),
    ("compression vs Binning+AC", "compression_vs_binning", "{:.1f}x"),
    ("MSE", "mse", "{:.2e}"),
    ("integrated MSE", "integrated_mse", "{:.2e}"),
    ("raw MSE", "mse_raw", "{:.2e}"),
    ("max abs err", "max_abs_err", "{:.3f}"),
    ("jump mean / max", None, None),
    ("jerk / true jerk", "jerk_ratio", "{:.2f}"),
    ("gripper switches wrong / timing (steps)", None, None),
    ("enc us/chunk b1 / b256", None, None),
    ("dec us/chunk b1 / b256", None, None),
    ("fail after 1 substitution", "substitution_failures", "{:.1%}"),
    ("MSE after 1 substitution", "substitution_mse", "{:.2e}"),
]


def _fast_note(s: dict[str, Any]) -> str:
    fast = {"scale": 10.0, "vocab_size": 1024, **s.get("tokenizer_settings", {}).get("fast", {})}
    return f"FAST: scale {fast['scale']:g}, BPE vocabulary {fast['vocab_size']}."


def _number(fmt: str, value: float) -> str:
    return "-" if value is None or (isinstance(value, float) and np.isnan(value)) else fmt.format(value)


def _cells(res: dict) -> list[str]:
    cells = []
    for name, key, fmt in COLUMNS:
        if key is not None:
            cells.append(_number(fmt, res[key]) if fmt != "{}" else res[key])
        elif name == "tokens mean [min, max]":
            cells.append(f"{res['tokens_mean']:.1f} [{res['tokens_min']}, {res['tokens_max']}]")
        elif name == "jump mean / max":
            cells.append(f"{_number('{:.4f}', res['jump_mean'])} / {_number('{:.3f}', res['jump_max'])}")
        elif name.startswith("gripper"):
            wrong, timing = res["gripper_switch_count_errors"], res["gripper_switch_timing_steps"]
            cells.append("-" if wrong is None or np.isnan(wrong) else f"{wrong:.1%} / {_number('{:.2f}', timing)}")
        elif name.startswith("enc"):
            cells.append(f"{res['encode_us_b1']:.1f} / {res['encode_us_b256']:.2f}")
        else:
            cells.append(f"{res['decode_us_b1']:.1f} / {res['decode_us_b256']:.2f}")
    return cells


PER_DOF = (("MSE", "mse"), ("integrated MSE", "integrated_mse"), ("raw MSE", "mse_raw"))


def markdown_report(payload: dict) -> str:
    """compare.md: the settings, one row per tokenizer (every column), the per-DoF errors and what each column means."""
    s = payload["settings"]
    kind = s["action_kind"]
    lines = [
        "# Tokenizer comparison",
        "",
        f"Data: {payload['data']}; {payload['episodes']['train']} training / {payload['episodes']['test']} held-out "
        f"episodes; {payload['chunks']['train']} / {payload['chunks']['test']} chunks of {s['seq_len']} steps "
        f"(stride {s['stride']}); {kind} actions, gripper DoFs {list(s['gripper_dims']) or 'none'}. Errors in "
        "normalised units (1st/99th training percentiles map to -1 and +1) unless raw. " + _fast_note(s),
        "",
        "| " + " | ".join(c[0] for c in COLUMNS) + " |",
        "|" + "---|" * len(COLUMNS),
    ]
    lines += ["| " + " | ".join(_cells(r)) + " |" for r in payload["rows"]]
    lines += [
        "",
        "MSE: per step. Integrated MSE (delta actions only): of the running sum of the decoded deltas over the "
        "chunk divided by T, the drift of the reached position (gripper DoFs left out). Raw MSE: in the data's "
        "units. Jump: error of the decoded step across a chunk boundary when an episode is decoded chunk by "
        "chunk; jerk: mean squared third difference of those decoded episodes over the true ones'. Gripper: "
        "share of chunks decoded with a wrong number of switches, and the timing error of the others' switches. "
        "Substitution: one token of each held-out encoding replaced by a random id; a failure is a chunk "
        "that no longer decodes (FAST: wrong number of coefficients). BEAST and binning decode every sequence.",
        "",
        "## Per DoF",
        "",
    ]
    D = len(payload["rows"][0]["per_dof"]["mse"])
    for title, key in PER_DOF:
        if key.startswith("integrated") and kind != "delta":
            continue
        lines += [f"{title}:", "", "| tokenizer | " + " | ".join(f"DoF {d}" for d in range(D)) + " |"]
        lines += ["|" + "---|" * (D + 1)]
        for r in payload["rows"]:
            lines.append(f"| {r['name']} | " + " | ".join(_number("{:.2e}", v) for v in r["per_dof"][key]) + " |")
        lines.append("")
    return "\n".join(lines)


CONSOLE_COLUMNS = (0, 1, 3, 4, 8, 9, 12)  # the rest is in compare.md


def print_summary(console: Console, results: list[dict], kind: str) -> None:
    """The main columns of every row as a table on the console."""
    table = Table(title="Tokenizer comparison (held-out data, normalised units; all columns in compare.md)")
    shown = [i for i in CONSOLE_COLUMNS if kind == "delta" or COLUMNS[i][1] != "integrated_mse"]
    for i in shown:
        table.add_column(COLUMNS[i][0], justify="right")
    for res in results:
        cells = _cells(res)
        table.add_row(*(cells[i] for i in shown))
    console.print(table)


def plot_dofs(path: Path, results: list[dict], kind: str) -> None:
    """Per-DoF per-step (and integrated) MSE of every row, log scale."""
    plt = pyplot("the per-DoF plot")
    keys = [k for k in PER_DOF if kind == "delta" or not k[1].startswith("integrated")][:2]
    fig, axes = plt.subplots(len(keys), 1, figsize=(10, 3.2 * len(keys)), squeeze=False, constrained_layout=True)
    rows = [r for r in results if "init_action" not in r["name"]]
    D = len(rows[0]["per_dof"]["mse"])
    width = 0.8 / len(rows)
    for ax, (title, key) in zip(axes[:, 0], keys, strict=True):
        for i, r in enumerate(rows):
            values = np.array([np.nan if v is None else v for v in r["per_dof"][key]], dtype=float)
            ax.bar(np.arange(D) + (i - (len(rows) - 1) / 2) * width, np.nan_to_num(values), width,
                   label=f"{r['name']} ({r['tokens_mean']:.0f} tokens)")  # fmt: skip
        ax.set_yscale("log")
        ax.set_xticks(np.arange(D))
        ax.set_xlabel("DoF")
        ax.set_ylabel(title + " (normalised)")
        ax.legend(fontsize=7, ncol=2)
    fig.suptitle("Held-out error per DoF")
    fig.savefig(path, dpi=90)
    plt.close(fig)
