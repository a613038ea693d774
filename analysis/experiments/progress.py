"""The sweep's progress line on stderr: jobs done of the total, failures, in flight (submitted, not ended:
running or queued), and the time left.

    exp1 smoke-6a56df03c7: 3/18 done, 0 failed, 2 in flight, ETA 2m10s (train-flex_reacher-reach-... 14s)

The estimate is the mean time per job finished in this session (wall seconds, with the parallelism of the
cluster in it) times the jobs left; none before the first job ends.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO


def format_seconds(seconds: float) -> str:
    """`seconds` as 45s, 2m10s or 3h05m."""
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


class Progress:
    """Counts of a sweep's jobs; `finished(key, ok)` records one and prints the line on `stream`."""

    def __init__(self, label: str, total: int, already_done: int, stream: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.label, self.total, self.done, self.failed = label, total, already_done, 0
        self.running = 0
        self._session_finished = 0
        self.stream = stream or sys.stderr
        self.clock = clock
        self.start = clock()
        self._last_end = self.start

    def eta(self) -> float | None:
        """Seconds left (None before the first job of this session ends)."""
        if not self._session_finished:
            return None
        left = self.total - self.done - self.failed
        return (self._last_end - self.start) / self._session_finished * left

    def line(self, last: str = "") -> str:
        eta = self.eta()
        text = (f"{self.label}: {self.done}/{self.total} done, {self.failed} failed, {self.running} in flight, "
                f"ETA {'?' if eta is None else format_seconds(eta)}")
        return f"{text} ({last})" if last else text

    def show(self, last: str = "") -> None:
        print(self.line(last), file=self.stream, flush=True)

    def finished(self, key: str, ok: bool, seconds: float) -> None:
        self._last_end = self.clock()
        self._session_finished += 1
        self.running = max(0, self.running - 1)
        if ok:
            self.done += 1
        else:
            self.failed += 1
        self.show(f"{key} {'finished' if ok else 'FAILED'} after {format_seconds(seconds)}")
