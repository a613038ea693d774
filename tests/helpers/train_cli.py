"""`flexsuite-train` as the tests run it: the tiny settings `TINY`, in this process (its jitted functions and
imports shared with the other tests) or, where the process must die at a chosen moment, in a subprocess
(`tests/helpers/kill_launcher.py`); and readers of what a run wrote."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from agents import checkpoint, train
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
    stderr). Run in this process, except with `kill` (SIGKILL it at that point: `tests/helpers/kill_launcher.py`)
    or with `wait=False` (a `subprocess.Popen` of it, for the caller to kill), which need a process to die."""
    argv = [*TINY, "--run-dir", str(run_dir), *extra]
    if kill is None and wait:
        return in_process(train.main, argv, "flexsuite-train")
    env = {**os.environ, "MUJOCO_GL": "disable", "JAX_PLATFORMS": "cpu"}
    launcher = ["agents.train"] if kill is None else ["tests.helpers.kill_launcher", kill]
    cmd = [sys.executable, "-m", *launcher, *argv]
    if not wait:
        return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)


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
