"""Cost of recording per control step: the same episodes with no recorder, with `flexsuite.recording`
(buffer, one `send_columns` per entity and episode) and with a naive recorder that calls `rec.log` for the
same entities at every step, interleaved in one run so the ratios compare like with like.

    MUJOCO_GL=disable .venv/bin/python benchmarks/record.py [--episodes 3] [--repeats 3] [--tasks ...]

Prints a markdown table (median seconds per control step over repeats; ratios to no recording) and an
estimate of the end-to-end slowdown of training with `--record eval` (see --train-steps-per-s).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np
import rerun as rr

from flexsuite import suite
from flexsuite.recording import EpisodeRecorder, random_policy

TASKS = {
    "flex_reacher/stay": dict(flex=8, sensors="both"),
    "flex_thrower/throw": dict(flex=4, sensors="angles"),
    "flex_ant/walk": dict(flex=4, sensors="both"),
}


class NaiveRecorder:
    """The same entities as `EpisodeRecorder` (scene, reward, return, action, diagnostics, observations),
    logged row by row with `rec.log` at every step: what batching saves."""

    def __init__(self, path):
        self.rec = rr.RecordingStream("flexsuite-naive")
        self.rec.save(path)
        self.step, self.ret = 0, 0.0

    def record_step(self, ts, action, env):
        rec = self.rec
        rec.set_time("step", sequence=self.step)
        rec.set_time("sim_time", duration=float(env.physics.data.time))
        self.step += 1
        d = env.task.diagnostics(env.physics)
        if "tip_position" in d:
            rec.log("scene/arm", rr.LineStrips3D([[d["base_position"], d["pseudo_joint_position"]],
                                                  [d["pseudo_joint_position"], d["tip_position"]]]))
            rec.log("scene/tip", rr.Points3D([d["tip_position"]]))
        for key, value in d.items():
            value = np.asarray(value, dtype=float)
            if key.endswith("_position") or key.endswith("_positions"):
                rec.log(f"scene/{key}", rr.Points3D(value.reshape(-1, 3)))
            else:
                rec.log(f"diagnostics/{key}", rr.Scalars(value.reshape(-1)))
        for key, value in ts.observation.items():
            rec.log(f"observations/{key}", rr.Scalars(np.asarray(value, dtype=float).reshape(-1)))
        if not ts.first():
            self.ret += float(ts.reward)
            rec.log("reward/step", rr.Scalars(float(ts.reward)))
            rec.log("reward/return", rr.Scalars(self.ret))
            rec.log("action", rr.Scalars(np.asarray(action, dtype=float).reshape(-1)))
        else:
            self.ret = 0.0

    def end_episode(self):
        pass

    def close(self):
        self.rec.flush()
        self.rec.disconnect()


def run(env, mode: str, episodes: int, tmp: Path, seed: int) -> tuple[float, int, int]:
    """Seconds for `episodes` episodes (reset to the file written), control steps, file bytes."""
    policy = random_policy(env.action_spec(), seed)
    path = tmp / f"{mode}.rrd"
    t = time.perf_counter()
    recorder = {"none": None, "recorder": lambda: EpisodeRecorder(path), "naive": lambda: NaiveRecorder(path)}[mode]
    recorder = recorder() if recorder else None
    steps = 0
    for _ in range(episodes):
        ts = env.reset()
        if recorder:
            recorder.record_step(ts, None, env)
        while not ts.last():
            action = policy(ts.observation)
            ts = env.step(action)
            steps += 1
            if recorder:
                recorder.record_step(ts, action, env)
        if recorder:
            recorder.end_episode()
    if recorder:
        recorder.close()
    elapsed = time.perf_counter() - t
    return elapsed, steps, path.stat().st_size if path.exists() else 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=3, help="episodes per measurement")
    p.add_argument("--repeats", type=int, default=3, help="interleaved repeats (medians reported)")
    p.add_argument("--tasks", nargs="*", default=list(TASKS), help=f"any of {list(TASKS)}")
    p.add_argument("--train-steps-per-s", type=float, default=350.0,
                   help="end-to-end training speed for the estimate (DESIGN.md section 8: about 350 env steps/s)")
    p.add_argument("--eval-every", type=int, default=10, help="training episodes between evaluations")
    p.add_argument("--eval-episodes", type=int, default=5, help="episodes per evaluation")
    args = p.parse_args(argv)
    modes = ("none", "recorder", "naive")
    print(f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}, rerun-sdk {rr.__version__}")
    print(f"date: {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC")
    print(f"command: {' '.join([Path(sys.executable).name, *sys.argv])}\n")
    print("| task | no recording (ms/step) | recorder (ms/step) | ratio | naive rec.log per step (ms/step) | ratio "
          "| file per episode (kB) |")
    print("|---|---|---|---|---|---|---|")
    overheads = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.tasks:
            if name == "flex_ant/walk" and not suite.TASKS_BY_DOMAIN.get("flex_ant"):
                continue
            domain, task = name.split("/")
            env = suite.load(domain, task, task_kwargs=dict(**TASKS[name], random=0))
            run(env, "recorder", 1, Path(tmp), 0)  # warm-up (imports, first-use costs)
            times = {m: [] for m in modes}
            size = {}
            for r in range(args.repeats):
                for m in modes:
                    elapsed, steps, nbytes = run(env, m, args.episodes, Path(tmp), r)
                    times[m].append(elapsed / steps)
                    size[m] = nbytes / args.episodes / 1e3
            med = {m: statistics.median(v) for m, v in times.items()}
            overheads[name] = (med["recorder"] - med["none"], med["none"])
            print(f"| {name} (flex {TASKS[name]['flex']}, {TASKS[name]['sensors']}) | {med['none'] * 1e3:.3f} | "
                  f"{med['recorder'] * 1e3:.3f} | {med['recorder'] / med['none']:.2f} | {med['naive'] * 1e3:.3f} | "
                  f"{med['naive'] / med['none']:.2f} | {size['recorder']:.0f} |")
    print("\nEnd-to-end estimate for `flexsuite-train --record eval` (recording every K-th evaluation):")
    print(f"training at {args.train_steps_per_s:.0f} env steps/s, an evaluation of {args.eval_episodes} episodes every "
          f"{args.eval_every} training episodes (episodes of equal length):\n")
    print("| task | K=1 | K=5 | K=10 |")
    print("|---|---|---|---|")
    for name, (extra, step) in overheads.items():
        train_time = args.eval_every / args.train_steps_per_s  # per training step of one episode length unit
        eval_time = args.eval_episodes * step
        row = []
        for k in (1, 5, 10):
            row.append(f"+{100 * args.eval_episodes * extra / k / (train_time + eval_time):.2f}%")
        print(f"| {name} | " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
