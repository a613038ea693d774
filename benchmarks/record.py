"""Cost of recording per control step: the same episodes with no recorder, with `flexsuite.recording`
(buffer, one `send_columns` per entity and episode) and with a naive recorder that calls `rec.log` for the
same entities at every step, interleaved in one run so the ratios compare like with like.

    MUJOCO_GL=disable .venv/bin/python -m benchmarks.record [--episodes 3] [--repeats 3] [--tasks ...] [--train]

Prints a markdown table (median seconds per control step over repeats; ratios to no recording) and an
estimate of the end-to-end slowdown of training with `--record eval` (see --train-steps-per-s). With
`--train` it also measures it: `agents.trainer.Trainer` runs the same seeded training with `--record eval
--record-every K` and without recording, alternated, and checks that both end with the same parameters.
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


def run(env, mode: str, episodes: int, tmp: Path, seed: int) -> tuple[float, float, int, int]:
    """Wall and process CPU seconds (all threads: rerun's batcher and writer included) for `episodes` episodes,
    from creating the recorder to the file closed; control steps; file bytes."""
    policy = random_policy(env.action_spec(), seed)
    path = tmp / f"{mode}.rrd"
    t, c = time.perf_counter(), time.process_time()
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
    elapsed, cpu = time.perf_counter() - t, time.process_time() - c
    return elapsed, cpu, steps, path.stat().st_size if path.exists() else 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=3, help="episodes per measurement")
    p.add_argument("--repeats", type=int, default=3, help="interleaved repeats (medians reported)")
    p.add_argument("--tasks", nargs="*", default=list(TASKS), help=f"any of {list(TASKS)}")
    p.add_argument("--train-steps-per-s", type=float, default=350.0,
                   help="end-to-end training speed for the estimate, env steps/s (below the 542-624 measured "
                        "in benchmarks/RESULTS.md, so the estimated overhead errs high)")
    p.add_argument("--eval-every", type=int, default=10, help="training episodes between evaluations")
    p.add_argument("--eval-episodes", type=int, default=5, help="episodes per evaluation")
    p.add_argument("--train", action="store_true", help="also measure training end to end (agents.trainer.Trainer)")
    p.add_argument("--train-steps", type=int, default=6000, help="training steps per --train run")
    p.add_argument("--train-repeats", type=int, default=2, help="alternated --train runs of each kind")
    p.add_argument("--record-every", type=int, default=1, help="--train: record every K-th evaluation")
    args = p.parse_args(argv)
    modes = ("none", "recorder", "naive")
    print(f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}, rerun-sdk {rr.__version__}")
    print(f"date: {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC")
    print(f"command: {' '.join([Path(sys.executable).name, *sys.argv])}\n")
    print("CPU ms per control step (process CPU time, all threads; wall time in brackets), medians:\n")
    print("| task | no recording | recorder | ratio | naive `rec.log` per step | ratio | file per episode |")
    print("|---|---|---|---|---|---|---|")
    overheads = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.tasks:
            if name == "flex_ant/walk" and not suite.TASKS_BY_DOMAIN.get("flex_ant"):
                continue
            domain, task = name.split("/")
            env = suite.load(domain, task, task_kwargs=dict(**TASKS[name], random=0))
            run(env, "recorder", 1, Path(tmp), 0)  # warm-up (imports, first-use costs)
            cpu = {m: [] for m in modes}
            wall = {m: [] for m in modes}
            size = {}
            for r in range(args.repeats):
                for m in modes:
                    elapsed, used, steps, nbytes = run(env, m, args.episodes, Path(tmp), r)
                    wall[m].append(elapsed / steps)
                    cpu[m].append(used / steps)
                    size[m] = nbytes / args.episodes / 1e3
            med = {m: statistics.median(v) * 1e3 for m, v in cpu.items()}
            wmed = {m: statistics.median(v) * 1e3 for m, v in wall.items()}
            overheads[name] = (med["recorder"] - med["none"], med["none"])
            print(f"| {name} (flex {TASKS[name]['flex']}, {TASKS[name]['sensors']}) | {med['none']:.3f} "
                  f"({wmed['none']:.3f}) | {med['recorder']:.3f} ({wmed['recorder']:.3f}) | "
                  f"{med['recorder'] / med['none']:.2f} ({wmed['recorder'] / wmed['none']:.2f}) | "
                  f"{med['naive']:.3f} ({wmed['naive']:.3f}) | {med['naive'] / med['none']:.2f} "
                  f"({wmed['naive'] / wmed['none']:.2f}) | {size['recorder']:.0f} kB |")
    print("\nEnd-to-end estimate for `flexsuite-train --record eval` (recording every K-th evaluation):")
    print(f"training at {args.train_steps_per_s:.0f} env steps/s, an evaluation of {args.eval_episodes} episodes every "
          f"{args.eval_every} training episodes (episodes of equal length):\n")
    print("| task | K=1 | K=5 | K=10 |")
    print("|---|---|---|---|")
    for name, (extra, step) in overheads.items():  # milliseconds per step
        extra, step = extra / 1e3, step / 1e3
        train_time = args.eval_every / args.train_steps_per_s  # per training step of one episode length unit
        eval_time = args.eval_episodes * step
        row = []
        for k in (1, 5, 10):
            row.append(f"+{100 * args.eval_episodes * extra / k / (train_time + eval_time):.2f}%")
        print(f"| {name} | " + " | ".join(row) + " |")
    if args.train:
        train_benchmark(args)
    return 0


def train_benchmark(args) -> None:
    import dataclasses

    import jax

    from agents.config import make_config
    from agents.trainer import Trainer

    cfg = make_config("paper", domain="flex_reacher", task="stay", flex=4, sensors="angles", seed=0,
                      steps=args.train_steps, heatup_steps=1000, eval_every_episodes=args.eval_every,
                      eval_episodes=args.eval_episodes, final_eval_episodes=1, checkpoint_every_steps=10**9)

    def one(tmp: Path, every: int):
        """One training run: `--record eval --record-every every` (every > 0), or no recording (every = 0)."""
        run_dir = tmp / f"run-{every}"
        run_cfg = dataclasses.replace(cfg, record="eval", record_every=every) if every else cfg
        trainer = Trainer(run_cfg, run_dir, progress=False, log=lambda msg: None)
        t, c = time.perf_counter(), time.process_time()
        trainer.train()
        elapsed, cpu = time.perf_counter() - t, time.process_time() - c
        files = sorted((run_dir / "recordings").glob("*.rrd")) if every else []
        leaves = [np.asarray(x) for x in jax.tree_util.tree_leaves(trainer.state)]
        return elapsed, cpu, leaves, files

    print(f"\nEnd to end: `agents.trainer.Trainer` on flex_reacher/stay (flex 4, angles, paper preset, seed 0), "
          f"{args.train_steps} steps, evaluation of {args.eval_episodes} episodes every {args.eval_every} episodes; "
          "train() process CPU and wall time, runs alternated:\n")
    with tempfile.TemporaryDirectory() as tmp:
        one(Path(tmp) / "warm-up", args.record_every)  # first-use costs (XLA compilation) out of the timings
        results = {0: [], args.record_every: []}
        walls = {0: [], args.record_every: []}
        reference = None
        for r in range(args.train_repeats):
            for every in (0, args.record_every):
                elapsed, cpu, leaves, files = one(Path(tmp) / f"r{r}", every)
                results[every].append(cpu)
                walls[every].append(elapsed)
                if reference is None:
                    reference = leaves
                same = all(np.array_equal(a, b) for a, b in zip(reference, leaves, strict=True))
                size = sum(f.stat().st_size for f in files) / 1e6
                print(f"- repeat {r}, record every {every or 'none'}: CPU {cpu:.1f} s, wall {elapsed:.1f} s, "
                      f"{len(files)} recordings ({size:.1f} MB), final parameters identical to the first run: {same}")
        base, rec = statistics.median(results[0]), statistics.median(results[args.record_every])
        wbase, wrec = statistics.median(walls[0]), statistics.median(walls[args.record_every])
        print(f"\n| recording | train() CPU s | ratio | wall s | ratio |\n|---|---|---|---|---|\n"
              f"| none | {base:.1f} | 1.00 | {wbase:.1f} | 1.00 |\n"
              f"| every {args.record_every} evaluation(s) | {rec:.1f} | {rec / base:.3f} | {wrec:.1f} | "
              f"{wrec / wbase:.3f} |")


if __name__ == "__main__":
    sys.exit(main())
