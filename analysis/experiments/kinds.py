"""The built-in kinds of job a sweep runs, registered (`analysis.experiments.registry`) when the package
`analysis.experiments` is imported: each says which jobs a sweep has (`JobKind.jobs`), what one job does in the
worker (`JobKind.run`) and what it adds to the experiment's report (`JobKind.section`).

The built-in kinds, in the order a sweep lists their jobs: ``reference`` (a cell of reference scores,
`flexsuite.measure.baselines`), ``train`` (a training run), ``score`` (a run's primary score: its chosen policy
on fresh episodes at its level, the episodes its references play; after its training run), ``robustness`` (a
run's best and final policies at every evaluation level; after its training run) and ``information`` (exp3's
information analysis of a robot at a level, with the report's "Information (Fig. 4)" section). The runner
(`analysis.experiments.runner`) submits each job through its kind and knows none of them by name.
"""

from __future__ import annotations

from pathlib import Path

from analysis.experiments import information, layout, work
from analysis.experiments.definitions import INFORMATION_SEED, REFERENCE_SEED, ROBUSTNESS_SEED, SCORE_SEED
from analysis.experiments.layout import Job
from analysis.experiments.registry import JobKind, register
from analysis.experiments.sweep import Sweep

# ---- the built-in kinds ----------------------------------------------------------------------------------------

def reference_jobs(sweep: Sweep, root: Path) -> list[Job]:
    """The sweep's own reference cells, then the required experiments' in their folders
    (`Sweep.inherited_references`)."""
    folder = sweep.folder(root)
    out = []
    for name, cell in (*((None, cell) for cell in sweep.references), *sweep.inherited_references):
        home = folder if name is None else sweep.folder(root, name)
        key = ("reference-{}-{}-flex{}" if name is None else f"reference-{name}-" + "{}-{}-flex{}").format(*cell)
        out.append(Job("reference", key, layout.reference_path(home, cell), home / "failures" / f"{key}.json",
                       cell=cell, owner=name or sweep.experiment.name))
    return out


def train_jobs(sweep: Sweep, root: Path) -> list[Job]:
    """The sweep's training runs, each in its experiment's folder."""
    out = []
    for run in sweep.runs:
        run_dir = sweep.run_dir(root, run)
        out.append(Job("train", f"train-{run.name}", run_dir / "summary.json",
                       sweep.folder(root, run.experiment) / "failures" / f"train-{run.name}.json", run=run,
                       run_dir=run_dir, owner=run.experiment))
    return out


def score_jobs(sweep: Sweep, root: Path) -> list[Job]:
    """The primary score of every fixed-level run the sweep reads (`Sweep.scores`), each in its experiment's
    folder."""
    out = []
    for run in sweep.scores:
        key, home = f"score-{run.name}", sweep.folder(root, run.experiment)
        out.append(Job("score", key, layout.score_path(home, run), home / "failures" / f"{key}.json", run=run,
                       run_dir=sweep.run_dir(root, run), owner=run.experiment))
    return out


def robustness_jobs(sweep: Sweep, root: Path) -> list[Job]:
    """The required experiments' robustness evaluations (`Sweep.inherited`, in their folders), then its own."""
    out = []
    for name, run in (*sweep.inherited, *((sweep.experiment.name, run) for run in sweep.evaluations)):
        key, home = f"robustness-{run.name}", sweep.folder(root, name)
        out.append(Job("robustness", key, layout.robustness_path(home, run), home / "failures" / f"{key}.json",
                       run=run, run_dir=sweep.run_dir(root, run), owner=name))
    return out


def information_jobs(sweep: Sweep, root: Path) -> list[Job]:
    """One information analysis per (robot, level) of the sweep (`Sweep.information`)."""
    folder = sweep.folder(root)
    out = []
    for cell in sweep.information:
        key = f"information-{cell[0]}-flex{cell[2]}"
        out.append(Job("information", key, layout.information_path(folder, cell),
                       folder / "failures" / f"{key}.json", cell=cell, owner=sweep.experiment.name))
    return out


def run_reference(job: Job, sweep: Sweep) -> dict:
    # tasks version 2 on: episode k from seed SCORE_SEED + k, the primary score's (`work.references`)
    seed = REFERENCE_SEED if sweep.scale.tasks_version == 1 else SCORE_SEED
    return work.references(*job.cell, sweep.scale.reference_episodes, seed, job.result, sweep.scale.tasks_version)


def run_train(job: Job, sweep: Sweep) -> dict:
    return work.train(job.run.cfg, job.run_dir)


def run_score(job: Job, sweep: Sweep) -> dict:
    return work.score(job.run_dir, job.run.cfg.flex, sweep.scale.score_episodes, SCORE_SEED, job.result)


def run_robustness(job: Job, sweep: Sweep) -> dict:
    return work.robustness(job.run_dir, sweep.eval_levels, sweep.scale.robustness_episodes, ROBUSTNESS_SEED,
                           job.result)


def run_information(job: Job, sweep: Sweep) -> dict:
    return work.information(*job.cell, sweep.scale.information, INFORMATION_SEED, job.result)


def information_section(sweep: Sweep, root: Path) -> list[str]:
    """The "Information (Fig. 4)" section of an experiment with information jobs (exp3):
    `analysis.experiments.information.report_section`'s lines; none for the others."""
    if not sweep.experiment.information:
        return []
    return list(information.report_section(sweep, root))


BUILTIN_KINDS = (JobKind("reference", "reference", reference_jobs, run_reference),
                 JobKind("train", "summary", train_jobs, run_train),
                 JobKind("score", "score", score_jobs, run_score, after_training=True),
                 JobKind("robustness", "robustness", robustness_jobs, run_robustness, after_training=True),
                 JobKind("information", "information", information_jobs, run_information,
                         section=information_section))
for kind in BUILTIN_KINDS:
    register(kind)
