"""A sweep on Ray: one Ray task per job (a training run, a robustness evaluation, a cell of reference scores, an
information analysis).

    summary = run_sweep(build_sweep("exp1", "smoke"), Path("logs"))            # an embedded local Ray
    summary = run_sweep(sweep, Path("/mnt/nfs/logs"), address="head-node:6379")  # an existing cluster

* **Where.** With no address (and no ``RAY_ADDRESS``) Ray starts inside this process
  (``ray.init(num_cpus=..., include_dashboard=False)``) and stops with it; nothing is installed or started by
  hand. An address connects to a running cluster after a TCP check of at most `CONNECT_TIMEOUT_S` seconds (an
  address with nothing behind it is one clear error, not a hang); the results root must then be a folder every
  node sees at the same path (the workers write the run directories).
* **Workers.** Each task declares ``num_cpus=cpus_per_run`` (default 1); the workers' environment
  (`worker_env`) keeps XLA, OpenMP, MKL and OpenBLAS to that many threads each, so tasks on the cores Ray
  hands out do not oversubscribe them (``benchmarks/sweep_throughput.py`` compares one CPU per run with two).
* **Failures.** A task that raises, or whose worker dies, is retried `retries` times (``max_retries``,
  ``retry_exceptions=True``); then its error is written to ``failures/<job key>.json`` and the sweep goes on.
  A robustness evaluation whose training run failed fails with it. A job that later succeeds loses its
  failure file.
* **Resuming.** Jobs whose result exists are not submitted; a training run that was started resumes from its
  latest checkpoint (`analysis.experiments.work.train`). Running the same sweep again after a kill (of a
  worker, of this process) finishes what is missing, and each result is written once.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections import Counter
from pathlib import Path
from typing import TextIO

from analysis.experiments import layout, work
from analysis.experiments.definitions import INFORMATION_SEED, REFERENCE_SEED, ROBUSTNESS_SEED
from analysis.experiments.layout import Job
from analysis.experiments.progress import Progress
from analysis.experiments.sweep import Sweep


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


def connect(address: str | None, num_cpus: int | None, cpus_per_run: int = 1) -> None:
    """ray.init: an existing cluster at `address` (or $RAY_ADDRESS), else an embedded local one with
    `num_cpus` CPUs (all of this machine's when None); workers run `cpus_per_run` threads. Raises SweepError
    with one line."""
    ray = _import_ray()
    address = address or os.environ.get("RAY_ADDRESS") or None
    options = dict(runtime_env={"env_vars": worker_env(cpus_per_run)}, log_to_driver=False,
                   logging_level=logging.WARNING)
    try:
        if address:
            check_reachable(address)
            ray.init(address=address, **options)
        else:
            ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, **options)
    except ConnectionError as e:
        raise SweepError(f"cannot connect to a Ray cluster at {address}: {' '.join(str(e).split())}") from e


# ---- the tasks: thin wrappers of analysis.experiments.work, timed, with the test-only failure hook ------------

def _timed(fn, *args) -> float:
    start = time.monotonic()
    fn(*args)
    return time.monotonic() - start


def _train_task(key, cfg, run_dir, fail, attempts_log):
    work.inject(key, fail, attempts_log)
    return _timed(work.train, cfg, run_dir)


def _robustness_task(trained, key, run_dir, levels, episodes, seed, out, fail, attempts_log):
    work.inject(key, fail, attempts_log)
    return _timed(work.robustness, run_dir, levels, episodes, seed, out)


def _reference_task(key, cell, episodes, seed, out, fail, attempts_log, version):
    work.inject(key, fail, attempts_log)
    return _timed(work.references, *cell, episodes, seed, out, version)


def _information_task(key, cell, size, seed, out, fail, attempts_log):
    work.inject(key, fail, attempts_log)
    return _timed(work.information, *cell, size, seed, out)


def error_text(error: BaseException) -> str:
    """One line for a failed task: the exception the task raised (a RayTaskError's cause), else Ray's own."""
    cause = getattr(error, "cause", None)
    error = cause if isinstance(cause, BaseException) else error
    return f"{type(error).__name__}: {' '.join(str(error).split())}"


def run_sweep(sweep: Sweep, root: Path | str, address: str | None = None, num_cpus: int | None = None,
              retries: int = DEFAULT_RETRIES, stream: TextIO | None = None, fail: tuple[str, ...] = (),
              attempts_log: str | None = None, cpus_per_run: int = 1) -> dict:
    """Run every job of `sweep` not yet done (module docstring), printing progress on `stream` (stderr).
    Each job declares `cpus_per_run` CPUs and its worker runs that many threads.

    `fail` / `attempts_log` are a test hook: the jobs whose keys are in `fail` raise on every attempt, each
    attempt appending its key to the file `attempts_log`. Returns {"done", "failed", "total", "failures":
    {key: error}}."""
    root = Path(root)
    jobs = layout.jobs(sweep, root)
    todo = [job for job in jobs if not job.done]
    label = f"{sweep.experiment.name} {sweep.scale.name}-{sweep.version}"
    progress = Progress(label, Counter(job.kind for job in todo), len(jobs) - len(todo), stream)
    failures: dict[str, str] = {}
    if todo:
        if num_cpus is not None and cpus_per_run > num_cpus:
            raise SweepError(f"--cpus-per-run {cpus_per_run} is more than --num-cpus {num_cpus}: no job could start")
        connect(address, num_cpus, cpus_per_run)  # first: a sweep that cannot start writes nothing
        ray = _import_ray()
        try:
            progress.slots = max(1, int(ray.cluster_resources().get("CPU", 1) // cpus_per_run))
            layout.prepare_folders(sweep, root)
            _run(ray, sweep, todo, progress, failures, retries, tuple(fail), attempts_log, cpus_per_run)
        finally:
            ray.shutdown()
    else:
        layout.prepare_folders(sweep, root)
        progress.show("nothing to do")
    return {"done": progress.done, "failed": len(failures), "total": len(jobs), "failures": failures}


def _run(ray, sweep: Sweep, todo: list[Job], progress: Progress, failures: dict, retries: int, fail: tuple,
         attempts_log: str | None, cpus_per_run: int = 1) -> None:
    def remote(fn):
        return ray.remote(num_cpus=cpus_per_run, max_retries=retries, retry_exceptions=True)(fn)

    train_task, robustness_task, reference_task = map(remote, (_train_task, _robustness_task, _reference_task))
    information_task = remote(_information_task)
    scale = sweep.scale
    pending, trained = {}, {}
    for job in todo:
        if job.kind == "reference":
            ref = reference_task.remote(job.key, job.cell, scale.reference_episodes, REFERENCE_SEED,
                                        str(job.result), fail, attempts_log, scale.tasks_version)
        elif job.kind == "information":
            ref = information_task.remote(job.key, job.cell, scale.information, INFORMATION_SEED, str(job.result),
                                          fail, attempts_log)
        elif job.kind == "train":
            ref = train_task.remote(job.key, job.run.cfg, str(job.run_dir), fail, attempts_log)
            trained[job.run] = ref
        else:  # robustness: after its training run (an ObjectRef argument: Ray waits for it)
            ref = robustness_task.remote(trained.get(job.run), job.key, str(job.run_dir), sweep.eval_levels,
                                         scale.robustness_episodes, ROBUSTNESS_SEED, str(job.result), fail,
                                         attempts_log)
        pending[ref] = job
    progress.running = len(pending)
    progress.show("started")
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            job = pending.pop(ref)
            try:
                seconds = ray.get(ref)
            except Exception as e:  # any task error is reported; the sweep goes on
                upstream = f"train-{job.run.name}" if job.kind == "robustness" else None
                prefix = "its training run failed: " if upstream in failures else ""
                failures[job.key] = prefix + error_text(e)
                layout.write_json_atomic(job.failure, {"key": job.key, "error": failures[job.key],
                                                       "attempts": retries + 1, "time": time.time()})
                progress.finished(job.key, job.kind, False, 0.0)
                continue
            job.failure.unlink(missing_ok=True)
            progress.finished(job.key, job.kind, True, seconds)
