"""The results tables of a sweep: one CSV row per run and evaluation level, and the aggregate over seeds.

    paths = write_tables(build_sweep("exp1", "smoke"), Path("logs"))   # <folder>/exp1.csv, exp1_aggregate.csv

`<experiment>.csv`: one row per (experiment, domain, task, level, sensors, task_inputs, seed, eval_level),
`KEY` then `METRICS`. exp1 and exp3 rows have ``eval_level`` = the training level and the training run's
numbers (`summary.json`: the best mean evaluation return over training, the best policy's final re-evaluation
return and success rate); exp2 adds a row per evaluation level with the best and the final policy's mean
return and success rate there (`analysis.experiments.work.robustness`); exp3's table sets exp1's rows
(``angles``, ``tip``) beside its own; exp4's rows, of runs trained across flexibility, name their
``flex_range`` and carry the fixed-level policies beside them (`PAIRED`). Every row has the reference scores
of its task at ``eval_level``
(`flexsuite.measure.baselines`: the zero, random and scripted policies' mean returns, the scripted one named in
``ref_scripted_policy``). A value that does not exist (success for the ant, a result not yet computed) is
an empty cell; rows of unfinished runs are left out, and so are those of damaged result files
(`analysis.experiments.results`; `flexsuite-experiment status`, `tables` and `report` name them).

`<experiment>_aggregate.csv`: per `KEY` without the seed, for each metric its mean, standard deviation
(ddof 1), the half-width of the t-based 95% confidence interval of the mean (t(0.975, n - 1) s / sqrt(n)) and
n, the number of seeds with a value; std and CI are empty for n < 2.

The primary score (tasks version 2 on): ``score_return`` and ``score_success_rate``, the run's chosen policy
(its best in-training evaluation) at its level on the scale's ``score_episodes`` fresh episodes, the episodes
its references play (`analysis.experiments.work.score`); `ERRORS`, in the per-run table only, are standard
errors over episodes: the score's, each reference's, and the paired ones of the score minus the random and the
scripted reference. ``best_eval_return`` stays beside it: the paper's score, a maximum over evaluations and so
biased upwards. A table of tasks version 1's results has none of `NEW_COLUMNS` (or leaves them empty).
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path

from analysis.experiments import layout, results
from analysis.experiments.sweep import RunSpec, Sweep
from flexsuite import atomic

KEY = ("experiment", "domain", "task", "level", "sensors", "task_inputs", "seed", "eval_level")
METRICS = ("best_eval_return", "final_eval_return", "final_success_rate", "best_policy_return",
           "best_policy_success_rate", "final_policy_return", "final_policy_success_rate", "ref_zero_return",
           "ref_random_return", "ref_scripted_return", "score_return", "score_success_rate")
# Standard errors over episodes (ddof 1 over sqrt(episodes)), in the per-run table only: the primary score's,
# each reference's, and the paired ones of the primary score minus a reference on the same episodes.
ERRORS = ("score_return_se", "ref_zero_return_se", "ref_random_return_se", "ref_scripted_return_se",
          "score_minus_random_se", "score_minus_scripted_se")
COLUMNS = (*KEY, *METRICS, "ref_scripted_policy", *ERRORS)
# The primary score (`work.score`) and the paired references exist from tasks version 2 on; a table of version
# 1's results (the committed laptop ones) has none of these columns, or leaves them empty.
NEW_COLUMNS = ("score_return", "score_success_rate", *ERRORS)
STATS = ("mean", "std", "ci95", "n")
GROUP = tuple(k for k in KEY if k != "seed")
# An experiment whose runs train across flexibility (`Experiment.flex_range`, exp4): its rows name the range
# ("1to8"; `level` is empty) and set beside each of its cells, for the same task, seed and evaluation level,
# the fixed-level policies of the robustness experiment it requires (exp2): the one trained at the evaluation
# level (`on_level_*`, empty where no run trained there) and the mean over all trained levels (`fixed_mean_*`).
RANGE_KEY = (*KEY[:4], "flex_range", *KEY[4:])
PAIRED = ("on_level_best_policy_return", "on_level_final_policy_return", "fixed_mean_best_policy_return",
          "fixed_mean_final_policy_return")


def _references(sweep: Sweep, root: Path, domain: str, task: str, level: int) -> tuple[dict, dict]:
    """The reference columns of a cell and (paired references only: tasks version 2 on) each reference
    column's per-episode returns, episode k from seed ``seed + k``."""
    result = results.read_if_sound(layout.reference_path(sweep.folder(root), (domain, task, level)), "reference")
    if result is None:  # not scored yet, or damaged (`layout.damaged` names it)
        return {}, {}
    scores = result["scores"]
    scripted = [name for name in scores if name not in ("zero", "random")]
    names = {"ref_zero_return": "zero", "ref_random_return": "random", **(
        {"ref_scripted_return": scripted[0]} if scripted else {})}
    out = {column: scores[name]["return"] for column, name in names.items()}
    if scripted:
        out["ref_scripted_policy"] = scripted[0]
    if not result.get("paired"):  # version 1: one stream of episodes, no per-episode returns kept
        return out, {}
    out.update({f"{column}_se": scores[name].get("return_se") for column, name in names.items()})
    return out, {column: scores[name]["returns"] for column, name in names.items()}


def paired_se(scores: list[float], reference: list[float]) -> float | None:
    """The standard error of mean(score - reference) over the episodes both played (the first
    min(len) episodes: episode k from seed ``seed + k`` in both): the standard deviation (ddof 1) of the
    per-episode differences over sqrt(episodes); None for fewer than 2."""
    n = min(len(scores), len(reference))
    if n < 2:
        return None
    d = [a - b for a, b in zip(scores[:n], reference[:n], strict=True)]
    mean = sum(d) / n
    return math.sqrt(sum((x - mean) ** 2 for x in d) / (n - 1) / n)


def _score(sweep: Sweep, root: Path, run: RunSpec, episodes: dict) -> dict:
    """The primary score columns of a run (`work.score`), with the paired standard errors of the score minus
    the random and scripted references on the same episodes (`episodes`: `_references`' per-episode
    returns); {} where the run has no score."""
    path = layout.score_path(sweep.folder(root, run.experiment), run)
    result = results.read_if_sound(path, "score") if sweep.scores else None
    if result is None:
        return {}
    out = {"score_return": result["return"], "score_return_se": result["return_se"],
           "score_success_rate": result["success_rate"]}
    for name in ("random", "scripted"):
        reference = episodes.get(f"ref_{name}_return")
        out[f"score_minus_{name}_se"] = None if reference is None else paired_se(result["returns"], reference)
    return out


def _run_key(run: RunSpec, eval_level: int) -> dict:
    cfg = run.cfg
    key = {"experiment": run.experiment, "domain": cfg.domain, "task": cfg.task, "level": cfg.flex,
           "sensors": cfg.sensors, "task_inputs": cfg.task_inputs, "seed": cfg.seed, "eval_level": eval_level}
    if cfg.flex_range is not None:
        key["flex_range"] = cfg.flex_label()
    return key


def key_columns(sweep: Sweep) -> tuple[str, ...]:
    """The key columns of the sweep's table: `KEY`, with ``flex_range`` for an experiment that has one."""
    return KEY if sweep.experiment.flex_range is None else RANGE_KEY


def metric_columns(sweep: Sweep) -> tuple[str, ...]:
    """The metrics of the sweep's table: `METRICS`, and `PAIRED` for an experiment with a ``flex_range``."""
    return METRICS if sweep.experiment.flex_range is None else (*METRICS, *PAIRED)


def fixed_level_rows(sweep: Sweep, root: Path) -> list[dict]:
    """The rows of the robustness experiments `sweep` requires (exp4: exp2's), from their own folders."""
    from analysis.experiments.definitions import get_experiment
    from analysis.experiments.sweep import build_sweep

    return [row for name in sweep.experiment.requires if get_experiment(name).robustness
            for row in rows(build_sweep(name, sweep.scale.name), root)]


def paired(row: dict, fixed: list[dict]) -> dict:
    """`PAIRED` of one row of a run trained across flexibility: the fixed-level rows (`fixed_level_rows`) of
    its task, sensors, task inputs, seed and evaluation level, trained at that level (``on_level_*``) and
    their mean over every trained level (``fixed_mean_*``); None where there are none."""
    same = [f for f in fixed if all(f[k] == row[k] for k in ("domain", "task", "sensors", "task_inputs", "seed",
                                                                   "eval_level"))]
    out = {}
    for policy in ("best", "final"):
        metric = f"{policy}_policy_return"
        on = [f[metric] for f in same if f["level"] == row["eval_level"] and f[metric] is not None]
        values = [f[metric] for f in same if f[metric] is not None]
        out[f"on_level_{metric}"] = on[0] if on else None
        out[f"fixed_mean_{metric}"] = sum(values) / len(values) if values else None
    return out


def rows(sweep: Sweep, root: Path) -> list[dict]:
    """The sweep's table rows (module docstring), in the sweep's run order, then by evaluation level."""
    root = Path(root)
    out = []
    fixed = fixed_level_rows(sweep, root) if sweep.experiment.flex_range is not None else None
    for run in (sweep.evaluations or sweep.runs):
        summary = results.read_if_sound(sweep.run_dir(root, run) / "summary.json", "summary")
        if summary is None:  # not finished, or damaged (`layout.damaged` names it)
            continue
        trained = {"best_eval_return": summary["best_eval_return"], "final_eval_return": summary["final_eval_return"],
                   "final_success_rate": summary["final_success_rate"]}
        if not sweep.experiment.robustness:
            cfg = run.cfg
            references, episodes = _references(sweep, root, cfg.domain, cfg.task, cfg.flex)
            out.append({**_run_key(run, cfg.flex), **trained, **references,
                        **_score(sweep, root, run, episodes)})
            continue
        result = results.read_if_sound(layout.robustness_path(sweep.folder(root), run), "robustness")
        if result is None:
            continue
        for best, final in zip(result["best"], result["final"], strict=True):
            level = best["flex"]
            row = {**_run_key(run, level), **trained,
                   "best_policy_return": best["return"], "best_policy_success_rate": best["success_rate"],
                   "final_policy_return": final["return"], "final_policy_success_rate": final["success_rate"],
                   **_references(sweep, root, run.cfg.domain, run.cfg.task, level)[0]}
            out.append(row if fixed is None else {**row, **paired(row, fixed)})
    return out


def _t975(dof: int) -> float:
    from scipy import stats

    return float(stats.t.ppf(0.975, dof))


def summarise(values) -> dict:
    """{"mean", "std", "ci95", "n"} of `values` (numbers; None left out): the mean, the standard deviation
    (ddof 1), the half-width of the t-based 95% interval of the mean (t(0.975, n - 1) std / sqrt(n)) and n;
    mean None for n = 0, std and ci95 None for n < 2. The one place the tables' and claims' intervals come
    from."""
    values = [float(v) for v in values if v is not None]
    n = len(values)
    mean = sum(values) / n if n else None
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)) if n >= 2 else None
    ci = _t975(n - 1) * std / math.sqrt(n) if n >= 2 else None
    return {"mean": mean, "std": std, "ci95": ci, "n": n}


def aggregate(table: list[dict], key: tuple[str, ...] = KEY, metrics: tuple[str, ...] = METRICS) -> list[dict]:
    """Per group of `key` but the seed (GROUP by default), each metric's mean, std, ci95 and n (module
    docstring)."""
    group = tuple(k for k in key if k != "seed")
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in table:
        groups[tuple(row.get(k) for k in group)].append(row)
    out = []
    for values_key, members in groups.items():
        row = dict(zip(group, values_key, strict=True))
        for metric in metrics:
            stats = summarise(m.get(metric) for m in members)
            row.update({f"{metric}_{name}": value for name, value in stats.items()})
        out.append(row)
    return out


def aggregate_columns(key: tuple[str, ...] = KEY, metrics: tuple[str, ...] = METRICS) -> tuple[str, ...]:
    return (*(k for k in key if k != "seed"), *(f"{m}_{s}" for m in metrics for s in STATS))


def write_csv(path: Path, columns: tuple[str, ...], table: list[dict]) -> None:
    """Write `table` (dicts) to `path` with `columns`; None is an empty cell. Written to a new temporary file,
    then renamed over the old table (`flexsuite.atomic.replacing`: a table is derived from the results, so it is
    replaced, never merged, and never written through a link)."""
    with atomic.replacing(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="raise")
        writer.writeheader()
        for row in table:
            writer.writerow({c: "" if row.get(c) is None else row[c] for c in columns})


def read_csv(path: Path) -> list[dict]:
    """A table written by `write_csv`: numbers as float (integers of KEY as int), empty cells as None."""
    out = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            out.append({k: _parse(k, v) for k, v in row.items()})
    return out


def _parse(column: str, text: str):
    if text == "":
        return None
    if column in ("level", "seed", "eval_level") or column.endswith("_n"):
        return int(text)
    try:
        return float(text)
    except ValueError:
        return text


def write_tables(sweep: Sweep, root: Path) -> tuple[Path, Path]:
    """Write `<experiment>.csv` and `<experiment>_aggregate.csv` into the sweep's folder; their paths."""
    folder = sweep.folder(root)
    folder.mkdir(parents=True, exist_ok=True)
    table = rows(sweep, root)
    per_run, summary = folder / f"{sweep.experiment.name}.csv", folder / f"{sweep.experiment.name}_aggregate.csv"
    key, metrics = key_columns(sweep), metric_columns(sweep)
    write_csv(per_run, (*key, *metrics, "ref_scripted_policy", *ERRORS), table)
    write_csv(summary, aggregate_columns(key, metrics), aggregate(table, key, metrics))
    return per_run, summary
