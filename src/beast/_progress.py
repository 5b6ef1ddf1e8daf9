"""Progress of a long job that is readable on a terminal and in a log file alike.

On a terminal it is a live rich bar. When the output goes to a file or a CI log (no terminal),
a live bar prints nothing until the end, so plain lines are written instead: one at the start,
one at most every ``every`` seconds, and one at the end, each with the count, the rate and the
time left.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

__all__ = ["JobProgress"]


def _duration(seconds: float) -> str:
    seconds = round(seconds)
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class JobProgress:
    """``update(done, info)`` as a job advances; ``close()`` (or leave the ``with`` block) when it ends.

    Parameters
    ----------
    description : str
        What runs ("train beast-act").
    total : int
        Units of work (steps, episodes).
    start : int
        Units already done (a resumed run).
    enabled : bool
        False: print nothing.
    every : float
        Seconds between plain lines when the output is not a terminal.
    stream : file, optional
        Where plain lines go (default ``sys.stdout``).
    """

    def __init__(
        self,
        description: str,
        total: int,
        *,
        start: int = 0,
        enabled: bool = True,
        every: float = 10.0,
        stream: TextIO | None = None,
    ) -> None:
        self.description, self.total, self.every = description, total, every
        self._stream = stream or sys.stdout
        self._start_count, self._done = start, start
        self._t0 = self._last = time.perf_counter()
        self._bar: Any = None
        self._enabled = enabled
        self._closed = False
        if not enabled:
            return
        if self._stream.isatty():
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self._bar = Progress(
                TextColumn(description), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[info]}"),
                TimeRemainingColumn(),
            )  # fmt: skip
            self._task = self._bar.add_task(description, total=total, completed=start, info="")
            self._bar.start()
        else:
            self._line("started")

    def _line(self, info: str) -> None:
        elapsed = time.perf_counter() - self._t0
        rate = (self._done - self._start_count) / elapsed if elapsed > 0 else 0.0
        left = (self.total - self._done) / rate if rate > 0 else float("nan")
        percent = 100.0 * self._done / self.total if self.total else 100.0
        eta = _duration(left) if left == left else "?"
        text = f"{self.description}: {self._done}/{self.total} ({percent:.0f}%)  {info}  [{_duration(elapsed)} < {eta}]"
        print(" ".join(text.split()), file=self._stream, flush=True)

    def update(self, done: int, info: str = "") -> None:
        """``done`` units are complete; ``info`` is shown beside the count (loss, success rate, ...)."""
        self._done = done
        if not self._enabled:
            return
        if self._bar is not None:
            self._bar.update(self._task, completed=done, info=info)
            return
        now = time.perf_counter()
        if now - self._last >= self.every or done >= self.total:
            self._last = now
            self._line(info)

    def advance(self, units: int = 1, info: str = "") -> None:
        self.update(self._done + units, info)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.stop()

    def __enter__(self) -> JobProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
