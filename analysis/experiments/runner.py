"""A sweep on Ray: one Ray task per job (a training run, a robustness evaluation, a cell of reference scores, an
information analysis).

    summary = run_sweep(build_sweep("exp1", "smoke"), Path("logs"))            # an embedded local Ray
    summary = run_sweep(sweep, Path("/mnt/nfs/logs"), address="head-node:6379")  # an existing cluster

* **Where.** With no address (and no ``RAY_ADDRESS``) Ray starts inside this process
  (``ray.init(num_cpus=..., include_dashboard=False)``) and stops with it; nothing is installed or started by
  hand. A process already connected to a Ray (a test session's, say) runs its sweeps there and stays
  connected. An address connects to a running cluster after a TCP check of at most `CONNECT_TIMEOUT_S` seconds (an
  address with nothing behind it is one clear error, not a hang); the results root must then be a folder every
  node sees at the same path (the workers write the run directories).
* **Workers.** Each task declares ``num_cpus=cpus_per_run`` (default 1); the workers' environment
  (`worker_env`) keeps XLA, OpenMP, MKL and OpenBLAS to that many threads each, so tasks on the cores Ray
  hands out do not oversubscribe them (``benchmarks/sweep_throughput.py`` compares one CPU per run with two).
* **Registered domains.** A domain added with `flexsuite.suite.register` in the sweep's process goes with each
  job that needs it and is registered in the worker for the job (`added_domains`): a Ray worker imports
  flexsuite afresh and would know only the built-in ones.
* **Kinds.** Every job is one Ray task, `run_job`, which runs it through its kind
  (a registered `JobKind`'s `run`, `analysis.experiments.registry`); a kind that needs its training run gets that
  run's task as an argument, so Ray starts it after. The runner names no kind. Jobs go to Ray as CPUs free
  up (as many in flight as the cluster has slots, counted again each time), in `submission_order`: a job
  after its training run right after it, so each run's score and evaluations follow it as it ends.
* **Failures.** A task that raises, or whose worker dies, is retried `retries` times (``max_retries``,
  ``retry_exceptions=True``); then its error is written to ``failures/<job key>.json`` and the sweep goes on.
  A robustness evaluation whose training run failed fails with it. A job that later succeeds loses its
  failure file.
* **Resources.** Before any job is submitted, `--cpus-per-run` is checked against the largest live node
  (`check_cpus_per_run`): a job no node can hold would wait for ever.
* **Records.** Every ended job appends a line to its results folder's ``jobs.jsonl``
  (`analysis.experiments.layout.append_record`): ok or its error, its seconds, the node and process that ran it.
* **A locked run directory** (another trainer in it) is waited for `work.LOCK_WAIT_S` once: that failure is
  returned, not raised, so Ray does not retry it.
* **Resuming.** Jobs whose result exists and reads back sound are not submitted (a damaged one is set aside
  first: `analysis.experiments.results`); a training run that was started resumes from its
  latest checkpoint (`analysis.experiments.work.train`). Running the same sweep again after a kill (of a
  worker, of this process) finishes what is missing, and each result is written once.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import socket
import sys
import threading
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Protocol, TextIO

from analysis.experiments import layout, sessions, work
from analysis.experiments.layout import Job
from analysis.experiments.progress import Progress
from analysis.experiments.registry import JobKind, get_kind, independent_kinds
from analysis.experiments.sweep import Sweep
from flexsuite import suite


def worker_env(threads: int = 1) -> dict[str, str]:
    """The environment of a sweep's Ray workers: XLA, OpenMP, MKL and OpenBLAS at `threads` threads each, no
    rendering. One thread switches XLA's multi-threaded Eigen off altogether."""
    eigen = "false" if threads == 1 else "true"
    return {"XLA_FLAGS": f"--xla_cpu_multi_thread_eigen={eigen} intra_op_parallelism_threads={threads}",
            "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads),
            "OPENBLAS_NUM_THREADS": str(threads), "MUJOCO_GL": "disable"}


CONNECT_TIMEOUT_S = 5.0
DEFAULT_RETRIES = 2


class SweepError(ValueError):
    """A sweep could not start (no Ray, no cluster at the address): one line for the command to print."""


def _import_ray():
    try:
        import ray
    except ImportError as e:
        raise SweepError("Ray is not installed; install it with pip install 'ray[default]>=2.50' (the "
                         "cluster extra: pip install -e '.[cluster]')") from e
    return ray


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """SweepError unless something listens at `address` ("host:port" or "ray://host:port"; "auto" is left
    to Ray, which fails at once when no cluster runs on this machine)."""
    if address == "auto":
        return
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise SweepError(f"Ray address {address!r} is not host:port, ray://host:port or auto")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as e:
        raise SweepError(f"no Ray cluster at {address} ({e.strerror or e}); start one with `ray start --head`, "
                         "or leave --address and RAY_ADDRESS out to run on this machine") from e


def connect(address: str | None, num_cpus: int | None, cpus_per_run: int = 1) -> bool:
    """ray.init: an existing cluster at `address` (or $RAY_ADDRESS), else an embedded local one with
    `num_cpus` CPUs (all of this machine's when None); workers run `cpus_per_run` threads. The caller's
    SIGTERM handler is kept (Ray's driver would otherwise take the signal over). Raises SweepError with one
    line. With no address, a Ray this process is already connected to is used as it is (its CPUs and its
    workers' threads; the caller who connected it shuts it down): returns False then, True after a ray.init."""
    ray = _import_ray()
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address is None and ray.is_initialized():
        return False
    options = dict(runtime_env={"env_vars": worker_env(cpus_per_run)}, log_to_driver=False,
                   logging_level=logging.WARNING)
    in_main_thread = threading.current_thread() is threading.main_thread()
    handler = signal.getsignal(signal.SIGTERM) if in_main_thread else None
    try:
        if address:
            check_reachable(address)
            ray.init(address=address, **options)
        else:
            ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, **options)
    except ConnectionError as e:
        raise SweepError(f"cannot connect to a Ray cluster at {address}: {' '.join(str(e).split())}") from e
    finally:
        if in_main_thread and handler is not None:
            signal.signal(signal.SIGTERM, handler)
    return True


def largest_node_cpus(ray) -> float:
    """The CPUs of the connected cluster's largest live node (the embedded Ray's own CPUs): the most one job
    can declare and still be placed."""
    return max((node["Resources"].get("CPU", 0.0) for node in ray.nodes() if node.get("Alive")), default=0.0)


def check_cpus_per_run(ray, cpus_per_run: int, address: str | None) -> None:
    """SweepError unless a job declaring `cpus_per_run` CPUs fits on a node of the connected Ray (else every
    job would wait for ever), naming both numbers."""
    largest = largest_node_cpus(ray)
    if cpus_per_run > largest:
        where = (f"the largest node of the Ray cluster at {address} has" if address else
                 "the embedded Ray has (--num-cpus, or this machine's CPUs)")
        raise SweepError(f"--cpus-per-run {cpus_per_run} is more than the {largest:g} CPUs {where}: no job "
                         "could start; give --cpus-per-run at most that")


# ---- the task: one job of any kind (`analysis.experiments.registry`), timed -------------------------------------

class JobError(RuntimeError):
    """A job's error as one line (`error_text`) and the seconds its attempt ran: Ray retries it."""

    def __init__(self, message: str, seconds: float):
        super().__init__(message, seconds)
        self.message, self.seconds = message, seconds

    def __str__(self) -> str:
        return self.message


def where_am_i() -> dict:
    """Which Ray node and process run the calling task: {"node_id", "node_ip", "hostname", "pid"} (the node
    None in a process connected to no Ray: `InProcessExecutor`'s without one, where Ray need not be installed)."""
    ray = sys.modules.get("ray")
    inside = ray is not None and ray.is_initialized()  # never start a Ray just to ask
    return {"node_id": ray.get_runtime_context().get_node_id() if inside else None,
            "node_ip": ray.util.get_node_ip_address() if inside else None, "hostname": socket.gethostname(),
            "pid": os.getpid()}


def added_domains(sweep: Sweep) -> dict[str, tuple]:
    """The domains the sweep's jobs use that `flexsuite.suite.register` added in this process (not built in):
    name -> (domain, its references and budgets), as `flexsuite.suite.added_domains` gives them. A Ray worker
    imports flexsuite afresh and knows only the built-in ones, so each job takes these along (`run_job`); the
    domain object travels by reference where it is a module (its name imported in the worker, which must find
    it: a module of an installed package, or of the folder the sweep was started in)."""
    cells = (*sweep.references, *(cell for _, cell in sweep.inherited_references), *sweep.information)
    used = {run.cfg.domain for run in sweep.runs} | {cell[0] for cell in cells}
    return {name: added for name, added in suite.added_domains().items() if name in used}


@contextlib.contextmanager
def _registered(domains: dict[str, tuple]) -> Iterator[None]:
    """Each of `domains` (`added_domains`) that this process lacks registered for the block, then removed."""
    missing = [name for name in domains if name not in suite.TASKS_BY_DOMAIN]
    for name in missing:
        domain, extras = domains[name]
        suite.register(name, domain, **extras)
    try:
        yield
    finally:
        for name in missing:
            suite.unregister(name)


def run_job(kind: JobKind, job: Job, sweep: Sweep, after: object = None,
            lock_wait_s: float = work.LOCK_WAIT_S, domains: dict[str, tuple] | None = None) -> dict:
    """Run one job through its kind: {"ok", "seconds", "error" (when not ok), where_am_i()}. A run directory
    still locked after the lock wait (`lock_wait_s` seconds, `work.RunLocked`) is returned as failed, not
    raised: Ray would retry it, and each retry would wait the whole time again. Any other exception is raised
    as a JobError (retried). `after`: the result of the job this one waits for (its training run's; Ray
    resolves it first). `domains`: the sweep's `added_domains`, registered for the job where this process
    lacks them (a Ray worker)."""
    start = time.monotonic()
    try:
        with work.lock_wait(lock_wait_s), _registered(domains or {}):
            kind.run(job, sweep)
    except work.RunLocked as e:
        return {"ok": False, "error": error_text(e), "seconds": time.monotonic() - start, "attempts": 1,
                **where_am_i()}
    except Exception as e:
        raise JobError(error_text(e), time.monotonic() - start) from None
    return {"ok": True, "seconds": time.monotonic() - start, **where_am_i()}


def error_text(error: BaseException) -> str:
    """One line for a failed task: the exception the task raised (a RayTaskError's cause; a JobError's own
    line), else Ray's own."""
    cause = getattr(error, "cause", None)
    error = cause if isinstance(cause, BaseException) else error
    if isinstance(error, JobError):
        return error.message
    return f"{type(error).__name__}: {' '.join(str(error).split())}"


def attempt_seconds(error: BaseException) -> float | None:
    """The seconds the last attempt of a failed task ran (a JobError's, or a RayTaskError's cause's), None
    where its worker died."""
    cause = getattr(error, "cause", None)
    error = cause if isinstance(cause, JobError) else error
    return error.seconds if isinstance(error, JobError) else None


# ---- where the jobs run: Ray, or this process ------------------------------------------------------------------

Outcome = dict | BaseException  # `run_job`'s result, or the error its job's last attempt ended with


class Executor(Protocol):
    """Where a sweep's jobs run, entered (``with``) around `submit` and `outcomes`. `slots`: how many jobs run
    at once (known once entered). `run_sweep` does everything else: what is done, the records, the failure
    files, the progress."""

    slots: int

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc: object) -> None: ...

    def submit(self, sweep: Sweep, todo: list[Job], retries: int, lock_wait_s: float) -> None:
        """Take every job of `todo`, in its order (a job after training follows its training run's): each
        through `run_job`, an error retried `retries` times; a job after its training run gets that run's
        error where it failed."""

    def outcomes(self) -> Iterator[tuple[Job, Outcome]]:
        """Each job submitted with its outcome, as it ends."""


class RayExecutor:
    """One Ray task per job (the module docstring): a cluster at `address` (or ``RAY_ADDRESS``), else a Ray
    this process is connected to, else an embedded local one of `num_cpus` CPUs, started on entering and
    stopped on leaving (its session folder removed unless a job failed: `analysis.experiments.sessions`, the
    note printed on `stream`). Each job declares `cpus_per_run` CPUs. Entering raises SweepError where no Ray
    can be reached or a job would fit no node, before anything is written."""

    def __init__(self, address: str | None = None, num_cpus: int | None = None, cpus_per_run: int = 1,
                 stream: TextIO | None = None):
        self.address = address or os.environ.get("RAY_ADDRESS") or None
        self.num_cpus, self.cpus_per_run, self.stream = num_cpus, cpus_per_run, stream
        self.slots = 0
        self.failed = False  # a job failed: the embedded session's folder (its workers' logs) is kept
        self._pending: dict = {}

    def __enter__(self) -> RayExecutor:
        self._owned = connect(self.address, self.num_cpus, self.cpus_per_run)
        self._ray = ray = _import_ray()
        self._session = sessions.session_dir(ray) if self._owned and not self.address else None
        self._watchdog = sessions.Watchdog(self._session)  # stops the session's processes should we be SIGKILLed
        try:
            check_cpus_per_run(ray, self.cpus_per_run, self.address)
        except BaseException:
            self.__exit__()
            raise
        self.slots = max(1, int(ray.cluster_resources().get("CPU", 1) // self.cpus_per_run))
        return self

    def __exit__(self, *exc: object) -> None:
        if self._owned:
            self._ray.shutdown()
        self._watchdog.close()
        sessions.clean_up(self._session, keep=self.failed, stream=self.stream or sys.stderr)

    def submit(self, sweep: Sweep, todo: list[Job], retries: int, lock_wait_s: float) -> None:
        """Queue `todo`; `outcomes` hands the jobs to Ray, at most `slots` at a time, in the queue's order."""
        ray = self._ray
        self._task = ray.remote(num_cpus=self.cpus_per_run, max_retries=retries, retry_exceptions=True)(run_job)
        self._shared, self._domains = ray.put(sweep), ray.put(added_domains(sweep))  # once, not with every job
        self._lock_wait_s = lock_wait_s
        self._queue = list(todo)
        self._training = {job.run for job in todo if _is_training(job)}
        self._trained: dict = {}  # a training run that ended -> its ObjectRef (its outcome, or its error)

    def _ready(self, job: Job) -> bool:
        """Whether `job` can start now: it needs no training run of this sweep, or that run has ended."""
        return not (get_kind(job.kind).after_training and job.run in self._training and job.run not in self._trained)

    def _fill(self) -> None:
        """Hand Ray the first ready jobs of the queue until `slots` are in flight. Ray queues a task whose
        argument is pending behind every task already queued, so submitting all at once would run every
        training run before any score; submitting as slots free up keeps the queue's order (a run's score and
        robustness right after it: `submission_order`)."""
        slots = max(1, int(self._ray.cluster_resources().get("CPU", 1) // self.cpus_per_run))  # nodes come, go
        while len(self._pending) < slots:
            job = next((j for j in self._queue if self._ready(j)), None)
            if job is None:
                return
            self._queue.remove(job)
            kind = get_kind(job.kind)
            # a job after its training run gets that run's ObjectRef: its result, or its error handed on
            after = self._trained.get(job.run) if kind.after_training else None
            # named per kind, so a worker's process title says what it runs (ray::_train_task)
            ref = self._task.options(name=f"_{kind.name}_task").remote(kind, job, self._shared, after,
                                                                       self._lock_wait_s, self._domains)
            self._pending[ref] = job

    def outcomes(self) -> Iterator[tuple[Job, Outcome]]:
        self._fill()
        while self._pending:
            ready, _ = self._ray.wait(list(self._pending), num_returns=1)
            for ref in ready:
                job = self._pending.pop(ref)
                try:
                    outcome = self._ray.get(ref)
                except Exception as e:  # any task error is reported; the sweep goes on
                    outcome = e
                if _is_training(job):
                    self._trained[job.run] = ref
                self.failed |= isinstance(outcome, BaseException) or not outcome["ok"]
                yield job, outcome
            self._fill()


class InProcessExecutor:
    """Every job in this process, one after another in the order submitted, through the same `run_job` a Ray
    worker runs: an error retried `retries` times (as Ray retries a task's exception), a job after a failed
    training run failing with that run's error (as Ray hands it on), a locked run directory not retried. No
    Ray is needed (nor started); no worker can die. For tests of the runner's logic (retries, failures,
    resuming, progress) and for debugging a job where it can be stepped through."""

    slots = 1

    def __init__(self):
        self._todo: list[Job] = []

    def __enter__(self) -> InProcessExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def submit(self, sweep: Sweep, todo: list[Job], retries: int, lock_wait_s: float) -> None:
        self._sweep, self._retries, self._lock_wait_s = sweep, retries, lock_wait_s
        self._todo += todo

    def outcomes(self) -> Iterator[tuple[Job, Outcome]]:
        failed_runs: dict = {}  # a training run -> the error it failed with
        while self._todo:
            job = self._todo.pop(0)
            kind = get_kind(job.kind)
            outcome = failed_runs.get(job.run) if kind.after_training else None
            for _ in range(self._retries + 1 if outcome is None else 0):
                try:
                    outcome = run_job(kind, job, self._sweep, lock_wait_s=self._lock_wait_s)
                    break
                except JobError as e:
                    outcome = e
            if isinstance(outcome, BaseException) and not kind.after_training and job.run is not None:
                failed_runs[job.run] = outcome
            yield job, outcome


def _is_training(job: Job) -> bool:
    """Whether `job` is a training run (it has a run and needs no other job's result), the job others wait for."""
    return job.run is not None and not get_kind(job.kind).after_training


def submission_order(todo: list[Job]) -> list[Job]:
    """`todo` in the order it is submitted: a job after training (its kind's ``after_training``) right after its
    training run, or first where that run is done already (it can start at once); every other job in its
    order. So each run's score and robustness evaluation follow it as soon as it ends, and a sweep stopped
    half-way leaves finished runs whose results are complete, not all of its training and none of its scores."""
    waiting: dict = {}  # training run -> the jobs after it, in order
    first: list[Job] = []
    training = {job.run for job in todo if _is_training(job)}
    for job in todo:
        if get_kind(job.kind).after_training:
            (waiting.setdefault(job.run, []) if job.run in training else first).append(job)
    out = list(first)
    for job in todo:
        if not get_kind(job.kind).after_training:
            out.append(job)
            if _is_training(job):
                out += waiting.pop(job.run, [])
    return out


def job_task(job: Job) -> str:
    """The ``domain/task`` a job belongs to: its training run's, or its cell's (a reference's, an information
    job's robot and task)."""
    domain, task = job.run.task if job.run is not None else job.cell[:2]
    return f"{domain}/{task}"


def select_tasks(jobs: list[Job], tasks: tuple[str, ...] | None) -> list[Job]:
    """The jobs of `jobs` whose `job_task` is one of `tasks` (``domain/task``; None: every job). SweepError for
    a task the sweep has no job of, naming the sweep's tasks."""
    if tasks is None:
        return jobs
    known = list(dict.fromkeys(job_task(job) for job in jobs))
    unknown = [task for task in tasks if task not in known]
    if unknown:
        raise SweepError(f"the sweep has no task {', '.join(unknown)}; its tasks: {', '.join(known)}")
    return [job for job in jobs if job_task(job) in tasks]


def run_sweep(sweep: Sweep, root: Path | str, address: str | None = None, num_cpus: int | None = None,
              retries: int = DEFAULT_RETRIES, stream: TextIO | None = None, cpus_per_run: int = 1,
              kinds: tuple[str, ...] | None = None, lock_wait_s: float = work.LOCK_WAIT_S,
              executor: Executor | None = None, tasks: tuple[str, ...] | None = None) -> dict:
    """Run every job of `sweep` not yet done (module docstring), printing progress on `stream` (stderr).
    Each job declares `cpus_per_run` CPUs and its worker runs that many threads. `kinds`: only the jobs of
    these kinds (`analysis.experiments.registry.independent_kinds`: jobs that need no other job's result; None:
    every job). `tasks`: only the jobs of these tasks (``domain/task``, `select_tasks`; None: every task), e.g.
    the cheap ones first, so that a sweep cut short leaves whole tasks rather than part of each.
    `lock_wait_s`: how long a job waits for a run directory another trainer holds (seconds).
    `executor`: where the jobs run (None: a `RayExecutor` of `address`, `num_cpus` and `cpus_per_run`;
    `InProcessExecutor()`: this process, one job at a time). Returns {"done", "failed", "total", "failures":
    {key: error}}."""
    root = Path(root)
    jobs = layout.jobs(sweep, root)
    independent = independent_kinds()
    if kinds is not None and not set(kinds) <= set(independent):
        raise SweepError(f"only jobs that need no other job's result can run alone: {', '.join(independent)}; "
                         f"got {', '.join(kinds)}")
    todo = submission_order([job for job in select_tasks(jobs, tasks)
                             if not job.done and (kinds is None or job.kind in kinds)])
    label = f"{sweep.experiment.name} {sweep.scale.name}-{sweep.version}"
    # done: the jobs already done (those of the kinds not asked for are not done by being left out)
    progress = Progress(label, Counter(job.kind for job in todo), sum(job.done for job in jobs), stream)
    failures: dict[str, str] = {}
    if todo:
        if num_cpus is not None and cpus_per_run > num_cpus:
            raise SweepError(f"--cpus-per-run {cpus_per_run} is more than --num-cpus {num_cpus}: no job could start")
        if executor is None:
            executor = RayExecutor(address, num_cpus, cpus_per_run, progress.stream)
        with executor:  # first: a sweep that cannot start writes nothing
            progress.slots = executor.slots
            _set_aside(sweep, root, progress)
            layout.prepare_folders(sweep, root)
            _run(executor, sweep, todo, progress, failures, retries, lock_wait_s)
    else:
        _set_aside(sweep, root, progress)
        layout.prepare_folders(sweep, root)
        progress.show("nothing to do")
    return {"done": progress.done, "failed": len(failures), "total": len(jobs), "failures": failures}


def _set_aside(sweep: Sweep, root: Path, progress: Progress) -> None:
    """Move the sweep's damaged files aside (`layout.set_aside_damaged`), one line each on the progress stream."""
    for path, problem, moved in layout.set_aside_damaged(sweep, root):
        print(f"{path} is damaged ({problem}): moved to {moved.name} beside it; its job runs again",
              file=progress.stream, flush=True)


def _run(executor: Executor, sweep: Sweep, todo: list[Job], progress: Progress, failures: dict, retries: int,
         lock_wait_s: float = work.LOCK_WAIT_S) -> None:
    executor.submit(sweep, todo, retries, lock_wait_s)
    progress.running = len(todo)
    progress.show("started")
    for job, outcome in executor.outcomes():
        if isinstance(outcome, BaseException):
            upstream = f"train-{job.run.name}" if get_kind(job.kind).after_training else None
            prefix = "its training run failed: " if upstream in failures else ""
            outcome = {"ok": False, "error": prefix + error_text(outcome), "seconds": attempt_seconds(outcome),
                       "attempts": retries + 1}
        record = {"key": job.key, "kind": job.kind, "time": time.time(), **outcome}
        layout.append_record(job, record)
        if not outcome["ok"]:
            failures[job.key] = outcome["error"]
            layout.write_json_atomic(job.failure, {"key": job.key, "error": outcome["error"],
                                                   "attempts": outcome["attempts"], "time": record["time"]})
            progress.finished(job.key, job.kind, False, outcome["seconds"])
            continue
        job.failure.unlink(missing_ok=True)
        progress.finished(job.key, job.kind, True, outcome["seconds"])
