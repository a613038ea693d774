"""Where a sweep's results live and what is done: the one reader of the results folder's layout.

    <root>/<experiment>/<scale>-<version>/
        definition.json                      what the version hashes (the experiment's whole content)
        runs/<run name>/                     a training run directory (agents.trainer; summary.json = done)
        robustness/<run name>.json           exp2, exp4: the run's best and final policies at every level
        references/<domain>-<task>-flex<L>.json   flexsuite.measure.baselines' reference scores at that level
        scores/<run name>.json               a run's primary score: its chosen policy on fresh episodes
        information/<robot>-flex<L>.json, .csv    exp3: flexsuite-mi's rows for the robot at that level
        failures/<job key>.json              the last error of a job that failed after its retries
        <experiment>.csv, <experiment>_aggregate.csv   the tables (analysis.experiments.tables)

A job is done when its result exists and reads back sound (written atomically, so a killed job leaves none;
read through `analysis.experiments.results`, so a damaged one is not done, and `set_aside_damaged` moves it
aside for its job to run again); a training run that was started (config.json) but is not done resumes from
its latest checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from analysis.experiments import registry, results
from analysis.experiments.registry import get_kind
from analysis.experiments.sweep import RunSpec, Sweep
from flexsuite import atomic

DEFINITION = "definition.json"


@dataclasses.dataclass(frozen=True)
class Job:
    """One unit of work. `kind`: a registered kind (`analysis.experiments.registry.KINDS`); `result`: the file
    whose existence says it is done; `run`: the training run (train, robustness) or None; `cell`: (domain,
    task, level) for a reference, (robot, task, level) for an information job."""

    kind: str
    key: str
    result: Path
    failure: Path
    run: RunSpec | None = None
    run_dir: Path | None = None
    cell: tuple[str, str, int] | None = None
    owner: str = ""  # the experiment whose folder holds the result (a required experiment's, or the sweep's)

    @property
    def result_kind(self) -> str:
        """The kind of its result file (`analysis.experiments.results.KINDS`), as its kind declares."""
        return get_kind(self.kind).result_kind

    @property
    def done(self) -> bool:
        """Whether its result exists and reads back sound (`analysis.experiments.results`): a damaged result
        is not done."""
        return results.read_if_sound(self.result, self.result_kind) is not None

    @property
    def damage(self) -> str | None:
        """What is wrong with its result file, or None (sound or absent)."""
        return results.problem(self.result, self.result_kind)

    @property
    def started(self) -> bool:
        return self.kind == "train" and (self.run_dir / "config.json").exists()


def reference_path(folder: Path, cell: tuple[str, str, int]) -> Path:
    domain, task, level = cell
    return folder / "references" / f"{domain}-{task}-flex{level}.json"


def robustness_path(folder: Path, run: RunSpec) -> Path:
    return folder / "robustness" / f"{run.name}.json"


def score_path(folder: Path, run: RunSpec) -> Path:
    """A run's primary score (`analysis.experiments.work.score`), in its experiment's folder."""
    return folder / "scores" / f"{run.name}.json"


def information_path(folder: Path, cell: tuple[str, str, int]) -> Path:
    """An information job's result (JSON: its rows and size); the same rows as CSV beside it (suffix .csv)."""
    robot, _, level = cell
    return folder / "information" / f"{robot}-flex{level}.json"


def jobs(sweep: Sweep, root: Path) -> list[Job]:
    """Every job of the sweep, kind after kind (`analysis.experiments.registry.jobs`; the built-in kinds:
    references, its own then the required experiments'; training runs; robustness evaluations, the required
    experiments' then its own; information analyses)."""
    return registry.jobs(sweep, root)


def write_json_atomic(path: Path, obj) -> None:
    """Write `obj` as JSON to `path` through a temporary file and a rename: a reader or a killed writer sees
    the old file or the new one, never a part."""
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic.write_json(path, obj, indent=1, sort_keys=True)


RECORDS = "jobs.jsonl"


def append_record(job: Job, record: dict) -> None:
    """Append one line to the sweep's job record, ``<folder>/jobs.jsonl`` of the folder holding the job's
    result: which job ended when, whether it succeeded, in how many seconds, and where (the Ray node's id and
    IP, the host, the worker's pid). One write of one line, opened without following a link
    (`flexsuite.atomic.open_append`: ``O_APPEND``), so two sweeps on one root never interleave within a line."""
    path = job.failure.parent.parent / RECORDS
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic.open_append(path) as f:
        f.write((json.dumps(record, sort_keys=True) + "\n").encode())


def read_records(folder: Path) -> list[dict]:
    """The job records of a results folder (`append_record`), oldest first; a line cut short is left out."""
    path = Path(folder) / RECORDS
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def check_folders(sweep: Sweep, root: Path) -> None:
    """ValueError where a results folder of this sweep (or of a required experiment) under `root` holds a
    definition.json of another content: results are never mixed."""
    for name in sweep.versions:  # every experiment whose folder this sweep reads or writes
        path = sweep.folder(root, name) / DEFINITION
        if path.exists() and results.read(path, "definition") != json.loads(json.dumps(sweep.contents[name],
                                                                                      sort_keys=True)):
            raise ValueError(f"{path} describes another definition than version {sweep.versions[name]}; "
                             "move the folder away (results of two definitions are never mixed)")


def prepare_folder(sweep: Sweep, root: Path, name: str) -> None:
    """Write experiment `name`'s results folder's definition.json (of this sweep's content) where missing."""
    path = sweep.folder(root, name) / DEFINITION
    if not path.exists():
        write_json_atomic(path, sweep.contents[name])


def prepare_folders(sweep: Sweep, root: Path) -> None:
    """Create this sweep's results folder (and its required experiments') with their definition.json; refuse
    a folder whose definition.json says another content (ValueError): results are never mixed."""
    check_folders(sweep, root)
    for name in sweep.versions:
        prepare_folder(sweep, root, name)


def damaged(sweep: Sweep, root: Path) -> list[tuple[Path, str]]:
    """Every damaged file the sweep reads (`analysis.experiments.results`), with what is wrong: the folders'
    definition.json, the jobs' results and failure reports."""
    out = []
    for name in sweep.versions:
        path = sweep.folder(root, name) / DEFINITION
        if (bad := results.problem(path, "definition")) is not None:
            out.append((path, bad))
    for job in jobs(sweep, root):
        for path, kind in ((job.result, job.result_kind), (job.failure, "failure")):
            if (bad := results.problem(path, kind)) is not None:
                out.append((path, bad))
    return out


def set_aside_damaged(sweep: Sweep, root: Path) -> list[tuple[Path, str, Path]]:
    """Move every damaged file of `damaged` aside (`results.set_aside`: renamed beside it, never deleted), so
    that its job runs again and a damaged definition.json is written anew; (path, problem, new path) each."""
    return [(path, bad, results.set_aside(path)) for path, bad in damaged(sweep, root)]


def set_aside_earlier(sweep: Sweep, root: Path) -> list[Path]:
    """The damaged files set aside in the sweep's folders by earlier runs (kept for the user to inspect)."""
    return [p for name in sweep.versions for p in results.set_aside_files(sweep.folder(root, name))]


def other_versions(sweep: Sweep, root: Path) -> list[Path]:
    """Results folders of the same experiment and scale with another version (never read by this sweep)."""
    parent = Path(root) / sweep.experiment.name
    if not parent.is_dir():
        return []
    mine = sweep.folder(root).name
    return sorted(p for p in parent.glob(f"{sweep.scale.name}-*") if p.is_dir() and p.name != mine)


def status(sweep: Sweep, root: Path) -> dict:
    """Counts of the sweep's jobs per kind and state (done, failed, started, pending), and ("own") of those
    the experiment's own (not a required experiment's) per kind ({"done", "total"}); the failed jobs with their
    errors, the other versions' folders, and ("run_times") the wall time in seconds of each finished training
    run by task ("domain/task"), in run order: the run's own `train_time_s` (training, evaluations and
    checkpoints, summed over the sessions it was resumed in); ("damaged") every damaged file it reads, with
    what is wrong (`damaged`: such a job counts as not done), and ("set_aside") those earlier runs moved aside."""
    counts = {kind: {"done": 0, "failed": 0, "started": 0, "pending": 0} for kind in registry.KINDS}
    own = {kind: {"done": 0, "total": 0} for kind in registry.KINDS}
    failed = []
    times: dict[str, list[float]] = {}
    for job in jobs(sweep, root):
        done = job.done
        if job.owner == sweep.experiment.name:
            own[job.kind]["total"] += 1
            own[job.kind]["done"] += done
        if done and job.kind == "train":  # its result is the run's summary.json
            task = f"{job.run.cfg.domain}/{job.run.cfg.task}"
            times.setdefault(task, []).append(results.read(job.result, "summary")["train_time_s"])
        if done:
            state = "done"
        elif job.failure.exists():
            state = "failed"
            report = results.read_if_sound(job.failure, "failure")
            failed.append((job.key, "(its failure report is damaged)" if report is None else report["error"]))
        elif job.started:
            state = "started"
        else:
            state = "pending"
        counts[job.kind][state] += 1
    return {"counts": counts, "own": own, "failed": failed, "other_versions": other_versions(sweep, root),
            "run_times": times, "damaged": damaged(sweep, root), "set_aside": set_aside_earlier(sweep, root)}
