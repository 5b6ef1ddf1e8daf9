"""What a binary gripper DoF costs BEAST's encode and decode, batch by batch: tables against the array path.

D = 7, N = 10, a gripper in DoF 6, for B in 1, 2, 4, ..., 4096 chunks: encode and decode without a
gripper DoF, with it as the tokenizer runs it (decoding: up to 6 (row, gripper) pairs in plain Python
through tables of every id's switch time, above that vectorised through bit masks of the steps each
id flips, ``beast.gripper.decode_switch_tokens`` / ``decode_switch_ids``; encoding: up to 16 pairs
in plain Python through tables of every slot's bin per switch step), and with it through the
array path (``encode_switches`` / ``decode_sorted`` on dequantised values, what every batch used
before and what model outputs in continuous values still take). The calls
alternate in rounds and each figure is the fastest round: robust to other jobs on the machine,
which slow some rounds but not all. The ratio is to the same call without the gripper DoF.

Run: ``.venv/bin/python benchmarks/gripper_control_step.py [--seq-len 20] [--rounds 20]``
"""

from __future__ import annotations

import argparse
import timeit

from beast import BeastTokenizer
from beast.data import smooth_chunks
from beast.gripper import GripperColumns

BATCHES = (1, 2, 4, 8, 16, 32, 64, 256, 1024, 4096)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seq-len", type=int, default=20)
    parser.add_argument("--rounds", type=int, default=20)
    args = parser.parse_args()
    T, D, N = args.seq_len, 7, 10
    data = smooth_chunks(4096, T, D, seed=1, gripper_dims=(6,))
    plain, grip = BeastTokenizer(D, T, N).fit(data), BeastTokenizer(D, T, N, gripper_dims=(6,)).fit(data)
    saved = GripperColumns.TABLE_ROWS

    def arrays(call):  # the same call through the array path: no encoding tables, decoding at given times
        def run() -> None:
            GripperColumns.TABLE_ROWS = 0
            try:
                call()
            finally:
                GripperColumns.TABLE_ROWS = saved

        return run

    print(f"T = {T}, D = 7, N = 10, microseconds per call (fastest of {args.rounds} rounds); x: over no gripper")
    print()
    print("| B | decode, no gripper | decode, gripper | decode, gripper (arrays) | encode, no gripper "
          "| encode, gripper | encode, gripper (arrays) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for B in BATCHES:
        best = time_batch(plain, grip, data[:B], args.rounds, arrays)
        cells = []
        for name, seconds in best.items():
            base = best[name.split(",")[0] + ", no gripper"]
            cells.append(f"{1e6 * seconds:.1f}" + ("" if seconds is base else f" ({seconds / base:.2f}x)"))
        print(f"| {B} | " + " | ".join(cells) + " |")


def time_batch(plain: BeastTokenizer, grip: BeastTokenizer, x, rounds: int, arrays) -> dict[str, float]:
    """Seconds per call of each encode and decode of the chunks ``x``: the fastest of ``rounds`` alternated rounds."""
    t_plain, t_grip = plain.encode(x), grip.encode(x)
    times = grip.times.copy()  # times given: the dequantised values' path (the same values)
    calls = {"decode, no gripper": lambda: plain.decode(t_plain), "decode, gripper": lambda: grip.decode(t_grip),
             "decode, gripper (arrays)": lambda: grip.decode(t_grip, times=times),
             "encode, no gripper": lambda: plain.encode(x), "encode, gripper": lambda: grip.encode(x),
             "encode, gripper (arrays)": arrays(lambda: grip.encode(x))}  # fmt: skip
    number = max(1, 3000 // len(x))
    best = dict.fromkeys(calls, float("inf"))
    for _ in range(rounds):
        for name, fn in calls.items():
            best[name] = min(best[name], timeit.timeit(fn, number=number) / number)
    return best


if __name__ == "__main__":
    main()
