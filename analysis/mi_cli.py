"""``flexsuite-mi``: the paper's information analysis (Fig. 4) with the paper's estimator and honest ones.

    flexsuite-mi --robot flex_reacher --levels 0 4 8 --samples 200000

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
import csv
import math
import os
import sys
import time
from collections.abc import Sequence

import numpy as np

from analysis import rollouts, rollouts_io
from analysis.mi import mutual_information
from analysis.mi.consistency import nesting_status
from analysis.mi.decoder import DECODERS, decoder_bound
from flexsuite import atomic
from flexsuite.argtypes import bounded_int, seed
from flexsuite.levels import VALID_LEVELS
from flexsuite.seeding import MAX_SEED
from flexsuite.sensors import SENSOR_SETS

TARGETS = ("end_effector", "reward")
DEFAULT_LEVELS = (0, 4, 8)
COLLECTORS = ("batched", "dm_env")
# Upper bound of --samples. Collecting the rollouts peaks at about 4.8 kB per sample for the ant (74 float64
# columns kept as per-step arrays, then stacked; tracemalloc, 2000 samples, sensors "both") and 2.3 kB for the
# reacher, so 10^6 samples need about 5 GB; the paper's analysis uses 2 x 10^5. (That was measured on the former
# per-step collector; the collector preallocates one float64 per column and sample and copies one array at a
# time to order them, which needs less.)
MAX_SAMPLES = 1_000_000
PEAK_BYTES_PER_SAMPLE = 4_800
# Estimator settings, chosen from the validation table (docs/mutual_information.md, "Validation"):
KSG_K = 3
KSG_SAMPLES = 50_000
REWARD_ESTIMATORS = ("ksg", "mixed_ksg")
REWARD_ESTIMATOR = "ksg"
DECODER_SAMPLES = 50_000
DECODER_FOLDS = 5
DECODER_STEPS = 3000


def _parser() -> argparse.ArgumentParser:
    from flexsuite import suite  # the robots are the suite's domains

    robots = list(suite.TASKS_BY_DOMAIN)
    p = argparse.ArgumentParser(prog="flexsuite-mi", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--robot", nargs="+", default=None, choices=robots, help=f"robots (default: {robots[0]})")
    p.add_argument("--task", default=None,
                   help=f"task (default per robot: {', '.join(map(rollouts.default_task, robots))})")
    p.add_argument("--levels", nargs="+", type=int, default=None, choices=VALID_LEVELS, metavar="LEVEL",
                   help=f"flexibility levels {VALID_LEVELS[0]}..{VALID_LEVELS[-1]} (default: "
                        f"{' '.join(map(str, DEFAULT_LEVELS))})")
    p.add_argument("--sensors", nargs="+", default=None, choices=SENSOR_SETS,
                   help="sensor sets (default: all of SENSOR_SETS)")
    p.add_argument("--samples", type=bounded_int(1), default=200_000,
                   help=f"samples per (robot, level), whole episodes; at most {MAX_SAMPLES}")
    p.add_argument("--position", default=None, metavar="KEY[a:b]",
                   help="diagnostic used as end-effector position, optionally its columns a..b-1 (default: "
                        "analysis.rollouts.mi_position: the task's end-effector; the ant's first foot)")
    p.add_argument("--obs", choices=["all", "sensors"], default="all",
                   help="all: the agent's whole observation (the paper); sensors: only the sensor set's keys")
    p.add_argument("--bins", nargs="+", type=bounded_int(2), default=[50])
    p.add_argument("--nreps", nargs="+", type=bounded_int(0, why="2 * nreps + 1 grids"), default=[3, 1],
                   help="ASH nreps (2*nreps+1 grids): 3 and 1 are the two readings of the paper's '3 shifts'")
    p.add_argument("--null", type=bounded_int(0), default=20, help="episode shuffles for the binned null")
    p.add_argument("--boot", type=bounded_int(0), default=20, help="episode-block bootstrap resamples (binned)")
    p.add_argument("--ksg-k", type=bounded_int(1), default=KSG_K)
    p.add_argument("--ksg-samples", type=bounded_int(1), default=KSG_SAMPLES,
                   help="KSG on every m-th step of every episode, at most this many samples")
    p.add_argument("--ksg-null", type=bounded_int(0), default=3)
    p.add_argument("--ksg-boot", type=bounded_int(0), default=6, help="KSG half-samples for its interval")
    p.add_argument("--reward-ksg", choices=REWARD_ESTIMATORS, default=REWARD_ESTIMATOR,
                   help="the k-NN estimator of I(obs; reward): ksg, or mixed_ksg (Gao et al. 2017, for atoms)")
    p.add_argument("--no-ksg", action="store_true")
    p.add_argument("--decoder", choices=(*DECODERS, "none"), default=DECODERS[0],
                   help="the decoder of the cross-validated lower bound (none: no bound)")
    p.add_argument("--decoder-samples", type=bounded_int(1), default=DECODER_SAMPLES,
                   help="the bound on every m-th step of every episode, at most this many samples")
    p.add_argument("--decoder-folds", type=bounded_int(2), default=DECODER_FOLDS,
                   help="cross-validation folds of the bound, whole episodes each")
    p.add_argument("--decoder-steps", type=bounded_int(1), default=DECODER_STEPS,
                   help="Adam steps of each fold's MLP decoder")
    p.add_argument("--decoder-boot", type=bounded_int(0), default=20,
                   help="episode-block bootstrap resamples of the bound's held-out errors")
    p.add_argument("--seed", type=seed(MAX_SEED - VALID_LEVELS[-1], "level L's rollouts use seed + L"), default=0,
                   help="level L's simulation i uses seed + L * envs + i (dm_env: seed + L)")
    p.add_argument("--collector", choices=COLLECTORS, default=COLLECTORS[0],
                   help="batched: one BatchedEnv of --envs simulations; dm_env: one simulation (one environment's "
                        "episodes)")
    p.add_argument("--envs", type=bounded_int(1), default=rollouts.DEFAULT_ENVS,
                   help="simulations of the batched collector (fewer where the samples need fewer episodes)")
    p.add_argument("--threads", type=bounded_int(0, why="0: all CPUs"), default=1,
                   help="threads of the batched collector")
    p.add_argument("--collect-only", action="store_true",
                   help="write the rollouts to --out as rollouts_<robot>_flex<L>.npz and stop")
    p.add_argument("--rollouts", nargs="+", default=None, metavar="FILE",
                   help="analyse these rollouts files (--collect-only writes them) instead of collecting")
    p.add_argument("--out", default="results/mi", help="output directory")
    p.add_argument("--no-figure", action="store_true")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def thin(step: np.ndarray, max_samples: int) -> np.ndarray:
    """Indices of every m-th step of every episode, m the smallest stride leaving at most max_samples.

    KSG assumes independent samples: in a dense rollout a sample's nearest neighbours are its own neighbours
    in time, in X and in Y alike, and the estimate measures the smoothness of trajectories, not information.
    Thinning in time, across all episodes, makes the neighbours come from other episodes.
    """
    stride = max(1, math.ceil(step.shape[0] / max_samples))
    return np.flatnonzero(step % stride == 0)


def n_envs(args: argparse.Namespace) -> int:
    """Simulations per level: one with ``--collector dm_env``; else ``--envs``, or fewer where ``--samples``
    needs fewer episodes."""
    if args.collector == "dm_env":
        return 1
    return rollouts.default_envs(None, args.samples, most=args.envs)


def level_seed(args: argparse.Namespace, level: int) -> int:
    """The first seed of level ``level``'s rollouts: ``seed + level * envs`` (simulation i adds i; with one
    simulation, dm_env, ``seed + level``)."""
    return args.seed + level * n_envs(args)


def collect(args: argparse.Namespace, robot: str, task: str, level: int) -> rollouts.Rollouts:
    """The rollouts of one (robot, level), sensors "both" (`analysis.rollouts.collect_random_policy`)."""
    return rollouts.collect_random_policy(robot, task, level, "both", max_samples=args.samples,
                                          seed=level_seed(args, level), n_envs=n_envs(args), threads=args.threads,
                                          progress=not args.quiet)


def rollouts_path(out: str, robot: str, level: int) -> str:
    """Where ``--collect-only`` writes the rollouts of (robot, level)."""
    return os.path.join(out, f"rollouts_{robot}_flex{level}.npz")


def datasets(args: argparse.Namespace, log=print):
    """(robot, task, level, Rollouts) for each robot and level: read from ``--rollouts``, else collected."""
    if args.rollouts:
        for path in args.rollouts:
            data = rollouts_io.load_rollouts(path)
            meta = data.meta
            log(f"{path}: {meta['domain']}/{meta['task']} flex={meta['flex']}, {len(data)} samples, "
                f"{meta['episodes']} episodes")
            yield meta["domain"], meta["task"], meta["flex"], data
        return
    for robot in args.robot:
        task = args.task or rollouts.default_task(robot)
        for level in args.levels:
            t0 = time.perf_counter()
            data = collect(args, robot, task, level)
            log(f"{robot}/{task} flex={level}: {len(data)} samples, {data.meta['episodes']} episodes "
                f"({data.meta['n_envs']} simulations) in {time.perf_counter() - t0:.0f} s")
            yield robot, task, level, data


def analyse(args: argparse.Namespace, log=print) -> list[dict[str, object]]:
    """Runs the analysis; returns the table rows (one per robot, level, sensors, target, estimator)."""
    sensor_sets = list(args.sensors or SENSOR_SETS)
    rows: list[dict[str, object]] = []
    for robot, task, level, data in datasets(args, log):
        keys = {s: rollouts.observation_keys(robot, task, level, s) for s in SENSOR_SETS}
        # task inputs are the keys every sensor set has; --obs sensors leaves them out
        always = set.intersection(*map(set, keys.values())) if args.obs == "sensors" else set()
        spec = args.position or rollouts.mi_position(robot, data.meta["end_effector"])
        position_key, columns = rollouts.parse_position(spec)
        if position_key not in data.positions:
            raise ValueError(f"{robot} has no diagnostic {position_key!r}; it has {sorted(data.positions)}.")
        width = data.positions[position_key].shape[1]
        if columns.stop is not None and columns.stop > width:
            raise ValueError(f"position {spec!r}: {position_key} has {width} columns.")
        names = [f"{position_key}[{i}]" for i in range(width)][columns]
        pos, _, pos_dropped = rollouts.drop_constant_columns(data.positions[position_key][:, columns], names)
        targets = {"end_effector": (pos, spec, pos_dropped), "reward": (data.reward[:, None], "reward", [])}
        ksg_idx = thin(data.step, args.ksg_samples)
        bound_idx = thin(data.step, args.decoder_samples)
        first = len(rows)
        for s in sensor_sets:
            obs_keys = [k for k in keys[s] if k not in always]
            missing = [k for k in obs_keys if k not in data.observations]
            if missing:
                raise ValueError(f"sensor set {s!r} has keys {missing} that sensors='both' does not record.")
            x, _, dropped = data.informative_matrix(obs_keys)
            for target, (y, y_name, y_dropped) in targets.items():
                base = dict(robot=robot, task=task, level=level, sensors=s, target=target, y=y_name,
                            x_dims=x.shape[1], y_dims=y.shape[1],
                            dropped="; ".join(dropped + y_dropped))
                if y.shape[1] == 0 or np.ptp(y) == 0:
                    log(f"  {s} / {target}: {y_name} is constant, skipped")
                    continue
                done = []
                for bins in args.bins:
                    for nreps in args.nreps:
                        t1 = time.perf_counter()
                        r = mutual_information(x, y, estimator="ash", bins=bins, nreps=nreps,
                                               episodes=data.episode, n_null=args.null, n_boot=args.boot,
                                               seed=args.seed, warn=False)
                        done.append({**base, **_row(r), "label": f"ash{bins}x{2 * nreps + 1}",
                                     "seconds": time.perf_counter() - t1})
                if not args.no_ksg:
                    t1 = time.perf_counter()
                    estimator = knn_estimator(args, target)
                    r = mutual_information(x[ksg_idx], y[ksg_idx], estimator=estimator, k=args.ksg_k,
                                           episodes=data.episode[ksg_idx], n_null=args.ksg_null,
                                           n_boot=args.ksg_boot, seed=args.seed, warn=False)
                    done.append({**base, **_row(r), "label": knn_label(args, target),
                                 "seconds": time.perf_counter() - t1})
                if args.decoder != "none":
                    t1 = time.perf_counter()
                    b = decoder_bound(x[bound_idx], y[bound_idx], episodes=data.episode[bound_idx],
                                      decoder=args.decoder, folds=args.decoder_folds, n_boot=args.decoder_boot,
                                      seed=args.seed,
                                      **({"steps": args.decoder_steps} if args.decoder == "mlp" else {}))
                    done.append({**base, **bound_row(b), "label": bound_label(args),
                                 "seconds": time.perf_counter() - t1})
                log(f"  {s:>6} / {target:<12} {x.shape[1]:>2}-D x {y.shape[1]:>2}-D  " + "  ".join(
                    f"{d['label']} {d['estimate']:.3f} (corr {d['corrected']:.3f})" for d in done))
                rows.extend(done)
        annotate_nesting(rows[first:])
    return rows


def knn_estimator(args: argparse.Namespace, target: str) -> str:
    """The k-nearest-neighbour estimator of ``target``: KSG, or ``--reward-ksg`` for the reward."""
    return args.reward_ksg if target == "reward" else "ksg"


def knn_label(args: argparse.Namespace, target: str) -> str:
    """The row label of the k-NN estimate of ``target``: ``ksg3``, or ``mksg3`` for the mixed estimator."""
    return f"{'mksg' if knn_estimator(args, target) == 'mixed_ksg' else 'ksg'}{args.ksg_k}"


def bound_label(args: argparse.Namespace) -> str:
    """The row label of the decoder bound: ``bound_mlp`` or ``bound_knn``."""
    return f"bound_{args.decoder}"


def bound_row(b) -> dict[str, object]:
    """A `analysis.mi.decoder.DecoderBound` as a table row: the bound is the estimate and its own corrected
    value (a bound needs no shuffle null), with its interval."""
    return dict(estimator="decoder", estimate=b.bound, null_mean=math.nan, null_std=math.nan, corrected=b.bound,
                ci_low=b.ci_low, ci_high=b.ci_high, miller_madow=math.nan, n=b.n, n_episodes=b.n_episodes,
                n_boot=b.n_boot, ci_method="bootstrap" if b.n_boot else "", confidence=b.confidence, h_y=b.h_y,
                r2=" ".join(f"{v:.3f}" for v in b.r2), decoder=b.decoder, folds=b.folds)


def annotate_nesting(rows: Sequence[dict[str, object]]) -> None:
    """Sets ``nesting`` and ``nesting_note`` of every row (`analysis.mi.consistency.nesting_status`, per robot,
    level, target and label, on the number each label is read by: ``corrected`` with its interval; the raw
    ASH number is checked on ``estimate``, without one)."""
    groups: dict[tuple, dict[str, dict]] = {}
    for r in rows:
        groups.setdefault((r["robot"], r["level"], r["target"], r["label"]), {})[r["sensors"]] = r
    for (_, _, _, label), by_set in groups.items():
        raw = str(label).startswith("ash")
        values = {s: ((float(r["estimate"]), math.nan, math.nan) if raw else
                      (float(r["corrected"]), float(r["ci_low"]), float(r["ci_high"]))) for s, r in by_set.items()}
        status, note = nesting_status(values)
        for r in by_set.values():
            r["nesting"], r["nesting_note"] = status, note


FIELDS = ("robot", "task", "level", "sensors", "target", "y", "label", "estimator", "estimate", "null_mean",
          "null_std", "corrected", "ci_low", "ci_high", "miller_madow", "n", "n_episodes", "x_dims", "y_dims",
          "bins", "nreps", "grids", "k", "occupied_cells", "n_null", "n_boot", "ci_method", "confidence",
          "h_y", "r2", "decoder", "folds", "nesting", "nesting_note", "seconds", "dropped", "warnings")


def _row(r) -> dict[str, object]:
    d = r.as_dict()
    d.pop("x_dims")
    d.pop("y_dims")
    return d


def write_csv(rows: Sequence[dict[str, object]], path: str) -> None:
    """Write the rows of `analyse` as CSV to `path` (`flexsuite.atomic.replacing`: renamed into place)."""
    with atomic.replacing(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS, extrasaction="ignore")
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) and not math.isnan(v) else
                            ("" if isinstance(v, float) else v)) for k, v in row.items()})


def _first_label(rows: Sequence[dict[str, object]], *prefixes: str) -> str | None:
    return next((str(r["label"]) for r in rows if str(r["label"]).startswith(prefixes)), None)


def markdown_tables(rows: Sequence[dict[str, object]]) -> str:
    """Per robot and target: raw paper-style ASH (labelled: it grows with the dimension), its null and corrected
    value, the k-NN estimate (KSG, or the mixed KSG for the reward) less its null, and the decoder lower bound,
    bits with intervals; under each level the nesting check of each estimate (`annotate_nesting`)."""
    ash = _first_label(rows, "ash")
    index = {(r["robot"], r["level"], r["sensors"], r["target"], r["label"]): r for r in rows}

    def ci(r) -> str:
        return "" if _nan(r["ci_low"]) else f" [{r['ci_low']:.2f}, {r['ci_high']:.2f}]"

    out = []
    for robot in dict.fromkeys(r["robot"] for r in rows):
        for target in TARGETS:
            keys = [k for k in index if k[0] == robot and k[3] == target]
            if not keys:
                continue
            mine = [index[k] for k in keys]
            knn, bound = _first_label(mine, "ksg", "mksg"), _first_label(mine, "bound")
            out.append(f"\n{robot}, I(observations; {target}):\n")
            head = "| level | sensors | dims |"
            if ash:
                head += f" raw {ash} (paper; grows with dims) | {ash} null | {ash} corrected [CI] |"
            if knn:
                head += f" {knn} corrected [CI] |"
            if bound:
                head += f" {bound} lower bound [CI] |"
            out += [head, "|" + "---|" * (head.count("|") - 1)]
            notes = []
            for level in sorted({k[1] for k in keys}):
                for s in dict.fromkeys(k[2] for k in keys if k[1] == level):
                    a, k, b = (index.get((robot, level, s, target, lab)) for lab in (ash, knn, bound))
                    some = a or k or b
                    if some is None:
                        continue
                    line = f"| {level} | {s} | {some['x_dims']}x{some['y_dims']} |"
                    if ash:
                        line += (f" {a['estimate']:.2f} | {a['null_mean']:.2f} | {a['corrected']:.2f}{ci(a)} |"
                                 if a else " | | |")
                    if knn:
                        line += f" {k['corrected']:.2f}{ci(k)} |" if k else " |"
                    if bound:
                        line += f" {b['corrected']:.2f}{ci(b)} |" if b else " |"
                    out.append(line)
                for lab in (ash, knn, bound):
                    r = next((index[k] for k in keys if k[1] == level and k[4] == lab), None)
                    if r is not None and r.get("nesting"):
                        text = f"{r['nesting']}" + (f" ({r['nesting_note']})" if r.get("nesting_note") else "")
                        notes.append(f"- level {level}, {lab}: both >= angles, imu {text}")
            out += ["", *notes]
    return "\n".join(out) + "\n"


def _nan(value: object) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def check_rollouts_files(p: argparse.ArgumentParser, args: argparse.Namespace) -> list[dict]:
    """For ``--rollouts``: the files' headers, each a rollouts file of a known robot, task and level with
    sensors "both", one file per (robot, level), every robot at the same levels; sets ``args.robot`` and
    ``args.levels`` from them. Else ``p.error`` (one line, exit 2)."""
    from flexsuite import suite

    if args.collect_only:
        p.error("argument --rollouts: not allowed with --collect-only (the files are collected already)")
    given = [flag for flag, value in (("--robot", args.robot), ("--levels", args.levels), ("--task", args.task))
             if value is not None]
    if given:
        p.error(f"argument --rollouts: the files give the robots, tasks and levels; drop {' '.join(given)}")
    headers, seen, tasks = [], {}, {}
    for path in args.rollouts:
        try:
            header = rollouts_io.read_header(path)
        except ValueError as error:
            p.error(f"argument --rollouts: {error}")
        meta = header["meta"]
        robot, task, level = meta.get("domain"), meta.get("task"), meta.get("flex")
        if robot not in suite.TASKS_BY_DOMAIN or task not in suite.TASKS_BY_DOMAIN[robot] or level not in VALID_LEVELS:
            p.error(f"argument --rollouts: {path!r} holds {robot}/{task} level {level}; valid robots "
                    f"{', '.join(suite.TASKS_BY_DOMAIN)}, their tasks, levels {VALID_LEVELS[0]}..{VALID_LEVELS[-1]}")
        if meta.get("sensors") != "both":
            p.error(f"argument --rollouts: {path!r} was collected with sensors {meta.get('sensors')!r}; the analysis "
                    "needs sensors 'both' (every sensor set's keys), as --collect-only writes")
        if (robot, level) in seen:
            p.error(f"argument --rollouts: {seen[robot, level]!r} and {path!r} both hold {robot} level {level}")
        if tasks.setdefault(robot, task) != task:
            p.error(f"argument --rollouts: {robot} files hold the tasks {tasks[robot]} and {task}; give one task")
        seen[robot, level] = path
        headers.append(header)
    levels = {robot: sorted(level for r, level in seen if r == robot) for robot in tasks}
    if len({tuple(v) for v in levels.values()}) > 1:
        p.error("argument --rollouts: every robot needs the same levels; the files hold "
                + "; ".join(f"{robot} levels {' '.join(map(str, v))}" for robot, v in levels.items()))
    args.robot, args.levels = list(tasks), next(iter(levels.values()))
    return headers


def check_args(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """The checks between arguments, before any work: ``p.error`` (one line, exit 2) naming the valid choices.
    Fills in the defaults of ``--robot`` and ``--levels`` (or, with ``--rollouts``, takes them from the files)."""
    from flexsuite import suite
    from flexsuite.tasks.base import EPISODE_STEPS

    headers = check_rollouts_files(p, args) if args.rollouts is not None else None
    if headers is None:
        args.robot = args.robot or [next(iter(suite.TASKS_BY_DOMAIN))]
        args.levels = args.levels or list(DEFAULT_LEVELS)
    for robot in args.robot:
        tasks = suite.TASKS_BY_DOMAIN[robot]
        if args.task is not None and args.task not in tasks:
            p.error(f"argument --task: {args.task!r} is not a task of {robot}; valid: {', '.join(tasks)}")
    if args.position is not None:
        try:
            position_key, _ = rollouts.parse_position(args.position)
        except ValueError as error:
            p.error(f"argument --position: {error}")
        for robot in args.robot:
            env = suite.load(robot, args.task or rollouts.default_task(robot))
            env.reset()
            # the task's diagnostics in metres and its end-effector (the ant's "feet_position", 12 columns)
            valid = tuple(dict.fromkeys((*rollouts.position_keys(env), rollouts.end_effector(env)[0])))
            if position_key not in valid:
                p.error(f"argument --position: {args.position!r} is not a position of {robot}; valid: "
                        f"{', '.join(valid)}")
    resampling = ("null", "boot") + (() if args.no_ksg else ("ksg_null", "ksg_boot"))
    resampled = [f"--{name.replace('_', '-')} {getattr(args, name)}" for name in resampling if getattr(args, name)]
    if headers is not None:
        samples, source = min(h["samples"] for h in headers), "--rollouts"
        few = [h for h in headers if h["meta"]["episodes"] < 2]
        if resampled and few and not args.collect_only:
            p.error(f"argument --rollouts: a file holds {few[0]['meta']['episodes']} episode, but "
                    f"{' '.join(resampled)} need at least 2 episodes: give --null 0 --boot 0 --ksg-null 0 --ksg-boot 0")
    else:
        samples, source = args.samples, "--samples"
        if args.samples > MAX_SAMPLES:
            p.error(f"argument --samples: {args.samples} samples would need about "
                    f"{args.samples * PEAK_BYTES_PER_SAMPLE / 1e9:.3g} GB of memory ({PEAK_BYTES_PER_SAMPLE} bytes "
                    f"per sample); the limit is {MAX_SAMPLES}")
        if resampled and args.samples <= EPISODE_STEPS and not args.collect_only:
            p.error(f"argument --samples: {args.samples} samples may be a single episode ({EPISODE_STEPS} steps), "
                    f"but {' '.join(resampled)} need at least 2 episodes: give --samples {EPISODE_STEPS + 1} or "
                    "more, or --null 0 --boot 0 --ksg-null 0 --ksg-boot 0")
        top = level_seed(args, max(args.levels)) + n_envs(args) - 1
        if top > MAX_SEED:
            p.error(f"argument --seed: level {max(args.levels)}'s last simulation would use seed {top} (seed + L * "
                    f"envs + i with --envs {n_envs(args)}), beyond {MAX_SEED}; give --seed "
                    f"{args.seed - (top - MAX_SEED)} or less, or fewer --envs")
        existing = [path for robot in args.robot for level in args.levels
                    if os.path.exists(path := rollouts_path(args.out, robot, level))]
        if args.collect_only and existing:
            p.error(f"argument --out: {existing[0]!r} exists; remove it or choose another --out (rollouts are never "
                    "overwritten)")
    if args.collect_only:
        return
    if samples < max(args.bins):
        p.error(f"argument {source}: {samples} samples are fewer than --bins {max(args.bins)} (ASH needs one "
                "sample per bin)")
    if not args.no_ksg and min(samples, args.ksg_samples) <= args.ksg_k + 1:
        p.error(f"argument --ksg-samples: KSG with --ksg-k {args.ksg_k} needs more than {args.ksg_k + 1} samples; "
                f"got {source} {samples}, --ksg-samples {args.ksg_samples}")
    episodes = min(h["meta"]["episodes"] for h in headers) if headers is not None else -(-samples // EPISODE_STEPS)
    if args.decoder != "none" and episodes < args.decoder_folds:
        p.error(f"argument --decoder-folds: {args.decoder_folds} folds of whole episodes need at least as many "
                f"episodes; {source} gives {episodes}: give fewer folds, more samples or --decoder none")


def main(argv: Sequence[str] | None = None) -> int:
    p = _parser()
    args = p.parse_args(argv)
    check_args(p, args)

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    if args.collect_only:
        for robot, _, level, data in datasets(args, log):
            os.makedirs(args.out, exist_ok=True)  # only once there is something to write
            log(f"wrote {rollouts_io.save_rollouts(data, rollouts_path(args.out, robot, level))}")
        return 0
    rows = analyse(args, log=log)
    os.makedirs(args.out, exist_ok=True)  # only once there is something to write
    stem = os.path.join(args.out, "mi_" + "_".join(r.replace("flex_", "") for r in args.robot))
    write_csv(rows, stem + ".csv")
    log(f"wrote {stem}.csv ({len(rows)} rows)")
    atomic.write_text(stem + ".md", markdown_tables(rows))
    log(f"wrote {stem}.md")
    if not args.no_figure and rows:
        from analysis.figure import plot_fig4

        plot_fig4(rows, stem + ".png")
        log(f"wrote {stem}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
