"""A sweep's small results copied into a folder of the same layout, to commit: what redraws every table, figure,
claim and learning curve, without the checkpoints and replay buffers.

    flexsuite-experiment export exp2 --scale laptop --root logs --to docs/experiments
    flexsuite-experiment report exp1 exp2 --scale laptop --root docs/experiments

Per results folder the sweep reads (its own and its required experiments') that gets a result:
``definition.json``; every
finished training run's ``config.json``, ``summary.json`` and the eval rows of its ``metrics.jsonl`` (the train
rows, one per episode, are left out: about 1 MB per 100k steps); and every other job's result that is done
(references, primary scores, robustness evaluations, information tables, the CSV beside an information JSON).
A run not finished is left out whole, so a copy never holds a run that looks done and is not; so is a finished
run whose after-training jobs (its primary score, its robustness evaluation: `JobKind.after_training`) are not
all done yet, since they need its checkpoints, which the copy does not hold (a sweep continuing from the copy
trains such a run again rather than fail to score it); a result that does not read back sound is left out
(`analysis.experiments.results`).

The copy has the layout of a results root (`analysis.experiments.layout`), so `report` reads it as it reads
``logs/``, and a sweep continues from it on another machine: copy it under a root (``cp -r docs/experiments/.
logs/``) and `run`: every exported job is done there (a training run by its ``summary.json``) and only the
rest runs. Exporting again replaces what changed; nothing in `to` that the sweep does not write is touched.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from agents import run_dir
from analysis.experiments import layout
from analysis.experiments.registry import get_kind
from analysis.experiments.sweep import Sweep
from flexsuite import atomic


@dataclasses.dataclass(frozen=True)
class Exported:
    """What one export wrote: `runs` finished training runs, `results` other jobs' result files, `left_out` the
    training runs not finished (started or pending) or not yet scored (an after-training job not done) and the
    other jobs not done."""

    runs: int
    results: int
    left_out: int


def eval_rows_text(metrics: Path) -> str:
    """The eval rows of a run's ``metrics.jsonl`` as JSON lines (a last line cut short by a kill is skipped:
    `agents.run_dir.read_rows`)."""
    return "".join(json.dumps(row) + "\n" for row in run_dir.read_rows(metrics) if row.get("kind") == "eval")


def _write(target: Path, data: bytes) -> None:
    """Write `data` to `target` atomically (a reader sees the old file or the new one), unless equal already."""
    if not (target.exists() and target.read_bytes() == data):
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic.write_bytes(target, data)


def export(sweep: Sweep, root: Path, to: Path) -> Exported:
    """Copy the small results of `sweep` under `root` into `to` (module docstring). ValueError where `to` is
    `root`, or where `to` holds a folder of another definition under the same name (results are never mixed)."""
    root, to = Path(root), Path(to)
    if root.resolve() == to.resolve():
        raise ValueError(f"--to {to} is the results root itself: give another folder")
    layout.check_folders(sweep, to)  # another definition's folder under the same name: refused, nothing written
    runs = results = left_out = 0
    jobs = layout.jobs(sweep, root)
    waiting = {job.run_dir for job in jobs if get_kind(job.kind).after_training and not job.done}
    for job in jobs:
        if not job.done or (job.kind == "train" and job.run_dir in waiting):
            left_out += 1
            continue
        target = to / job.result.relative_to(root)
        layout.prepare_folder(sweep, to, job.owner)  # definition.json of the folders that get a result
        if job.kind == "train":
            for name in (run_dir.CONFIG, run_dir.SUMMARY):
                _write(target.parent / name, (job.run_dir / name).read_bytes())
            _write(target.parent / run_dir.METRICS, eval_rows_text(job.run_dir / run_dir.METRICS).encode())
            runs += 1
            continue
        _write(target, job.result.read_bytes())
        if (beside := job.result.with_suffix(".csv")).exists() and job.result.suffix == ".json":
            _write(target.with_suffix(".csv"), beside.read_bytes())
        results += 1
    return Exported(runs, results, left_out)

