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
import types
import typing
from pathlib import Path

from agents import run_dir as rundir
from agents.config import PRESETS, SUITES, Config, field_types, make_config
from flexsuite.levels import DEFAULT_LEVEL

_EXPLICIT = ("suite", "domain", "task", "flex", "sensors", "seed", "steps")


def _parse_bool(s: str) -> bool:
    if s.lower() in ("1", "true", "yes", "on"):
        return True
    if s.lower() in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {s!r}")


def _int_list(s: str) -> tuple[int, ...]:
    """'400,300' -> (400, 300); empty items are dropped (Config.validate refuses an empty list)."""
    return tuple(int(x) for x in s.split(",") if x.strip())


_int_list.__name__ = "comma-separated integer list"  # argparse names the type in its error


def _parser_for(tp):
    """A string -> value converter for a Config field type."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        inner = next(a for a in typing.get_args(tp) if a is not type(None))
        conv = _parser_for(inner)
        return lambda s: None if s.lower() == "none" else conv(s)
    if origin is tuple:
        return _int_list
    if tp is bool:
        return _parse_bool
    return tp


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="flexsuite-train", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--preset", choices=sorted(PRESETS), default=None, help="settings preset (default: paper)")
    p.add_argument("--run-dir", type=Path, default=None, help="run directory (default: LOGDIR/<task>-<preset>-s<seed>)")
    p.add_argument("--logdir", type=Path, default=Path("logs"), help="parent of the default run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its latest checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    types_ = field_types()
    helps = {"suite": f"one of {', '.join(SUITES)}",
             "flex": f"flexibility level 0..8 (flexsuite; default {DEFAULT_LEVEL})",
             "sensors": "angles, imu or both (flexsuite)", "steps": "training environment steps"}
    for f in dataclasses.fields(Config):
        if f.name == "preset":
            continue
        p.add_argument("--" + f.name.replace("_", "-"), dest=f.name, type=_parser_for(types_[f.name]),
                       default=None, help=helps.get(f.name, f"(default {f.default!r})"))
    return p


def config_from_args(args, saved: Config | None = None) -> Config:
    names = [f.name for f in dataclasses.fields(Config) if f.name != "preset"]
    explicit = {n: getattr(args, n) for n in names if getattr(args, n) is not None}
    if saved is not None:
        if args.preset is not None and args.preset != saved.preset:
            raise ValueError(f"the run was started with --preset {saved.preset}, not {args.preset}")
        if explicit.get("suite") == "dm_control":  # a dm_control task has no level or sensors to keep
            explicit = {"flex": None, "sensors": None, **explicit}
        return dataclasses.replace(saved, **explicit).validate()
    if explicit.get("suite") == "dm_control" and "domain" not in explicit:
        raise ValueError("--suite dm_control needs --domain and --task (e.g. --domain cartpole --task balance)")
    return make_config(args.preset or "paper", **explicit)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        from agents import loop

        saved = None
        if args.resume:
            if args.run_dir is None:
                raise ValueError("--resume needs --run-dir")
            saved = rundir.read_config(args.run_dir)
        cfg = config_from_args(args, saved)
        run_dir = args.run_dir or args.logdir / loop.run_name(cfg)
        rundir.check_location(run_dir)
        trainer = loop.Trainer(cfg, run_dir, resume=args.resume, progress=False if args.no_progress else None)
        summary = trainer.train()
    except (ValueError, OSError) as e:  # OSError: whatever the run dir checks could not foresee
        print(f"flexsuite-train: error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
