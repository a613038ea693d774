"""What one job of a sweep does, in whatever process runs it (a Ray worker, or a test's own process).

Each function writes its result where `analysis.experiments.layout` says and returns a small JSON-ready
summary. A result that exists is read, not recomputed; a training run that was started resumes from its
latest checkpoint (`agents.trainer.Trainer(resume=True)`), so running a job again after a kill continues it.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import time
from collections.abc import Iterator
from pathlib import Path

from agents import run_dir as rundir
from agents.batched_eval import evaluate_batched
from agents.config import Config
from agents.trainer import Trainer
from analysis.experiments import results
from analysis.experiments.definitions import InformationSize
from analysis.experiments.layout import write_json_atomic
from flexsuite.measure.baselines import paired_reference_scores, reference_scores
from flexsuite.versions import TASKS_VERSION, UNVERSIONED

# A run directory still locked by a trainer (one of a killed sweep's workers, not yet gone, or another process)
# is waited for this long before the job fails (`RunLocked`: not retried, so the wait is this long, once). The
# default; a sweep sets its own for its jobs (`lock_wait`, `flexsuite-experiment run --lock-wait`).
LOCK_WAIT_S = 60.0
LOCK_POLL_S = 1.0
_LOCK_WAIT = contextvars.ContextVar("lock_wait_s", default=LOCK_WAIT_S)
CHECKPOINTS = {"best": "best", "final": "latest"}  # a robustness row's policy -> the run's checkpoint


class RunLocked(rundir.RunDirError):
    """A run directory still locked by another trainer after the lock wait: the job fails without a retry."""


@contextlib.contextmanager
def lock_wait(seconds: float) -> Iterator[None]:
    """Within the block, `train` waits `seconds` (>= 0) for a locked run directory, instead of `LOCK_WAIT_S`
    (what a sweep's job runs in: `analysis.experiments.runner.run_job`)."""
    if not seconds >= 0:
        raise ValueError(f"the lock wait must be >= 0 seconds, got {seconds!r}")
    token = _LOCK_WAIT.set(float(seconds))
    try:
        yield
    finally:
        _LOCK_WAIT.reset(token)


def train(cfg: Config, run_dir: Path | str) -> dict:
    """Train (or resume, or just read) the run `cfg` in `run_dir`; its summary.json. A run directory another
    trainer holds is waited for (the lock wait: `LOCK_WAIT_S`, or the `lock_wait` around the call), polled
    every `LOCK_POLL_S`; then `RunLocked`."""
    run_dir = Path(run_dir)
    wait_s = _LOCK_WAIT.get()
    summary = run_dir / rundir.SUMMARY
    if summary.exists():
        return results.read(summary, "summary")
    start = time.monotonic()
    while True:
        try:
            trainer = Trainer(cfg, run_dir, resume=(run_dir / rundir.CONFIG).exists(), progress=False,
                              log=lambda msg: None)
            break
        except rundir.RunDirError as e:
            if "in use by another trainer" not in str(e):
                raise
            waited = time.monotonic() - start
            if waited >= wait_s:
                raise RunLocked(f"{e}; waited {waited:.0f} s for it to be let go (the sweep's lock wait, "
                                f"{wait_s:g} s): stop the other trainer or run the sweep again later") from e
            time.sleep(min(LOCK_POLL_S, wait_s - waited))
    return trainer.train()


def robustness(run_dir: Path | str, levels: tuple[int, ...], episodes: int, seed: int, out: Path | str) -> dict:
    """The run's best and final policies at every level of `levels` (`evaluate_batched`: episode k from seed
    ``seed + k`` at each level), written to `out`: {"run_dir", "levels", "episodes", "seed", "best": [row per
    level], "final": [...]}, each row `LevelResult.summary()` (flex, return, return_std, success_rate, ...)."""
    out = Path(out)
    if out.exists():
        return results.read(out, "robustness")
    result = {"run_dir": str(run_dir), "levels": list(levels), "episodes": episodes, "seed": seed}
    for policy, which in CHECKPOINTS.items():
        rows = evaluate_batched([run_dir], levels, episodes, seed=seed, which=which)
        result[policy] = [row.summary() for row in rows]
    write_json_atomic(out, result)
    return result


def references(domain: str, task: str, level: int, episodes: int, seed: int, out: Path | str,
               version: int = TASKS_VERSION) -> dict:
    """The reference scores of the task at `level` of tasks `version`, written to `out`: from tasks version 2
    `flexsuite.measure.baselines.paired_reference_scores` (episode k from seed ``seed + k``, the primary
    score's episodes; per-episode returns and standard errors kept, "paired": true), on version 1
    `reference_scores` (one stream of episodes from `seed`, as its results were measured)."""
    out = Path(out)
    if out.exists():
        return results.read(out, "reference")
    paired = version != UNVERSIONED
    scores = (paired_reference_scores if paired else reference_scores)(domain, task, level, episodes, seed, version)
    result = {"domain": domain, "task": task, "level": level, "episodes": episodes, "seed": seed,
              "tasks_version": version, "paired": paired, "scores": scores}
    write_json_atomic(out, result)
    return result


def score(run_dir: Path | str, level: int, episodes: int, seed: int, out: Path | str) -> dict:
    """The primary score of a run: its chosen policy (``best/``, the best in-training evaluation) at its
    `level` on `episodes` fresh episodes, episode k from seed ``seed + k`` (`evaluate_batched`; the episodes
    its references play), written to `out`: {"run_dir", "level", "episodes", "seed", "policy": "best",
    "return", "return_se" (ddof 1 over sqrt(episodes); None for one episode), "success_rate", "returns":
    per-episode returns}."""
    out = Path(out)
    if out.exists():
        return results.read(out, "score")
    (row,) = evaluate_batched([run_dir], (level,), episodes, seed=seed, which=CHECKPOINTS["best"])
    returns = row.returns
    se = float(returns.std(ddof=1) / math.sqrt(len(returns))) if len(returns) > 1 else None
    result = {"run_dir": str(run_dir), "level": level, "episodes": episodes, "seed": seed, "policy": "best",
              "return": float(returns.mean()), "return_se": se, "success_rate": row.summary()["success_rate"],
              "returns": returns.tolist()}
    write_json_atomic(out, result)
    return result


def information(robot: str, task: str, level: int, size: InformationSize, seed: int, out: Path | str) -> dict:
    """`analysis.mi.analyse` of `robot` (rollouts of `task`) at `level`, sized by `size`
    (`analysis.experiments.information.information_spec`; `mi_arguments` is its `flexsuite-mi` command line):
    its CSV rows written beside `out` (``.csv``), then `out`: {"robot", "task", "level", "seed", "size",
    "arguments", "seconds", "rows": [one per sensor set, target and estimator label, NaN as null]}."""
    from analysis.experiments.information import information_spec, mi_arguments
    from analysis.mi import analyse
    from analysis.mi.csv_table import write_csv

    out = Path(out)
    if out.exists():
        return results.read(out, "information")
    start = time.monotonic()
    rows = analyse(information_spec(robot, task, level, size, seed))
    csv_path = out.with_suffix(".csv")
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    write_csv(rows, csv_path)
    clean = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()} for row in rows]
    own = size.for_robot(robot)
    result = {"robot": robot, "task": task, "level": level, "seed": seed,
              "size": {k: v for k, v in vars(own).items() if k not in ("reason", "cells", "per_robot")},
              "arguments": mi_arguments(robot, task, level, size, seed),
              "seconds": time.monotonic() - start, "rows": clean}
    write_json_atomic(out, result)
    return result
