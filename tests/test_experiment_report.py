"""The experiments' report: the claims' statistics on hand-made rows with answers computed by hand, the
verdict rule at its edges, the figures' layouts, and the report of exp1, exp2 and exp3 at scale ``ci`` end to
end (swept once for the module, in this process, from the session's exp1 sweep on its embedded Ray)."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from analysis.experiments import claims, cli, figures, progress, report, tables
from analysis.experiments.claims import INCONCLUSIVE, NOT_SUPPORTED, SUPPORTED, Estimate
from analysis.experiments.definitions import ALL_LEVELS, EXPERIMENTS, REACH, SCALES
from analysis.experiments.sweep import build_sweep
from flexsuite.measure import doc_tables

T975 = {1: 12.706204736174707, 3: 3.182446305284263}  # scipy.stats.t.ppf(0.975, dof)


def _row(level: int, seed: int, score: float | None, sensors: str = "angles", inputs: str = "tip",
         eval_level: int | None = None, **extra) -> dict:
    row = {k: None for k in tables.COLUMNS}
    row.update(experiment="exp1", domain="flex_reacher", task="reach", level=level, sensors=sensors,
               task_inputs=inputs, seed=seed, eval_level=level if eval_level is None else eval_level,
               best_eval_return=score)
    row.update(extra)
    return row


# ---- the verdict rule --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("estimate, direction, threshold, expected", [
    (Estimate(1.0, 0.999, 2), "above", 0.0, SUPPORTED),
    (Estimate(1.0, 1.0, 2), "above", 0.0, INCONCLUSIVE),  # the interval touches 0
    (Estimate(1.0, 2.0, 5), "above", 0.0, INCONCLUSIVE),
    (Estimate(-1.0, 0.5, 2), "above", 0.0, NOT_SUPPORTED),
    (Estimate(-1.0, 0.5, 2), "below", 0.0, SUPPORTED),
    (Estimate(1.0, 0.5, 2), "below", 0.0, NOT_SUPPORTED),
    (Estimate(5.0, None, 1), "above", 0.0, INCONCLUSIVE),  # one seed: no interval
    (Estimate(None, None, 0), "below", 0.0, INCONCLUSIVE),  # no data
    (Estimate(1.0, 0.1, 3), "above", 0.9, INCONCLUSIVE),  # low end 0.9 is not above 0.9
    (Estimate(1.0, 0.09, 3), "above", 0.9, SUPPORTED),
    (Estimate(0.7, 0.1, 3), "above", 0.9, NOT_SUPPORTED),
])
def test_a_verdict_needs_the_whole_interval_strictly_on_one_side(estimate, direction, threshold, expected):
    assert claims.verdict(estimate, direction, threshold) == expected


def test_combining_verdicts_and_a_bad_direction():
    assert claims.combine_all([SUPPORTED, SUPPORTED]) == SUPPORTED
    assert claims.combine_all([SUPPORTED, INCONCLUSIVE]) == INCONCLUSIVE
    assert claims.combine_all([SUPPORTED, NOT_SUPPORTED, INCONCLUSIVE]) == NOT_SUPPORTED
    assert claims.combine_all([]) == INCONCLUSIVE
    assert claims.combine_any([INCONCLUSIVE, SUPPORTED]) == SUPPORTED
    assert claims.combine_any([SUPPORTED, NOT_SUPPORTED]) == NOT_SUPPORTED
    assert claims.combine_any([INCONCLUSIVE]) == claims.combine_any([]) == INCONCLUSIVE
    # a part waiting on runs not yet in: the whole waits too, unless a part already contradicts
    assert claims.combine_all([SUPPORTED, claims.NOT_ALL_IN, INCONCLUSIVE]) == claims.NOT_ALL_IN
    assert claims.combine_all([claims.NOT_ALL_IN, NOT_SUPPORTED]) == NOT_SUPPORTED
    assert claims.combine_any([SUPPORTED, claims.NOT_ALL_IN]) == claims.NOT_ALL_IN
    with pytest.raises(ValueError, match="'above' or 'below'"):
        claims.verdict(Estimate(1.0, 0.1, 2), "up")


# ---- (i) learning and the slope ----------------------------------------------------------------------------------

def test_the_slope_is_the_least_squares_one_and_its_interval_is_over_seeds():
    # x = 0, 4, 8; y = 10, 8, 3: mean (4, 7), sum (x - 4)(y - 7) = -12 + 0 - 16 = -28, sum (x - 4)^2 = 32
    assert claims.slope([0, 4, 8], [10, 8, 3]) == pytest.approx(-0.875)
    with pytest.raises(ValueError, match="2 distinct"):
        claims.slope([4, 4], [1, 2])
    rows = [_row(lv, 0, y) for lv, y in zip((0, 4, 8), (10, 8, 3), strict=True)]
    rows += [_row(lv, 1, 9.0) for lv in (0, 4, 8)] + [_row(0, 2, 5.0)]  # seed 2: one level, no slope
    (est,) = claims.level_slopes(rows).values()
    # slopes -0.875 and 0: mean -0.4375, std 0.4375 sqrt(2), CI t(0.975, 1) std / sqrt(2)
    assert (est.mean, est.n) == (pytest.approx(-0.4375), 2)
    assert est.ci95 == pytest.approx(T975[1] * 0.4375)
    assert claims.trend(est) == "no trend detected"
    assert claims.trend(Estimate(-1.0, 0.5, 3)) == "declines" and claims.trend(Estimate(1.0, None, 1)) == INCONCLUSIVE


def test_learning_compares_each_level_with_the_random_policy_and_flags_a_missing_level():
    refs = {"ref_random_return": -100.0, "ref_scripted_return": -10.0}
    rows = [_row(0, 0, -20.0, final_eval_return=-40.0, **refs), _row(0, 1, -30.0, final_eval_return=-50.0, **refs),
            _row(0, 0, -5.0, sensors="imu", **refs)]
    level0, level8 = claims.learning(rows, {REACH: (0, 8)})
    # margins 80 and 70: mean 75, std 5 sqrt(2), CI t(0.975, 1) * 5
    assert level0["margin"].mean == pytest.approx(75.0) and level0["margin"].ci95 == pytest.approx(T975[1] * 5)
    # "of scripted" from the 100-episode re-evaluation (mean -45), not from the best-of-training score
    assert level0["score"].mean == pytest.approx(-25.0) and level0["reevaluated"].mean == pytest.approx(-45.0)
    assert level0["of_scripted"] == pytest.approx(55 / 90)
    assert (level0["random"], level0["scripted"], level0["verdict"]) == (-100.0, -10.0, SUPPORTED)
    assert (level8["level"], level8["score"].n, level8["verdict"]) == (8, 0, INCONCLUSIVE)
    below = [_row(0, s, -150.0 - s, **refs) for s in (0, 1)]
    assert claims.learning(below)[0]["verdict"] == NOT_SUPPORTED
    ant = [{**_row(lv, 0, 1.0), "domain": "flex_ant", "task": "walk"} for lv in (4, 0)]
    assert [(r["task"], r["level"]) for r in claims.learning(ant + rows)] == [
        (("flex_ant", "walk"), 0), (("flex_ant", "walk"), 4), (REACH, 0)]  # the rows' task order, then level
    ordered = claims.learning(ant + rows, {REACH: (0,), ("flex_ant", "walk"): (0, 4)})  # the scale's task order
    ant_task = ("flex_ant", "walk")
    assert [(r["task"], r["level"]) for r in ordered] == [(REACH, 0), (ant_task, 0), (ant_task, 4)]


# ---- (ii) robustness ---------------------------------------------------------------------------------------------

def test_the_robustness_ratio_is_normalised_against_random_and_leaves_out_levels_not_beating_it():
    random = {0: -100.0, 4: -120.0, 8: -140.0}
    scores = {  # (trained level, seed) -> {eval level: final policy's return}
        (0, 0): {0: -20.0, 4: -40.0, 8: -100.0},  # on-level margin 80; off-level r = 80/80, 40/80
        (8, 0): {8: -60.0, 0: -20.0, 4: -60.0},  # margin 80; r = 80/80, 60/80
        (0, 1): {0: -110.0, 4: -50.0, 8: -50.0},  # below random at its own level: left out
        (8, 1): {8: -40.0, 0: -10.0, 4: -30.0},  # margin 100; r = 90/100, 90/100
    }
    rows = [_row(lv, s, None, eval_level=e, final_policy_return=v, best_policy_return=v, ref_random_return=random[e])
            for (lv, s), by in scores.items() for e, v in by.items()]
    (result,) = claims.robustness_ratios(rows).values()
    seed0, seed1 = (1 + 0.5 + 1 + 0.75) / 4, 0.9
    assert result["ratio"].mean == pytest.approx((seed0 + seed1) / 2)
    assert result["ratio"].ci95 == pytest.approx(T975[1] * abs(seed0 - seed1) / 2)
    assert result["excluded"] == [(0, 1)] and result["verdict"] == INCONCLUSIVE and result["missing"] == []
    with pytest.raises(ValueError, match="'best' or 'final'"):
        claims.robustness_ratios(rows, "latest")


def test_a_level_barely_beating_random_cannot_blow_the_robustness_ratio_up():
    random = {0: -100.0, 8: -140.0}
    scores = {(0, 0): {0: -98.0, 8: -110.0},  # on-level margin 2, off-level margin 30: r = 15 on its own
              (8, 0): {8: -40.0, 0: -10.0},  # margin 100, off-level 90: r = 0.9
              (0, 1): {0: -20.0, 8: -68.0},  # margin 80, off 72: r = 0.9
              (8, 1): {8: -40.0, 0: -10.0}}  # r = 0.9
    rows = [_row(lv, s, None, eval_level=e, final_policy_return=v, best_policy_return=v, ref_random_return=random[e])
            for (lv, s), by in scores.items() for e, v in by.items()]
    result = claims.robustness_ratios(rows, expected_levels={REACH: (0, 8), ("flex_thrower", "throw"): (0,)})
    seed0 = (30.0 + 90.0) / (2.0 + 100.0)  # the margins summed, not r averaged ((15 + 0.9) / 2 = 7.95)
    assert result[REACH]["ratio"].mean == pytest.approx((seed0 + 0.9) / 2) and result[REACH]["missing"] == []
    # a task the scale runs with no rows yet, and a trained level missing: inconclusive, whatever the CI says
    thrower = result[("flex_thrower", "throw")]
    assert (thrower["ratio"].n, thrower["missing"], thrower["verdict"]) == (0, [0], INCONCLUSIVE)
    assert list(result) == [REACH, ("flex_thrower", "throw")]
    only_level_0 = [r for r in rows if r["level"] == 0]
    partial = claims.robustness_ratios(only_level_0, expected_levels={REACH: (0, 8)})[REACH]
    assert partial["missing"] == [8] and partial["verdict"] == INCONCLUSIVE


# ---- (iii) sensor choice -----------------------------------------------------------------------------------------

def test_sensor_differences_are_paired_on_task_level_seed_and_inputs():
    base = {(0, 0): -20.0, (0, 1): -25.0, (8, 0): -40.0, (8, 1): -45.0}
    diffs = {(0, 0): -2.0, (0, 1): -4.0, (8, 0): -3.0, (8, 1): -5.0}
    rows = [_row(lv, s, v) for (lv, s), v in base.items()]
    rows += [_row(lv, s, base[lv, s] + diffs[lv, s], sensors="imu") for lv, s in base]
    rows += [_row(4, 0, 100.0, sensors="imu")]  # no angles run to pair with: left out
    rows += [_row(lv, s, base[lv, s] - 10.0, inputs="goal") for lv, s in base]  # angles with goal inputs
    rows += [_row(0, 0, -60.0, inputs="goal", sensors="imu")]
    tip = claims.sensor_differences(rows, "tip")[REACH]
    # d = -2, -4, -3, -5: mean -3.5, std sqrt(5/3), CI t(0.975, 3) std / 2
    assert tip["imu"].mean == pytest.approx(-3.5) and tip["imu"].n == 4
    assert tip["imu"].ci95 == pytest.approx(T975[3] * math.sqrt(5 / 3) / 2)
    assert claims.sensor_verdicts(tip) == {"imu": SUPPORTED}
    goal = claims.sensor_differences(rows, "goal")[REACH]
    assert goal["imu"].mean == pytest.approx(-60.0 - (-30.0)) and goal["imu"].n == 1
    inputs = claims.input_differences(rows)[REACH]
    assert inputs["angles"].mean == pytest.approx(-10.0) and inputs["angles"].n == 4 and inputs["angles"].ci95 == 0
    assert inputs["imu"].mean == pytest.approx(-60.0 - (-22.0)) and inputs["imu"].n == 1
    with pytest.raises(ValueError, match="two rows"):
        claims.sensor_differences([*rows, _row(0, 0, 1.0)])


# ---- the report with nothing run ---------------------------------------------------------------------------------

def test_a_report_of_experiments_with_no_results_says_what_is_missing(tmp_path, capsys):
    assert cli.main(["report", "exp1", "exp2", "exp3", "--scale", "ci", "--root", str(tmp_path)]) == 0
    paths = [Path(p) for p in capsys.readouterr().out.split()]
    combined = report.combined_path(tmp_path, "ci")
    assert paths[-1] == combined and len(paths) == 4
    text = combined.read_text()
    for name in ("exp1", "exp2", "exp3"):
        assert f"**Missing:** {name} has no results at scale ci" in text
    waiting = f": {claims.NOT_ALL_IN}$"  # runs planned at this scale, none in yet: not "at this scale"
    assert len(re.findall(rf"^### \((i|ii|iii)\) .*{waiting}", text, re.M)) == 3
    assert not list(tmp_path.rglob("*.png"))
    assert "## Information (Fig. 4)" in text and "No information results yet." in text


def test_a_claim_with_no_results_waits_on_its_runs_unless_its_scale_leaves_it_out(tmp_path):
    waiting = report.Results(build_sweep("exp1", "ci"), tmp_path, [], [], {})
    left_out = dataclasses.replace(waiting, sweep=build_sweep("exp4", "laptop"))
    assert not waiting.rows and left_out.sweep.runs_nothing
    assert report._unrun_verdict(waiting) == claims.NOT_ALL_IN
    assert report._unrun_verdict(left_out) == INCONCLUSIVE


def test_the_sensor_claim_names_the_tasks_it_trains_but_does_not_compare_and_where_they_are():
    """At laptop exp3 trains the ant (exp1's angles runs) but compares no sensor sets on it: the committed
    report says so in the claim's task table and in a sentence naming the scales that compare them."""
    assert report.unplanned_tasks(build_sweep("exp3", "laptop")) == [(("flex_ant", "walk"), ["smoke", "paper"])]
    assert report.unplanned_tasks(build_sweep("exp3", "paper")) == []
    text = report.LAPTOP_REPORT.read_text()
    assert f"| flex_ant/walk | {report.NOT_RUN} | {report.NOT_RUN} |" in text
    assert ("**Not tested at scale laptop:** flex_ant/walk's sensor sets are not compared here, so claim (iii)'s "
            "verdict does not cover it; scales smoke and paper compare them") in text


def test_a_smoke_report_says_first_that_its_runs_learn_nothing_and_links_the_laptop_report(tmp_path, capsys):
    assert cli.main(["report", "exp1", "exp2", "--scale", "smoke", "--root", str(tmp_path)]) == 0
    for path in map(Path, capsys.readouterr().out.split()):
        first = path.read_text().splitlines()[0]
        assert first.startswith("**The runs at scale smoke learn nothing**")
        (link,) = re.findall(r"\[docs/experiments/report-laptop\.md\]\(([^)]+)\)", first)
        assert (path.parent / link).resolve() == report.LAPTOP_REPORT and report.LAPTOP_REPORT.is_file()
    laptop = report.write_report(build_sweep("exp1", "laptop"), tmp_path)
    assert laptop.read_text().startswith("# exp1: ")  # a scale that learns opens with its title


def test_the_committed_version_1_tables_are_reported_as_they_are_and_labelled(tmp_path, capsys):
    """docs/experiments/ holds tasks version 1's laptop tables without their result files, and without the
    primary score's columns: the report reads them as they lie (never rewriting them), tests the claims on the
    version-1 stand-in score and says so; a rerun gives the same bytes."""
    committed = Path(__file__).resolve().parents[1] / "docs" / "experiments"
    version_1 = dataclasses.replace(SCALES["laptop"], tasks_version=1)
    sweeps = {name: build_sweep(name, version_1) for name in ("exp1", "exp2")}
    for name, sweep in sweeps.items():
        shutil.copytree(committed / name / sweep.folder(".").name, sweep.folder(tmp_path))
    csvs = sorted(tmp_path.rglob("*.csv"))
    before = {p: p.read_bytes() for p in csvs}
    assert "score_return" not in before[csvs[0]].decode().splitlines()[0]  # an old table: no new columns
    argv = ["report", "exp1", "exp2", "--scale", "laptop", "--tasks-version", "1", "--root", str(tmp_path)]
    assert cli.main(argv) == 0
    capsys.readouterr()
    assert {p: p.read_bytes() for p in sorted(tmp_path.rglob("*.csv"))} == before  # read, not rewritten
    combined = report.combined_path(tmp_path, "laptop", tasks_version=1)
    assert combined.name == "report-laptop-v1.md" and not report.combined_path(tmp_path, "laptop").exists()
    text = combined.read_text()
    assert report.VERSION_1_LINE in text and "**Missing:**" not in text and "as they are (84 rows" in text
    exp1_rows = tables.read_csv(sweeps["exp1"].folder(tmp_path) / "exp1.csv")
    learned = claims.learning_tests(exp1_rows, version_1.levels_for("exp1"), reference_episodes=20)
    assert claims.VERSION_1_NOTE in learned[REACH]["notes"]
    assert f"Note: {claims.VERSION_1_NOTE[0].upper()}{claims.VERSION_1_NOTE[1:]}." in text
    assert f"- {learned[REACH]['levels'][0].sentence()}" in text
    # the primary score's column is empty in the aggregate table, the biased score beside it is not
    assert "| flex_reacher/reach | 0 | angles | tip | 0 | - | - | -24.2 +- 13.8 |" in text
    assert cli.main(argv) == 0
    assert combined.read_text() == text


COMMITTED = Path(__file__).resolve().parents[1] / "docs" / "experiments"
DOCS_EXPERIMENTS = COMMITTED.parent / "experiments.md"
EVERY_TEST_START, EVERY_TEST_END = "<!-- every test: copied from report-laptop.md -->", "<!-- end of every test -->"
LAPTOP_EXPERIMENTS = ("exp1", "exp2", "exp3")  # the committed version-2 laptop report's
# One unit in the last printed digit of every number: the statistics are exact functions of the committed
# tables, but another CPU's last bits may round a printed digit the other way.
LAST_DIGIT = {column: doc_tables.Tolerance(0.0, "rounding on another CPU") for column in report.EVERY_TEST_HEAD}


def _table_rows(text: str) -> str:
    """The table rows of `text` (a marked block of a document, without its markers)."""
    return "\n".join(line for line in text.splitlines() if line.startswith("|"))


def test_the_committed_laptop_reports_table_of_every_test_is_recomputed_from_the_committed_files(tmp_path, capsys):
    """`flexsuite-experiment report exp1 exp2 exp3 --scale laptop --root docs/experiments` rebuilds the
    committed laptop report's table of every test (from a copy), and docs/experiments.md shows that table."""
    shutil.copytree(COMMITTED, tmp_path, dirs_exist_ok=True)
    assert cli.main(["report", *LAPTOP_EXPERIMENTS, "--scale", "laptop", "--root", str(tmp_path)]) == 0
    capsys.readouterr()

    fresh, committed = (doc_tables.section(path.read_text(), report.EVERY_TEST_TITLE)
                        for path in (report.combined_path(tmp_path, "laptop"), report.LAPTOP_REPORT))
    assert fresh.count("\n") >= 20
    assert doc_tables.differences(committed, fresh, LAST_DIGIT) == [], (
        "docs/experiments/report-laptop.md is older than its files: run the report command of this test's docstring")
    shown = _table_rows(doc_tables.block(DOCS_EXPERIMENTS.read_text(), EVERY_TEST_START, EVERY_TEST_END))
    assert shown == committed, ("docs/experiments.md's table of every test differs from report-laptop.md's: copy "
                                f"the report's '{report.EVERY_TEST_TITLE}' table between its markers")


def test_a_report_naming_an_unknown_experiment_is_one_line_and_writes_nothing(tmp_path, capsys):
    assert cli.main(["report", "exp1", "exp9", "--scale", "ci", "--root", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexsuite-experiment: error: ") and "valid: exp1, exp2, exp3" in err
    assert err.count("\n") == 1 and not (tmp_path / "r").exists()
    with pytest.raises(ValueError, match="one scale"):
        report.write_reports([build_sweep("exp1", "ci"), build_sweep("exp1", "smoke")], tmp_path / "r")
    assert not (tmp_path / "r").exists()


def test_the_information_section_is_exp3s_and_says_what_is_missing_before_any_result(tmp_path):
    text = report.write_report(build_sweep("exp3", "ci"), tmp_path).read_text()
    assert "## Information (Fig. 4)" in text and "No information results yet." in text
    assert "## Information (Fig. 4)" not in report.write_report(build_sweep("exp1", "ci"), tmp_path).read_text()


# ---- end to end at scale ci --------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def reported(tmp_path_factory, exp1_ci):
    """exp1, exp2 and exp3 at scale ci, exp3 narrowed to level 0 and two variants (imu / tip, angles / goal:
    a paired sensor difference and a paired input difference, in seconds), then `flexsuite-experiment report
    exp1 exp2 exp3`: the root and the sweeps. In this process (`InProcessExecutor`), from a copy of the
    session's exp1 sweep (`exp1_ci`, tests/conftest.py: the narrowing leaves exp1's version as it is, so its
    runs are reused)."""
    from analysis.experiments.runner import InProcessExecutor, run_sweep

    root = tmp_path_factory.mktemp("report") / "root"
    shutil.copytree(exp1_ci[0], root, symlinks=True)
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(SCALES, "ci", dataclasses.replace(SCALES["ci"], experiment_levels={"exp3": {REACH: (0,)}}))
        mp.setitem(EXPERIMENTS, "exp3", dataclasses.replace(EXPERIMENTS["exp3"], variants=(("imu", "tip"),),
                                                            arm_variants=(("angles", "goal"),)))
        sweeps = {name: build_sweep(name, "ci") for name in ("exp1", "exp2", "exp3")}
        for name in ("exp1", "exp2", "exp3"):
            result = run_sweep(sweeps[name], root, executor=InProcessExecutor())
            assert result["failed"] == 0 and result["done"] == result["total"]
        assert cli.main(["report", "exp1", "exp2", "exp3", "exp1", "--scale", "ci", "--root", str(root)]) == 0
        yield root, sweeps


def _aggregate(sweep, root) -> list[dict]:
    return tables.read_csv(sweep.folder(root) / f"{sweep.experiment.name}_aggregate.csv")


def _labels(ax) -> list[str]:
    return ax.get_legend_handles_labels()[1]


def _figure_legend(fig) -> list[str]:
    (legend,) = fig.legends
    return [text.get_text() for text in legend.get_texts()]


def _assert_same(values, expected) -> None:
    np.testing.assert_allclose(np.asarray(values, dtype=float), np.asarray(expected, dtype=float), rtol=0, atol=1e-12)


def test_the_report_of_three_experiments_tests_each_claim(reported):
    root, sweeps = reported
    text = report.combined_path(root, "ci").read_text()
    verdicts = re.findall(r"^### \((i|ii|iii)\) .*\((exp\d)\): (.+)$", text, re.M)
    assert [(v[0], v[1]) for v in verdicts] == [("i", "exp1"), ("ii", "exp2"), ("iii", "exp3")]
    assert all(v[2] in claims.VERDICTS for v in verdicts)
    assert "**Missing:**" not in text and claims.ROBUST_FRACTION == 0.9 and "off >= 0.9 x on" in text
    # the statistics printed are the claims' tests on the tables: each record's row and its sentence
    exp2_rows = tables.read_csv(sweeps["exp2"].folder(root) / "exp2.csv")
    final = claims.robustness_tests(exp2_rows, "final", {REACH: (0, 8)}, reference_episodes=2)[REACH]
    assert "| " + " | ".join(report._record_cells(final)) + " |" in text and f"- {final.sentence()}" in text
    assert "reference's own variance at each evaluation level is in the test" in final.sentence()
    exp3_rows = tables.read_csv(sweeps["exp3"].folder(root) / "exp3.csv")
    (imu,) = [r for r in claims.sensor_tests(exp3_rows) if r.subject == "angles vs imu, tip inputs"]
    assert imu.n == 2 and f"- {imu.sentence()}" in text and "Holm over the 1 comparisons" in imu.sentence()
    # each task's verdict per family of task inputs: the claim's is the tip-to-goal family's
    records = claims.sensor_tests(exp3_rows)
    # (this sweep compares sensor sets with tip inputs only: its goal-input runs are angles alone)
    assert not any(r.inputs == "goal" for r in records)
    tip = claims.combine_all(r.verdict for r in records if r.task == REACH and r.inputs == "tip")
    assert f"| flex_reacher/reach | {tip} | not run at this scale |" in text
    assert "| flex_reacher/reach | goal - tip, angles |" in text
    # one table of every test, the claims in their order, each row its record's cells after the claim
    every = doc_tables.section(text, report.EVERY_TEST_TITLE)
    assert "| (ii) | " + " | ".join(report._record_cells(final)) + " |" in every
    assert "| (iii) | " + " | ".join(report._record_cells(imu)) + " |" in every
    order = re.findall(r"^\| \((i+)\) \|", every, re.M)
    assert order == sorted(order, key=len) and set(order) == {"i", "ii", "iii"}
    exp1_rows = tables.read_csv(sweeps["exp1"].folder(root) / "exp1.csv")
    assert [r["level"] for r in claims.learning(exp1_rows)] == [0, 8]
    # the primary score and its paired errors are in every exp1 row, and the margins carry them
    assert all(r["score_return"] is not None and r["score_minus_random_se"] is not None for r in exp1_rows)
    learned = claims.learning_tests(exp1_rows, {REACH: (0, 8)}, reference_episodes=2)[REACH]
    assert learned["notes"] == (claims.PAIRED_NOTE,) and f"- {learned['levels'][0].sentence()}" in text
    # the report opens with what ci runs are: they learn nothing
    assert text.startswith("**The runs at scale ci learn nothing**")
    # what the runs took, from their own summaries
    times = [json.loads((sweeps["exp1"].run_dir(root, run) / "summary.json").read_text())["train_time_s"]
             for run in sweeps["exp1"].runs]
    assert len(times) == 4 and f"- train: 4 of 4 done, 0 failed; run times ({progress.RUN_TIME_NOTE}):" in text
    # exp2's section counts exp1's runs and says they are not its own
    assert "- train: 4 of 4 done, 0 failed (all the required experiments'); run times" in text
    assert "- robustness: 4 of 4 done, 0 failed\n" in text
    assert f"  - flex_reacher/reach: {progress.run_time_text(times)}" in text
    # each experiment's own report has its claim only; figures are linked where they lie
    for name, claim in (("exp1", "(i)"), ("exp2", "(ii)"), ("exp3", "(iii)")):
        own = (sweeps[name].folder(root) / report.REPORT).read_text()
        assert len(re.findall(r"^### \(", own, re.M)) == 1 and f"### {claim}" in own
        for png, _, _ in report.report_of(name).figures:
            assert f"]({png})" in own
            assert f"]({sweeps[name].folder(root).relative_to(root).as_posix()}/{png})" in text


def test_a_rerun_of_the_report_from_the_same_files_is_byte_identical(reported, capsys):
    root, sweeps = reported
    paths = [report.combined_path(root, "ci"), *(sweeps[n].folder(root) / report.REPORT for n in sweeps)]
    before = [p.read_bytes() for p in paths]
    with pytest.MonkeyPatch.context() as mp:  # the fixture's narrowed exp3
        mp.setitem(SCALES, "ci", dataclasses.replace(SCALES["ci"], experiment_levels={"exp3": {REACH: (0,)}}))
        mp.setitem(EXPERIMENTS, "exp3", dataclasses.replace(EXPERIMENTS["exp3"], variants=(("imu", "tip"),),
                                                            arm_variants=(("angles", "goal"),)))
        assert cli.main(["report", "exp1", "exp2", "exp3", "--scale", "ci", "--root", str(root)]) == 0
    assert [p.read_bytes() for p in paths] == before


def test_every_figure_opens_and_has_the_papers_layout(reported):
    import matplotlib.image

    root, sweeps = reported
    for name, entries in report.REPORTS.items():
        for png, _, _ in entries.figures:
            assert matplotlib.image.imread(sweeps[name].folder(root) / png).ndim == 3
    exp1 = _aggregate(sweeps["exp1"], root)
    fig = figures.plot_performance(exp1)
    (ax,) = fig.axes
    assert _labels(ax) == ["angles", "zero policy", "random policy", "scripted policy"]
    assert _figure_legend(fig) == _labels(ax) and ax.get_legend() is None  # one legend, outside the panels
    # levels 0 and 8 ran: a marker at each, no line across 1-7 (a NaN breaks it), a one-std bar at each
    _assert_same(ax.lines[0].get_xdata(), [0, np.nan, 8])
    # the primary score (these runs have one), not the biased best evaluation
    assert ax.get_ylabel() == figures.PRIMARY_SCORE[1]
    _assert_same(ax.lines[0].get_ydata(), [exp1[0]["score_return_mean"], np.nan, exp1[1]["score_return_mean"]])
    _assert_same(ax.lines[1].get_xdata(), [-0.35, 0.35, np.nan, 7.65, 8.35])  # the zero policy: two short segments
    assert len(ax.collections) == 2 and "level" in ax.get_xlabel() and "return" in ax.get_ylabel()

    exp2 = _aggregate(sweeps["exp2"], root)
    fig = figures.plot_robustness_lines(exp2)
    assert [ax.get_title() for ax in fig.axes] == ["trained at 0", "trained at 8"]  # small multiples
    assert _figure_legend(fig) == ["each trained level's own policy there",
                                   "this policy at every level (mean, one std)", "at its trained level",
                                   "random policy", "scripted policy"]
    on_level = {r["level"]: r["final_policy_return_mean"] for r in exp2 if r["eval_level"] == r["level"]}
    for ax, level in zip(fig.axes, (0, 8), strict=True):
        _assert_same(ax.lines[0].get_xdata(), [0, np.nan, 8])
        _assert_same(ax.lines[0].get_ydata(), [on_level[0], np.nan, on_level[8]])
        assert ax.lines[0].get_marker() == "o"  # levels 0 and 8 are not consecutive: without markers, nothing shows
        mine = {r["eval_level"]: r["final_policy_return_mean"] for r in exp2 if r["level"] == level}
        assert list(ax.lines[1].get_xdata()) == list(ALL_LEVELS)
        assert list(ax.lines[1].get_ydata()) == [mine[v] for v in ALL_LEVELS]
        assert list(ax.lines[2].get_xdata()) == [level] and list(ax.lines[2].get_ydata()) == [on_level[level]]
        assert len(ax.collections) == 1  # the policy's one-std band
    heat = figures.plot_robustness(exp2)
    assert len(heat.axes) == 4 and [im.get_array().shape for a in heat.axes for im in a.images] == [(2, 9)] * 2
    assert len(heat.axes[0].texts) == 18  # every cell written with its value

    exp3 = _aggregate(sweeps["exp3"], root)
    fig = figures.plot_sensors(exp3)
    tip, goal = fig.axes
    assert _labels(tip) == ["angles", "imu"] and _labels(goal) == ["angles"]
    assert _figure_legend(fig) == ["angles", "imu"]
    # side by side at level 0 (dodged by figures.DODGE), angles' line broken between its levels 0 and 8
    _assert_same(tip.lines[0].get_xdata(), np.array([0, np.nan, 8]) - figures.DODGE / 2)
    _assert_same(tip.lines[1].get_xdata(), [figures.DODGE / 2])
    assert "tip inputs" in tip.get_title() and "goal inputs" in goal.get_title()
    assert tip.get_ylabel() == figures.PRIMARY_SCORE[1]
    angles = [r for r in exp3 if (r["sensors"], r["task_inputs"]) == ("angles", "tip")]
    _assert_same(tip.lines[0].get_ydata(), [angles[0]["score_return_mean"], np.nan, angles[1]["score_return_mean"]])


def test_the_robustness_lines_draw_the_final_or_the_best_policy():
    rows = [{"domain": "flex_reacher", "task": "reach", "level": trained, "eval_level": evaluated,
             **{f"{p}_policy_return_{s}": (v if s == "mean" else None) for p, v in (("best", 1.0 * evaluated),
                                                                                  ("final", -1.0 * evaluated))
                for s in ("mean", "std")},
             **{f"ref_{n}_return_mean": None for n in ("zero", "random", "scripted")}}
            for trained in (2, 6) for evaluated in ALL_LEVELS]
    two, six = figures.plot_robustness_lines(rows, policy="best").axes
    _assert_same(two.lines[0].get_ydata(), [2.0, np.nan, 6.0])  # the trained-level line, broken over 3-5
    assert list(six.lines[1].get_ydata()) == [1.0 * v for v in ALL_LEVELS] and not six.collections  # one seed
    assert np.allclose(figures.plot_robustness_lines(rows).axes[0].lines[1].get_ydata(), -np.array(ALL_LEVELS))
    with pytest.raises(ValueError, match="'best' or 'final'"):
        figures.plot_robustness_lines(rows, policy="latest")


def test_the_level_axis_names_each_robots_own_spring_periods():
    from flexsuite.entities.ant import ANT_FLOPPIEST_PERIOD

    assert figures.level_label("flex_reacher") == "flexibility level (0 rigid; 1-8 spring period 0.05-0.5 s)"
    assert figures.level_label("flex_ant", "evaluated at flexibility level") == (
        f"evaluated at flexibility level (0 rigid; 1-8 spring period 0.05-{ANT_FLOPPIEST_PERIOD:g} s)")


def test_a_task_at_one_level_draws_its_references_as_short_segments_in_their_styles():
    row = {"domain": "flex_ant", "task": "walk", "level": 0, "sensors": "angles", "task_inputs": "tip",
           "eval_level": 0, "best_eval_return_mean": 480.0, "best_eval_return_std": 90.0,
           "ref_zero_return_mean": 200.0, "ref_random_return_mean": 190.0, "ref_scripted_return_mean": 294.0}
    fig = figures.plot_performance([row])
    (ax,) = fig.axes
    lines = {line.get_label(): line for line in ax.get_lines()}
    for name, style in (("zero", ":"), ("random", "--"), ("scripted", "-")):
        line = lines[f"{name} policy"]
        assert list(line.get_xdata()) == [-0.35, 0.35]
        assert list(line.get_ydata()) == [row[f"ref_{name}_return_mean"]] * 2
        assert line.get_linestyle() == style
    assert "0.05-0.18 s" in ax.get_xlabel()
    assert ax.get_ylabel() == figures.BIASED_SCORE[1] and "biased" in ax.get_ylabel()  # no primary score here
    # with a primary score the figure draws it instead
    scored = {**row, "score_return_mean": 300.0, "score_return_std": 20.0}
    (ax,) = figures.plot_performance([scored]).axes
    assert ax.get_ylabel() == figures.PRIMARY_SCORE[1] and list(ax.lines[0].get_ydata()) == [300.0]


def test_lines_join_neighbouring_levels_only_and_lone_levels_get_a_bar():
    assert figures.runs([0, 1, 2, 5, 7, 8]) == [[0, 1, 2], [5], [7, 8]]
    xs, ys = figures.gapped([0, 1, 4, 7, 8], [1.0, 2.0, 3.0, 4.0, 5.0])
    _assert_same(xs, [0, 1, np.nan, 4, np.nan, 7, 8])
    _assert_same(ys, [1.0, 2.0, np.nan, 3.0, np.nan, 4.0, 5.0])
    assert figures.dodge(0, 1) == 0.0 and figures.dodge(0, 2) == -figures.dodge(1, 2) == -figures.DODGE / 2
    rows = [{"domain": "flex_reacher", "task": "stay", "level": lv, "sensors": "angles", "task_inputs": "tip",
             "eval_level": lv, "best_eval_return_mean": -10.0 * lv, "best_eval_return_std": 1.0,
             **{f"ref_{n}_return_mean": -100.0 for n in ("zero", "random", "scripted")}} for lv in (0, 1, 2, 6)]
    (ax,) = figures.plot_performance(rows).axes
    _assert_same(ax.lines[0].get_xdata(), [0, 1, 2, np.nan, 6])
    # a band over 0-2 (a polygon) and a one-std bar at the lone level 6 (a line collection), nothing between
    from matplotlib.collections import LineCollection, PolyCollection

    band, bar = ax.collections
    assert isinstance(band, PolyCollection) and not isinstance(band, LineCollection)
    assert band.get_paths()[0].vertices[:, 0].min() == 0 and band.get_paths()[0].vertices[:, 0].max() == 2
    assert isinstance(bar, LineCollection)
    _assert_same(bar.get_segments()[0], [[6, -61.0], [6, -59.0]])
    _assert_same(ax.lines[1].get_xdata(), [0, 1, 2, np.nan, 5.65, 6.35])  # the zero policy


def test_an_experiments_report_draws_its_own_runs_learning_curves_with_their_references(reported, monkeypatch):
    """exp1 and exp3 train runs of their own: their reports show learning_curves.png, one curve per task,
    variant and level from the runs' eval rows, with the random and scripted references of the sweep's own
    reference results at that level; exp2 trains none and shows none."""
    from analysis.experiments import curves, layout, results

    root, sweeps = reported
    import matplotlib.image

    assert matplotlib.image.imread(sweeps["exp1"].folder(root) / report.LEARNING_CURVES_PNG).ndim == 3  # drawn
    drawn = []
    monkeypatch.setattr(curves, "plot_curves", lambda found, references, path: drawn.append((found, references, path)))
    for name in ("exp1", "exp2", "exp3"):
        assert report.write_learning_curves(sweeps[name], root) == (name != "exp2")
        text = (sweeps[name].folder(root) / report.REPORT).read_text()
        assert (f"![{report.LEARNING_CURVES_PNG}]" in text) == (name != "exp2")
    (exp1_found, exp1_refs, path), (exp3_found, _, _) = drawn
    assert path == sweeps["exp1"].folder(root) / report.LEARNING_CURVES_PNG
    own = {r.name for r in sweeps["exp1"].runs}
    assert {m.path.split("/", 1)[1] for m in exp1_found} == own  # each of its runs, and only its own
    assert {m.path.split("/", 1)[1] for m in exp3_found} == {r.name for r in sweeps["exp3"].runs
                                                           if r.experiment == "exp3"}
    for key, lines in exp1_refs.items():
        cell = (*key[:2], key[2])
        scores = results.read(layout.reference_path(sweeps["exp1"].folder(root), cell), "reference")["scores"]
        assert lines == {"random": scores["random"]["return"], "pd": scores["pd"]["return"]}
    assert len(exp1_refs) == 2  # reach at levels 0 and 8
