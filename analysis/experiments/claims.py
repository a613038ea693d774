"""The statistics that test the paper's three claims, as pure functions of the per-run table rows
(`analysis.experiments.tables.rows`, or `<experiment>.csv` read back: one dict per run and evaluation level).

    claims.learning(exp1_rows)                 # (i) per task and level: score vs the random and scripted policies
    claims.level_slopes(exp1_rows)             # (i) per task: the least-squares slope of score on level, over seeds
    claims.robustness_ratios(exp2_rows)        # (ii) per task: off-level / on-level score, random-normalised
    claims.sensor_differences(exp3_rows)       # (iii) per task: paired imu - angles and both - angles
    claims.input_differences(exp3_rows)        # goal - tip inputs per sensor set, paired

and, as tests stated before the data (docs/experiments.md, "Claims and their tests"; their constants in the one
table `TESTS`, the statistics in `analysis.experiments.inference`), each result a `ClaimRecord` whose
`sentence()` says what was tested, n, the correction and the power line:

    claims.learning_tests(exp1_rows, expected_levels, reference_episodes=100)   # (i) per task: levels, trend
    claims.robustness_tests(exp2_rows, "final", expected_levels)               # (ii) per task
    claims.sensor_tests(exp3_rows)                                             # (iii) Holm per task-input family

The first group tests the paper's best-of-training score with t intervals over seeds, as the committed
version-1 report did; the second, which the report uses (`analysis.experiments.report`), the primary score
(`TESTS.score`; tasks version 1's rows, without it, their stand-in `VERSION_1_SCORE`: `primary_tests`), seeds
as blocks, with the references' own uncertainty (paired where the rows say so: `PAIRED_SE`).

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
import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence

from analysis.experiments import inference
from analysis.experiments.tables import summarise

SUPPORTED, NOT_SUPPORTED, INCONCLUSIVE = "supported", "not supported", "inconclusive at this scale"
# The first word of the note of a planned comparison whose runs are not all in (a sweep still running)
INTERIM = "interim"
# The verdict of such a comparison, and of a task or claim that waits on one: not "at this scale", since the
# scale's runs would decide it once in
NOT_ALL_IN = "inconclusive until all runs are in"
VERDICTS = (SUPPORTED, NOT_SUPPORTED, INCONCLUSIVE, NOT_ALL_IN)


@dataclasses.dataclass(frozen=True)
class ClaimTests:
    """The tests of the claims, stated before the data: the one table of their levels, margins and fractions
    (docs/experiments.md, "Claims and their tests", gives the reasoning for each).

    `alpha`: each one-sided test's level (a family's, under Holm). `power`: the power of the power line.
    `score`: the primary score, the selected policy re-evaluated on fresh episodes, the ones its references
    play (`analysis.experiments.work.score`; rows without it, tasks version 1's: `primary_tests`).
    `learn_fraction`: (i) a
    run learns when its score beats random and its margin over random is at least this fraction of the
    level-aware reference's (the scripted policy's) margin. `reliable_share`: (i) a level is learned
    reliably when the share of its runs that learn is shown above this (exact one-sided test).
    `robust_fraction`: (ii) off-level the policies keep at least this fraction of their on-level margin
    over random. `sensor_margin`: (iii) angles are non-inferior when their score is at most this fraction of
    the level-aware reference's margin over random below the other sensor set's."""

    alpha: float = 0.05
    power: float = 0.8
    score: str = "score_return"
    learn_fraction: float = 0.8
    reliable_share: float = 0.5
    robust_fraction: float = 0.9
    sensor_margin: float = 0.2


TESTS = ClaimTests()
# Tasks version 1's results have no primary score on fresh paired episodes (`TESTS.score`); their stand-in is
# the selected policy's re-evaluation on the run's own final episodes (the `final_env` stream of
# `agents.member.seeds`: fresh, but not the episodes the references played).
VERSION_1_SCORE = "final_eval_return"
VERSION_1_NOTE = ("tasks version 1's results: no primary score on fresh episodes paired with the references; the "
                  "selected policy's re-evaluation on the run's own final episodes (`final_eval_return`) stands in")
ROBUST_FRACTION = TESTS.robust_fraction  # (ii): off-level policies keep at least 90% of their on-level margin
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
    """Every part supported: SUPPORTED; any part not: NOT_SUPPORTED; else NOT_ALL_IN where a part waits on
    runs not yet in; else (or no parts) INCONCLUSIVE."""
    verdicts = list(verdicts)
    if NOT_SUPPORTED in verdicts:
        return NOT_SUPPORTED
    if verdicts and all(v == SUPPORTED for v in verdicts):
        return SUPPORTED
    return NOT_ALL_IN if NOT_ALL_IN in verdicts else INCONCLUSIVE


def combine_any(verdicts: Iterable[str]) -> str:
    """Any part NOT_SUPPORTED: NOT_SUPPORTED; else NOT_ALL_IN where a part waits on runs not yet in (it may
    yet contradict); else some part SUPPORTED: SUPPORTED; else INCONCLUSIVE."""
    verdicts = list(verdicts)
    if NOT_SUPPORTED in verdicts:
        return NOT_SUPPORTED
    if NOT_ALL_IN in verdicts:
        return NOT_ALL_IN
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

def _check_policy(policy: str) -> None:
    if policy not in ("best", "final"):
        raise ValueError(f"policy must be 'best' or 'final', not {policy!r}")


def _margins_over_random(rows: Sequence[dict], task: Task, policy: str) -> dict[tuple[int, int, int], float]:
    """exp2's cells of `task`: {(trained level, seed, evaluation level): the `policy` ("best" or "final")
    policy's return there minus the random policy's}, cells without either left out."""
    metric = f"{policy}_policy_return"
    return {(r["level"], r["seed"], r["eval_level"]): r[metric] - r["ref_random_return"] for r in rows
            if (r["domain"], r["task"]) == task and r[metric] is not None and r["ref_random_return"] is not None}


def robustness_ratios(rows: Sequence[dict], policy: str = "final",
                      expected_levels: Mapping[Task, Sequence[int]] | None = None) -> dict[Task, dict]:
    """Claim (ii) per task from exp2 rows (module docstring): {"ratio": Estimate over seeds of the
    random-normalised off-level / on-level score of `policy` ("best" or "final"), per seed the ratio of the
    summed margins over random; "excluded": the (level, seed) pairs left out because their on-level score does
    not beat random; "missing": the trained levels of `expected_levels` with no rows; "verdict" (lower CI end
    above ROBUST_FRACTION; inconclusive while a level is missing)}. Tasks of `expected_levels` with no rows
    appear with n = 0."""
    _check_policy(policy)
    expected = expected_levels or {}
    out = {}
    for task in _tasks(rows, expected):
        cells = _margins_over_random(rows, task, policy)
        off: dict[int, float] = defaultdict(float)  # per seed: the summed off-level margins ...
        on_sum: dict[int, float] = defaultdict(float)  # ... and the on-level margins they are measured against
        excluded = []
        for (level, seed, eval_level), on_margin in sorted(cells.items()):
            if eval_level != level:
                continue
            if on_margin <= 0:
                excluded.append((level, seed))
                continue
            margins = [cells[k] for k in cells if k[:2] == (level, seed) and k[2] != level]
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


# ---- the claims as tests stated before the data ------------------------------------------------------------------
#
# Each function below takes the table rows and returns `ClaimRecord`s: what was tested (the hypothesis, its
# margin or fraction from `TESTS`), n, the correction, the p-value, the verdict and the power line. They test
# the primary score (`TESTS.score`); the functions above test the paper's best-of-training score and stay as
# they are for the version-1 report.

# The reference's standard error per reference column: the standard deviation (ddof 1) of its episodes over
# the square root of their number. A row without it treats the reference as exact, and the record says so.
REFERENCE_SE = {"ref_random_return": "ref_random_return_se", "ref_scripted_return": "ref_scripted_return_se"}
NO_REFERENCE_SE = "the reference's own uncertainty is not in the rows: it is treated as exact"


@dataclasses.dataclass(frozen=True)
class ClaimRecord:
    """One claim's test on one task (and level or comparison): `claim` "(i)", "(ii)" or "(iii)"; `subject`
    what part ("level 4", "imu vs angles, tip inputs"); `hypothesis` the alternative the test would show, with
    its margin; `estimate`, `bound` (the one-sided 1 - alpha confidence bound on the hypothesis' side) and
    `interval` (a two-sided 1 - alpha interval: a count's exact one, a trend's) in `units`; `n` the replicates
    (seeds, or runs for a count); `correction` for multiple tests; `p` and `p_adjusted` (after the
    correction; p where none); `verdict` one of VERDICTS (a trend's: its direction in `trend`'s words);
    `detectable` the power line in `units` (None where it cannot be computed); `notes` anything the reader
    must know (levels missing, collapsed policies, a reference treated as exact)."""

    claim: str
    task: Task
    subject: str
    hypothesis: str
    units: str
    estimate: float | None
    bound: float | None
    n: int
    alpha: float
    correction: str
    p: float | None
    p_adjusted: float | None
    verdict: str
    detectable: float | None
    power_line: str
    interval: tuple[float | None, float | None] | None = None
    notes: tuple[str, ...] = ()
    pairs_in: tuple[int, int] | None = None  # a planned comparison not all in: (pairs in, pairs planned)
    inputs: str | None = None  # a (iii) comparison's task inputs ("tip", "goal"); None for the other claims

    @property
    def corrected(self) -> bool:
        """Whether a correction adjusted its p-value: shown beside p even where the adjustment leaves it equal
        (Holm's last step multiplies by 1), so the reader sees that it was applied."""
        return self.p_adjusted is not None and (self.p_adjusted != self.p or self.correction.startswith("Holm"))

    def sentence(self, digits: int = 2) -> str:
        """The verdict in one sentence that says what was tested, n, the correction and the power line."""
        def number(x: float | None) -> str:
            return "-" if x is None else f"{x:.{digits}f}"

        p = "no test" if self.p is None else f"p = {self.p:.3g}"
        corrected = self.corrected
        if corrected:
            p += f" (adjusted {self.p_adjusted:.3g})"
        spread = ", ".join(part for part in (
            None if self.bound is None else f"one-sided bound {number(self.bound)}"
                                            + (" (uncorrected)" if corrected else ""),
            None if self.interval is None else f"{1 - self.alpha:.0%} interval [{number(self.interval[0])}, "
                                               f"{number(self.interval[1])}]") if part) or "no interval"
        notes = "".join(f" {note[0].upper()}{note[1:]}." for note in self.notes)
        return (f"{self.task[0]}/{self.task[1]}, {self.subject}: {self.verdict}. Tested: {self.hypothesis}; "
                f"n = {self.n}, alpha = {self.alpha}, {self.correction}; estimate {number(self.estimate)} "
                f"{self.units}, {spread}, {p}. Power: {self.power_line}.{notes}")


def interim_text(pairs_in: tuple[int, int]) -> str:
    """What an interim comparison has so far (`ClaimRecord.pairs_in`): "interim: 4 of 16 (level, seed) pairs
    in"."""
    return f"{INTERIM}: {pairs_in[0]} of {pairs_in[1]} (level, seed) pairs in"


def primary_tests(rows: Sequence[dict], tests: ClaimTests = TESTS) -> tuple[ClaimTests, str | None]:
    """The tests to run on `rows` and what the reader must know: `tests` itself where some row has its score
    (`tests.score`), else (tasks version 1's rows, which lack the column or leave it empty) `tests` with
    `VERSION_1_SCORE` and `VERSION_1_NOTE`; the note is None in the first case."""
    if any(r.get(tests.score) is not None for r in rows) or not any(r.get(VERSION_1_SCORE) is not None for r in rows):
        return tests, None
    return dataclasses.replace(tests, score=VERSION_1_SCORE), VERSION_1_NOTE


PAIRED_SE = {"ref_random_return": "score_minus_random_se", "ref_scripted_return": "score_minus_scripted_se"}
PAIRED_NOTE = ("the runs and the reference played the same episodes: the episodes' part of the error, the mean "
               "over seeds of each run's squared paired standard error of score minus reference, is added once "
               "(an upper bound of `inference.paired_margin`'s: it counts the run-by-episode term once more)")


def _episode_se(members: Sequence[dict], column: str, tests: ClaimTests) -> tuple[float | None, str | None]:
    """The episodes' part of the error of (score - reference) at a level, and a note saying which: paired
    (the rows carry each run's paired standard error, `PAIRED_SE`: the root mean square over the runs), else
    the reference's own standard error (scored on other episodes than the runs), else (None, the note that it
    is treated as exact)."""
    paired = [r.get(PAIRED_SE[column]) for r in members if r.get(tests.score) is not None]
    if tests.score == TESTS.score and paired and None not in paired:
        return math.sqrt(sum(v * v for v in paired) / len(paired)), PAIRED_NOTE
    se = _reference_se(members, column)
    return (se, None) if se is not None else (None, NO_REFERENCE_SE)


def _reference_se(members: Sequence[dict], column: str) -> float | None:
    """The reference's standard error at a level from its rows (one value, shared by every row of the level);
    None where the rows do not carry it."""
    values = {r.get(REFERENCE_SE[column]) for r in members}
    return None if None in values or len(values) != 1 else float(next(iter(values)))


def learns(row: Mapping, tests: ClaimTests = TESTS) -> bool | None:
    """(i): does this run learn? Its score beats the random policy at its level and its margin over random is
    at least `tests.learn_fraction` of the scripted policy's (when the scripted policy beats random; else
    beating random is enough). None when the score or the random reference is missing."""
    score, random, scripted = row.get(tests.score), row.get("ref_random_return"), row.get("ref_scripted_return")
    if score is None or random is None:
        return None
    if score <= random:
        return False
    return scripted is None or scripted <= random or score - random >= tests.learn_fraction * (scripted - random)


def _seed_matrix(cells: Mapping[tuple[int, int], float], levels: Sequence[int]) -> tuple[list[int], list[list]]:
    """{(seed, level): value} as (seeds, matrix (seeds, levels), None where no value)."""
    seeds = sorted({seed for seed, _ in cells})
    return seeds, [[cells.get((seed, level)) for level in levels] for seed in seeds]


def learning_tests(rows: Sequence[dict], expected_levels: Mapping[Task, Sequence[int]] | None = None,
                   tests: ClaimTests = TESTS, reference_episodes: int | None = None, sensors: str = BASE_SENSORS,
                   task_inputs: str = "tip") -> dict[Task, dict]:
    """Claim (i), tested, per task: {"levels": a ClaimRecord per level (the count of runs that learn, `learns`,
    with the exact one-sided test that their share is above `tests.reliable_share`: supported when shown
    above, not supported when shown below it, Clopper-Pearson bound; beside it in "margins" the mean margin
    over random at the level, a t interval over seeds with the random reference's own uncertainty when the
    rows carry it, `reference_episodes` its episodes), "margins": {level: inference.Interval}, "mean_margin":
    the margin averaged over levels with seeds as blocks (seeds with every level), "trend": a ClaimRecord of the
    seed-blocked slope of the score on the level (two-sided), "verdict": every level supported (an
    intersection-union test: each level at alpha, no correction), any not supported, else inconclusive}.
    Levels of `expected_levels` with no rows are inconclusive and named. Rows without `tests.score` (tasks
    version 1's) are tested on `VERSION_1_SCORE`, and "notes" says so (`primary_tests`)."""
    mine = [r for r in _own_level(rows) if (r["sensors"], r["task_inputs"]) == (sensors, task_inputs)]
    tests, version_note = primary_tests(mine, tests)
    expected = expected_levels or {}
    out = {}
    for task in _tasks(mine, expected):
        members = [r for r in mine if (r["domain"], r["task"]) == task]
        levels = sorted({*expected.get(task, ()), *(r["level"] for r in members)})
        records, margins, notes = [], {}, {version_note} - {None}
        for level in levels:
            at = [r for r in members if r["level"] == level]
            outcomes = [o for o in (learns(r, tests) for r in at) if o is not None]
            k, n = sum(outcomes), len(outcomes)
            shown = inference.binomial_greater(k, n, tests.reliable_share, tests.alpha, tests.power)
            against = inference.binomial_less(k, n, tests.reliable_share, tests.alpha)
            result = SUPPORTED if shown.reject else NOT_SUPPORTED if against.reject else INCONCLUSIVE
            power = (f"the test needs a true share of at least {shown.detectable + tests.reliable_share:.2f} "
                     f"for power {tests.power} at n = {n}" if shown.detectable is not None else
                     f"no count of {n} runs can show a share above {tests.reliable_share} at alpha {tests.alpha}")
            records.append(ClaimRecord(
                "(i)", task, f"level {level}",
                f"the share of runs whose score beats random by at least {tests.learn_fraction:.0%} of the "
                f"scripted policy's margin is above {tests.reliable_share} (exact binomial, one-sided)",
                "(share)", None if n == 0 else k / n, shown.interval.low, n, tests.alpha,
                "no correction (every level must pass: intersection-union)", shown.p, shown.p, result,
                shown.detectable, power, interval=_exact_interval(k, n, tests.alpha),
                notes=(f"{k} of {n} runs learn",) if n else ("no runs yet",)))
            cells = [(r[tests.score], r["ref_random_return"]) for r in at
                     if r.get(tests.score) is not None and r.get("ref_random_return") is not None]
            se, note = _episode_se(at, "ref_random_return", tests)
            if se is None or reference_episodes is None:
                if cells:
                    notes.add(NO_REFERENCE_SE)
                margins[level] = inference.mean_interval([s - rnd for s, rnd in cells])
            else:
                if cells and note is not None:
                    notes.add(note)
                margins[level] = inference.margin_with_reference(
                    [s for s, _ in cells], cells[0][1] if cells else 0.0, se, reference_episodes)
        margin_cells = {(r["seed"], r["level"]): r[tests.score] - r["ref_random_return"] for r in members
                        if r.get(tests.score) is not None and r.get("ref_random_return") is not None}
        _, matrix = _seed_matrix(margin_cells, levels)
        complete = [row for row in matrix if None not in row]
        score_cells = {(r["seed"], r["level"]): r[tests.score] for r in members if r.get(tests.score) is not None}
        _, scores = _seed_matrix(score_cells, levels)
        trend_record = _trend_record(task, levels, scores, tests)
        missing = [level for level in expected.get(task, ()) if not any(r["level"] == level for r in members)]
        out[task] = {"levels": records, "margins": margins,
                     "mean_margin": inference.blocked_mean(complete) if complete else inference.mean_interval([]),
                     "trend": trend_record, "missing": missing, "notes": tuple(sorted(notes)),
                     "verdict": INCONCLUSIVE if missing else combine_all(r.verdict for r in records)}
    return out


def _exact_interval(k: int, n: int, alpha: float) -> tuple[float | None, float | None]:
    """The two-sided 1 - alpha Clopper-Pearson interval of k of n, reported beside the one-sided test."""
    interval = inference.clopper_pearson(k, n, 1 - alpha)
    return interval.low, interval.high


def _trend_record(task: Task, levels: Sequence[int], scores: list[list], tests: ClaimTests) -> ClaimRecord:
    """(i)'s trend: the seed-blocked slope of the score on the level, its two-sided 1 - alpha interval."""
    slope_ = inference.blocked_slope(levels, scores, 1 - tests.alpha) if len(levels) >= 2 and scores \
        else inference.mean_interval([])
    sd = None if slope_.se is None else slope_.se * math.sqrt(slope_.n)
    detectable = None if sd is None else inference.detectable_shift(slope_.n, sd, tests.alpha, tests.power, "two")
    verdict_ = {"below": "declines", "above": "rises", "contains": "no trend detected", None: INCONCLUSIVE}[
        _side(slope_)]
    return ClaimRecord(
        "(i)", task, "trend over levels", "the score's slope on the level differs from 0 (seeds as blocks: "
        "each seed's least-squares slope, a t interval over seeds)", "return per level", slope_.estimate, None,
        slope_.n, tests.alpha, "no correction (descriptive, not part of the verdict)", None, None, verdict_,
        detectable, "no interval yet" if detectable is None else
        f"a slope of {detectable:.2f} per level would be detected with power {tests.power} at n = {slope_.n}",
        interval=(slope_.low, slope_.high))


def _side(interval: inference.Interval, threshold: float = 0.0) -> str | None:
    """`side` of an `inference.Interval`: "above", "below" (strictly), "contains", None without bounds."""
    if interval.low is None or interval.high is None:
        return None
    return "above" if interval.low > threshold else "below" if interval.high < threshold else "contains"


def _reference_term(rows: Sequence[dict], task: Task, coefficients: Mapping[int, Mapping[int, float]]
                    ) -> float | None:
    """The standard error that the random reference adds to every seed's contrast alike: the reference at
    evaluation level E enters seed s's contrast with coefficient c_s(E) (`coefficients`: seed -> {E: c}),
    so the mean contrast carries sqrt(sum_E (mean_s c_s(E) se_E)^2), se_E the reference's standard error at E
    (`ref_random_return_se`); None where a level's rows do not carry it."""
    if not coefficients:
        return None
    levels = sorted({e for by_level in coefficients.values() for e in by_level})
    total = 0.0
    for level in levels:
        se = _reference_se([r for r in rows if (r["domain"], r["task"]) == task and r["eval_level"] == level],
                           "ref_random_return")
        if se is None:
            return None
        mean = sum(by_level.get(level, 0.0) for by_level in coefficients.values()) / len(coefficients)
        total += (mean * se) ** 2
    return math.sqrt(total)


def robustness_tests(rows: Sequence[dict], policy: str = "final",
                     expected_levels: Mapping[Task, Sequence[int]] | None = None,
                     tests: ClaimTests = TESTS, reference_episodes: int | None = None
                     ) -> dict[Task, ClaimRecord]:
    """Claim (ii), tested, per task from exp2 rows: off-level policies keep at least `tests.robust_fraction`
    of their on-level margin over random, one-sided, seeds as blocks. Per seed: off = the sum over trained
    levels L and evaluation levels E != L of R(L, E) - random(E); on = the sum of R(L, L) - random(L), each
    counted once per E != L (the weighting of `robustness_ratios`); the test is of mean(off - fraction on) > 0
    (`inference.noninferiority_ratio`, Fieller's test of the ratio). Every policy counts, those that do not beat
    random at their own level (collapsed) included; the record counts them. Supported when shown,
    not supported when the opposite one-sided test shows off < fraction on, inconclusive otherwise or while a
    trained level has no rows. The estimate is the ratio of the summed margins. Where the rows carry the random
    reference's standard error at every evaluation level and `reference_episodes` is given, the test adds the
    reference's variance, common to every seed (`_reference_term`, `inference.mean_test_with_reference`); the
    record's bound stays Fieller's, over seeds."""
    _check_policy(policy)
    expected = expected_levels or {}
    out = {}
    for task in _tasks(rows, expected):
        cells = _margins_over_random(rows, task, policy)
        off: dict[int, float] = defaultdict(float)
        on: dict[int, float] = defaultdict(float)
        collapsed, policies = [], 0
        # seed -> {evaluation level: the random reference's coefficient in the seed's contrast off - f on}
        coefficients: dict[int, dict[int, float]] = defaultdict(lambda: defaultdict(float))
        for (level, seed, eval_level), on_margin in sorted(cells.items()):
            if eval_level != level:
                continue
            policies += 1
            if on_margin <= 0:
                collapsed.append((level, seed))
            others = [k for k in cells if k[:2] == (level, seed) and k[2] != level]
            off[seed] += sum(cells[k] for k in others)
            on[seed] += on_margin * len(others)
            for k in others:
                coefficients[seed][k[2]] -= 1.0
            coefficients[seed][level] += tests.robust_fraction * len(others)
        seeds = sorted(on)
        off_, on_ = [off[s] for s in seeds], [on[s] for s in seeds]
        shown, ratio = inference.noninferiority_ratio(off_, on_, tests.robust_fraction, tests.alpha, tests.power)
        term = _reference_term(rows, task, coefficients) if reference_episodes else None
        reference_note = NO_REFERENCE_SE if term is None else (
            "the random reference's own variance at each evaluation level is in the test (common to every seed)")
        if term is not None and len(seeds) >= 2:
            contrasts = [o - tests.robust_fraction * n for o, n in zip(off_, on_, strict=True)]
            shown = inference.mean_test_with_reference(contrasts, 0.0, term, reference_episodes, tests.alpha,
                                                       tests.power)
        bound = inference.fieller_lower_bound(off_, on_, tests.alpha) if len(seeds) >= 2 else None
        p_against = None if shown.p is None else 1.0 - shown.p
        trained = {level for level, _, _ in cells}
        missing = [level for level in expected.get(task, ()) if level not in trained]
        result = (INCONCLUSIVE if missing or shown.p is None else SUPPORTED if shown.reject
                  else NOT_SUPPORTED if p_against < tests.alpha else INCONCLUSIVE)
        mean_on = sum(on.values()) / len(on) if on else 0.0
        detectable = None if shown.detectable is None or mean_on <= 0 else shown.detectable / mean_on
        notes = [f"{len(collapsed)} of {policies} policies do not beat random at their own level (collapsed); "
                 "they are included", *((reference_note,) if seeds else ())]
        if missing:
            notes.append(f"trained levels with no results: {', '.join(map(str, missing))}")
        out[task] = ClaimRecord(
            "(ii)", task, f"{policy} policies off-level",
            f"off-level margin over random >= {tests.robust_fraction} x the on-level margin (one-sided, "
            "Fieller's test of the ratio of summed margins, seeds as blocks)", "(ratio)", ratio, bound,
            len(seeds), tests.alpha, "no correction (every task must pass: intersection-union)",
            shown.p, shown.p, result, detectable,
            "no interval yet" if detectable is None else f"a true ratio of about "
            f"{tests.robust_fraction + detectable:.2f} or more would be shown with power {tests.power} at "
            f"n = {len(seeds)}",
            notes=tuple(notes))
    return out


# A planned comparison of claim (iii): (task, other sensor set, task inputs) -> the (level, seed) pairs the
# sweep runs for it (`analysis.experiments.report.planned_comparisons`)
Planned = Mapping[tuple[Task, str, str], frozenset[tuple[int, int]]]


def sensor_tests(rows: Sequence[dict], families: Sequence[Sequence[str]] = (("tip",), ("goal",)),
                 tests: ClaimTests = TESTS, planned: Planned | None = None) -> list[ClaimRecord]:
    """Claim (iii), tested: for every task, sensor set other than angles and task inputs in the rows, angles
    are non-inferior to it: per (level, seed) the normalised difference (angles - other) / (scripted - random)
    at the level (the level-aware reference's margin over random, from the angles row), per seed its mean over
    levels (seeds as blocks), and the one-sided test of mean > -`tests.sensor_margin`. Holm's correction over
    every comparison of a family: `families` lists the task inputs of each (by default the paper's tip-to-goal
    inputs one family, the goal inputs another); not supported when the opposite test (angles worse by more
    than the margin) survives Holm over the same family. Comparisons whose reference margin is missing or not
    positive are left out of a seed's mean and noted. The records in the families' order, then by task and
    sensor set.

    `planned` (the comparisons the sweep runs, each with its (level, seed) pairs; None: those the rows hold) is
    the family stated before the data: every planned comparison gets a record, and one whose pairs are not all
    in (a sweep still running) is not tested (NOT_ALL_IN, the pairs in counted), and Holm's m is
    the planned family's, each comparison not yet tested entering the step-down with p = 1. Holm's adjusted
    p-values only grow with any input's p, so an interim adjusted p-value is never below the one the complete
    family will give it: an interim "supported" stands when the rest comes in."""
    tests, version_note = primary_tests(_own_level(rows), tests)
    records = [record for family in families for record in _sensor_family(rows, family, tests, planned)]
    if version_note is None:
        return records
    return [dataclasses.replace(r, notes=(*r.notes, version_note)) for r in records]


def _sensor_family(rows: Sequence[dict], task_inputs: Sequence[str], tests: ClaimTests,
                   planned: Planned | None = None) -> list[ClaimRecord]:
    """`sensor_tests`' records of one Holm family: the comparisons with these task inputs (those `planned`
    for them, else those of the rows)."""
    comparisons, skipped = [], defaultdict(int)
    own = _own_level(rows)
    for inputs in task_inputs:
        angles = {(r["domain"], r["task"], r["level"], r["seed"]): r for r in own
                  if (r["sensors"], r["task_inputs"]) == (BASE_SENSORS, inputs) and r.get(tests.score) is not None}
        if planned is None:
            others = list(dict.fromkeys(r["sensors"] for r in own if r["sensors"] != BASE_SENSORS
                                        and r["task_inputs"] == inputs))
            wanted = [(task, other) for task in _tasks(own) for other in others]
        else:
            wanted = [(task, other) for task, other, of_inputs in planned if of_inputs == inputs]
        for task, other in wanted:
            per_seed: dict[int, list[float]] = defaultdict(list)
            pairs = set()
            for r in own:
                key = (r["domain"], r["task"], r["level"], r["seed"])
                if key[:2] != task or (r["sensors"], r["task_inputs"]) != (other, inputs) \
                        or r.get(tests.score) is None or key not in angles:
                    continue
                pairs.add((r["level"], r["seed"]))
                base = angles[key]
                scale = (None if None in (base["ref_scripted_return"], base["ref_random_return"])
                         else base["ref_scripted_return"] - base["ref_random_return"])
                if scale is None or scale <= 0:
                    skipped[task, other, inputs] += 1
                    continue
                per_seed[r["seed"]].append((base[tests.score] - r[tests.score]) / scale)
            expected = None if planned is None else planned[task, other, inputs]
            if expected is not None and not expected <= pairs:
                comparisons.append((task, other, inputs, None, (len(pairs & expected), len(expected))))
            elif per_seed:
                comparisons.append((task, other, inputs, [sum(v) / len(v) for _, v in sorted(per_seed.items())],
                                    None))
    shown = [None if v is None else inference.noninferiority(v, tests.sensor_margin, tests.alpha, tests.power)
             for _, _, _, v, _ in comparisons]
    testable = [i for i, t in enumerate(shown) if t is not None and t.p is not None]
    # the planned family's size: a comparison not yet tested enters the step-down with p = 1
    m = len(comparisons) if planned is not None else len(testable)
    untested = [1.0] * (m - len(testable))
    holm_for = inference.holm([*(shown[i].p for i in testable), *untested], tests.alpha)
    holm_against = inference.holm([*(1.0 - shown[i].p for i in testable), *untested], tests.alpha)
    # the untested comparisons' entries come last: the first len(testable) are the tested ones'
    adjusted = dict(zip(testable, holm_for.adjusted.tolist()[:len(testable)], strict=True))
    rejected = dict(zip(testable, holm_for.reject.tolist()[:len(testable)], strict=True))
    against = dict(zip(testable, holm_against.reject.tolist()[:len(testable)], strict=True))
    correction = f"Holm over the {m} comparisons with {' and '.join(task_inputs)} inputs"
    out = []
    for i, (task, other, inputs, _, pairs_in) in enumerate(comparisons):
        test = shown[i]
        hypothesis = (f"angles - {other} > -{tests.sensor_margin} x the scripted policy's margin over random "
                      "(one-sided non-inferiority, per seed the mean over levels)")
        if test is None:
            out.append(ClaimRecord(
                "(iii)", task, f"angles vs {other}, {inputs} inputs", hypothesis, "(of the reference margin)",
                None, None, 0, tests.alpha, correction, None, None, NOT_ALL_IN, None, "not tested yet",
                notes=(f"{interim_text(pairs_in)}; tested when all are",), pairs_in=pairs_in, inputs=inputs))
            continue
        result = (INCONCLUSIVE if i not in adjusted else SUPPORTED if rejected[i]
                  else NOT_SUPPORTED if against[i] else INCONCLUSIVE)
        # the power line at Holm's first step (alpha / m), the level the most significant comparison meets
        sd = None if test.interval.se is None else test.interval.se * math.sqrt(test.interval.n)
        detectable = None if sd is None or m == 0 else inference.detectable_shift(
            test.interval.n, sd, tests.alpha / m, tests.power)
        notes = (f"{skipped[task, other, inputs]} (level, seed) pairs left out: no positive reference margin",) \
            if skipped[task, other, inputs] else ()
        out.append(ClaimRecord(
            "(iii)", task, f"angles vs {other}, {inputs} inputs", hypothesis, "(of the reference margin)",
            test.interval.estimate, test.interval.low, test.interval.n, tests.alpha, correction, test.p,
            adjusted.get(i),
            result, detectable,
            "no interval yet" if detectable is None else f"angles would be shown non-inferior with power "
            f"{tests.power} (at Holm's first step, alpha / {m}) where the true difference is at least "
            f"{detectable - tests.sensor_margin:+.2f} of the reference margin", notes=notes, inputs=inputs))
    return out
