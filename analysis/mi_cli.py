"""``flexsuite-mi``: the paper's information analysis (Fig. 4) with the paper's estimator and honest ones.

    flexsuite-mi --robot flex_reacher --flex 0,4,8 --samples 200000

A thin shell over the library call: its flags make an `analysis.mi.spec.MISpec` (the fields of the same
names; ``--flex`` is ``levels``, in ``flexsuite-train``'s syntax: ``0-8``, ``0,4,8``), checked by
`analysis.mi.spec.plan`, analysed by `analysis.mi.pipeline.run` and written by `analysis.mi.outputs`.
For each robot, flexibility level and sensor set it rolls out a random policy (`analysis.rollouts`),
measures I(observations; end-effector position) and I(observations; reward) with infotheory's ASH estimator
(50 bins; nreps 3 = 7 grids and nreps 1 = 3 grids, the two readings of the paper's "3 shifts") and with KSG,
each with a whole-episode shuffle null, the null-corrected estimate and an episode-block interval, and the
cross-validated decoder lower bound (`analysis.mi.decoder`), which ranks the sensor sets; every estimate carries
the nesting check ``both >= angles, imu`` (`analysis.mi.consistency`: where it fails beyond the intervals the
estimate is biased there and ranks nothing). It writes ``mi_<robots>.csv`` (every field), ``mi_<robots>.md``
(summary tables) and ``mi_<robots>.png`` (top row: end-effector, bottom row: reward; corrected estimates and
the bound with intervals on the left axis, the raw paper-style numbers on the right axis).

Rollouts are collected once per (robot, level) with ``sensors="both"``: sensors do not change the physics,
so each sensor set's observation is the subset of keys its own environment declares. They come from one
`flexsuite.batched.BatchedEnv` of ``--envs`` simulations (`analysis.rollouts.collect_random_policy`; level L's
simulation i is seeded ``seed + L * envs + i``, so no two simulations of a run share a stream) or, with
``--collector dm_env``, from one simulation seeded ``seed + L``: the episodes of one environment seeded so.
``--collect-only`` writes them as ``rollouts_<robot>_flex<L>.npz``
(`analysis.rollouts_io`) and stops; ``--rollouts FILE...`` analyses such files instead of collecting. Columns that are
constant (to 1e-9 of their magnitude, e.g. the height of a planar arm's tip) or declared constant by their
entity (the arm's vertical acceleration, its gyro about the horizontal axes) are dropped and listed.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from collections.abc import Sequence

from analysis import rollouts, rollouts_io
from analysis.mi.decoder import DECODERS
from analysis.mi.outputs import write_outputs
from analysis.mi.pipeline import datasets, run
from analysis.mi.spec import (
    COLLECTORS,
    ESTIMATORS,
    MAX_SAMPLES,
    MI_SENSOR_SETS,
    OBSERVATIONS,
    REWARD_ESTIMATORS,
    MISpec,
    Naming,
    Plan,
    SpecError,
    plan,
    rollouts_path,
)
from flexsuite import argtypes
from flexsuite.argtypes import bounded_int, seed
from flexsuite.levels import VALID_LEVELS
from flexsuite.seeding import MAX_SEED

PROG = "flexsuite-mi"
_DEFAULTS = {f.name: f.default for f in dataclasses.fields(MISpec)}
# the flags whose names are not their MISpec field's (``--some-field`` for ``some_field``)
FLAGS = {"robots": "--robot", "levels": "--flex"}
# how the command leaves an estimator out
WITHOUT = {"ksg": "--no-ksg", "decoder": "--decoder none"}


def flag(field: str) -> str:
    """The flag of a `MISpec` field."""
    return FLAGS.get(field, "--" + field.replace("_", "-"))


CLI_NAMING = Naming(name=flag, setting=lambda field, value: f"{flag(field)} {value}",
                    without=lambda estimator: WITHOUT[estimator])


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``flexsuite-mi``: each flag a `MISpec` field (`spec_from_args`) or an output setting."""
    from flexsuite import suite  # the robots are the suite's domains

    robots = list(suite.TASKS_BY_DOMAIN)
    d = _DEFAULTS
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--robot", nargs="+", default=None, choices=robots, help=f"robots (default: {robots[0]})")
    p.add_argument("--task", default=None,
                   help=f"task (default per robot: {', '.join(map(rollouts.default_task, robots))})")
    argtypes.add_flex(p, f"flexibility levels {VALID_LEVELS[0]}..{VALID_LEVELS[-1]}, as flexsuite-train takes them: "
                         "0-8, 0,4,8 (default: 0,4,8)")
    p.add_argument("--sensors", nargs="+", default=None, choices=MI_SENSOR_SETS,
                   help="sensor sets (default: all of MI_SENSOR_SETS, those a sensors-'both' rollout records)")
    p.add_argument("--samples", type=bounded_int(1), default=d["samples"],
                   help=f"samples per (robot, level), whole episodes; at most {MAX_SAMPLES}")
    p.add_argument("--position", default=None, metavar="KEY[a:b]",
                   help="diagnostic used as end-effector position, optionally its columns a..b-1 (default: "
                        "analysis.rollouts.mi_position: the task's end-effector; the ant's first foot)")
    p.add_argument("--obs", choices=OBSERVATIONS, default=d["obs"],
                   help="all: the agent's whole observation (the paper); sensors: only the sensor set's keys")
    p.add_argument("--bins", nargs="+", type=bounded_int(2), default=list(d["bins"]))
    p.add_argument("--nreps", nargs="+", type=bounded_int(0, why="2 * nreps + 1 grids"), default=list(d["nreps"]),
                   help="ASH nreps (2*nreps+1 grids): 3 and 1 are the two readings of the paper's '3 shifts'")
    p.add_argument("--null", type=bounded_int(0), default=d["null"], help="episode shuffles for the binned null")
    p.add_argument("--boot", type=bounded_int(0), default=d["boot"],
                   help="episode-block bootstrap resamples (binned)")
    p.add_argument("--ksg-k", type=bounded_int(1), default=d["ksg_k"])
    p.add_argument("--ksg-samples", type=bounded_int(1), default=d["ksg_samples"],
                   help="KSG on every m-th step of every episode, at most this many samples")
    p.add_argument("--ksg-null", type=bounded_int(0), default=d["ksg_null"])
    p.add_argument("--ksg-boot", type=bounded_int(0), default=d["ksg_boot"], help="KSG half-samples for its interval")
    p.add_argument("--reward-ksg", choices=REWARD_ESTIMATORS, default=d["reward_ksg"],
                   help="the k-NN estimator of I(obs; reward): ksg, or mixed_ksg (Gao et al. 2017, for atoms)")
    p.add_argument("--no-ksg", action="store_true")
    p.add_argument("--decoder", choices=(*DECODERS, "none"), default=d["decoder"],
                   help="the decoder of the cross-validated lower bound (none: no bound)")
    p.add_argument("--decoder-samples", type=bounded_int(1), default=d["decoder_samples"],
                   help="the bound on every m-th step of every episode, at most this many samples")
    p.add_argument("--decoder-folds", type=bounded_int(2), default=d["decoder_folds"],
                   help="cross-validation folds of the bound, whole episodes each")
    p.add_argument("--decoder-steps", type=bounded_int(1), default=d["decoder_steps"],
                   help="Adam steps of each fold's MLP decoder")
    p.add_argument("--decoder-boot", type=bounded_int(0), default=d["decoder_boot"],
                   help="episode-block bootstrap resamples of the bound's held-out errors")
    p.add_argument("--seed", type=seed(MAX_SEED - VALID_LEVELS[-1], "level L's rollouts use seed + L"),
                   default=d["seed"], help="level L's simulation i uses seed + L * envs + i (dm_env: seed + L)")
    p.add_argument("--collector", choices=COLLECTORS, default=d["collector"],
                   help="batched: one BatchedEnv of --envs simulations; dm_env: one simulation (one environment's "
                        "episodes)")
    p.add_argument("--envs", type=bounded_int(1), default=d["envs"],
                   help="simulations of the batched collector (fewer where the samples need fewer episodes)")
    p.add_argument("--threads", type=bounded_int(0, why="0: all CPUs"), default=d["threads"],
                   help="threads of the batched collector")
    p.add_argument("--collect-only", action="store_true",
                   help="write the rollouts to --out as rollouts_<robot>_flex<L>.npz and stop")
    p.add_argument("--rollouts", nargs="+", default=None, metavar="FILE",
                   help="analyse these rollouts files (--collect-only writes them) instead of collecting")
    p.add_argument("--out", default="results/mi", help="output directory")
    p.add_argument("--no-figure", action="store_true")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def spec_from_args(args: argparse.Namespace) -> MISpec:
    """The `MISpec` of parsed flags: each flag its field (`flag`), ``--no-ksg`` and ``--decoder none`` leave
    their estimator out, ``--quiet`` turns the progress bars off."""
    left_out = {"ksg": args.no_ksg, "decoder": args.decoder == "none"}
    return MISpec(robots=args.robot, task=args.task, levels=args.flex, sensors=args.sensors or MI_SENSOR_SETS,
                  samples=args.samples, estimators=tuple(e for e in ESTIMATORS if not left_out.get(e)),
                  position=args.position, obs=args.obs, bins=args.bins, nreps=args.nreps, null=args.null,
                  boot=args.boot, ksg_k=args.ksg_k, ksg_samples=args.ksg_samples, ksg_null=args.ksg_null,
                  ksg_boot=args.ksg_boot, reward_ksg=args.reward_ksg,
                  decoder=_DEFAULTS["decoder"] if args.decoder == "none" else args.decoder,
                  decoder_samples=args.decoder_samples, decoder_folds=args.decoder_folds,
                  decoder_steps=args.decoder_steps, decoder_boot=args.decoder_boot, seed=args.seed,
                  collector=args.collector, envs=args.envs, threads=args.threads, rollouts=args.rollouts or (),
                  progress=not args.quiet)


def check(p: argparse.ArgumentParser, args: argparse.Namespace) -> Plan:
    """The checked plan of the flags (`analysis.mi.spec.plan`), before any work; else ``p.error`` (one line,
    exit 2) naming the flag and the valid choices."""
    if args.rollouts is not None and args.collect_only:
        p.error("argument --rollouts: not allowed with --collect-only (the files are collected already)")
    try:
        checked = plan(spec_from_args(args), analysing=not args.collect_only, say=CLI_NAMING)
    except SpecError as error:
        p.error(f"argument {flag(error.field)}: {error.message}")
    if args.collect_only:
        existing = [path for robot in checked.robots for level in checked.levels
                    if os.path.exists(path := rollouts_path(args.out, robot, level))]
        if existing:
            p.error(f"argument --out: {existing[0]!r} exists; remove it or choose another --out (rollouts are "
                    "never overwritten)")
    return checked


def main(argv: Sequence[str] | None = None) -> int:
    p = build_parser()
    args = p.parse_args(argv)
    checked = check(p, args)

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    if args.collect_only:
        for robot, _, level, data in datasets(checked, log):
            os.makedirs(args.out, exist_ok=True)  # only once there is something to write
            log(f"wrote {rollouts_io.save_rollouts(data, rollouts_path(args.out, robot, level))}")
        return 0
    rows = run(checked, log=log)
    write_outputs(rows, checked.robots, args.out, figure=not args.no_figure, log=log)
    return 0


if __name__ == "__main__":
    sys.exit(main())
