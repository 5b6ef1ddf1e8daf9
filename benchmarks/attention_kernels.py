"""One attention's forward + backward on CPU, each way PyTorch offers it, side by side in one run.

    .venv/bin/python benchmarks/attention_kernels.py                       # BEAST-D's per-step shape
    .venv/bin/python benchmarks/attention_kernels.py --tokens 100 --heads 4 --head-dim 32   # ACT's decoder

Candidates, interleaved round by round (median ms per call, one thread): the fused kernels
(``F.scaled_dot_product_attention`` on the math and the flash backends) in fp32 and under bf16
autocast, and the explicit form (two matrix products and a softmax,
:func:`beast.models.transformer.explicit_attention`) in both. Why ``train.amp=bf16`` on a CPU
computes attention the explicit way: docs/results/inference.md, training table.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time

import torch
import torch.nn.functional as F
from torch.nn.attention import SDPBackend, sdpa_kernel


def _call(kind: str, q: torch.Tensor, k: torch.Tensor, v: torch.Tensor) -> None:
    dtype, backend = kind.split("-", 1)
    cast = torch.autocast("cpu", dtype=torch.bfloat16) if dtype == "bf16" else contextlib.nullcontext()
    with cast:
        if backend == "explicit":
            y = ((q @ k.transpose(-2, -1)) * q.shape[-1] ** -0.5).softmax(-1) @ v
        else:
            chosen = SDPBackend.MATH if backend == "math" else SDPBackend.FLASH_ATTENTION
            with sdpa_kernel(chosen):
                qq, kk, vv = (t.bfloat16() for t in (q, k, v)) if dtype == "bf16" else (q, k, v)
                y = F.scaled_dot_product_attention(qq, kk, vv)
    y.float().sum().backward()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--heads", type=int, default=4)
    parser.add_argument("--tokens", type=int, default=150)
    parser.add_argument("--head-dim", type=int, default=32)
    parser.add_argument("--calls", type=int, default=20, help="timed calls per candidate and round")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    kinds = ["fp32-math", "fp32-flash", "fp32-explicit", "bf16-math", "bf16-flash", "bf16-explicit"]
    shape = (args.batch, args.heads, args.tokens, args.head_dim)
    q, k, v = (torch.randn(shape, requires_grad=True) for _ in range(3))
    times: dict[str, list[float]] = {kind: [] for kind in kinds}
    for kind in kinds:  # warm-up
        for _ in range(3):
            _call(kind, q, k, v)
    for _ in range(args.rounds):
        for kind in kinds:
            start = time.perf_counter()
            for _ in range(args.calls):
                _call(kind, q, k, v)
            times[kind].append(1000 * (time.perf_counter() - start) / args.calls)
    ref = statistics.median(times["fp32-flash"])
    print(f"attention forward + backward, {' x '.join(map(str, shape))} (batch, heads, tokens, head dim), one thread")
    print("| kernel | ms per call (median) | against fp32 flash |")
    print("|---|---|---|")
    for kind in kinds:
        ms = statistics.median(times[kind])
        print(f"| {kind} | {ms:.2f} | {ref / ms:.2f}x |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
