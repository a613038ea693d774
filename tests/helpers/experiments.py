"""The sweeps as the tests run them: `flexsuite-experiment` in a subprocess or in this process, and the checks
of a finished sweep's run directories and tables."""

from __future__ import annotations

import functools
import json
import math
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from analysis.experiments import cli, runner, tables
from tests.helpers.cli import in_process

ROOT = Path(__file__).resolve().parents[2]


def env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}


def experiment_cli(*args: str, timeout: float = 400, environment: dict | None = None) -> subprocess.CompletedProcess:
    """`flexsuite-experiment` in a subprocess (its own embedded Ray, started and stopped by it)."""
    return subprocess.run([sys.executable, "-m", "analysis.experiments.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, env=environment or env())


def experiment_main(*args: str, executor: runner.Executor | None = None) -> subprocess.CompletedProcess:
    """`flexsuite-experiment` in this process: the exit status, stdout and stderr, as `experiment_cli` gives
    them. Its sweeps run on `executor` (`runner.InProcessExecutor()`: in this process, no Ray), or (None) on the
    Ray this process is connected to, else an embedded one of its own."""
    if executor is None:
        return in_process(cli.main, args, "flexsuite-experiment")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(runner, "run_sweep", functools.partial(runner.run_sweep, executor=executor))
        return in_process(cli.main, args, "flexsuite-experiment")


def gcs_server_running() -> bool:
    """Whether a Ray GCS server (the head of any Ray cluster, embedded or started) runs on this machine."""
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and b"gcs_server" in (entry / "cmdline").read_bytes():
                return True
        except OSError:
            continue
    return False


def free_port() -> int:
    (port,) = free_ports(1)
    return port


def free_ports(count: int) -> list[int]:
    """`count` distinct ports free on the loopback now. They are all held open until the last is chosen: asked one
    at a time, the kernel may hand the same port out twice (a head's GCS port and its runtime-env agent's did)."""
    sockets = [socket.socket() for _ in range(count)]
    try:
        for s in sockets:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


def expected_keys(sweep) -> set[tuple]:
    levels = sweep.eval_levels
    return {(r.experiment, r.cfg.domain, r.cfg.task, r.cfg.flex, r.cfg.sensors, r.cfg.task_inputs, r.cfg.seed, lv)
            for r in sweep.runs for lv in (levels or (r.cfg.flex,))}


def check_table(sweep, root: Path) -> list[dict]:
    """The per-run CSV read back: one row per expected key, its numbers finite; the aggregate CSV too."""
    per_run = tables.read_csv(sweep.folder(root) / f"{sweep.experiment.name}.csv")
    keys = [tuple(row[k] for k in tables.KEY) for row in per_run]
    assert len(keys) == len(set(keys))
    assert set(keys) == expected_keys(sweep)
    numbers = ["best_eval_return", "final_eval_return", "final_success_rate", "ref_zero_return",
               "ref_random_return", "ref_scripted_return"]
    if sweep.experiment.robustness:
        numbers += ["best_policy_return", "best_policy_success_rate", "final_policy_return",
                    "final_policy_success_rate"]
    else:  # the primary score and its standard errors (tasks version 2 on; ci scores 2 episodes)
        numbers += ["score_return", "score_success_rate", "score_return_se", "ref_random_return_se",
                    "score_minus_random_se", "score_minus_scripted_se"]
    for row in per_run:
        for name in numbers:
            assert isinstance(row[name], float) and math.isfinite(row[name]), (name, row)
        assert 0.0 <= row["final_success_rate"] <= 1.0
        assert row["ref_scripted_policy"] == "pd"
    aggregate = tables.read_csv(sweep.folder(root) / f"{sweep.experiment.name}_aggregate.csv")
    assert len(aggregate) == len({k[:6] + k[7:] for k in keys})
    for row in aggregate:
        assert row["best_eval_return_n"] == len(sweep.scale.seeds)
        assert math.isfinite(row["best_eval_return_mean"]) and math.isfinite(row["best_eval_return_ci95"])
    return per_run


def check_runs_once(sweep, root: Path) -> None:
    """Every run of the sweep is one finished run directory whose metrics hold each episode exactly once; no
    other run directory, no failure left."""
    runs_dir = sweep.folder(root, "exp1") / "runs"
    assert sorted(p.name for p in runs_dir.iterdir()) == sorted(r.name for r in sweep.runs)
    for run in sweep.runs:
        run_dir = sweep.run_dir(root, run)
        summary = json.loads((run_dir / "summary.json").read_text())
        rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
        episodes = [row["episode"] for row in rows if row["kind"] == "train"]
        assert episodes == list(range(1, summary["episodes"] + 1))
        assert summary["steps"] == run.cfg.steps
    assert not (sweep.folder(root) / "failures").exists() or not any((sweep.folder(root) / "failures").iterdir())
