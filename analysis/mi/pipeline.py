"""The information analysis of an `analysis.mi.spec.MISpec`: rollouts, then every estimate, as table rows.

    rows = analyse(MISpec(robots=("flex_reacher",), levels=(0, 8), samples=20_000))

For each robot and flexibility level it rolls out a random policy (or reads the spec's rollouts files) once,
with sensors "both" (sensors do not change the physics, so each sensor set's observation is the subset of keys
its own environment declares), and measures, per sensor set, I(observations; end-effector position) and
I(observations; reward) in bits: infotheory's ASH estimator with a whole-episode shuffle null, the
null-corrected estimate and an episode-block interval; KSG on every m-th step (`thin`); the cross-validated
decoder lower bound (`analysis.mi.decoder`), which ranks the sensor sets. Every estimate carries the nesting
check ``both >= angles, imu`` (`analysis.mi.consistency`: where it fails beyond the intervals the estimate is
biased there and ranks nothing). Columns that are constant (to 1e-9 of their magnitude, e.g. the height of a
planar arm's tip) or declared constant by their entity are dropped and listed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from analysis import rollouts, rollouts_io
from analysis.mi.api import mutual_information
from analysis.mi.consistency import nesting_status
from analysis.mi.spec import MI_SENSOR_SETS, MISpec, Plan, plan

Log = Callable[[str], None]


def _quiet(message: str) -> None:
    """The default log: nothing."""


def thin(step: np.ndarray, max_samples: int) -> np.ndarray:
    """Indices of every m-th step of every episode, m the smallest stride leaving at most max_samples.

    KSG assumes independent samples: in a dense rollout a sample's nearest neighbours are its own neighbours
    in time, in X and in Y alike, and the estimate measures the smoothness of trajectories, not information.
    Thinning in time, across all episodes, makes the neighbours come from other episodes.
    """
    stride = max(1, math.ceil(step.shape[0] / max_samples))
    return np.flatnonzero(step % stride == 0)


def collect(spec: MISpec, robot: str, task: str, level: int) -> rollouts.Rollouts:
    """The rollouts of one (robot, level), sensors "both", with the spec's seeds and simulations
    (`analysis.rollouts.collect_random_policy`)."""
    return rollouts.collect_random_policy(robot, task, level, "both", max_samples=spec.samples,
                                          seed=spec.level_seed(level), n_envs=spec.n_envs(), threads=spec.threads,
                                          progress=spec.progress)


def datasets(checked: Plan, log: Log = _quiet) -> Iterator[tuple[str, str, int, rollouts.Rollouts]]:
    """(robot, task, level, Rollouts) for each robot and level of `checked`: read from its rollouts files,
    else collected."""
    spec = checked.spec
    if spec.rollouts:
        for path in spec.rollouts:
            data = rollouts_io.load_rollouts(path)
            meta = data.meta
            log(f"{path}: {meta['domain']}/{meta['task']} flex={meta['flex']}, {len(data)} samples, "
                f"{meta['episodes']} episodes")
            yield meta["domain"], meta["task"], meta["flex"], data
        return
    for robot in checked.robots:
        task = spec.task or rollouts.default_task(robot)
        for level in checked.levels:
            t0 = time.perf_counter()
            data = collect(spec, robot, task, level)
            log(f"{robot}/{task} flex={level}: {len(data)} samples, {data.meta['episodes']} episodes "
                f"({data.meta['n_envs']} simulations) in {time.perf_counter() - t0:.0f} s")
            yield robot, task, level, data


def analyse(spec: MISpec, log: Log = _quiet) -> list[dict[str, object]]:
    """The information analysis of `spec` (checked first: `analysis.mi.spec.plan`, `SpecError` naming the
    setting and its valid choices): its table rows, one per robot, level, sensor set, target and estimate
    label (`analysis.mi.csv_table.FIELDS`); `log` gets a line per dataset and per sensor set and target."""
    return run(plan(spec), log)


def run(checked: Plan, log: Log = _quiet) -> list[dict[str, object]]:
    """The rows of a checked spec (`analyse` checks it first)."""
    spec = checked.spec
    rows: list[dict[str, object]] = []
    for robot, task, level, data in datasets(checked, log):
        first = len(rows)
        for target_rows in _dataset_rows(spec, robot, task, level, data, log):
            rows.extend(target_rows)
        annotate_nesting(rows[first:])
    return rows


def _targets(spec: MISpec, robot: str, data: rollouts.Rollouts) -> dict[str, tuple[np.ndarray, str, list[str]]]:
    """target -> (its samples (n, d), its name, its dropped constant columns)."""
    position = spec.position or rollouts.mi_position(robot, data.meta["end_effector"])
    position_key, columns = rollouts.parse_position(position)
    if position_key not in data.positions:
        raise ValueError(f"{robot} has no diagnostic {position_key!r}; it has {sorted(data.positions)}.")
    width = data.positions[position_key].shape[1]
    if columns.stop is not None and columns.stop > width:
        raise ValueError(f"position {position!r}: {position_key} has {width} columns.")
    names = [f"{position_key}[{i}]" for i in range(width)][columns]
    pos, _, pos_dropped = rollouts.drop_constant_columns(data.positions[position_key][:, columns], names)
    return {"end_effector": (pos, position, pos_dropped), "reward": (data.reward[:, None], "reward", [])}


def _dataset_rows(spec: MISpec, robot: str, task: str, level: int, data: rollouts.Rollouts, log: Log):
    """The rows of one dataset, per sensor set and target (a list each)."""
    keys = {s: rollouts.observation_keys(robot, task, level, s) for s in MI_SENSOR_SETS}
    # task inputs are the keys every sensor set has; obs "sensors" leaves them out
    always = set.intersection(*map(set, keys.values())) if spec.obs == "sensors" else set()
    targets = _targets(spec, robot, data)
    for s in spec.sensors:
        obs_keys = [k for k in keys[s] if k not in always]
        missing = [k for k in obs_keys if k not in data.observations]
        if missing:
            raise ValueError(f"sensor set {s!r} has keys {missing} that sensors='both' does not record.")
        x, _, dropped = data.informative_matrix(obs_keys)
        for target, (y, y_name, y_dropped) in targets.items():
            base = dict(robot=robot, task=task, level=level, sensors=s, target=target, y=y_name,
                        x_dims=x.shape[1], y_dims=y.shape[1], dropped="; ".join(dropped + y_dropped))
            if y.shape[1] == 0 or np.ptp(y) == 0:
                log(f"  {s} / {target}: {y_name} is constant, skipped")
                continue
            done = [{**base, **row} for row in estimates(spec, x, y, data.step, data.episode, target)]
            log(f"  {s:>6} / {target:<12} {x.shape[1]:>2}-D x {y.shape[1]:>2}-D  " + "  ".join(
                f"{d['label']} {d['estimate']:.3f} (corr {d['corrected']:.3f})" for d in done))
            yield done


def estimates(spec: MISpec, x: np.ndarray, y: np.ndarray, step: np.ndarray, episode: np.ndarray,
              target: str) -> list[dict[str, object]]:
    """The spec's estimates of I(x; y) in bits, x (n, dx) and y (n, dy) samples with their step within the
    episode and episode label (n,): one row each (its fields, its ``label`` and ``seconds``)."""
    out = []
    if "ash" in spec.estimators:
        for bins in spec.bins:
            for nreps in spec.nreps:
                t1 = time.perf_counter()
                r = mutual_information(x, y, estimator="ash", bins=bins, nreps=nreps, episodes=episode,
                                       n_null=spec.null, n_boot=spec.boot, seed=spec.seed, warn=False)
                out.append({**_row(r), "label": spec.ash_label(bins, nreps), "seconds": time.perf_counter() - t1})
    if "ksg" in spec.estimators:
        t1 = time.perf_counter()
        idx = thin(step, spec.ksg_samples)
        r = mutual_information(x[idx], y[idx], estimator=spec.knn_estimator(target), k=spec.ksg_k,
                               episodes=episode[idx], n_null=spec.ksg_null, n_boot=spec.ksg_boot, seed=spec.seed,
                               warn=False)
        out.append({**_row(r), "label": spec.knn_label(target), "seconds": time.perf_counter() - t1})
    if "decoder" in spec.estimators:
        from analysis.mi.decoder import decoder_bound

        t1 = time.perf_counter()
        idx = thin(step, spec.decoder_samples)
        b = decoder_bound(x[idx], y[idx], episodes=episode[idx], decoder=spec.decoder, folds=spec.decoder_folds,
                          n_boot=spec.decoder_boot, seed=spec.seed,
                          **({"steps": spec.decoder_steps} if spec.decoder == "mlp" else {}))
        out.append({**bound_row(b), "label": spec.bound_label(), "seconds": time.perf_counter() - t1})
    return out


def _row(r) -> dict[str, object]:
    d = r.as_dict()
    d.pop("x_dims")
    d.pop("y_dims")
    return d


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
        status, note = nesting_status(values, lower_bound=str(label).startswith("bound"))
        for r in by_set.values():
            r["nesting"], r["nesting_note"] = status, note
