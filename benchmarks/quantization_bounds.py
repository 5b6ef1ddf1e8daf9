"""Reconstruction error of BEAST's quantisation choices on the built-in smooth data.

Prints two tables:

1. Control-point bounds: per-point min/max fitted on the data (the official code), the same
   widened by our default 10% margin, and the fixed ``[-1, 1]`` the paper implies, at 256
   bins, with and without the continuity constraint (``init_action`` = the action before the
   chunk).
2. Binary grippers: the official degree-0 ``segments`` against our ``switches`` encoding,
   in the same N tokens per gripper DoF.

Fitted on 1000 chunks (seed 0), measured on 1000 other chunks (seed 1). MSE and max error
are in normalised units (actions mapped to about [-1, 1]).

Run: ``.venv/bin/python benchmarks/quantization_bounds.py``
"""

from __future__ import annotations

import argparse

import numpy as np
from rich.console import Console
from rich.table import Table

from beast import BeastTokenizer
from beast.data import smooth_chunks


def bounds_table(console: Console) -> None:
    table = Table(title="Control-point bounds (7 smooth DoF, 256 bins)")
    for col in ("T", "N", "bounds", "margin", "MSE", "max |err|", "MSE with init_action", "bound range"):
        table.add_column(col, justify="right")
    for T in (20, 50):
        # T + 1 samples: step 0 is the executed action before the chunk (u = 0).
        train = smooth_chunks(1000, T + 1, 7, seed=0)
        test = smooth_chunks(1000, T + 1, 7, seed=1)
        for N in (5, 10, 15):
            for bounds, margin in (("per_point", 0.1), ("per_point", 0.0), ("unit", 0.0)):
                tok = BeastTokenizer(7, T, N, bounds=bounds, bounds_margin=margin).fit(train[:, 1:])
                norm = tok.normalizer.normalize
                x = test[:, 1:]
                err = norm(tok.decode(tok.encode(x))) - norm(x)
                init = test[:, 0]
                err_init = norm(tok.decode(tok.encode(x, init), init)) - norm(x)
                low, high = tok.control_bounds
                table.add_row(
                    str(T),
                    str(N),
                    bounds,
                    f"{margin:g}",
                    f"{np.mean(err**2):.3g}",
                    f"{np.abs(err).max():.3g}",
                    f"{np.mean(err_init**2):.3g}",
                    f"{low.min():.2f}..{high.max():.2f}",
                )
    console.print(table)


def gripper_table(console: Console) -> None:
    table = Table(title="Binary gripper (DoF 6), same N tokens per DoF")
    for col in ("T", "N", "encoding", "gripper MSE", "chunks with a wrong step", "joint MSE"):
        table.add_column(col, justify="right")
    for T in (20, 50):
        train = smooth_chunks(1000, T, 7, seed=0, gripper_dims=(6,))
        test = smooth_chunks(1000, T, 7, seed=1, gripper_dims=(6,))
        for N in (5, 10, 15):
            for encoding in ("segments", "switches"):
                tok = BeastTokenizer(7, T, N, gripper_dims=(6,), gripper_encoding=encoding).fit(train)
                norm = tok.normalizer.normalize
                err = norm(tok.decode(tok.encode(test))) - norm(test)
                wrong = (np.abs(err[..., 6]) > 0.5).any(axis=1).mean()
                table.add_row(
                    str(T),
                    str(N),
                    encoding,
                    f"{np.mean(err[..., 6] ** 2):.3g}",
                    f"{100 * wrong:.1f}%",
                    f"{np.mean(err[..., :6] ** 2):.3g}",
                )
    console.print(table)


def main() -> None:
    argparse.ArgumentParser(description=__doc__.split("\n")[0]).parse_args()  # --help; no options
    console = Console(width=140)
    bounds_table(console)
    gripper_table(console)


if __name__ == "__main__":
    main()
