"""Encode/decode speed of BeastTokenizer against one raw matmul of the same shape.

For every B in {1, 256, 4096}, T in {20, 50}, D = 7 (N = 10, no gripper) and both backends
(NumPy float64 / torch float32 on the CPU, or on CUDA with ``--device cuda``), it times, in
the same interleaved loop:

* ``encode``: raw actions (B, T, D) -> tokens (B, N*D), checks and normalisation included;
* ``decode``: tokens -> raw actions (B, T, D);
* ``matmul``: ``W @ x`` with W (N, T) and x (B, T, D), the contraction that encoding must do
  anyway (its practical limit); for decode the same-sized ``Phi @ c`` with Phi (T, N).

Times are medians over repetitions, in microseconds. Run:
``.venv/bin/python benchmarks/tokenizer_speed.py``
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from rich.console import Console
from rich.table import Table

from beast import BeastTokenizer
from beast.data import smooth_chunks
from beast.experiments.timing import median_seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu", help="torch device for the torch rows")
    parser.add_argument("--num-basis", type=int, default=10)
    args = parser.parse_args()
    console = Console(width=140)
    console.print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, numpy {np.__version__}")
    table = Table(title=f"BEAST speed, D = 7, N = {args.num_basis}, median microseconds per call")
    for col in ("backend", "T", "B", "encode", "matmul", "enc/mm", "decode", "matmul", "dec/mm"):
        table.add_column(col, justify="right")
    device = torch.device(args.device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    for T in (20, 50):
        data = smooth_chunks(4096, T, 7, seed=0)
        tok = BeastTokenizer(7, T, args.num_basis).fit(data)
        W = np.ascontiguousarray(tok._operators[0][0])  # (N, T) encoding operator
        Phi = np.ascontiguousarray(np.linalg.pinv(W))  # (T, N), same size as the decoding basis
        for backend in ("numpy", "torch"):
            for B in (1, 256, 4096):
                x = data[:B]
                if backend == "torch":
                    x = torch.tensor(x, dtype=torch.float32, device=device)
                    w = torch.tensor(W, dtype=torch.float32, device=device)
                    phi = torch.tensor(Phi, dtype=torch.float32, device=device)
                else:
                    w, phi = W, Phi
                tokens = tok.encode(x)
                ctrl = tok.encode_continuous(x)
                repeats = {1: 400, 256: 100, 4096: 30}[B]
                t = median_seconds(
                    {
                        "encode": lambda x=x, tok=tok: tok.encode(x),
                        "enc_mm": lambda x=x, w=w: w @ x,
                        "decode": lambda tokens=tokens, tok=tok: tok.decode(tokens),
                        "dec_mm": lambda ctrl=ctrl, phi=phi: phi @ ctrl,
                    },
                    repeats,
                    sync,
                )
                t = {k: 1e6 * v for k, v in t.items()}
                table.add_row(
                    f"{backend}" + (f" ({device.type})" if backend == "torch" else ""),
                    str(T),
                    str(B),
                    f"{t['encode']:.1f}",
                    f"{t['enc_mm']:.1f}",
                    f"{t['encode'] / t['enc_mm']:.1f}x",
                    f"{t['decode']:.1f}",
                    f"{t['dec_mm']:.1f}",
                    f"{t['decode'] / t['dec_mm']:.1f}x",
                )
    console.print(table)


if __name__ == "__main__":
    main()
