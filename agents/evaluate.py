"""`flexsuite-eval RUN_DIR --flex L --episodes 100`: evaluate a saved policy, at any flexibility level.

Prints one JSON object (mean/std return, success rate, the mean of each of the task's result measures, e.g.
the thrower's puck displacement in metres) and optionally writes it to --out (an existing file only with
--force). The environment is seeded with --seed (default 0), separately from the training run's
environments. Every argument is checked before the evaluation starts.

--flex takes what flexsuite-train's --flex takes: one level, or several as ranges and lists (0-8, 0,4,8).
Several levels are evaluated at once (`agents.batched_eval`: all levels x episodes in one batch of
simulations): one JSON object whose "levels" holds a row per level (the same measures, and the per-episode
returns); there episode k runs from seed --seed + k at every level, while one level runs its episodes back to
back on one environment seeded with --seed, so the two differ in their episodes' start states after the
first. Both take at most 2**32 - --seed episodes (the several-level one seeds each), and show a progress bar on
a terminal.

A multi-seed run's directory (`flexsuite-train --seeds`) is refused with its members listed: each member is a
run directory of its own, evaluated by naming it (a run of 180 members is 180 evaluations, not started unasked).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from agents import cli
from agents import run_dir as rundir
from flexsuite.argtypes import bounded_int

PROG = "flexsuite-eval"


def evaluate_run(run_dir, flex=None, episodes=100, seed=0, which="best", progress: bool | None = False) -> dict:
    """The evaluation flexsuite-eval prints; ValueError for a bad argument or run directory. `progress`: a bar
    over the episodes (None: on a terminal only)."""
    from agents import envs
    from agents.policy import evaluate, load_policy

    run_dir = Path(run_dir)
    cfg = rundir.read_config(run_dir)
    if flex is not None and cfg.suite != "flexsuite":
        raise ValueError(f"--flex applies to flexsuite tasks only; {run_dir} trained on {cfg.suite}")
    cli.check_episodes(episodes, seed)
    env = envs.make_env(cfg, seed, flex=flex)
    policy = load_policy(run_dir, which, action_spec=env.action_spec(), obs_spec=env.observation_spec())
    res = evaluate(env, policy, episodes, progress=progress)
    return {"run_dir": str(run_dir), "checkpoint": which, "env": cfg.env_key(),
            "flex": cfg.flex if flex is None else flex, "seed": seed, "episodes": episodes,
            "return": res["return"], "return_std": res["return_std"], "success_rate": res["success"],
            "outcomes": res["outcomes"]}


def evaluate_levels(run_dir, levels, episodes=100, seed=0, which="best", threads=1) -> dict:
    """The evaluation flexsuite-eval --flex 0-8 (several levels) prints: a row per level
    (`LevelResult.summary`); ValueError for a bad argument or run directory."""
    from agents.batched_eval import evaluate_batched

    run_dir = Path(run_dir)
    cfg = rundir.read_config(run_dir)
    if cfg.suite != "flexsuite":
        raise ValueError(f"--flex applies to flexsuite tasks only; {run_dir} trained on {cfg.suite}")
    cli.check_episodes(episodes, seed)
    rows = evaluate_batched([run_dir], levels, episodes, seed=seed, threads=threads, which=which)
    return {"run_dir": str(run_dir), "checkpoint": which, "env": cfg.env_key(), "seed": seed,
            "episode_seeds": f"episode k at each level runs from seed {seed} + k", "episodes": episodes,
            "levels": [row.summary() for row in rows]}


def build_parser() -> cli.Parser:
    p = cli.Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--flex", type=cli.levels_arg, default=None, metavar="LEVELS",
                   help="flexibility level 0..8 (default: the training level); several (0-8, 0,4,8) are evaluated "
                        "at once, episode k from seed --seed + k at every level")
    p.add_argument("--levels", nargs="*", default=None, help=argparse.SUPPRESS)  # refused, naming --flex
    p.add_argument("--threads", type=bounded_int(0, why="0: all CPUs"), default=None,
                   help="with several levels: the batch's threads (default 1; the results do not depend on it)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0, help=f"environment seed, 0..{cli.SEED_LIMIT - 1}")
    p.add_argument("--checkpoint", choices=("best", "latest"), default="best")
    p.add_argument("--out", type=Path, default=None, help="also write the result as JSON here (a new file)")
    p.add_argument("--force", action="store_true", help="let --out overwrite an existing file")
    return p


def main(argv=None) -> int:
    return cli.run(PROG, lambda: _main(argv))


def _main(argv) -> int:
    args = build_parser().parse_args(argv)
    if args.levels is not None:
        raise cli.UsageError("--levels is not an argument: give the levels to --flex, as flexsuite-train takes them "
                             "(--flex 0-8, --flex 0,4,8)")
    several = args.flex is not None and len(args.flex) > 1
    if args.threads is not None and not several:
        raise cli.UsageError("--threads applies to the evaluation of several levels (--flex 0-8) only")
    if args.out is not None:
        cli.check_new_file(args.out, args.force, "the result")
    if several:
        result = evaluate_levels(args.run_dir, args.flex, args.episodes, args.seed, args.checkpoint,
                                 1 if args.threads is None else args.threads)
    else:
        flex = None if args.flex is None else args.flex[0]
        result = evaluate_run(args.run_dir, flex, args.episodes, args.seed, args.checkpoint, progress=None)
    text = json.dumps(result, indent=2)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        rundir.write_text(args.out, text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
