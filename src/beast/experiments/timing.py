"""Side-by-side wall-clock timing: candidates interleaved in one loop, medians reported."""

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
