"""`flexsuite-experiment report`: the tables, the figures and a Markdown report that tests the paper's claims.

    write_report(build_sweep("exp1", "ci"), root)          # <folder>/report.md (and the tables, the figures)
    write_reports([build_sweep(e, "ci") for e in ("exp1", "exp2", "exp3")], root)
        # each experiment's <folder>/report.md, then the combined <root>/report-ci.md

A report has, per experiment, what ran and is done (or what is missing: an experiment with no results is a
section saying so, never an error), its figures (`analysis.experiments.figures`, PNG files beside its tables
in the experiment's folder) and its aggregate table; then the paper's claims that its experiments test, each
one table of the claims' tests stated before the data (`analysis.experiments.claims`: `learning_tests`,
`robustness_tests`, `sensor_tests`; verdict, effect size, interval, n, p, power) and a sentence per test; then the
information section of exp3 (Fig. 4, `analysis.experiments.information`), and for exp4 its figure and summary
(`analysis.experiments.randomised`). Reports at scales whose runs learn nothing (`LEARNS_NOTHING`) say so in
their first line. A folder holding tables and no result files (a published copy, docs/experiments/) is reported
from its tables as they are (`holds_results`); the report is a function of the files it reads, the same bytes
on a rerun.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

from analysis.experiments import claims, figures, layout, tables
from analysis.experiments.claims import Estimate
from analysis.experiments.definitions import SCALES
from analysis.experiments.progress import RUN_TIME_NOTE, run_time_text
from analysis.experiments.registry import KINDS
from analysis.experiments.sweep import Sweep, build_sweep
from flexsuite import atomic
from flexsuite.versions import TASKS_VERSION

REPORT = "report.md"
PERFORMANCE_PNG, ROBUSTNESS_PNG, HEATMAP_PNG, SENSORS_PNG = ("performance.png", "robustness.png",
                                                           "robustness_matrix.png", "sensors.png")
LEARNING_CURVES_PNG = "learning_curves.png"  # an experiment's own runs' in-training evaluations

class Figure(NamedTuple):
    """A figure of an experiment's report: its file (PNG, in the experiment's folder), the function drawing it
    from the aggregate rows (`analysis.experiments.figures`: rows, path -> Figure) and its caption."""

    file: str
    draw: Callable[[list[dict], Path], object]
    caption: str


@dataclasses.dataclass(frozen=True)
class Claim:
    """A claim of the paper an experiment tests: its title, what its statistic is and how its verdict is
    reached (said before its numbers), and `verdict`: Results -> `ClaimOutcome`."""

    title: str
    text: str
    verdict: Callable[[Results], ClaimOutcome]


class ClaimOutcome(NamedTuple):
    """What a claim's test of an experiment's results gives the report: the claim's verdict, the Markdown lines
    of its section (tables, one sentence per test) and its tests' records, which also go into the report's one
    table of every test (`every_test_table`)."""

    verdict: str
    lines: list[str]
    records: list[claims.ClaimRecord]


@dataclasses.dataclass(frozen=True)
class ExperimentReport:
    """What an experiment's report shows beside its status and aggregate table: its figures and the claim it
    tests (`REPORTS`, `register_report`)."""

    figures: tuple[Figure, ...] = ()
    claim: Claim | None = None


def combined_path(root: Path | str, scale: str, tasks_version: int = TASKS_VERSION) -> Path:
    """Where the report of several experiments at `scale` goes: `<root>/report-<scale>.md`, and for tasks
    version 1's results `<root>/report-<scale>-v1.md` (so the two versions' reports never overwrite each
    other in one root, docs/experiments/)."""
    return Path(root) / (f"report-{scale}-v1.md" if tasks_version == 1 else f"report-{scale}.md")


def _number(value, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _with_ci(row: dict, metric: str) -> str:
    mean, ci = row.get(f"{metric}_mean"), row.get(f"{metric}_ci95")  # an older table may lack the column
    return _number(mean) + ("" if ci is None else f" +- {ci:.1f}")


# (column title, metric, shown as: "ci" mean +- CI, "rate" a mean with 2 digits)
_COLUMNS = {
    False: (("primary score", "score_return", "ci"), ("success", "score_success_rate", "rate"),
            ("paper's best eval (biased)", "best_eval_return", "ci"),
            ("final re-evaluation", "final_eval_return", "ci"),
            ("its success", "final_success_rate", "rate")),
    True: (("best policy", "best_policy_return", "ci"), ("final policy", "final_policy_return", "ci"),
           ("best success", "best_policy_success_rate", "rate")),
}


def markdown_table(aggregate: list[dict], robustness: bool) -> str:
    """The aggregate rows as a Markdown table: mean +- 95% CI over seeds of the returns, success, references."""
    columns = _COLUMNS[robustness]
    head = ["task", "level", "sensors", "inputs", "eval level", *(c[0] for c in columns), "scripted ref", "seeds"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in aggregate:
        values = [_with_ci(r, m) if how == "ci" else _number(r.get(f"{m}_mean"), 2) for _, m, how in columns]
        level = r["level"] if r["level"] is not None else r.get("flex_range")  # exp4: the range it drew from
        cells = [f"{r['domain']}/{r['task']}", str(level), r["sensors"], r["task_inputs"], str(r["eval_level"]),
                 *values, _number(r["ref_scripted_return_mean"]), str(r["best_eval_return_n"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _table(head: Sequence[str], body: Sequence[Sequence[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head), *("| " + " | ".join(r) + " |" for r in body)]


@dataclasses.dataclass(frozen=True)
class Results:
    """One experiment's results: its per-run rows and aggregate rows (the tables, written and read back), its
    folder and its status (`layout.status`)."""

    sweep: Sweep
    folder: Path
    rows: list[dict]
    aggregate: list[dict]
    state: dict
    extra: tuple[str, ...] = ()  # exp4: its figure's file name and summary lines (`randomised.write_outputs`)
    published: bool = False  # the tables were read as they lie (`holds_results`), not made from result files
    curves: bool = False  # `LEARNING_CURVES_PNG` drawn from its own runs' eval rows (`write_learning_curves`)


RESULT_FOLDERS = ("runs", "references", "scores", "robustness", "information")


def holds_results(folder: Path) -> bool:
    """Whether a results folder holds result files (any of `RESULT_FOLDERS`), or only tables: a published
    copy such as docs/experiments/, whose tables (when they have rows) are read as they are, never rewritten
    (`results`)."""
    return any((Path(folder) / name).is_dir() for name in RESULT_FOLDERS)


def results(sweep: Sweep, root: Path) -> Results:
    """Write the sweep's tables and, when it has results, its figures (its `ExperimentReport`'s) into its
    folder; the tables read back with its status. A folder with tables and no result files (a published copy:
    `holds_results`) has its tables read as they are: older ones may lack columns (tasks version 1's lack the
    primary score and the standard errors, `tables.NEW_COLUMNS`), which read as empty."""
    folder = sweep.folder(root)
    per_run, aggregate = folder / f"{sweep.experiment.name}.csv", folder / f"{sweep.experiment.name}_aggregate.csv"
    published = (not holds_results(folder) and per_run.is_file() and aggregate.is_file()
                 and bool(tables.read_csv(per_run)))  # an empty table (a report before any result) is made anew
    if not published:
        per_run, aggregate = tables.write_tables(sweep, root)
    res = Results(sweep, folder, tables.read_csv(per_run), tables.read_csv(aggregate), layout.status(sweep, root),
                  published=published)
    if res.aggregate:
        for png, draw, _ in report_of(sweep.experiment.name).figures:
            draw(res.aggregate, res.folder / png)
        if sweep.experiment.flex_range is not None:  # trained across flexibility: beside the fixed-level policies
            from analysis.experiments import randomised

            png, summary = randomised.write_outputs(res.rows, res.folder)
            res = dataclasses.replace(res, extra=(png.name, *summary))
    if not published:
        res = dataclasses.replace(res, curves=write_learning_curves(sweep, root))
    return res


def write_learning_curves(sweep: Sweep, root: Path) -> bool:
    """Draw `LEARNING_CURVES_PNG` in the sweep's folder from the eval rows of its own training runs there
    (`analysis.experiments.curves`: median and interquartile band over seeds per task, variant and level), with
    the random and scripted references of its reference results at each run's level; False where no run of its
    own has evaluated yet (nothing drawn)."""
    from analysis.experiments import curves
    from analysis.experiments import results as result_files

    own = {run.name for run in sweep.runs if run.experiment == sweep.experiment.name}
    try:
        found = [m for m in curves.members([sweep.folder(root) / "runs"])
                 if m.evals and m.path.split("/", 1)[-1] in own]
    except FileNotFoundError:  # no runs folder, or no run in it with its metrics yet
        return False
    if not found:
        return False
    references = {}
    for key in curves.group(found):
        domain, task, level = key[:3]
        scores = result_files.read_if_sound(layout.reference_path(sweep.folder(root), (domain, task, level)),
                                            "reference") if level is not None else None
        references[key] = curves.chosen_references(key, scores["scores"]) if scores else {}
    curves.plot_curves(found, references, sweep.folder(root) / LEARNING_CURVES_PNG)
    return True


def _ownership(res: Results, kind: str, total: int) -> str:
    """Which of a kind's `total` jobs are the experiment's own and which a required experiment's."""
    own = res.state["own"][kind]
    if own["total"] == total:
        return ""
    if not own["total"]:
        return " (all the required experiments')"
    return (f" ({res.sweep.experiment.name}'s own: {own['done']} of {own['total']}; the others are the required "
            "experiments')")


def _status_lines(res: Results) -> list[str]:
    lines = []
    for kind, counts in res.state["counts"].items():
        if sum(counts.values()):
            total = sum(counts.values())
            lines.append(f"- {kind}: {counts['done']} of {total} done, {counts['failed']} failed"
                         f"{_ownership(res, kind, total)}"
                         + (f"; run times ({RUN_TIME_NOTE}):" if kind == "train" and res.state["run_times"] else ""))
            if kind == "train":
                lines += [f"  - {task}: {run_time_text(times)}" for task, times in res.state["run_times"].items()]
    return lines + [f"- failed: {key}: {error}" for key, error in res.state["failed"]]


def _missing(res: Results) -> str:
    exp, scale = res.sweep.experiment.name, res.sweep.scale.name
    if res.sweep.runs_nothing:
        return f"**Nothing to run:** {exp} {nothing_to_run(res.sweep)}."
    return (f"**Missing:** {exp} has no results at scale {scale} (version {res.sweep.version}) under "
            f"`{res.folder}`; run `flexsuite-experiment run {exp} --scale {scale}`.")


def _unrun_verdict(res: Results) -> str:
    """The verdict of a claim whose experiment has no results: waiting on its runs (NOT_ALL_IN), or, at a
    scale that leaves the experiment out, INCONCLUSIVE (nothing at this scale can test it)."""
    return claims.INCONCLUSIVE if res.sweep.runs_nothing else claims.NOT_ALL_IN


def nothing_to_run(sweep: Sweep) -> str:
    """Why `sweep`'s experiment has nothing of its own at its scale, and the scales where it has."""
    elsewhere = [name for name in SCALES if not build_sweep(sweep.experiment.name, name).runs_nothing]
    return (f"has no runs at scale {sweep.scale.name}: the scale leaves it out (docs/experiments.md says why); "
            f"it runs at {', '.join(elsewhere)}")


VERSION_1_LINE = (
    "Tasks version 1 (the first design of the tasks, on which flexibility did not matter to control: "
    "docs/tasks.md): its runs have no primary score on fresh episodes paired with the references; the claims "
    "are tested on the best policy's re-evaluation on each run's own final episodes, with the references "
    "treated as exact, and every verdict says so.")


def _tasks_version_line(scale) -> str:
    """Which tasks version the results are of (version 1's: labelled, what its results lack and the
    evaluation sizes they were measured with, `Scale.sized`)."""
    if scale.tasks_version != 1:
        return f"Tasks version {scale.tasks_version}."
    return (f"{VERSION_1_LINE} Its evaluation sizes: {scale.robustness_episodes} episodes per policy and level "
            f"for robustness, {scale.reference_episodes} for the references.")


def experiment_section(res: Results, base: Path) -> list[str]:
    """An experiment's section: status, figures (in its folder, linked relative to `base`, the folder of the
    report) and the aggregate table; a note of what is missing when it has no results."""
    exp, scale = res.sweep.experiment, res.sweep.scale
    status = ([f"- read from the tables in `{res.folder.name}/` as they are ({len(res.rows)} rows of "
               f"`{exp.name}.csv`): the result files they were made from are not in this folder"]
              if res.published else _status_lines(res))
    lines = [f"## {exp.name}: {exp.title} (scale {scale.name}, version {res.sweep.version})", "",
             f"Scale: {scale.about}.", "", _tasks_version_line(scale), "", *status, ""]
    if not res.aggregate:
        return [*lines, _missing(res), ""]
    for png, _, caption in report_of(exp.name).figures:
        link = Path(os.path.relpath(res.folder / png, base)).as_posix()
        lines += [f"![{png}]({link})", "", f"*{caption}.*", ""]
    if res.curves:
        link = Path(os.path.relpath(res.folder / LEARNING_CURVES_PNG, base)).as_posix()
        lines += [f"![{LEARNING_CURVES_PNG}]({link})", "", "*Learning curves: each task, variant and level's "
                  "in-training evaluations (the return of the noise-free policy), median over seeds with the "
                  "interquartile band, against training steps; the random and scripted references at that level "
                  f"in grey ({res.sweep.scale.reference_episodes} episodes each).*", ""]
    if res.extra:
        png, *summary = res.extra
        link = Path(os.path.relpath(res.folder / png, base)).as_posix()
        lines += [f"![{png}]({link})", "", "*The final policy trained across flexibility levels "
                  f"{exp.flex_range[0]}-{exp.flex_range[1]} beside the fixed-level final policies, at every evaluation "
                  "level.*",
                  "", *summary, ""]
    lines += ["Mean over seeds +- the half-width of the 95% t interval; returns are undiscounted episode returns; "
              "the scripted reference is flexsuite.measure.baselines' PD / open-loop throw / trot.", "",
              markdown_table(res.aggregate, exp.robustness), ""]
    return lines


# ---- the claims ------------------------------------------------------------------------------------------------

RULE = ("Verdicts come from the tests stated before the data (`analysis.experiments.claims`, docs/experiments.md, "
        "\"Claims and their tests\"; their constants in `claims.TESTS`): each is a one-sided test at alpha = "
        f"{claims.TESTS.alpha}; **supported** when the test shows the claim, **not supported** when the opposite "
        "test shows it false, **inconclusive until all runs are in** while the runs a test needs are not all in "
        "(a sweep still running, or not started), **inconclusive at this scale** otherwise (an interval touching "
        "its threshold, too few seeds). The score is the primary one: each run's chosen policy (its best in-training "
        "evaluation, the paper's rule) re-evaluated on fresh episodes, the ones its references play (paired); "
        "the paper's best-of-evaluation score, a maximum over evaluations and so biased upwards, is shown "
        "beside it and tested by nothing. Each claim has one table (verdict, effect size, interval, n, p, "
        f"power: the smallest true effect each test detects with power {claims.TESTS.power}) and one sentence "
        "per test saying what was tested, the margin, n and the correction.")


def _task(task: tuple[str, str]) -> str:
    return "/".join(task)


# What each claim's test is, said in the report before its numbers.
LEARNING_TEXT = (
    "The paper: \"DDPG was able to reliably learn efficient policies across all levels of flexibility\" with "
    f"joint-angle sensors. Tested per task and level: a run learns when its primary score beats the random "
    f"policy by at least {claims.TESTS.learn_fraction:.0%} of the scripted policy's margin over random; the "
    f"share of runs that learn is shown above {claims.TESTS.reliable_share} by the exact one-sided binomial "
    "test (its exact 95% interval beside it). A task is supported when every level is (an intersection-union "
    "test: no correction), not supported when some level is shown below. Beside it: the mean margin of the "
    "primary score over random with a t interval over seeds that carries the reference's own uncertainty, the "
    "paper's score's margin (biased), and the trend, the seed-blocked slope of the primary score on the level "
    "(two-sided, descriptive). A task the scale trains at level 0 only (rigid) says nothing about flexibility.")
ROBUSTNESS_TEXT = (
    "The paper: policies from the end of training \"were able to adapt robustly and earn a total reward similar "
    "to the reward received on the task they were trained on\". Returns of reach and stay are costs, so each "
    "return is taken as its margin over the random policy at its evaluation level. Tested per task, seeds as "
    "blocks: per seed off = the summed off-level margins, on = the on-level margins counted once per other "
    f"level; off >= {claims.TESTS.robust_fraction} x on, one-sided (Fieller's test of the ratio; the bound is "
    "Fieller's), the random reference's own variance added where the rows carry it. Collapsed policies (not "
    "beating random at their own level) stay in and are counted. The verdict is the final policies' (the "
    "paper's); the best policies' test beside it.")
SENSORS_TEXT = (
    "The paper: \"Policy search performs at least as well if not better with joint angles, when compared to "
    "performance with the addition of IMU sensors.\" Tested per task and other sensor set (imu and both, the "
    "paper's; imu_orientation, ours, where the sweep ran it: the IMU with the tip's orientation, so that a lost "
    "heading cannot decide the comparison): per (level, seed) "
    "(angles - other) / (scripted - random at the level), per seed its mean over levels; angles are "
    f"non-inferior when its mean is shown above -{claims.TESTS.sensor_margin} (one-sided t test), Holm's "
    "correction over every comparison of a family (the paper's tip-to-goal inputs one family, the goal inputs "
    "another). The claim's verdict is the tip-to-goal family's: every task supported (every comparison shown), "
    "not supported when some comparison is shown worse by more than the margin after Holm.")
HIDING_TEXT = (
    "What the hiding task inputs change (`task_inputs=\"goal\"`: the base-frame goal / puck instead of the "
    "tip-to-goal vector, which gives the bend away): goal - tip of the primary score per sensor set, paired on "
    "task, level and seed, mean and 95% t interval over the pairs (descriptive: below 0, hiding the bend costs "
    "return).")
NO_DATA = "no data yet (inconclusive)"
RECORD_HEAD = ("task", "test", "verdict", "effect size", "95% interval / one-sided bound", "n", "p", "power")


def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _interval_text(record: claims.ClaimRecord, digits: int = 2) -> str:
    """A record's two-sided interval where it has one, else its one-sided bound as [bound, inf)."""
    if record.interval is not None and None not in record.interval:
        return f"[{_fmt(record.interval[0], digits)}, {_fmt(record.interval[1], digits)}]"
    return "-" if record.bound is None else f"[{_fmt(record.bound, digits)}, inf)"


def _p_text(record: claims.ClaimRecord) -> str:
    if record.p is None:
        return "-"
    return f"{record.p:.3g}" + (f" (Holm {record.p_adjusted:.3g})" if record.corrected else "")


def _record_cells(record: claims.ClaimRecord, digits: int = 2) -> list[str]:
    """A record's row of `RECORD_HEAD`."""
    # a planned comparison not all in: "interim: 4 of 16 (level, seed) pairs in: inconclusive until all runs are in"
    verdict = (record.verdict if record.n else f"{claims.interim_text(record.pairs_in)}: {record.verdict}"
               if record.pairs_in is not None else NO_DATA)
    effect = "-" if record.estimate is None else f"{record.estimate:.{digits}f} {record.units}"
    return [_task(record.task), record.subject, verdict, effect, _interval_text(record, digits), str(record.n),
            _p_text(record), record.power_line]


def _sentences(records: Sequence[claims.ClaimRecord]) -> list[str]:
    return [f"- {r.sentence()}" for r in records]


def _notes(notes: Sequence[str | None]) -> list[str]:
    """Notes said once under a claim's table (the primary score's stand-in, the references' treatment)."""
    kept = list(dict.fromkeys(n for n in notes if n))
    return ["", *(f"Note: {n[0].upper()}{n[1:]}." for n in kept)] if kept else []


def claim_learning(res: Results) -> ClaimOutcome:
    """Claim (i) from exp1's rows (`claims.learning_tests`): its verdict and its table."""
    expected = res.sweep.scale.levels_for(res.sweep.experiment.name)
    tested = claims.learning_tests(res.rows, expected, reference_episodes=res.sweep.scale.reference_episodes)
    paper = {(r["task"], r["level"]): r["margin"] for r in claims.learning(res.rows, expected)}
    body, records, notes = [], [], []
    for task, result in tested.items():
        for record in result["levels"]:
            level = int(record.subject.split()[-1])
            body.append([*_record_cells(record), result["margins"][level].text(1),
                         paper.get((task, level), Estimate(None, None, 0)).text(1)])
            records.append(record)
        trend = result["trend"]
        body.append([*_record_cells(trend), f"levels: {_levels_text(expected.get(task, ()))}", "-"])
        records.append(trend)
        notes += result["notes"]
    verdicts = {task: result["verdict"] for task, result in tested.items()}
    head = [*RECORD_HEAD, "primary score - random [95% CI]", "paper's best eval - random (biased)"]
    lines = _table(head, body) if body else ["No runs yet."]
    lines += ["", *_table(["task", "task verdict"], [[_task(t), v] for t, v in verdicts.items()]), "",
              *_sentences(records), *_notes(notes)]
    return ClaimOutcome(claims.combine_all(verdicts.values()), lines, records)


def _levels_text(levels: Sequence[int]) -> str:
    """A task's trained levels: "0-8", "0, 4, 8", or "0 only (rigid: flexibility not tested)"."""
    levels = sorted(levels)
    if not levels:
        return "-"
    if levels == [0]:
        return "0 only (rigid: flexibility not tested)"
    if levels == list(range(levels[0], levels[-1] + 1)) and len(levels) > 2:
        return f"{levels[0]}-{levels[-1]}"
    return ", ".join(map(str, levels))


def _trained_levels(res: Results):
    """The tasks and levels of the runs an experiment evaluates: its required experiment's (exp2 evaluates
    exp1's runs), else its own."""
    exp = res.sweep.experiment
    return res.sweep.scale.levels_for(exp.requires[0] if exp.requires else exp.name)


def claim_robustness(res: Results) -> ClaimOutcome:
    """Claim (ii) from exp2's rows (`claims.robustness_tests`, the final policies; the best ones beside):
    its verdict and its table."""
    expected = _trained_levels(res)
    episodes = res.sweep.scale.reference_episodes
    final = claims.robustness_tests(res.rows, "final", expected, reference_episodes=episodes)
    best = claims.robustness_tests(res.rows, "best", expected, reference_episodes=episodes)
    records = [r for task in final for r in (final[task], best[task])]
    lines = _table(RECORD_HEAD, [_record_cells(r) for r in records]) if records else ["No evaluations yet."]
    return ClaimOutcome(claims.combine_all(r.verdict for r in final.values()), [*lines, "", *_sentences(records)],
                        records)


NOT_RUN = "not run at this scale"
_SIGN = {"below": "below 0", "above": "above 0", "contains": "CI contains 0", None: claims.INCONCLUSIVE}


def planned_comparisons(sweep: Sweep) -> claims.Planned:
    """Claim (iii)'s comparisons as the sweep plans them, before any result: per (task, other sensor set, task
    inputs) of the experiment's own runs that are not angles, the (level, seed) pairs it runs that have an
    angles run with the same task inputs beside them (exp1's, for the tip inputs). In the runs' order."""
    cfgs = [run.cfg for run in sweep.runs]
    angles = {(c.domain, c.task, c.task_inputs, c.flex, c.seed) for c in cfgs if c.sensors == claims.BASE_SENSORS}
    planned: dict = {}
    for run in sweep.runs:
        c = run.cfg
        if run.experiment == sweep.experiment.name and c.sensors != claims.BASE_SENSORS \
                and (c.domain, c.task, c.task_inputs, c.flex, c.seed) in angles:
            planned.setdefault(((c.domain, c.task), c.sensors, c.task_inputs), set()).add((c.flex, c.seed))
    return {key: frozenset(pairs) for key, pairs in planned.items()}


def unplanned_tasks(sweep: Sweep, planned: claims.Planned | None = None) -> list[tuple[tuple[str, str], list[str]]]:
    """The tasks `sweep` trains with which it plans no sensor comparison (`planned`, its `planned_comparisons`,
    computed here when not given), each with the scales whose version of the sweep plans one: at `laptop`, the
    ant (left to `paper`)."""
    planned = {key[0] for key in (planned_comparisons(sweep) if planned is None else planned)}
    tasks = [task for task in dict.fromkeys((run.cfg.domain, run.cfg.task) for run in sweep.runs)
             if task not in planned]
    if not tasks:
        return []
    elsewhere = {name: {key[0] for key in planned_comparisons(build_sweep(sweep.experiment.name, name))}
                 for name in SCALES if name != sweep.scale.name}
    return [(task, [name for name, there in elsewhere.items() if task in there]) for task in tasks]


def claim_sensors(res: Results) -> ClaimOutcome:
    """Claim (iii) from exp3's rows (which carry exp1's angles rows; `claims.sensor_tests`) against the
    comparisons its sweep plans (`planned_comparisons`; tables read as published: those they hold): its
    verdict (the tip-to-goal family's) and its tables, which name the tasks the sweep trains but compares no
    sensor sets on (`unplanned_tasks`): the claim is not tested there."""
    planned = None if res.published else planned_comparisons(res.sweep)
    records = claims.sensor_tests(res.rows, planned=planned)
    def by_task(inputs: str) -> dict:
        family = [r for r in records if r.inputs == inputs]
        return {r.task: claims.combine_all(x.verdict for x in family if x.task == r.task) for r in family}

    tip, goal_only = by_task("tip"), by_task("goal")
    lines = _table(RECORD_HEAD, [_record_cells(r) for r in records]) if records else [
        "No paired runs yet."]
    unplanned = [] if planned is None else unplanned_tasks(res.sweep, planned)
    if tip:  # the claim's verdict is the tip-to-goal family's (the paper's inputs); the goal inputs' beside it
        lines += ["", *_table(["task", "task verdict (tip-to-goal inputs)", "task verdict (goal inputs)"],
                              [[_task(t), v, goal_only.get(t, NOT_RUN)] for t, v in tip.items()]
                              + [[_task(t), NOT_RUN, NOT_RUN] for t, _ in unplanned])]
    for task, scales in unplanned:
        lines += ["", f"**Not tested at scale {res.sweep.scale.name}:** {_task(task)}'s sensor sets are not compared "
                  "here, so claim (iii)'s verdict does not cover it; "
                  + (f"scale{'s' * (len(scales) > 1)} {' and '.join(scales)} compare{'s' * (len(scales) == 1)} them"
                     if scales else "no scale compares them")
                  + " (docs/experiments.md, the compute plan, says why)."]
    lines += ["", *_sentences(records)]
    tests, _ = claims.primary_tests(res.rows)
    goal = [[_task(task), f"goal - tip, {name}", est.text(1), _SIGN[claims.side(est)]]
            for task, by in claims.input_differences(res.rows, tests.score).items() for name, est in by.items()
            if est.n]
    lines += ["", HIDING_TEXT, ""]
    lines += _table(["task", "difference", "mean [95% CI] (n pairs)", "sign"], goal) if goal else [
        "No paired runs with goal inputs yet."]
    return ClaimOutcome(claims.combine_all(tip.values()), lines, records)


EVERY_TEST_TITLE = "Every test in one table"
EVERY_TEST_HEAD = ("claim", *RECORD_HEAD)


def every_test_table(records: Sequence[claims.ClaimRecord]) -> list[str]:
    """One Markdown table of every claim's tests (`EVERY_TEST_HEAD`: the claim, then `RECORD_HEAD`), in the
    claims' order; the lines of the section titled `EVERY_TEST_TITLE`, which docs/experiments.md copies."""
    return _table(EVERY_TEST_HEAD, [[r.claim, *_record_cells(r)] for r in records])


def claims_section(found: dict[str, Results]) -> list[str]:
    """The claims whose experiments are in `found` (name -> Results): a verdict table and one table of every
    test (`every_test_table`), then each claim (an experiment with no results: what is missing,
    and `_unrun_verdict`)."""
    outcomes = []
    for exp, claim in ((name, rep.claim) for name, rep in REPORTS.items() if rep.claim is not None):
        if exp in found:
            res = found[exp]
            outcome = claim.verdict(res) if res.rows else ClaimOutcome(_unrun_verdict(res), [_missing(res)], [])
            outcomes.append((claim.title, exp, outcome.verdict, [claim.text, "", *outcome.lines], outcome.records))
    if not outcomes:
        return []
    lines = ["## The paper's claims", "", RULE, ""]
    lines += _table(["claim", "experiment", "verdict"],
                    [[title, exp, verdict] for title, exp, verdict, _, _ in outcomes])
    records = [r for *_, tested in outcomes for r in tested]
    if records:
        lines += ["", f"### {EVERY_TEST_TITLE}", "", *every_test_table(records)]
    for title, exp, verdict, body, _ in outcomes:
        lines += ["", f"### {title} ({exp}): {verdict}", "", *body]
    return [*lines, ""]


# Per experiment, its figures and its claim, in the order the claims are reported.
REPORTS: dict[str, ExperimentReport] = {
    "exp1": ExperimentReport(
        (Figure(PERFORMANCE_PNG, figures.plot_performance,
                "Fig. 1 E-H: the primary score (the policy chosen in training, on fresh episodes; where runs have "
                "none, the best mean evaluation return, biased up) vs flexibility, mean over seeds with one std "
                "shaded; the zero, random and scripted policies in grey"),),
        Claim("(i) DDPG learns at every level of flexibility", LEARNING_TEXT, claim_learning)),
    "exp2": ExperimentReport(
        (Figure(ROBUSTNESS_PNG, figures.plot_robustness_lines,
                "Fig. 2: small multiples, one panel per task and trained level: that level's final policy at "
                "every level (mean over seeds, one std), a diamond at its own level; each level's own policy in "
                "orange; the random and scripted references in grey"),
         Figure(HEATMAP_PNG, figures.plot_robustness,
                "mean return of the policy trained at a level (rows) evaluated at each level (columns)")),
        Claim("(ii) the policies are robust to other levels", ROBUSTNESS_TEXT, claim_robustness)),
    "exp3": ExperimentReport(
        (Figure(SENSORS_PNG, figures.plot_sensors,
                "Fig. 3: the primary score (where runs have none, the best mean evaluation return, biased up) vs "
                "flexibility per sensor set (mean, one std shaded); top row tip-to-goal task inputs, bottom row "
                "the goal inputs that hide the bend"),),
        Claim("(iii) angles alone do at least as well as with IMUs", SENSORS_TEXT, claim_sensors)),
}


def register_report(experiment: str, report: ExperimentReport) -> ExperimentReport:
    """Give `experiment` (a name of `analysis.experiments.definitions.EXPERIMENTS`) its figures and claim in
    the reports; `report`."""
    REPORTS[experiment] = report
    return report


def report_of(experiment: str) -> ExperimentReport:
    """The figures and claim of `experiment`'s report (none for an experiment without one, e.g. exp4, whose
    figure `analysis.experiments.randomised` draws)."""
    return REPORTS.get(experiment, ExperimentReport())


def kind_sections(sweep: Sweep, root: Path) -> list[str]:
    """What the sweep's kinds of job add to its report (`analysis.experiments.registry.JobKind.section`: exp3's
    "Information (Fig. 4)"), in the registry's order."""
    return [line for kind in KINDS.values() if kind.section is not None for line in kind.section(sweep, root)]


# Scales whose runs are too short to learn: their reports say so in their first line and link the committed
# laptop report (`LAPTOP_REPORT`), the results that learn.
LEARNS_NOTHING = ("ci", "smoke")
LAPTOP_REPORT = Path(__file__).resolve().parents[2] / "docs" / "experiments" / "report-laptop.md"


def first_line(scale: str, base: Path) -> list[str]:
    """The line a report of a scale that learns nothing opens with (none for the others), linking the
    committed laptop report relative to `base` (the report's folder)."""
    if scale not in LEARNS_NOTHING:
        return []
    link = Path(os.path.relpath(LAPTOP_REPORT, base)).as_posix()
    return [f"**The runs at scale {scale} learn nothing** (they are too short: they test the machinery, not the "
            f"paper's claims, so every verdict below is about these numbers only); the results that learn are the "
            f"committed laptop report, [docs/experiments/report-laptop.md]({link}) (tasks version 2; version 1's "
            f"is report-laptop-v1.md beside it).", ""]


def report_text(found: Sequence[Results], root: Path, base: Path, title: str) -> str:
    """The report of `found` (in order), figure links relative to `base`."""
    scales = list(dict.fromkeys(res.sweep.scale.name for res in found))
    lines = [*(first_line(scales[0], base) if len(scales) == 1 else []), f"# {title}", ""]
    for res in found:
        lines += experiment_section(res, base)
    lines += claims_section({res.sweep.experiment.name: res for res in found})
    for res in found:
        lines += kind_sections(res.sweep, root)
    return "\n".join(lines).rstrip("\n") + "\n"


def _title(sweep: Sweep) -> str:
    return f"{sweep.experiment.name}: {sweep.experiment.title} (scale {sweep.scale.name}, version {sweep.version})"


def _write(found: Sequence[Results], root: Path, path: Path, title: str) -> Path:
    atomic.write_text(path, report_text(found, root, path.parent, title))
    return path


def write_report(sweep: Sweep, root: Path) -> Path:
    """Write the tables, the figures and `<folder>/report.md` of one experiment; report.md's path."""
    res = results(sweep, Path(root))
    return _write([res], Path(root), res.folder / REPORT, _title(sweep))


def write_reports(sweeps: Sequence[Sweep], root: Path) -> list[Path]:
    """Each sweep's `<folder>/report.md` (as `write_report`), then for more than one sweep the combined report
    `<root>/report-<scale>.md` (`combined_path`; `-v1` for tasks version 1): every experiment's section and
    every claim. ValueError when the sweeps' scales differ or none is given. The paths written, the combined
    one last."""
    if not sweeps:
        raise ValueError("no experiment to report")
    scales = {s.scale.name for s in sweeps}
    if len(scales) > 1:
        raise ValueError(f"one report covers one scale, not {', '.join(sorted(scales))}")
    root = Path(root)
    found = [results(s, root) for s in sweeps]
    paths = [_write([res], root, res.folder / REPORT, _title(res.sweep)) for res in found]
    if len(found) > 1:
        names = ", ".join(s.experiment.name for s in sweeps)
        paths.append(_write(found, root, combined_path(root, sweeps[0].scale.name, sweeps[0].scale.tasks_version),
                            f"The paper's experiments {names} at scale {sweeps[0].scale.name}"))
    return paths
