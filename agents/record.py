"""`flexsuite-record RUN_DIR --flex L --episodes 3 [--random] [--spawn] [--out PATH]`: record a saved policy.

Loads the run's policy (`best` checkpoint by default) and records episodes of it at any flexibility level
(the robustness experiment's "same policy, other flexibility", made visible) with `flexsuite.recording`. The
run dir's `config.json` says the domain, task, sensors, level and seed; `--flex`, `--seed` override them.
`--random` records uniform random actions instead, and needs no checkpoint. The default writes
`RUN_DIR/recordings/record-<task>-flex<L>-<policy>-seed<S>.rrd` and needs no viewer or display; `--spawn`
streams to a live viewer where one can be shown (and still writes `--out` if given), and otherwise says why
and writes the file. An existing output file is refused unless `--force` is given (a recording is never
overwritten silently); every argument is checked before anything is loaded or written.
"""

from __future__ import annotations

import sys
from pathlib import Path

from agents import cli
from agents import run_dir as rundir
from agents.config import Config
from agents.policy import CHECKPOINTS

PROG = "flexsuite-record"


def build_parser() -> cli.Parser:
    p = cli.Parser(prog=PROG, description="Record episodes of a saved policy (or random actions) to a rerun .rrd file.")
    p.add_argument("run_dir", type=Path, help="a training run directory (holds config.json, best/, latest/)")
    p.add_argument("--flex", type=int, default=None, help="flexibility level 0..8 to record at (default: the run's)")
    p.add_argument("--episodes", type=int, default=3, help="episodes to record (default: 3)")
    p.add_argument("--random", action="store_true", help="uniform random actions instead of the saved policy")
    p.add_argument("--checkpoint", choices=CHECKPOINTS, default="best", help="which saved policy (default: best)")
    p.add_argument("--seed", type=int, default=None,
                   help=f"environment (and random-policy) seed, 0..{cli.SEED_LIMIT - 1} (default: the run's)")
    p.add_argument("--spawn", action="store_true", help="stream to a live rerun viewer where one can be shown")
    p.add_argument("--out", type=Path, default=None, help="the .rrd file to write (default: RUN_DIR/recordings/...)")
    p.add_argument("--force", action="store_true", help="overwrite the output file if it exists")
    return p


def read_config(run_dir: Path) -> Config:
    """The run's Config (`agents.run_dir.read_config`), for a flexsuite task; ValueError naming the problem."""
    config = rundir.read_config(run_dir)
    if config.suite != "flexsuite":
        raise ValueError(f"{run_dir} trained on the {config.suite!r} suite; flexsuite-record records "
                         "flexsuite tasks only")
    return config


def main(argv: list[str] | None = None) -> int:
    return cli.run(PROG, lambda: _main(argv))


def _main(argv) -> int:
    args = build_parser().parse_args(argv)
    if args.episodes < 1:
        raise cli.UsageError(f"--episodes must be >= 1, got {args.episodes}")
    run_dir: Path = args.run_dir
    config = read_config(run_dir)
    if args.seed is not None:
        cli.check_seed(args.seed)
    checkpoint_dir = None
    if not args.random:
        found = [run_dir / name for name in CHECKPOINTS if (run_dir / name).exists()]
        if not (run_dir / args.checkpoint).exists():
            hint = f" (there is {found[0].name}/: --checkpoint {found[0].name})" if found else ""
            raise ValueError(f"no {args.checkpoint!r} checkpoint in {run_dir}{hint}; train with flexsuite-train, "
                             "or record random actions with --random")
        checkpoint_dir = (run_dir / args.checkpoint).resolve()
    flex = config.flex if args.flex is None else args.flex  # None: a randomised run's own draws
    trained = config.flex if config.flex_range is None else config.flex_label()  # 4, or "1to8"
    shown = trained if flex is None else flex
    seed = config.seed if args.seed is None else args.seed
    kind = "random" if args.random else args.checkpoint
    out = args.out
    if out is None:
        out = run_dir / rundir.RECORDINGS / f"record-{config.task}-flex{shown}-{kind}-seed{seed}.rrd"
    cli.check_new_file(out, args.force, "a recording")

    from agents import envs
    from flexsuite.recording import RecordingError, record_episodes

    env = envs.make_env(config, seed, flex=flex)  # the observation the policy was trained on, at level `flex`
    policy = None
    if not args.random:
        from agents.policy import load_policy

        try:
            policy = load_policy(run_dir, args.checkpoint, action_spec=env.action_spec(),
                                 obs_spec=env.observation_spec())
        except Exception as e:  # a checkpoint that cannot be loaded, whatever the reason
            raise ValueError(f"cannot load the {args.checkpoint!r} policy of {run_dir}: {e}") from e
    metadata = {
        "task": f"{config.domain}/{config.task}", "flex": shown, "trained_flex": trained,
        "sensors": config.sensors, "seed": seed, "policy": kind, "run_dir": str(run_dir.resolve()),
        "checkpoint": str(checkpoint_dir) if checkpoint_dir else "none", "training_seed": config.seed,
    }
    try:
        summaries = record_episodes(env, policy, out, episodes=args.episodes, metadata=metadata, spawn=args.spawn,
                                    seed=seed)
    except RecordingError as e:
        raise ValueError(str(e)) from e
    for s in summaries:
        print(f"episode {s.index}: {s.steps} steps, return {s.episode_return:.3f}, success {s.success}")
    print(f"wrote {out}  (open it with: rerun {out})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
