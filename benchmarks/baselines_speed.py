"""Encode and decode time of BEAST, Binning+AC and FAST side by side (NumPy on the CPU).

For B in {1, 256, 4096}, T in {20, 50}, D = 7 (BEAST N = 10, FAST scale 10 and vocabulary
1024, each fitted on 4096 smooth chunks), all in one run, one timing block per tokenizer;
medians in milliseconds per batch and the FAST/BEAST ratio. Run:
``.venv/bin/python benchmarks/baselines_speed.py``
"""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

from beast import BeastTokenizer, BinningTokenizer, FastTokenizer
from beast.data import smooth_chunks
from beast.experiments.timing import median_seconds


def main() -> None:
    argparse.ArgumentParser(description=__doc__.split("\n")[0]).parse_args()  # --help; no options
    console = Console(width=140)
    table = Table(title="Encode / decode, median ms per batch, D = 7")
    for col in (
        "T",
        "B",
        "BEAST enc",
        "Binning enc",
        "FAST enc",
        "FAST/BEAST enc",
        "BEAST dec",
        "Binning dec",
        "FAST dec",
        "FAST/BEAST dec",
    ):
        table.add_column(col, justify="right")
    for T in (20, 50):
        data = smooth_chunks(8192, T, 7, seed=0)
        train, test = data[:4096], data[4096:]
        toks = {
            "BEAST": BeastTokenizer(7, T, 10).fit(train),
            "Binning": BinningTokenizer(7, T).fit(train),
            "FAST": FastTokenizer(7, T).fit(train),
        }
        for B in (1, 256, 4096):
            x = test[:B]
            ms = {}
            # One block per tokenizer: FAST's Rust thread pool spins for a while after each
            # call and, interleaved, slows whatever runs next on a 2-core machine.
            for name, tok in toks.items():
                tokens = tok.encode(x)
                fns = {
                    "enc": lambda tok=tok, x=x: tok.encode(x),
                    "dec": lambda tok=tok, tokens=tokens: tok.decode(tokens),
                }
                for op, sec in median_seconds(fns, {1: 200, 256: 20, 4096: 5}[B]).items():
                    ms[(name, op)] = 1e3 * sec
            row = [str(T), str(B)]
            for op in ("enc", "dec"):
                row += [f"{ms[(n, op)]:.3f}" for n in toks] + [f"{ms[('FAST', op)] / ms[('BEAST', op)]:.0f}x"]
            table.add_row(*row)
    console.print(table)


if __name__ == "__main__":
    main()
