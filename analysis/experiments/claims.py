"""The statistics that test the paper's three claims, as pure functions of the per-run table rows
(`analysis.experiments.tables.rows`, or `<experiment>.csv` read back: one dict per run and evaluation level).

    claims.learning(exp1_rows)                 # (i) per task and level: score vs the random and scripted policies
    claims.level_slopes(exp1_rows)             # (i) per task: the least-squares slope of score on level, over seeds
    claims.robustness_ratios(exp2_rows)        # (ii) per task: off-level / on-level score, random-normalised
    claims.sensor_differences(exp3_rows)       # (iii) per task: paired imu - angles and both - angles
    claims.input_differences(exp3_rows)        # goal - tip inputs per sensor set, paired

Every estimate is an `Estimate` over seeds: the mean, the half-width of its t-based 95% interval
(`tables.summarise`) and n. A verdict (`verdict`) is SUPPORTED when the interval lies wholly on the claimed side
of a threshold, NOT_SUPPORTED when it lies wholly on the other side, and INCONCLUSIVE otherwise: the interval
touches or contains the threshold, fewer than 2 seeds, or no data. The claims (the paper's Results section):

* (i) "DDPG was able to reliably learn efficient policies across all levels of flexibility": at each level the
  score (the best mean evaluation return over training, the paper's representative score) minus the random
  policy's mean return at that level is above 0. A task is supported when every level is, not supported when
  any level is below random (`combine_all`). The trend ("a gradual, albeit small, decline" for Reacher and
  Thrower, flat for Reacher Stay and Ant) is the slope of score on level per seed, reported beside it.
* (ii) "policies ... earn a total reward similar to the reward received on the task they were trained on":
  returns of reach and stay are negative (costs), so a raw ratio of returns means nothing. Each score is
  normalised against the random policy at its evaluation level: for the policy trained at level L and seed s,
  r(L, E) = (R(L, E) - random(E)) / (R(L, L) - random(L)) (1 = as good off-level as on-level, 0 = no better
  than random). Per seed the ratio of the sums over trained levels L and evaluation levels E != L,
  sum (R(L, E) - random(E)) / sum (R(L, L) - random(L)): the mean of r(L, E) weighted by L's on-level margin,
  so a level whose policy barely beats random at its own level cannot blow the ratio up (a margin of 2 and an
  off-level margin of 30 would make r = 15 on its own). Levels L whose on-level score does not beat random,
  R(L, L) <= random(L), are left out and counted; over seeds the ratio's mean and CI. Supported when the CI's
  lower end is above `ROBUST_FRACTION`, not supported when its upper end is below it; inconclusive while a
  trained level the scale runs has no results.
* (iii) "Policy search performs at least as well if not better with joint angles": paired differences (same
  task, level, seed, task inputs) imu - angles and both - angles of the score. A comparison supports the claim
  when its CI is wholly below 0 (angles better), contradicts it when wholly above 0 (the added sensors help);
  a task and the claim are supported when some comparison supports and none contradicts (`combine_any`); the
  paper's own Reacher ("no difference between sensor choices") reads as inconclusive under this rule.
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence

from analysis.experiments.tables import summarise

SUPPORTED, NOT_SUPPORTED, INCONCLUSIVE = "supported", "not supported", "inconclusive at this scale"
VERDICTS = (SUPPORTED, NOT_SUPPORTED, INCONCLUSIVE)
ROBUST_FRACTION = 0.9  # (ii): off-level policies keep at least 90% of their on-level margin over random
SCORE = "best_eval_return"
REEVALUATED = "final_eval_return"  # the best policy re-evaluated on the run's final episodes after training
BASE_SENSORS = "angles"

Task = tuple[str, str]


@dataclasses.dataclass(frozen=True)
class Estimate:
    """A mean over seeds with the half-width of its 95% t interval (None for n < 2) and n (0: no data)."""

    mean: float | None
    ci95: float | None
    n: int

    @classmethod
    def of(cls, values: Iterable[float | None]) -> Estimate:
        stats = summarise(values)
        return cls(stats["mean"], stats["ci95"], stats["n"])

    @property
    def low(self) -> float | None:
        return None if self.ci95 is None else self.mean - self.ci95

    @property
    def high(self) -> float | None:
        return None if self.ci95 is None else self.mean + self.ci95

    def text(self, digits: int = 2) -> str:
        """``mean [low, high] (n = N)``, or ``mean (n = 1)``, or ``no data``."""
        if self.n == 0:
            return "no data"
        if self.ci95 is None:
            return f"{self.mean:.{digits}f} (n = {self.n})"
        return f"{self.mean:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}] (n = {self.n})"


def side(estimate: Estimate, threshold: float = 0.0) -> str | None:
    """Where the 95% interval lies against `threshold`: "above" or "below" (wholly, strictly), "contains" (it
    touches or contains it), None for n < 2 (no interval)."""
    if estimate.n < 2 or estimate.ci95 is None:
        return None
    if estimate.low > threshold:
        return "above"
    return "below" if estimate.high < threshold else "contains"


def verdict(estimate: Estimate, direction: str = "above", threshold: float = 0.0) -> str:
    """SUPPORTED when the 95% interval lies strictly on the claimed side (`direction` "above" or "below") of
    `threshold`, NOT_SUPPORTED when strictly on the other side, INCONCLUSIVE when it touches or contains the
    threshold or n < 2."""
    if direction not in ("above", "below"):
        raise ValueError(f"direction must be 'above' or 'below', not {direction!r}")
    where = side(estimate, threshold)
    if where in (None, "contains"):
        return INCONCLUSIVE
    return SUPPORTED if where == direction else NOT_SUPPORTED


def combine_all(verdicts: Iterable[str]) -> str:
    """Every part supported: SUPPORTED; any part not: NOT_SUPPORTED; else (or no parts) INCONCLUSIVE."""
    verdicts = list(verdicts)
    if NOT_SUPPORTED in verdicts:
        return NOT_SUPPORTED
    return SUPPORTED if verdicts and all(v == SUPPORTED for v in verdicts) else INCONCLUSIVE


def combine_any(verdicts: Iterable[str]) -> str:
    """Any part NOT_SUPPORTED: NOT_SUPPORTED; else some part SUPPORTED: SUPPORTED; else INCONCLUSIVE."""
    verdicts = list(verdicts)
    if NOT_SUPPORTED in verdicts:
        return NOT_SUPPORTED
    return SUPPORTED if SUPPORTED in verdicts else INCONCLUSIVE


def slope(xs: Sequence[float], ys: Sequence[float]) -> float:
    """The least-squares slope of `ys` on `xs` (units of y per unit of x); ValueError for fewer than 2
    distinct xs."""
    if len(xs) != len(ys):
        raise ValueError(f"xs and ys differ in length ({len(xs)} and {len(ys)})")
    if len(set(xs)) < 2:
        raise ValueError("a slope needs at least 2 distinct x values")
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sum((x - mx) ** 2 for x in xs)


def _tasks(rows: Iterable[dict], expected: Iterable[Task] = ()) -> list[Task]:
    """The tasks of `expected` (a scale's order), then any other task of the rows, in the rows' order."""
    return list(dict.fromkeys([*expected, *((r["domain"], r["task"]) for r in rows)]))


def _own_level(rows: Iterable[dict]) -> list[dict]:
    """The rows of training runs at their own level (exp1 / exp3 rows; exp2's diagonal)."""
    return [r for r in rows if r["eval_level"] == r["level"]]


# ---- (i) learning at every level ------------------------------------------------------------------------------

def learning(rows: Sequence[dict], expected_levels: Mapping[Task, Sequence[int]] | None = None,
             metric: str = SCORE, sensors: str = BASE_SENSORS, task_inputs: str = "tip") -> list[dict]:
    """Claim (i) per task and level, from `sensors` / `task_inputs` rows: {"task", "level", "score" (Estimate
    of `metric`), "random", "scripted" (the references' mean returns at the level, None if absent), "margin"
    (Estimate of metric - random per seed), "reevaluated" (Estimate of `final_eval_return`, the best
    policy re-evaluated on the run's `Config.final_eval_episodes` after training: the score without the upward
    bias of a maximum over evaluations), "of_scripted" (the re-evaluation's mean margin over random as a
    fraction of scripted - random: 1 = as good as the scripted policy), "verdict" (of the margin above 0)}.
    Tasks and levels are in `expected_levels`' order; its levels with no rows appear with n = 0
    (inconclusive)."""
    mine = [r for r in _own_level(rows) if (r["sensors"], r["task_inputs"]) == (sensors, task_inputs)]
    cells: dict[tuple[Task, int], list[dict]] = defaultdict(list)
    for r in mine:
        cells[(r["domain"], r["task"]), r["level"]].append(r)
    for task, levels in (expected_levels or {}).items():
        for level in levels:
            cells.setdefault((task, level), [])
    order = {task: i for i, task in enumerate(_tasks(mine, expected_levels or ()))}
    out = []
    for (task, level), members in sorted(cells.items(), key=lambda item: (order[item[0][0]], item[0][1])):
        score = Estimate.of(r[metric] for r in members)
        random = Estimate.of(r["ref_random_return"] for r in members).mean
        scripted = Estimate.of(r["ref_scripted_return"] for r in members).mean
        margin = Estimate.of(r[metric] - r["ref_random_return"] for r in members
                             if r[metric] is not None and r["ref_random_return"] is not None)
        reevaluated = Estimate.of(r.get(REEVALUATED) for r in members)
        of_scripted = ((reevaluated.mean - random) / (scripted - random)
                       if None not in (reevaluated.mean, scripted, random) and scripted != random else None)
        out.append({"task": task, "level": level, "score": score, "random": random, "scripted": scripted,
                    "margin": margin, "reevaluated": reevaluated, "of_scripted": of_scripted,
                    "verdict": verdict(margin, "above")})
    return out


def level_slopes(rows: Sequence[dict], metric: str = SCORE, sensors: str = BASE_SENSORS,
                 task_inputs: str = "tip") -> dict[Task, Estimate]:
    """Per task the least-squares slope of `metric` on the training level (return per level) for each seed
    with at least 2 levels, as an Estimate over those seeds (n = 0 where no seed has 2 levels)."""
    mine = [r for r in _own_level(rows) if (r["sensors"], r["task_inputs"]) == (sensors, task_inputs)
            and r[metric] is not None]
    out = {}
    for task in _tasks(mine):
        per_seed: dict[int, list[tuple[int, float]]] = defaultdict(list)
        for r in mine:
            if (r["domain"], r["task"]) == task:
                per_seed[r["seed"]].append((r["level"], r[metric]))
        slopes = [slope(*zip(*pts, strict=True)) for pts in per_seed.values() if len({x for x, _ in pts}) >= 2]
        out[task] = Estimate.of(slopes)
    return out


def trend(estimate: Estimate) -> str:
    """A slope's direction in words: "declines", "rises", "no trend detected" (its CI contains 0), or
    INCONCLUSIVE (n < 2)."""
    return {"below": "declines", "above": "rises", "contains": "no trend detected", None: INCONCLUSIVE}[
        side(estimate)]


# ---- (ii) robustness ------------------------------------------------------------------------------------------

def robustness_ratios(rows: Sequence[dict], policy: str = "final",
                      expected_levels: Mapping[Task, Sequence[int]] | None = None) -> dict[Task, dict]:
    """Claim (ii) per task from exp2 rows (module docstring): {"ratio": Estimate over seeds of the
    random-normalised off-level / on-level score of `policy` ("best" or "final"), per seed the ratio of the
    summed margins over random; "excluded": the (level, seed) pairs left out because their on-level score does
    not beat random; "missing": the trained levels of `expected_levels` with no rows; "verdict" (lower CI end
    above ROBUST_FRACTION; inconclusive while a level is missing)}. Tasks of `expected_levels` with no rows
    appear with n = 0."""
    if policy not in ("best", "final"):
        raise ValueError(f"policy must be 'best' or 'final', not {policy!r}")
    metric = f"{policy}_policy_return"
    expected = expected_levels or {}
    out = {}
    for task in _tasks(rows, expected):
        cells = {(r["level"], r["seed"], r["eval_level"]): r for r in rows
                 if (r["domain"], r["task"]) == task and r[metric] is not None and r["ref_random_return"] is not None}
        off: dict[int, float] = defaultdict(float)  # per seed: the summed off-level margins ...
        on_sum: dict[int, float] = defaultdict(float)  # ... and the on-level margins they are measured against
        excluded = []
        for (level, seed, eval_level), on in sorted(cells.items()):
            if eval_level != level:
                continue
            on_margin = on[metric] - on["ref_random_return"]
            if on_margin <= 0:
                excluded.append((level, seed))
                continue
            margins = [cells[k][metric] - cells[k]["ref_random_return"]
                       for k in cells if k[:2] == (level, seed) and k[2] != level]
            off[seed] += sum(margins)
            on_sum[seed] += on_margin * len(margins)
        ratio = Estimate.of(off[seed] / on_sum[seed] for seed in sorted(on_sum) if on_sum[seed] > 0)
        trained = {level for level, _, _ in cells}
        missing = [level for level in expected.get(task, ()) if level not in trained]
        result = INCONCLUSIVE if missing else verdict(ratio, "above", ROBUST_FRACTION)
        out[task] = {"ratio": ratio, "excluded": excluded, "missing": missing, "verdict": result}
    return out


# ---- (iii) sensor choice, and the hiding inputs ------------------------------------------------------------------

def paired_differences(rows: Sequence[dict], field: str, base: str, other: str, metric: str = SCORE,
                       where: Mapping[str, object] | None = None) -> dict[Task, Estimate]:
    """Per task the Estimate of `metric`(field = other) - `metric`(field = base) over rows paired on every
    other of (domain, task, level, seed, sensors, task_inputs), from rows at their own level matching `where`
    (column -> value). `field` is "sensors" or "task_inputs". ValueError on two rows for one key."""
    if field not in ("sensors", "task_inputs"):
        raise ValueError(f"field must be 'sensors' or 'task_inputs', not {field!r}")
    pair = tuple(k for k in ("domain", "task", "level", "seed", "sensors", "task_inputs") if k != field)
    values: dict[str, dict[tuple, float]] = {base: {}, other: {}}
    for r in _own_level(rows):
        if r[field] not in values or r[metric] is None or any(r[k] != v for k, v in (where or {}).items()):
            continue
        key = tuple(r[k] for k in pair)
        if key in values[r[field]]:
            raise ValueError(f"two rows for {dict(zip(pair, key, strict=True))} with {field}={r[field]}")
        values[r[field]][key] = r[metric]
    out = {}
    for task in _tasks(rows):
        keys = [k for k in values[other] if k[:2] == task and k in values[base]]
        out[task] = Estimate.of(values[other][k] - values[base][k] for k in keys)
    return out


def sensor_differences(rows: Sequence[dict], task_inputs: str = "tip", metric: str = SCORE
                       ) -> dict[Task, dict[str, Estimate]]:
    """Claim (iii): per task, for each sensor set other than angles present, the paired Estimate of its score
    minus the angles score (same task, level, seed, `task_inputs`)."""
    others = [s for s in dict.fromkeys(r["sensors"] for r in rows) if s != BASE_SENSORS]
    by_sensor = {s: paired_differences(rows, "sensors", BASE_SENSORS, s, metric, {"task_inputs": task_inputs})
                 for s in others}
    return {task: {s: by_sensor[s][task] for s in others} for task in _tasks(rows)}


def sensor_verdicts(differences: Mapping[str, Estimate]) -> dict[str, str]:
    """Each comparison's verdict for claim (iii) (other - angles below 0 supports the claim)."""
    return {s: verdict(e, "below") for s, e in differences.items()}


def input_differences(rows: Sequence[dict], metric: str = SCORE) -> dict[Task, dict[str, Estimate]]:
    """Per task and sensor set, the paired Estimate of the score with ``task_inputs="goal"`` minus with
    ``"tip"`` (same task, level, seed, sensors): what hiding the bend from the task inputs costs."""
    sensors = list(dict.fromkeys(r["sensors"] for r in rows))
    by_sensor = {s: paired_differences(rows, "task_inputs", "tip", "goal", metric, {"sensors": s}) for s in sensors}
    return {task: {s: by_sensor[s][task] for s in sensors} for task in _tasks(rows)}
