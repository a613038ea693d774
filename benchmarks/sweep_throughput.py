"""Sweep throughput on Ray (analysis.experiments.runner): the same N training runs swept with one worker of one
CPU, two workers of one CPU each, and one worker given both CPUs; against the same run trained in this process
without Ray (the baseline, measured in the same invocation).

    .venv/bin/python -m benchmarks.sweep_throughput                    # 8 flex_reacher/reach runs of 5,000 steps
    .venv/bin/python -m benchmarks.sweep_throughput --runs 4 --steps 20000

Per layout: wall time of the whole sweep (Ray's start and stop included), runs per hour, the speed-up over one
worker and the scaling efficiency (speed-up / workers), the mean wall time of one run inside its worker, and the
driver's overhead per run: (wall time x workers - the runs' summed time inside the workers) / runs, which is
Ray's start, scheduling and result passing, and the idle tail when the runs do not divide evenly. The
baseline is one run of the same Config trained directly (`agents.trainer.Trainer`) with the threads of each
layout, so the per-run time inside a worker can be read against it. Results go to stdout as JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

from analysis.experiments.definitions import REACH, SCALES, Budget
from analysis.experiments.runner import run_sweep, worker_env
from analysis.experiments.sweep import build_sweep

LAYOUTS = (  # (name, CPUs of the local Ray, CPUs per run)
    ("1 worker x 1 CPU", 1, 1),
    ("2 workers x 1 CPU", 2, 1),
    ("1 worker x 2 CPUs", 2, 2),
)


def bench_scale(runs: int, steps: int):
    """flex_reacher/reach at level 4, seeds 0..runs-1, `steps` steps with the paper's networks, evaluations sized
    as at scale smoke (so a run is mostly training)."""
    budget = Budget(steps, "paper", "a benchmark run: heat-up, updates, two evaluations, checkpoints",
                    (("heatup_steps", 500), ("checkpoint_every_steps", steps // 2)))
    return dataclasses.replace(SCALES["smoke"], name="bench", levels={REACH: (4,)}, seeds=tuple(range(runs)),
                               budgets={REACH: budget}, experiment_levels={})


def direct_run_seconds(scale, threads: int) -> float:
    """Wall time of the scale's first run trained in a fresh process without Ray, with `threads` threads."""
    cfg = build_sweep("exp1", scale).runs[0].cfg
    code = ("import json, sys, time, tempfile; from agents.config import Config; from agents.trainer import Trainer; "
            "cfg = Config.from_dict(json.loads(sys.stdin.read())); start = time.monotonic(); "
            "Trainer(cfg, tempfile.mkdtemp() + '/run', progress=False).train(); print(time.monotonic() - start)")
    env = {**os.environ, **worker_env(threads)}
    out = subprocess.run([sys.executable, "-c", code], input=cfg.to_json(), capture_output=True, text=True,
                         env=env, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def sweep_layout(scale, num_cpus: int, cpus_per_run: int) -> dict:
    with tempfile.TemporaryDirectory() as root:
        sweep = build_sweep("exp1", scale)
        start = time.monotonic()
        result = run_sweep(sweep, Path(root), num_cpus=num_cpus, cpus_per_run=cpus_per_run, stream=io.StringIO())
        wall = time.monotonic() - start
        if result["failed"]:
            raise RuntimeError(f"benchmark sweep failed: {result['failures']}")
        inside = [json.loads((sweep.run_dir(Path(root), r) / "summary.json").read_text())["train_time_s"]
                  for r in sweep.runs]
    runs, workers = len(inside), num_cpus // cpus_per_run
    return {"wall_s": round(wall, 1), "runs_per_hour": round(3600 * runs / wall, 1),
            "run_s_inside_worker": round(sum(inside) / runs, 2),
            "driver_overhead_per_run_s": round((wall * workers - sum(inside)) / runs, 2)}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=8, help="training runs per sweep (default 8)")
    p.add_argument("--steps", type=int, default=5000, help="environment steps per run (default 5000)")
    args = p.parse_args(argv)
    scale = bench_scale(args.runs, args.steps)
    report = {"machine": f"{platform.node()} ({os.cpu_count()} CPUs, {platform.processor() or platform.machine()})",
              "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "command": "python -m benchmarks.sweep_throughput " + " ".join(argv or sys.argv[1:]),
              "runs": args.runs, "steps": args.steps,
              "direct_run_s": {"1 thread": round(direct_run_seconds(scale, 1), 2),
                               "2 threads": round(direct_run_seconds(scale, 2), 2)}, "layouts": {}}
    for name, num_cpus, per_run in LAYOUTS:
        report["layouts"][name] = sweep_layout(scale, num_cpus, per_run)
        print(name, report["layouts"][name], file=sys.stderr, flush=True)
    base = report["layouts"][LAYOUTS[0][0]]["runs_per_hour"]
    for name, num_cpus, per_run in LAYOUTS:
        row = report["layouts"][name]
        row["speedup_vs_1_worker"] = round(row["runs_per_hour"] / base, 3)
        row["scaling_efficiency"] = round(row["speedup_vs_1_worker"] / (num_cpus // per_run), 3)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
