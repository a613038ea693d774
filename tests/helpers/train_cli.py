"""`flexsuite-train` as the tests run it: the tiny settings `TINY`, in this process (its jitted functions and
imports shared with the other tests) or, where the process must die at a chosen moment, in a process of its own
(`tests/helpers/kill_launcher.py`'s faults); and readers of what a run wrote.

A process of its own is forked from one server process that imported `agents.train` once for the session
(multiprocessing's forkserver; JAX's backend is started in each child, never in the server): a
fresh interpreter would import JAX, dm_control and the agents again for every run that is killed."""

from __future__ import annotations

import atexit
import io
import json
import multiprocessing
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from agents import checkpoint, train
from agents.faults import NO_FAULTS
from agents.trainer import TIMING_FIELDS
from tests.helpers.cli import in_process

ROOT = Path(__file__).resolve().parents[2]
# A tiny run of flex_reacher/stay (200-step episodes): a checkpoint at every episode end.
TINY = ["--suite", "flexsuite", "--domain", "flex_reacher", "--task", "stay", "--flex", "4", "--sensors", "angles",
        "--steps", "1000", "--heatup-steps", "200", "--actor-hidden", "32,32", "--critic-hidden", "32,32",
        "--batch-size", "16", "--update-every", "10", "--eval-every-episodes", "2", "--eval-episodes", "1",
        "--final-eval-episodes", "2", "--checkpoint-every-steps", "200", "--no-progress"]


def train_cli(run_dir, *extra, kill: str | None = None, wait: bool = True):
    """flexsuite-train TINY plus `extra` into `run_dir`: a `subprocess.CompletedProcess` (exit status, stdout,
    stderr). Run in this process, except with `kill` (SIGKILL it at that point: `tests/helpers/kill_launcher.py`;
    exit status -9) or with `wait=False` (a `Forked` process running it, for the caller to kill), which need a
    process to die."""
    argv = [*TINY, "--run-dir", str(run_dir), *extra]
    if kill is None and wait:
        return in_process(train.main, argv, "flexsuite-train")
    process = Forked(argv, kill)
    if not wait:
        return process
    code = process.wait()
    return subprocess.CompletedProcess(["flexsuite-train", *argv], code, process.output(1), process.output(2))


_OUTPUTS: list[str] = []  # the session's folder of the forked processes' outputs, removed at its end


def _outputs_folder() -> str:
    if not _OUTPUTS:
        _OUTPUTS.append(tempfile.mkdtemp(prefix="flexsuite-train-outputs-"))
        atexit.register(shutil.rmtree, _OUTPUTS[0], ignore_errors=True)
    return tempfile.mkdtemp(dir=_OUTPUTS[0])


def _forkserver():
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["agents.train", "tests.helpers.kill_launcher"])
    return context


def _run_train(argv: list[str], kill: str | None, outputs: tuple[str, str]) -> None:
    """In the forked process: its stdout and stderr (the file descriptors) into `outputs`, on the CPU as
    flexsuite-train's subprocesses were (JAX_PLATFORMS=cpu), then `agents.train.main`, SIGKILLed at `kill`."""
    import jax

    from tests.helpers.kill_launcher import KillAt

    for fd, path in zip((1, 2), outputs, strict=True):
        target = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(target, fd)
        os.close(target)
    jax.config.update("jax_platforms", "cpu")
    os.chdir(ROOT)
    sys.exit(train.main(argv, faults=NO_FAULTS if kill is None else KillAt(kill)))


class Forked:
    """`flexsuite-train argv` in a process forked from the session's server (the module docstring), as much of
    `subprocess.Popen` as the tests use: `pid`, `poll`, `wait`, `send_signal`, `stderr` (read once it ended)."""

    def __init__(self, argv: list[str], kill: str | None = None):
        folder = _outputs_folder()
        self._outputs = (os.path.join(folder, "stdout"), os.path.join(folder, "stderr"))
        self._process = _forkserver().Process(target=_run_train, args=(argv, kill, self._outputs))
        self._process.start()
        self.pid = self._process.pid

    def poll(self) -> int | None:
        return self._process.exitcode

    def wait(self, timeout: float | None = None) -> int:
        self._process.join(timeout)
        if self._process.exitcode is None:
            raise subprocess.TimeoutExpired("flexsuite-train", timeout)
        return self._process.exitcode

    def send_signal(self, sig: int) -> None:
        os.kill(self.pid, sig)

    def output(self, fd: int) -> str:
        """What it wrote to stdout (1) or stderr (2) so far."""
        return Path(self._outputs[fd - 1]).read_text(errors="replace")

    @property
    def stderr(self) -> io.BytesIO:
        return io.BytesIO(self.output(2).encode())


def rows(run_dir) -> list[dict]:
    """metrics.jsonl's rows without their timing fields (which differ between two runs)."""
    lines = (Path(run_dir) / "metrics.jsonl").read_text().splitlines()
    return [{k: v for k, v in json.loads(x).items() if k not in TIMING_FIELDS} for x in lines]


def final_arrays(run_dir) -> dict:
    """The agent's arrays of a finished run's latest/ checkpoint."""
    arrays, meta = checkpoint.read(run_dir, "latest")
    assert meta["done"]
    return arrays["agent"]


def assert_same_params(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def snapshot(run_dir) -> dict:
    """{path: bytes} of every file below `run_dir`."""
    return {p: p.read_bytes() for p in sorted(Path(run_dir).rglob("*")) if p.is_file()}


def finished_cli_run(tmp_path_factory, name: str, *extra: str) -> Path:
    """A finished `flexsuite-train` run of `TINY` plus `extra` flags, in a new temporary directory `name`/run."""
    run_dir = tmp_path_factory.mktemp(name) / "run"
    r = train_cli(run_dir, *extra)
    assert r.returncode == 0, r.stderr
    return run_dir
