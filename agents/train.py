"""`flexsuite-train`: train DDPG on a flexsuite or dm_control task.

    flexsuite-train --domain flex_reacher --task stay --flex 4 --sensors angles --seed 0 --steps 100000
    flexsuite-train --suite dm_control --domain cartpole --task balance --preset modern
    flexsuite-train --run-dir logs/my-run --resume          # continue a killed run exactly
    flexsuite-train --domain flex_reacher --task stay --seeds 0-19 --flex 0-8   # 180 runs in one process

Several seeds (--seeds 0-19) or levels (--flex 0-8, or 0,4,8) train as one multi-seed run (agents.multiseed):
each (level, seed) is the single run of that level and seed, written to <run>/seed_<k>/ (<run>/flex<L>/seed_<k>/
with several levels), the environments stepped as one batch and the updates of all members in one call.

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

from agents import cli, multiseed
from agents import run_dir as rundir
from agents.config import PRESETS, Config, make_config
from agents.faults import NO_FAULTS, Faults
from agents.trainer import SEED_PARALLEL

PROG = "flexsuite-train"


def build_parser() -> argparse.ArgumentParser:
    p = cli.Parser(prog=PROG, description=__doc__.split("\n\n")[0],
                   formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--preset", choices=sorted(PRESETS), default=None, help="settings preset (default: paper)")
    p.add_argument("--run-dir", type=Path, default=None, help="run directory (default: LOGDIR/<task>-<preset>-s<seed>)")
    p.add_argument("--logdir", type=Path, default=Path("logs"), help="parent of the default run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its latest checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--seeds", type=_seeds_arg, default=None,
                   help="train several seeds in one process: integers and ranges, e.g. 0-19 or 0,3,7")
    p.add_argument("--threads", type=_threads_arg, default=1,
                   help="MuJoCo threads stepping a multi-seed run's batch (0: all CPUs; default 1); a single run "
                        "steps its one environment on one thread")
    p.add_argument("--seed-parallel", choices=SEED_PARALLEL, default=None,
                   help="a multi-seed run's update over members: vmap (batched, default) or loop (one after "
                        "another, bit for bit the single runs); refused for a single run, whose one member is "
                        "always updated as loop does")
    cli.add_config_flags(p, types={"flex": (cli.levels_arg, "flexibility level 0..8 (flexsuite); several (0-8, "
                                                         "0,4,8) train one multi-seed run")})
    return p


def _seeds_arg(text: str) -> tuple[int, ...]:
    try:
        return cli.parse_seeds(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _threads_arg(text: str) -> int:
    if not text.strip().isdigit():
        raise argparse.ArgumentTypeError(f"expected an integer >= 0 (0: all CPUs), got {text!r}")
    return int(text)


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
    levels = args.flex
    if levels is not None:
        args.flex = levels[0]
    if args.resume and args.run_dir is None:
        raise ValueError("--resume needs --run-dir")
    if (args.resume and multiseed.is_multiseed(args.run_dir)) or args.seeds is not None or len(levels or ()) > 1:
        return _multi(args, levels, faults)
    if args.seed_parallel is not None:
        raise ValueError("--seed-parallel applies to several seeds or levels (--seeds 0-4, --flex 0-8)")
    saved = rundir.read_config(args.run_dir) if args.resume else None
    cfg = config_from_args(args, saved)
    run_dir = args.run_dir or args.logdir / run_name(cfg)
    rundir.check_location(run_dir)
    trainer = Trainer(cfg, run_dir, resume=args.resume, progress=False if args.no_progress else None,
                      faults=faults)
    summary = trainer.train()
    print(json.dumps(summary, indent=2))
    return 0


def _multi(args, levels: tuple[int, ...] | None, faults: Faults) -> int:
    """A multi-seed run (agents.multiseed): fresh from --seeds/--flex, or resumed from its manifest."""
    if args.resume:
        manifest = multiseed.read_manifest(args.run_dir)
        given = {"seeds": args.seeds, "levels": levels}
        if any(v is not None and list(v) != manifest[k] for k, v in given.items()):
            raise ValueError(f"{args.run_dir} is a multi-seed run of seeds {manifest['seeds']} at levels "
                             f"{manifest['levels']}: resume it with those (or without --seeds and --flex)")
        base = config_from_args(args, Config.from_dict(manifest["config"]))
        seed_list, levels = manifest["seeds"], manifest["levels"]
        seed_parallel = args.seed_parallel or manifest["seed_parallel"]
    else:
        base = config_from_args(args)
        seed_list = args.seeds if args.seeds is not None else (base.seed,)
        levels = levels or (base.flex,)
        seed_parallel = args.seed_parallel or "vmap"
    configs = multiseed.member_configs(base, seed_list, levels)
    run_dir = args.run_dir or args.logdir / multiseed.run_name(base, seed_list, levels)
    trainer = multiseed.MultiSeedTrainer(configs, run_dir, resume=args.resume, threads=args.threads,
                                         seed_parallel=seed_parallel,
                                         progress=False if args.no_progress else None, faults=faults)
    summaries = trainer.train()
    print(json.dumps(summaries, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
