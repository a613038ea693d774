"""`flexsuite-demo`: load every task, run a random policy, print per-task returns.

    flexsuite-demo                      # every task at the default level, angles, 2 episodes each
    flexsuite-demo --flex 0 8 --sensors both --episodes 3
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from flexsuite import suite
from flexsuite.argtypes import bounded_int, seed
from flexsuite.levels import DEFAULT_LEVEL, VALID_LEVELS
from flexsuite.rollout import random_policy, run_episodes
from flexsuite.sensors import DEFAULT_SENSORS, SENSOR_SETS


def random_policy_returns(env, episodes: int, seed: int) -> tuple[list[float], int]:
    """Undiscounted returns of a uniform-random policy (`flexsuite.rollout.random_policy` of `seed`) over
    `episodes` episodes, and the steps taken."""
    results = run_episodes(env, random_policy(env.action_spec(), seed), episodes)
    return [r.episode_return for r in results], sum(r.length for r in results)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="flexsuite-demo", description=__doc__.splitlines()[0])
    parser.add_argument("--flex", type=int, nargs="+", default=[DEFAULT_LEVEL], choices=VALID_LEVELS,
                        help=f"flexibility levels (default {DEFAULT_LEVEL}; 0 is rigid)")
    parser.add_argument("--sensors", nargs="+", default=[DEFAULT_SENSORS], choices=SENSOR_SETS)
    parser.add_argument("--episodes", type=bounded_int(1), default=2, help="episodes per task (default 2)")
    parser.add_argument("--seed", type=seed(), default=0)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    print(f"{'task':<22}{'flex':>5}  {'sensors':<8}{'mean return':>13}{'std':>9}{'steps/s':>10}")
    for domain, task in suite.ALL_TASKS:
        for flex in args.flex:
            for sensors in args.sensors:
                env = suite.load(domain, task, task_kwargs=dict(flex=flex, sensors=sensors, random=args.seed))
                start = time.perf_counter()
                returns, steps = random_policy_returns(env, args.episodes, args.seed)
                rate = steps / (time.perf_counter() - start)
                print(f"{domain + '/' + task:<22}{flex:>5}  {sensors:<8}{np.mean(returns):>13.2f}"
                      f"{np.std(returns):>9.2f}{rate:>10.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
