"""The registry of the kinds of job a sweep runs: plug-ins that say which jobs a sweep has (`JobKind.jobs`),
what one job does in the worker (`JobKind.run`) and what it adds to the experiment's report
(`JobKind.section`).

    for kind in KINDS.values():
        kind.jobs(sweep, root)                  # [Job, ...], each writing one result file
    KINDS["information"].run(job, sweep)        # in a Ray worker: writes job.result
    with registered(JobKind("my_kind", ...)):   # a kind of one's own (or a test's), for the block's duration
        run_sweep(sweep, root)

The built-in kinds (reference, train, robustness, information) are `analysis.experiments.kinds`'s, registered
when the package `analysis.experiments` is imported. This module imports no other module of the package, so
every one of them can ask it (`analysis.experiments.layout` lists a sweep's jobs through it).
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any


@dataclasses.dataclass(frozen=True)
class JobKind:
    """One kind of job.

    name: the kind (`Job.kind`; a job's key starts with it).
    result_kind: the kind of its result file, read and validated by `analysis.experiments.results`.
    jobs: (sweep, root) -> the sweep's jobs of this kind, in order.
    run: (job, sweep) -> what one job does, in whatever process runs it (a Ray worker); writes `job.result`.
      Its return value is not used. A `analysis.experiments.work.RunLocked` error is not retried.
    after_training: the job needs its training run's result first (`Job.run`'s ``train`` job), so it cannot
      run alone (``flexsuite-experiment run --only``).
    section: (sweep, root) -> the Markdown lines the kind adds to the report of an experiment that has jobs
      of this kind, after the claims; None: none.
    """

    name: str
    result_kind: str
    jobs: Callable[[Any, Path], list]  # (Sweep, root) -> [Job]
    run: Callable[[Any, Any], object]  # (Job, Sweep) -> anything
    after_training: bool = False
    section: Callable[[Any, Path], list[str]] | None = None  # (Sweep, root) -> Markdown lines


# kind name -> JobKind, in the order a sweep lists their jobs (`register` adds one at the end)
KINDS: dict[str, JobKind] = {}


def register(kind: JobKind) -> JobKind:
    """Add `kind` (or replace the kind of its name, keeping its place in the order); `kind`."""
    KINDS[kind.name] = kind
    return kind


@contextlib.contextmanager
def registered(kind: JobKind) -> Iterator[JobKind]:
    """`register(kind)` for the block's duration, then the kind it replaced (or none) again."""
    before = KINDS.get(kind.name)
    register(kind)
    try:
        yield kind
    finally:
        if before is None:
            del KINDS[kind.name]
        else:
            KINDS[kind.name] = before


def get_kind(name: str) -> JobKind:
    """The registered kind `name`; ValueError naming the registered ones."""
    if name not in KINDS:
        raise ValueError(f"unknown kind of job {name!r}; registered: {', '.join(KINDS)}")
    return KINDS[name]


def independent_kinds() -> tuple[str, ...]:
    """The kinds whose jobs need no other job's result: those a sweep may run alone."""
    return tuple(name for name, kind in KINDS.items() if not kind.after_training)


def jobs(sweep, root: Path) -> list:
    """Every job of the sweep, kind after kind in the registry's order."""
    return [job for kind in KINDS.values() for job in kind.jobs(sweep, root)]
