"""`flexsuite-train`: train DDPG on a flexsuite or dm_control task.

    flexsuite-train --domain flex_reacher --task stay --flex 4 --sensors angles --seed 0 --steps 100000
    flexsuite-train --suite dm_control --domain cartpole --task balance --preset modern
    flexsuite-train --run-dir logs/my-run --resume          # continue a killed run exactly

A run directory is used by one trainer at a time and never started afresh once it holds run output; --resume
first verifies everything the run depends on (docs/agents.md, "Run directory").

Every Config field is a flag (`--actor-lr 3e-4`, `--update-every 1`, `--batch-norm true`, ...), applied on top of
`--preset` (paper: the RL-Coach settings the paper used; modern: Gaussian 0.1 exploration and tau 0.005).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from agents import cli
from agents import run_dir as rundir
from agents.config import PRESETS, Config, make_config
from agents.faults import NO_FAULTS, Faults

PROG = "flexsuite-train"


def build_parser() -> argparse.ArgumentParser:
    p = cli.Parser(prog=PROG, description=__doc__.split("\n\n")[0],
                   formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--preset", choices=sorted(PRESETS), default=None, help="settings preset (default: paper)")
    p.add_argument("--run-dir", type=Path, default=None, help="run directory (default: LOGDIR/<task>-<preset>-s<seed>)")
    p.add_argument("--logdir", type=Path, default=Path("logs"), help="parent of the default run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its latest checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    cli.add_config_flags(p)
    return p


def config_from_args(args, saved: Config | None = None) -> Config:
    """The run's Config: `saved` (a resumed run's config.json) or the --preset's, with the given flags applied."""
    explicit = cli.given_fields(args)
    if saved is not None:
        if args.preset is not None and args.preset != saved.preset:
            raise ValueError(f"the run was started with --preset {saved.preset}, not {args.preset}")
        if explicit.get("suite") == "dm_control":  # a dm_control task has no level or sensors to keep
            explicit = {"flex": None, "sensors": None, **explicit}
        return dataclasses.replace(saved, **explicit)
    if explicit.get("suite") == "dm_control" and "domain" not in explicit:
        raise ValueError("--suite dm_control needs --domain and --task (e.g. --domain cartpole --task balance)")
    return make_config(args.preset or "paper", **explicit)


def main(argv=None, faults: Faults = NO_FAULTS) -> int:
    """flexsuite-train; `faults` (agents.faults) is for tests."""
    return cli.run(PROG, lambda: _main(argv, faults))


def _main(argv, faults: Faults) -> int:
    from agents.trainer import Trainer, run_name

    args = build_parser().parse_args(argv)
    saved = None
    if args.resume:
        if args.run_dir is None:
            raise ValueError("--resume needs --run-dir")
        saved = rundir.read_config(args.run_dir)
    cfg = config_from_args(args, saved)
    run_dir = args.run_dir or args.logdir / run_name(cfg)
    rundir.check_location(run_dir)
    trainer = Trainer(cfg, run_dir, resume=args.resume, progress=False if args.no_progress else None,
                      faults=faults)
    summary = trainer.train()
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
