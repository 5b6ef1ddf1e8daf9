"""Encode / decode speed of every tokenizer the package has, beside one raw matmul of the same shape.

For T in {20, 50}, B in {1, 256, 4096} and D = 7 it times, interleaved in one loop (medians,
microseconds per call): BEAST (N = 10) without and with a binary gripper (DoF 6), on NumPy
float64 and on torch float32 (CPU, or ``--device cuda``); Binning+AC and our FAST on NumPy;
and the contraction every BEAST encode must do anyway, ``W @ x`` with W (N, T) and x (B, T, D),
in each backend (its practical limit; the decode-shaped ``Phi @ c`` costs about the same). The
last columns are the ratios to that matmul and, for the gripper rows, to the same backend's
row without a gripper. A second table times BEAST at batch 1 (a control step) each call in a loop
of its own (fastest of five loops of 1000 calls).

Run: ``.venv/bin/python benchmarks/tokenizer_speed.py [--device cpu] [--num-basis 10]``
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from beast import BeastTokenizer, BinningTokenizer, FastTokenizer
from beast.data import smooth_chunks
from beast.experiments.timing import loop_seconds, median_seconds

D, GRIPPER = 7, 6
REPEATS = {1: 400, 256: 100, 4096: 20}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--device", default="cpu", help="torch device for the torch rows")
    parser.add_argument("--num-basis", type=int, default=10, help="BEAST control points N")
    args = parser.parse_args()
    device = torch.device(args.device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    print(f"torch {torch.__version__} ({torch.get_num_threads()} threads), numpy {np.__version__}, D = {D}")
    print()
    print(
        "| tokenizer | backend | T | B | encode (us) | decode (us) | matmul (us) | enc / mm | dec / mm "
        "| enc, dec vs no gripper |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for T in (20, 50):
        data = smooth_chunks(4096, T, D, seed=0, gripper_dims=(GRIPPER,))
        tokenizers = {
            "BEAST": BeastTokenizer(D, T, args.num_basis).fit(data),
            "BEAST + gripper": BeastTokenizer(D, T, args.num_basis, gripper_dims=(GRIPPER,)).fit(data),
            "Binning+AC": BinningTokenizer(D, T).fit(data),
            "FAST (ours)": FastTokenizer(D, T).fit(data),
        }
        W = np.random.default_rng(0).normal(size=(args.num_basis, T))
        for B in (1, 256, 4096):
            rows, calls = [], {}
            for backend in ("numpy", "torch"):
                x = data[:B]
                w = W
                if backend == "torch":
                    x = torch.tensor(x, dtype=torch.float32, device=device)
                    w = torch.tensor(W, dtype=torch.float32, device=device)
                calls[f"mm {backend}"] = lambda w=w, x=x: w @ x
                for name, tok in tokenizers.items():
                    if backend == "torch" and not name.startswith("BEAST"):
                        continue  # the baselines compute in NumPy
                    tokens = tok.encode(x)
                    calls[f"enc {name} {backend}"] = lambda tok=tok, x=x: tok.encode(x)
                    calls[f"dec {name} {backend}"] = lambda tok=tok, tokens=tokens: tok.decode(tokens)
                    rows.append((name, backend))
            t = {k: 1e6 * v for k, v in median_seconds(calls, REPEATS[B], sync).items()}
            for name, backend in rows:
                enc, dec, mm = t[f"enc {name} {backend}"], t[f"dec {name} {backend}"], t[f"mm {backend}"]
                vs = ""
                if name == "BEAST + gripper":
                    vs = f"{enc / t[f'enc BEAST {backend}']:.1f}x, {dec / t[f'dec BEAST {backend}']:.1f}x"
                label = backend + (f" ({device.type})" if backend == "torch" else "")
                print(f"| {name} | {label} | {T} | {B} | {enc:.1f} | {dec:.1f} | {mm:.1f} | {enc / mm:.1f}x "
                      f"| {dec / mm:.1f}x | {vs} |")  # fmt: skip
    print()
    print("Batch 1 (a control step), each call in a loop of its own (us per call):")
    print()
    print("| tokenizer | backend | T | encode (us) | decode (us) |")
    print("|---|---|---|---|---|")
    for T in (20, 50):
        data = smooth_chunks(256, T, D, seed=0, gripper_dims=(GRIPPER,))
        for name, dims in (("BEAST", ()), ("BEAST + gripper", (GRIPPER,))):
            tok = BeastTokenizer(D, T, args.num_basis, gripper_dims=dims).fit(data)
            for backend in ("numpy", "torch"):
                x = data[:1] if backend == "numpy" else torch.tensor(data[:1], dtype=torch.float32, device=device)
                tokens = tok.encode(x)
                enc = 1e6 * loop_seconds(lambda tok=tok, x=x: (tok.encode(x), sync()))
                dec = 1e6 * loop_seconds(lambda tok=tok, tokens=tokens: (tok.decode(tokens), sync()))
                label = backend + (f" ({device.type})" if backend == "torch" else "")
                print(f"| {name} | {label} | {T} | {enc:.1f} | {dec:.1f} |")


if __name__ == "__main__":
    main()
