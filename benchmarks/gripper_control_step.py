"""A control step's encode and decode with a binary gripper: the plain-Python tables against the array path.

One chunk (B = 1), D = 7, N = 10, a gripper in DoF 6: encode and decode without a gripper DoF, with
it through the tables (the default for a few rows: ``beast.gripper.decode_switch_tokens`` and the
tokenizer's table of every slot's bin per switch step), and with it through the array path
(``encode_switches`` / ``decode_sorted``, what B = 1 used before). The calls
alternate in 40 rounds of 300 and each figure is the fastest round: robust to other jobs on the
machine, which slow some rounds but not all.

Run: ``.venv/bin/python benchmarks/gripper_control_step.py [--seq-len 20]``
"""

from __future__ import annotations

import argparse
import timeit

import beast.tokenizer as tokenizer_module
from beast import BeastTokenizer
from beast.data import smooth_chunks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seq-len", type=int, default=20)
    T = parser.parse_args().seq_len
    D, N = 7, 10
    data = smooth_chunks(512, T, D, seed=1, gripper_dims=(6,))
    plain, grip = BeastTokenizer(D, T, N).fit(data), BeastTokenizer(D, T, N, gripper_dims=(6,)).fit(data)
    x = data[:1]
    t_plain, t_grip = plain.encode(x), grip.encode(x)
    rows = saved = tokenizer_module._ROW_LOOP

    def arrays(call):  # the same call through the array path
        def run() -> None:
            tokenizer_module._ROW_LOOP = 0
            call()
            tokenizer_module._ROW_LOOP = rows

        return run

    calls = {"decode, no gripper": lambda: plain.decode(t_plain),
             "decode, gripper (tables)": lambda: grip.decode(t_grip),
             "decode, gripper (arrays)": arrays(lambda: grip.decode(t_grip)),
             "encode, no gripper": lambda: plain.encode(x), "encode, gripper (tables)": lambda: grip.encode(x),
             "encode, gripper (arrays)": arrays(lambda: grip.encode(x))}  # fmt: skip
    best = dict.fromkeys(calls, float("inf"))
    try:
        for _ in range(40):
            for name, fn in calls.items():
                best[name] = min(best[name], timeit.timeit(fn, number=300) / 300)
    finally:
        tokenizer_module._ROW_LOOP = saved
    base = {"decode": best["decode, no gripper"], "encode": best["encode, no gripper"]}
    print(f"T = {T}, B = 1, D = 7, N = 10 (fastest of 40 rounds of 300 calls):")
    for name, seconds in best.items():
        print(f"  {name}: {1e6 * seconds:.1f} us ({seconds / base[name.split(',')[0]]:.2f}x without the gripper)")


if __name__ == "__main__":
    main()
