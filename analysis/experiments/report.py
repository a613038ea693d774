"""`flexsuite-experiment report`: the tables, the figures and a Markdown report that tests the paper's claims.

    write_report(build_sweep("exp1", "ci"), root)          # <folder>/report.md (and the tables, the figures)
    write_reports([build_sweep(e, "ci") for e in ("exp1", "exp2", "exp3")], root)
        # each experiment's <folder>/report.md, then the combined <root>/report-ci.md

A report has, per experiment, what ran and is done (or what is missing: an experiment with no results is a
section saying so, never an error), its figures (`analysis.experiments.figures`, PNG files beside its tables
in the experiment's folder) and its aggregate table; then the paper's claims that its experiments test, each
with our statistic and a verdict (`analysis.experiments.claims`: the rules are stated in the report); then the
information section of exp3 (Fig. 4, `analysis.experiments.information`), and for exp4 its figure and summary
(`analysis.experiments.randomised`).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

from analysis.experiments import claims, figures, layout, tables
from analysis.experiments.claims import Estimate
from analysis.experiments.progress import RUN_TIME_NOTE, run_time_text
from analysis.experiments.registry import KINDS
from analysis.experiments.sweep import Sweep
from flexsuite import atomic

REPORT = "report.md"
PERFORMANCE_PNG, ROBUSTNESS_PNG, HEATMAP_PNG, SENSORS_PNG = ("performance.png", "robustness.png",
                                                           "robustness_matrix.png", "sensors.png")

class Figure(NamedTuple):
    """A figure of an experiment's report: its file (PNG, in the experiment's folder), the function drawing it
    from the aggregate rows (`analysis.experiments.figures`: rows, path -> Figure) and its caption."""

    file: str
    draw: Callable[[list[dict], Path], object]
    caption: str


@dataclasses.dataclass(frozen=True)
class Claim:
    """A claim of the paper an experiment tests: its title, what its statistic is and how its verdict is
    reached (said before its numbers), and `verdict`: Results -> (verdict, Markdown lines of its tables)."""

    title: str
    text: str
    verdict: Callable[[Results], tuple[str, list[str]]]


@dataclasses.dataclass(frozen=True)
class ExperimentReport:
    """What an experiment's report shows beside its status and aggregate table: its figures and the claim it
    tests (`REPORTS`, `register_report`)."""

    figures: tuple[Figure, ...] = ()
    claim: Claim | None = None


def combined_path(root: Path | str, scale: str) -> Path:
    """Where the report of several experiments at `scale` goes: `<root>/report-<scale>.md`."""
    return Path(root) / f"report-{scale}.md"


def _number(value, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _with_ci(row: dict, metric: str) -> str:
    mean, ci = row[f"{metric}_mean"], row[f"{metric}_ci95"]
    return _number(mean) + ("" if ci is None else f" +- {ci:.1f}")


# (column title, metric, shown as: "ci" mean +- CI, "rate" a mean with 2 digits)
_COLUMNS = {
    False: (("best eval return", "best_eval_return", "ci"),
            ("best policy re-evaluated", "final_eval_return", "ci"),
            ("success", "final_success_rate", "rate")),
    True: (("best policy", "best_policy_return", "ci"), ("final policy", "final_policy_return", "ci"),
           ("best success", "best_policy_success_rate", "rate")),
}


def markdown_table(aggregate: list[dict], robustness: bool) -> str:
    """The aggregate rows as a Markdown table: mean +- 95% CI over seeds of the returns, success, references."""
    columns = _COLUMNS[robustness]
    head = ["task", "level", "sensors", "inputs", "eval level", *(c[0] for c in columns), "scripted ref", "seeds"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in aggregate:
        values = [_with_ci(r, m) if how == "ci" else _number(r[f"{m}_mean"], 2) for _, m, how in columns]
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


def results(sweep: Sweep, root: Path) -> Results:
    """Write the sweep's tables and, when it has results, its figures (its `ExperimentReport`'s) into its
    folder; the tables read back with its status."""
    per_run, aggregate = tables.write_tables(sweep, root)
    res = Results(sweep, sweep.folder(root), tables.read_csv(per_run), tables.read_csv(aggregate),
                  layout.status(sweep, root))
    if res.aggregate:
        for png, draw, _ in report_of(sweep.experiment.name).figures:
            draw(res.aggregate, res.folder / png)
        if sweep.experiment.flex_range is not None:  # trained across flexibility: beside the fixed-level policies
            from analysis.experiments import randomised

            png, summary = randomised.write_outputs(res.rows, res.folder)
            res = dataclasses.replace(res, extra=(png.name, *summary))
    return res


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
    return (f"**Missing:** {exp} has no results at scale {scale} (version {res.sweep.version}) under "
            f"`{res.folder}`; run `flexsuite-experiment run {exp} --scale {scale}`.")


def experiment_section(res: Results, base: Path) -> list[str]:
    """An experiment's section: status, figures (in its folder, linked relative to `base`, the folder of the
    report) and the aggregate table; a note of what is missing when it has no results."""
    exp, scale = res.sweep.experiment, res.sweep.scale
    lines = [f"## {exp.name}: {exp.title} (scale {scale.name}, version {res.sweep.version})", "",
             f"Scale: {scale.about}.", "", *_status_lines(res), ""]
    if not res.aggregate:
        return [*lines, _missing(res), ""]
    for png, _, caption in report_of(exp.name).figures:
        link = Path(os.path.relpath(res.folder / png, base)).as_posix()
        lines += [f"![{png}]({link})", "", f"*{caption}.*", ""]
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

RULE = ("Verdicts: **supported** when the 95% t interval over seeds lies wholly on the claimed side of the "
        "threshold, **not supported** when it lies wholly on the other side, **inconclusive at this scale** when "
        "it touches or contains the threshold, with fewer than 2 seeds, or with missing data.")


def _task(task: tuple[str, str]) -> str:
    return "/".join(task)


# What each claim's statistic is and how its verdict is reached, said in the report before its numbers.
LEARNING_TEXT = (
    "The paper: \"DDPG was able to reliably learn efficient policies across all levels of flexibility\" with "
    "joint-angle sensors. Our statistic: at each level the score (the best mean evaluation return over training, "
    "the paper's representative score; a maximum over evaluations, so biased upwards) minus the random policy's "
    "mean return at that level, per seed; its mean and 95% CI. A level supports the claim when the CI is above 0; "
    "a task when every level does (any level below random: not supported). Beside it, without that bias: the "
    "best policy re-evaluated on the run's final evaluation episodes after training (\"re-evaluated\"; 100 at "
    "scales laptop and paper), and its margin over random "
    "as a fraction of the scripted policy's (\"of scripted\": 1 = as good as the scripted policy). A task the "
    "scale trains at level 0 only (rigid) says nothing about flexibility: its row in the trend table says so.")
ROBUSTNESS_TEXT = (
    "The paper: policies from the end of training \"were able to adapt robustly and earn a total reward similar "
    "to the reward received on the task they were trained on\". Returns of reach and stay are negative (costs), so "
    "a raw ratio means nothing: each score is normalised against the random policy, r = (score of the policy "
    "trained at L, evaluated at E - random at E) / (its score at L - random at L) (1: as good off-level as "
    "on-level; 0: no better than random). Per seed, the ratio of those margins summed over the trained levels and "
    "the 8 other evaluation levels (r averaged with each level weighted by its on-level margin, so a level that "
    "barely beats random at its own level cannot blow the ratio up); its mean and 95% CI over seeds. Trained "
    "levels whose on-level score does not beat random are left out (counted). "
    f"Supported when the CI is above {claims.ROBUST_FRACTION} (off-level keeps at least "
    f"{claims.ROBUST_FRACTION:.0%} of the on-level margin), not supported when below it, inconclusive while a "
    "trained level has no results (\"missing\"). The verdict is the final policy's (the paper's); the best "
    "policy's ratio beside it.")
SENSORS_TEXT = (
    "The paper: \"Policy search performs at least as well if not better with joint angles, when compared to "
    "performance with the addition of IMU sensors.\" Our statistic: the paired difference of the score (same task, "
    "level, seed and task inputs) imu - angles and both - angles; its mean and 95% CI. A comparison supports the "
    "claim when the CI is below 0 (angles better), contradicts it when above 0; the claim is supported when some "
    "comparison supports it and none contradicts it (the paper's own Reacher, \"no difference between sensor "
    "choices\", reads as inconclusive under this rule).")
HIDING_TEXT = (
    "What the hiding task inputs change (`task_inputs=\"goal\"`: the base-frame goal / puck instead of the "
    "tip-to-goal vector, which gives the bend away): the same paired differences with goal inputs (verdicts by the "
    "same rule, not part of the claim's), and goal - tip per sensor set (below 0: hiding the bend costs return).")
TREND_TEXT = (
    "The trend: the least-squares slope of the score on the level per seed (return per level), its mean and 95% CI "
    "over seeds (the paper: a small decline for Reacher and Thrower, flat for Reacher Stay and Ant).")
REFERENCE_NOTE = (
    "The random and scripted references are means over {episodes} episodes at each level; their own uncertainty "
    "is not in these intervals, which are over training seeds only.")
NO_DATA = "no data yet (inconclusive)"
DIFFERENCE_HEAD = ("task", "difference", "mean [95% CI] (n pairs)")


def claim_learning(res: Results) -> tuple[str, list[str]]:
    """Claim (i) from exp1's rows: its verdict and its tables."""
    expected = res.sweep.scale.levels_for(res.sweep.experiment.name)
    rows = claims.learning(res.rows, expected)
    slopes = claims.level_slopes(res.rows)
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    per_task = {t: claims.combine_all(r["verdict"] for r in rows if r["task"] == t) for t in tasks}
    body = [[_task(r["task"]), str(r["level"]), r["score"].text(1), _number(r["random"]), _number(r["scripted"]),
             r["margin"].text(1), r["reevaluated"].text(1), _number(r["of_scripted"], 2),
             r["verdict"] if r["margin"].n else NO_DATA] for r in rows]
    trend = [[_task(t), _levels_text(expected.get(t, ())),
              slopes[t].text(2) if t in slopes and slopes[t].n else "no data",
              claims.trend(slopes.get(t, Estimate(None, None, 0))), per_task[t]] for t in tasks]
    return claims.combine_all(per_task.values()), [
        *_table(["task", "level", "score", "random", "scripted", "score - random", "re-evaluated", "of scripted",
                 "verdict"], body),
        "", TREND_TEXT, "", *_table(["task", "levels trained", "slope (per level)", "trend", "task verdict"], trend),
        "", REFERENCE_NOTE.format(episodes=res.sweep.scale.reference_episodes)]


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


def claim_robustness(res: Results) -> tuple[str, list[str]]:
    """Claim (ii) from exp2's rows: its verdict and its table."""
    expected = _trained_levels(res)
    final = claims.robustness_ratios(res.rows, "final", expected)
    best = claims.robustness_ratios(res.rows, "best", expected)
    body = [[_task(t), final[t]["ratio"].text(2), str(len(final[t]["excluded"])),
             ", ".join(map(str, final[t]["missing"])) or "none", best[t]["ratio"].text(2),
             final[t]["verdict"] if final[t]["ratio"].n else NO_DATA] for t in final]
    head = ["task", "final policy: off / on", "left out (level, seed)", "missing levels", "best policy: off / on",
            "verdict"]
    return claims.combine_all(r["verdict"] for r in final.values()), [
        *_table(head, body), "", REFERENCE_NOTE.format(episodes=res.sweep.scale.reference_episodes)]


_SIGN = {"below": "below 0", "above": "above 0", "contains": "CI contains 0", None: claims.INCONCLUSIVE}


def _differences(diffs: dict, label: Callable[[str], str], verdicts: bool) -> list[list[str]]:
    """Table rows of paired differences (task -> name -> Estimate) with data: task, label, the estimate, and its
    verdict for claim (iii) (`verdicts`) or the side of 0 its CI lies on."""
    return [[_task(task), label(name), est.text(1),
             claims.verdict(est, "below") if verdicts else _SIGN[claims.side(est)]]
            for task, by in diffs.items() for name, est in by.items() if est.n]


def claim_sensors(res: Results) -> tuple[str, list[str]]:
    """Claim (iii) from exp3's rows (which carry exp1's angles rows): its verdict and its tables."""
    tip = _differences(claims.sensor_differences(res.rows, "tip"), lambda s: f"{s} - angles", verdicts=True)
    goal = _differences(claims.sensor_differences(res.rows, "goal"), lambda s: f"{s} - angles, goal inputs",
                        verdicts=True)
    goal += _differences(claims.input_differences(res.rows), lambda s: f"goal - tip, {s}", verdicts=False)
    lines = _table([*DIFFERENCE_HEAD, "verdict"], tip) if tip else ["No paired runs with tip inputs yet."]
    lines += ["", HIDING_TEXT, ""]
    lines += _table([*DIFFERENCE_HEAD, "verdict / sign"], goal) if goal else ["No paired runs with goal inputs yet."]
    return claims.combine_any(row[-1] for row in tip), lines


def claims_section(found: dict[str, Results]) -> list[str]:
    """The claims whose experiments are in `found` (name -> Results): a verdict table, then each claim (an
    experiment with no results: what is missing, inconclusive)."""
    outcomes = []
    for exp, claim in ((name, rep.claim) for name, rep in REPORTS.items() if rep.claim is not None):
        if exp in found:
            res = found[exp]
            verdict, body = claim.verdict(res) if res.rows else (claims.INCONCLUSIVE, [_missing(res)])
            outcomes.append((claim.title, exp, verdict, [claim.text, "", *body]))
    if not outcomes:
        return []
    lines = ["## The paper's claims", "", RULE, ""]
    lines += _table(["claim", "experiment", "verdict"], [[title, exp, verdict] for title, exp, verdict, _ in outcomes])
    for title, exp, verdict, body in outcomes:
        lines += ["", f"### {title} ({exp}): {verdict}", "", *body]
    return [*lines, ""]


# Per experiment, its figures and its claim, in the order the claims are reported.
REPORTS: dict[str, ExperimentReport] = {
    "exp1": ExperimentReport(
        (Figure(PERFORMANCE_PNG, figures.plot_performance,
                "Fig. 1 E-H: best mean evaluation return vs flexibility, mean over seeds with one std shaded; the "
                "zero, random and scripted policies in grey"),),
        Claim("(i) DDPG learns at every level of flexibility", LEARNING_TEXT, claim_learning)),
    "exp2": ExperimentReport(
        (Figure(ROBUSTNESS_PNG, figures.plot_robustness_lines,
                "Fig. 2: the final policies; solid, each level's policy at its own level (mean, one std shaded); "
                "dashed, the policy trained at each level at every level (mean over seeds)"),
         Figure(HEATMAP_PNG, figures.plot_robustness,
                "mean return of the policy trained at a level (rows) evaluated at each level (columns)")),
        Claim("(ii) the policies are robust to other levels", ROBUSTNESS_TEXT, claim_robustness)),
    "exp3": ExperimentReport(
        (Figure(SENSORS_PNG, figures.plot_sensors,
                "Fig. 3: best mean evaluation return vs flexibility per sensor set (mean, one std shaded); top row "
                "tip-to-goal task inputs, bottom row the goal inputs that hide the bend"),),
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


def report_text(found: Sequence[Results], root: Path, base: Path, title: str) -> str:
    """The report of `found` (in order), figure links relative to `base`."""
    lines = [f"# {title}", ""]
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
    `<root>/report-<scale>.md` (`combined_path`): every experiment's section and every claim. ValueError when
    the sweeps' scales differ or none is given. The paths written, the combined one last."""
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
        paths.append(_write(found, root, combined_path(root, sweeps[0].scale.name),
                            f"The paper's experiments {names} at scale {sweeps[0].scale.name}"))
    return paths
