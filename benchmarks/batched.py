"""Control steps per second of `flexsuite.batched.BatchedEnv` beside the dm_env path and raw mj_step, and the
paper's second experiment (one policy at levels 0..8) evaluated batched and episode by episode.

    python -m benchmarks.batched [--task flex_reacher/reach] [--flex 4] [--steps 200] [--episodes 100]
                                 [--serial-episodes 5] [--run-dir RUN] [--quick]

Part 1, in one run: N simulations (N in --sizes, default 1 16 256 1024) of the task at level --flex stepped
--steps control steps under uniform random actions (auto-resets included) with 1 and 2 batch threads; the
same task's `suite.load` environment stepped one simulation at a time (resets included); and a raw
`mujoco.mj_step(model, data, substeps)` loop on that environment's model, the substeps of one control step
per call (no observations, rewards or resets). Rates are simulation control steps per second (N x steps /
seconds).

Part 2: a policy (--run-dir's best checkpoint, or a freshly initialised actor of the paper's 400 x 300 size:
the time does not depend on the weights beyond when episodes end) at levels 0..8 x --episodes episodes per
level: `agents.batched_eval.evaluate_batched` (one call), against the one-level evaluation
(`agents.policy.evaluate` on one `suite.load` environment per level, as flexsuite-eval runs). The
episode-by-episode side runs --serial-episodes episodes per level and is extrapolated to --episodes:
time(level) = building its environment + (--episodes / --serial-episodes) x the episodes' time.

Prints Markdown tables with the ratios, the machine, the date and the command. --quick: tiny sizes (seconds),
to check the script runs; its numbers mean nothing.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import jax
import mujoco
import numpy as np

from agents import ddpg, envs
from agents.batched_eval import evaluate_batched
from agents.config import make_config
from agents.policy import Policy, evaluate, load_policy
from agents.run_dir import read_config
from benchmarks.env_step import cpu_name, env_step_seconds
from flexsuite import suite
from flexsuite.batched import BatchedEnv
from flexsuite.levels import VALID_LEVELS


def batched_rate(domain: str, task: str, level: int, n: int, threads: int, steps: int, seed: int = 0) -> float:
    """Simulation control steps per second of a BatchedEnv of `n` simulations (random actions, auto-resets)."""
    env = BatchedEnv(domain, task, flex=level, seeds=seed, n=n, threads=threads)
    spec = env.action_spec()
    actions = np.random.RandomState(seed).uniform(spec.minimum, spec.maximum, size=(steps, n, *spec.shape))
    env.reset()
    start = time.perf_counter()
    for action in actions:
        env.step(action)
    seconds = time.perf_counter() - start
    env.close()
    return n * steps / seconds


def raw_rate(env, steps: int) -> float:
    """Control steps per second of bare `mujoco.mj_step` calls, one control step's substeps per call."""
    substeps = env.task.physics_steps_per_control_step
    model, data = env.physics.model.ptr, env.physics.data.ptr
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data, substeps)
    return steps / (time.perf_counter() - start)


def fresh_policy(domain: str, task: str):
    """(Policy, Config): a freshly initialised actor of the paper's size (400 x 300) for the task."""
    cfg = make_config(domain=domain, task=task)
    env = envs.make_env(cfg, 0)
    obs_dim = envs.ObsFlattener(env.observation_spec()).dim
    actor = ddpg.init_actor(jax.random.PRNGKey(0), obs_dim, int(np.prod(env.action_spec().shape)),
                           ddpg.DDPGHyperparams.from_config(cfg))
    return Policy(actor.params, actor.stats, env.action_spec(), env.observation_spec()), cfg


def experiment2(policy, cfg, episodes: int, serial_episodes: int, threads: int) -> tuple[float, float]:
    """(seconds batched, seconds episode by episode, extrapolated) for levels 0..8 x `episodes`."""
    start = time.perf_counter()
    evaluate_batched([(policy, cfg)], VALID_LEVELS, episodes, threads=threads)
    batched = time.perf_counter() - start
    serial = 0.0
    for level in VALID_LEVELS:
        start = time.perf_counter()
        env = envs.make_env(cfg, 0, flex=level)
        built = time.perf_counter() - start
        start = time.perf_counter()
        evaluate(env, policy, serial_episodes)
        serial += built + (time.perf_counter() - start) * episodes / serial_episodes
        env.close()
    return batched, serial


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="flex_reacher/reach", help="DOMAIN/TASK")
    parser.add_argument("--flex", type=int, default=4, help="the level of part 1")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 256, 1024], help="part 1's N")
    parser.add_argument("--steps", type=int, default=200, help="part 1: control steps per measurement")
    parser.add_argument("--episodes", type=int, default=100, help="part 2: episodes per level")
    parser.add_argument("--serial-episodes", type=int, default=5,
                        help="part 2: episodes per level actually run episode by episode")
    parser.add_argument("--threads", type=int, default=1, help="part 2: the batch's threads")
    parser.add_argument("--run-dir", default=None, help="part 2: this run's best policy (default: a fresh actor)")
    parser.add_argument("--quick", action="store_true", help="tiny sizes, to check the script runs")
    args = parser.parse_args(argv)
    if args.quick:
        args.sizes, args.steps, args.episodes, args.serial_episodes = [1, 16], 20, 2, 1
    domain, _, task = args.task.partition("/")

    print(f"# {cpu_name()}, {os.cpu_count()} cores, mujoco {mujoco.__version__}, {time.strftime('%Y-%m-%d')}")
    print(f"# python -m benchmarks.batched {' '.join(sys.argv[1:] if argv is None else argv)}")
    env = suite.load(domain, task, task_kwargs=dict(flex=args.flex, random=0))
    dm_env_rate = 1 / env_step_seconds(env, args.steps)
    env.reset()
    raw = raw_rate(env, args.steps)
    substeps = env.task.physics_steps_per_control_step
    env.close()
    print(f"\n{domain}/{task} at level {args.flex} ({substeps} substeps per control step), {args.steps} control "
          f"steps per measurement: dm_env path (suite.load) {dm_env_rate:,.0f} steps/s, raw mj_step {raw:,.0f}"
          " steps/s\n")
    print("| N | threads | control steps/s (all simulations) | / dm_env path | / raw mj_step | 2 threads / 1 |")
    print("|---|---|---|---|---|---|")
    for n in args.sizes:
        one = None
        for threads in (1, 2):
            rate = batched_rate(domain, task, args.flex, n, threads, args.steps)
            one = rate if threads == 1 else one
            speedup = f"{rate / one:.2f}" if threads == 2 else ""
            print(f"| {n} | {threads} | {rate:,.0f} | {rate / dm_env_rate:.2f} | {rate / raw:.2f} | {speedup} |")

    if args.run_dir is None:
        policy, cfg, which = *fresh_policy(domain, task), "a fresh 400 x 300 actor"
    else:
        policy, cfg, which = load_policy(args.run_dir), read_config(args.run_dir), f"{args.run_dir} (best)"
    batched, serial = experiment2(policy, cfg, args.episodes, args.serial_episodes, args.threads)
    print(f"\nExperiment 2: {cfg.domain}/{cfg.task}, {which}, levels 0..8 x {args.episodes} episodes "
          f"({len(VALID_LEVELS) * args.episodes} episodes; episode by episode: {args.serial_episodes} per level, "
          "extrapolated)\n")
    print("| evaluation | seconds | episodes/s | speed-up |")
    print("|---|---|---|---|")
    total = len(VALID_LEVELS) * args.episodes
    print(f"| episode by episode (agents.policy.evaluate, one env per level) | {serial:.1f} | {total / serial:.1f} "
          "| 1.00 |")
    print(f"| batched (evaluate_batched, one call, {args.threads} thread(s)) | {batched:.1f} | {total / batched:.1f} "
          f"| {serial / batched:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
