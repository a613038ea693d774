"""The sweep's progress line on stderr: jobs done of the total, failures, in flight (submitted, not ended:
running or queued), and the time left.

    exp1 smoke-6a56df03c7: 3/18 done, 0 failed, 2 in flight, ETA 2m10s (train-flex_reacher-reach-... 14s)

The estimate is per kind of job, because a sweep mixes kinds whose times differ a thousandfold (a training run
takes minutes to hours, a cell of reference scores seconds): the jobs left of each kind times the mean time of
that kind's jobs finished in this session (each job's own seconds, measured in its worker), summed and shared
among the `slots` jobs the cluster runs at once. Jobs in flight count as left. There is no estimate ("?")
while a kind with jobs left has none finished in this session.
"""

from __future__ import annotations

import statistics
import sys
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import TextIO


def format_seconds(seconds: float) -> str:
    """`seconds` as 45s, 2m10s or 3h05m."""
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


def run_time_text(seconds: Sequence[float]) -> str:
    """What finished training runs took: their number, the median and range of one run's wall time, the sum."""
    runs = f"{len(seconds)} run{'' if len(seconds) == 1 else 's'}"
    if not seconds:
        return runs
    return (f"{runs}, {format_seconds(statistics.median(seconds))} each (median; {format_seconds(min(seconds))} "
            f"to {format_seconds(max(seconds))}), {format_seconds(sum(seconds))} in all")


RUN_TIME_NOTE = "each run's own wall time, with whatever shared its cores"


def time_left(left: Mapping[str, int], seconds: Mapping[str, list[float]], slots: int) -> float | None:
    """Seconds until the jobs `left` ({kind: count}) are done when `slots` run at once and a job of a kind takes
    the mean of `seconds[kind]` (job seconds measured so far); None while a kind with jobs left has no
    measurement."""
    if slots < 1:
        raise ValueError(f"slots must be >= 1, got {slots}")
    total = 0.0
    for kind, count in left.items():
        if count <= 0:
            continue
        measured = seconds.get(kind)
        if not measured:
            return None
        total += count * sum(measured) / len(measured)
    return total / slots


class Progress:
    """Counts of a sweep's jobs; `finished(key, kind, ok, seconds)` records one and prints the line on `stream`.

    `left`: the jobs to do in this session, counted by kind; `already_done`: those done before it; `slots`: how
    many jobs the cluster runs at once (its CPUs over the CPUs one job declares)."""

    def __init__(self, label: str, left: Mapping[str, int], already_done: int, stream: TextIO | None = None,
                 slots: int = 1):
        self.label, self.done, self.failed = label, already_done, 0
        self.left = Counter(left)
        self.total = already_done + sum(self.left.values())
        self.slots = slots
        self.running = 0
        self.seconds: dict[str, list[float]] = {}
        self.stream = stream or sys.stderr

    def eta(self) -> float | None:
        """Seconds left (module docstring); None where a kind with jobs left has no finished job yet."""
        return time_left(self.left, self.seconds, self.slots)

    def line(self, last: str = "") -> str:
        eta = self.eta()
        text = (f"{self.label}: {self.done}/{self.total} done, {self.failed} failed, {self.running} in flight, "
                f"ETA {'?' if eta is None else format_seconds(eta)}")
        return f"{text} ({last})" if last else text

    def show(self, last: str = "") -> None:
        print(self.line(last), file=self.stream, flush=True)

    def finished(self, key: str, kind: str, ok: bool, seconds: float | None) -> None:
        """Record the job `key` of `kind` as ended (`ok` or failed) after `seconds` of its own time (of its
        last attempt; None where its worker died, so none is known). A failed job gives no measurement: its
        seconds are not a job's length."""
        self.left[kind] -= 1
        self.running = max(0, self.running - 1)
        if ok:
            self.done += 1
            self.seconds.setdefault(kind, []).append(seconds)
        else:
            self.failed += 1
        took = "(its worker died)" if seconds is None else f"after {format_seconds(seconds)}"
        self.show(f"{key} {'finished' if ok else 'FAILED'} {took}")
