"""Side-by-side wall-clock timing: candidates interleaved in one loop (medians), or each in a loop of its own."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Hashable
from typing import TypeVar

K = TypeVar("K", bound=Hashable)


def median_seconds(
    fns: dict[K, Callable[[], object]], repeats: int, sync: Callable[[], None] = lambda: None
) -> dict[K, float]:
    """Median seconds per call of each function.

    One warm-up call each, then ``repeats`` rounds in which every function runs once, so a
    load spike on a noisy machine hits all candidates alike. ``sync`` runs before and after each
    call (``torch.cuda.synchronize`` for GPU work).
    """
    for fn in fns.values():
        fn()
    samples: dict[K, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            sync()
            start = time.perf_counter()
            fn()
            sync()
            samples[name].append(time.perf_counter() - start)
    return {name: statistics.median(values) for name, values in samples.items()}


def loop_seconds(fn: Callable[[], object], calls: int = 1000, rounds: int = 5) -> float:
    """Seconds per call of ``fn`` run ``calls`` times back to back, the fastest of ``rounds`` loops.

    What a tight loop of one operation costs (a control loop calling the tokenizer at batch 1),
    without the cache and dispatch effects of interleaving it with other work.
    """
    fn()
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - start) / calls)
    return best
