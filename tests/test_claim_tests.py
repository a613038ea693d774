"""The claims as tests stated before the data (`analysis.experiments.claims`: `learning_tests`,
`robustness_tests`, `sensor_tests`, the constants of `TESTS`) on hand-made rows, each answer computed by hand
in the comment beside it."""

from __future__ import annotations

import math

import pytest

from analysis.experiments import claims, tables
from analysis.experiments.claims import INCONCLUSIVE, NOT_SUPPORTED, SUPPORTED, TESTS

REACH = ("flex_reacher", "reach")


def _row(level: int, seed: int, score: float | None, random: float = -100.0, scripted: float = -20.0,
         sensors: str = "angles", inputs: str = "tip", eval_level: int | None = None, **extra) -> dict:
    row = {k: None for k in tables.COLUMNS}
    row.update(experiment="exp1", domain="flex_reacher", task="reach", level=level, sensors=sensors,
               task_inputs=inputs, seed=seed, eval_level=level if eval_level is None else eval_level,
               score_return=score, ref_random_return=random, ref_scripted_return=scripted)
    row.update(extra)
    return row


def test_the_constants_are_one_table_and_the_version_1_rule_reads_it():
    assert claims.ROBUST_FRACTION == TESTS.robust_fraction == 0.9
    assert (TESTS.alpha, TESTS.power, TESTS.learn_fraction, TESTS.reliable_share, TESTS.sensor_margin) == (
        0.05, 0.8, 0.8, 0.5, 0.2)
    assert TESTS.score == "score_return"  # the primary score, not the best-of-training one
    assert claims.VERSION_1_SCORE == "final_eval_return"  # tasks version 1's stand-in


def test_a_run_learns_when_it_reaches_the_fraction_of_the_references_margin():
    # random -100, scripted -20: margin 80; a run needs -100 + 0.8 x 80 = -36 or better
    assert claims.learns(_row(0, 0, -36.0)) and not claims.learns(_row(0, 0, -36.5))
    assert not claims.learns(_row(0, 0, -100.0))  # equal to random: does not beat it
    # a scripted policy no better than random: beating random is enough
    assert claims.learns(_row(0, 0, -99.0, scripted=-120.0))
    assert claims.learns(_row(0, 0, None)) is None


def test_learning_counts_runs_per_level_with_the_exact_test_and_blocks_seeds():
    # 8 seeds; level 0: 7 learn (-30), seed 7 does not (-50): P(X >= 7 | 8, 0.5) = 9 / 256 < 0.05: supported.
    # level 4: 1 learns: P(X <= 1 | 8, 0.5) = 9 / 256: shown below one half: not supported.
    # level 8: 6 learn: P(X >= 6) = 37 / 256 and P(X <= 6) = 247 / 256: inconclusive.
    rows = [_row(0, s, -30.0 if s < 7 else -50.0) for s in range(8)]
    rows += [_row(4, s, -30.0 if s == 0 else -60.0) for s in range(8)]
    rows += [_row(8, s, -30.0 if s < 6 else -60.0) for s in range(8)]
    result = claims.learning_tests(rows, {REACH: (0, 4, 8)})[REACH]
    by_level = {r.subject: r for r in result["levels"]}
    assert by_level["level 0"].p == pytest.approx(9 / 256) and by_level["level 0"].verdict == SUPPORTED
    assert by_level["level 4"].verdict == NOT_SUPPORTED
    assert by_level["level 8"].p == pytest.approx(37 / 256) and by_level["level 8"].verdict == INCONCLUSIVE
    assert result["verdict"] == NOT_SUPPORTED  # every level must pass; one is shown to fail
    # the record says what was tested, n and the power line (7 of 8 needed; 80% power from p = 0.896)
    sentence = by_level["level 0"].sentence()
    assert "n = 8" in sentence and "7 of 8 runs learn" in sentence and "0.90" in sentence
    # beside the one-sided test, the exact two-sided 95% interval of 7 of 8: the low end solves
    # P(X >= 7 | p) = 8 p^7 - 7 p^8 = 0.025, p = 0.473490; the high end P(X <= 7 | p) = 1 - p^8 = 0.025,
    # p = 0.975^(1/8) = 0.996840
    low, high = by_level["level 0"].interval
    assert 8 * low ** 7 - 7 * low ** 8 == pytest.approx(0.025) and low == pytest.approx(0.473490, abs=1e-6)
    assert high == pytest.approx(0.975 ** (1 / 8))
    assert "95% interval [0.47, 1.00]" in sentence
    # the mean margin with seeds as blocks: seed 0: (70 + 70 + 70) / 3 = 70; seeds 1-5: (70 + 40 + 70) / 3 = 60;
    # seed 6: (70 + 40 + 40) / 3 = 50; seed 7: (50 + 40 + 40) / 3 = 43.333333: mean 58.333333, n = 8 (not 24)
    assert result["mean_margin"].estimate == pytest.approx((70 + 5 * 60 + 50 + 130 / 3) / 8)
    assert result["mean_margin"].n == 8
    # the trend per seed: seed 0 slope 0; seeds 1-5: (70, 40, 70) slope 0; seed 6: (70, 40, 40): -30 / 8;
    # seed 7: (50, 40, 40): -10 / 8. Mean (-3.75 - 1.25) / 8 = -0.625 per level
    assert result["trend"].estimate == pytest.approx(-0.625)


def test_a_missing_level_is_inconclusive_and_the_references_uncertainty_is_carried():
    # level 0 only, 8 seeds all learning, level 8 expected and missing: inconclusive
    se = 5.0
    rows = [_row(0, s, -30.0 + s, ref_random_return_se=se) for s in range(8)]
    result = claims.learning_tests(rows, {REACH: (0, 8)}, reference_episodes=20)[REACH]
    assert result["missing"] == [8] and result["verdict"] == INCONCLUSIVE
    # margins 70..77: mean 73.5, s^2 = 6, s^2 / 8 = 0.75; reference se^2 = 25: se = sqrt(25.75) = 5.074446
    margin = result["margins"][0]
    assert margin.estimate == pytest.approx(73.5) and margin.se == pytest.approx(math.sqrt(25.75))
    assert claims.NO_REFERENCE_SE not in result["notes"]
    # without the reference's se in the rows, the plain interval over seeds, and a note that says so
    plain = claims.learning_tests([_row(0, s, -30.0 + s) for s in range(8)])[REACH]
    assert plain["margins"][0].se == pytest.approx(math.sqrt(0.75)) and claims.NO_REFERENCE_SE in plain["notes"]


def test_the_paired_error_of_score_minus_reference_is_carried_and_version_1_rows_are_labelled():
    # 8 seeds at level 0, margins 70..77 (s^2 / 8 = 0.75); each run's paired standard error of score minus
    # random on the same episodes: 3 for seeds 0-3, 4 for seeds 4-7: mean square (4 x 9 + 4 x 16) / 8 = 12.5,
    # so se = sqrt(0.75 + 12.5) = 3.640055; the reference's own se (5) is not used where the pairing is known
    rows = [_row(0, s, -30.0 + s, ref_random_return_se=5.0, score_minus_random_se=3.0 if s < 4 else 4.0)
            for s in range(8)]
    result = claims.learning_tests(rows, {REACH: (0,)}, reference_episodes=100)[REACH]
    assert result["margins"][0].se == pytest.approx(math.sqrt(13.25))
    assert result["notes"] == (claims.PAIRED_NOTE,)
    # one run without it: the paired error is not known for the level, so the reference's own se (25 + 0.75)
    rows[3] = {**rows[3], "score_minus_random_se": None}
    assert claims.learning_tests(rows, {REACH: (0,)}, reference_episodes=100)[REACH]["margins"][0].se == \
        pytest.approx(math.sqrt(25.75))
    # tasks version 1's rows (the committed CSVs): no score_return column; the run's final re-evaluation stands
    # in, with the same numbers, and every record says so
    old = [{k: v for k, v in {**r, "final_eval_return": r["score_return"]}.items() if k not in tables.NEW_COLUMNS}
           for r in rows]
    version_1 = claims.learning_tests(old, {REACH: (0,)}, reference_episodes=100)[REACH]
    assert claims.VERSION_1_NOTE in version_1["notes"] and claims.NO_REFERENCE_SE in version_1["notes"]
    assert version_1["margins"][0].estimate == pytest.approx(73.5)
    assert version_1["levels"][0].n == 8 and version_1["levels"][0].p == pytest.approx(1 / 256)
    assert claims.primary_tests(rows) == (TESTS, None)
    sensors = claims.sensor_tests([{**{k: v for k, v in r.items() if k != "score_return"},
                                    "final_eval_return": r["score_return"]}
                                   for r in _angles_rows(3) + _sensor_rows("imu", (0.1, 0.2, 0.3))])
    assert [r.estimate for r in sensors] == [pytest.approx(0.2)] and claims.VERSION_1_NOTE in sensors[0].notes


def _robust(level: int, seed: int, eval_level: int, final: float) -> dict:
    return _row(level, seed, None, random=0.0, eval_level=eval_level, experiment="exp2", final_policy_return=final)


def test_robustness_is_a_non_inferiority_test_of_the_ratio_with_collapsed_policies_counted():
    # random 0 everywhere, levels 0 and 1, 3 seeds: off-level margins are R(L, E != L), on-level R(L, L).
    # seed 0: R(0, 0) = 10, R(0, 1) = 9.5; R(1, 1) = 10, R(1, 0) = 9.7: off 19.2, on 20, contrast 19.2 - 18 = 1.2
    # seed 1: R(0, 0) = 10, R(0, 1) = 9.6; R(1, 1) = 10, R(1, 0) = 9.6: off 19.2, on 20, contrast 1.2
    # seed 2: R(0, 0) = 10, R(0, 1) = 9.8; R(1, 1) = -2 (collapsed), R(1, 0) = -1: off 8.8, on 8,
    #         contrast 8.8 - 7.2 = 1.6
    # contrasts (1.2, 1.2, 1.6): mean 1.333333, sd 0.230940, se 0.133333, t = 10, p = P(T_2 > 10)
    # = 0.5 (1 - 10 / sqrt(102)) = 0.004926: supported. Ratio of sums 47.2 / 48 = 0.983333.
    values = {0: {(0, 0): 10, (0, 1): 9.5, (1, 1): 10, (1, 0): 9.7},
              1: {(0, 0): 10, (0, 1): 9.6, (1, 1): 10, (1, 0): 9.6},
              2: {(0, 0): 10, (0, 1): 9.8, (1, 1): -2, (1, 0): -1}}
    rows = [_robust(level, seed, eval_level, v) for seed, cells in values.items()
            for (level, eval_level), v in cells.items()]
    record = claims.robustness_tests(rows, "final", {REACH: (0, 1)})[REACH]
    assert record.estimate == pytest.approx(47.2 / 48)
    assert record.p == pytest.approx(0.5 * (1 - 10 / math.sqrt(102)), rel=1e-6)
    assert record.verdict == SUPPORTED and record.n == 3
    assert "1 of 6 policies do not beat random" in record.sentence()
    assert claims.NO_REFERENCE_SE in record.notes  # the rows carry no reference standard error
    # with the random reference's standard error, 1 at level 0 and 2 at level 1 (100 episodes): in each seed's
    # contrast off - 0.9 on the reference at E enters -1 per off-level cell at E and +0.9 per cell counted
    # against the on-level margin at E: -1 + 0.9 = -0.1 at both levels, the same for every seed, so the mean
    # contrast carries sqrt((0.1 x 1)^2 + (0.1 x 2)^2) = sqrt(0.05) once: se^2 = 0.053333 / 3 + 0.05,
    # se = 0.260342, Welch dof 25.06, t = 1.333333 / 0.260342 = 5.121475, p = 1.3514e-5
    with_se = [{**r, "ref_random_return_se": 1.0 if r["eval_level"] == 0 else 2.0} for r in rows]
    carried = claims.robustness_tests(with_se, "final", {REACH: (0, 1)}, reference_episodes=100)[REACH]
    assert carried.p == pytest.approx(1.351438e-5, rel=1e-5) and carried.verdict == SUPPORTED
    assert carried.estimate == record.estimate and claims.NO_REFERENCE_SE not in carried.notes
    # a trained level with no rows: inconclusive, named
    missing = claims.robustness_tests(rows, "final", {REACH: (0, 1, 2)})[REACH]
    assert missing.verdict == INCONCLUSIVE and "2" in missing.notes[-1]
    # every policy keeping half its margin off-level: shown below 0.9 (not supported)
    half = [_robust(level, seed, eval_level, 10 if level == eval_level else 5 + 0.1 * seed)
            for seed in range(3) for level in (0, 1) for eval_level in (0, 1)]
    assert claims.robustness_tests(half)[REACH].verdict == NOT_SUPPORTED


def _sensor_rows(other: str, per_seed: tuple[float, ...]) -> list[dict]:
    # angles scores -60; level 0: reference margin -50 - (-150) = 100; level 8: -70 - (-150) = 80.
    # the other set's normalised difference (angles - other) / margin is d - 0.05 at level 0 and d + 0.05 at 8,
    # so its mean over the two levels is the seed's d
    rows = []
    for seed, d in enumerate(per_seed):
        for level, scripted, shift in ((0, -50.0, -0.05), (8, -70.0, 0.05)):
            margin = scripted + 150.0
            rows.append(_row(level, seed, -60.0 - (d + shift) * margin, random=-150.0, scripted=scripted,
                             sensors=other))
    return rows


def _angles_rows(seeds: int) -> list[dict]:
    return [_row(level, seed, -60.0, random=-150.0, scripted=scripted)
            for seed in range(seeds) for level, scripted in ((0, -50.0), (8, -70.0))]


def test_sensor_non_inferiority_is_holm_corrected_over_every_comparison():
    tests = claims.ClaimTests(sensor_margin=0.1)  # a margin of 0.1 of the reference margin, for round numbers
    # imu: d = (0.1, 0.2, 0.3): mean 0.2, se 0.1 / sqrt(3) = 0.057735; t = (0.2 + 0.1) / 0.057735 = 5.196152;
    #      with 2 degrees of freedom P(T > t) = 0.5 (1 - t / sqrt(t^2 + 2)) = 0.5 (1 - 5.196152 / 5.385165)
    #      = 0.5 x 0.035099 = 0.017549
    # both: d = (-0.2, -0.1, 0.0): mean -0.1 = -margin: t = 0, p = 0.5
    two = claims.sensor_tests(_angles_rows(3) + _sensor_rows("imu", (0.1, 0.2, 0.3))
                              + _sensor_rows("both", (-0.2, -0.1, 0.0)), tests=tests)
    imu, both = two
    assert imu.estimate == pytest.approx(0.2) and imu.p == pytest.approx(0.017549, abs=1e-6)
    assert both.p == pytest.approx(0.5)
    # Holm over 2: 2 x 0.017549 = 0.035099 < 0.05: imu shown; both: max(0.035099, 0.5) = 0.5: inconclusive
    assert imu.p_adjusted == pytest.approx(0.035099, abs=1e-6) and imu.verdict == SUPPORTED
    assert both.verdict == INCONCLUSIVE and "Holm over the 2 comparisons with tip inputs" in imu.sentence()
    assert "(uncorrected)" in imu.sentence() and "adjusted 0.0351" in imu.sentence()
    # a third comparison, far worse: d = (-0.6, -0.5, -0.4): mean -0.5, t = (-0.5 + 0.1) / 0.057735 = -6.928203.
    # Holm over 3: 3 x 0.017549 = 0.052648 >= 0.05: imu is no longer shown (uncorrected it would be).
    # The opposite test of the worse set: P(T < -6.928203) = 0.5 (1 - 6.928203 / sqrt(50)) = 0.010102;
    # Holm over the opposite p-values (0.982451, 0.5, 0.010102): 3 x 0.010102 = 0.030306 < 0.05: not supported.
    three = claims.sensor_tests(_angles_rows(3) + _sensor_rows("imu", (0.1, 0.2, 0.3))
                                + _sensor_rows("both", (-0.2, -0.1, 0.0))
                                + _sensor_rows("imu_orientation", (-0.6, -0.5, -0.4)), tests=tests)
    verdicts = {r.subject: r.verdict for r in three}
    assert three[0].p_adjusted == pytest.approx(0.052648, abs=1e-6)
    assert verdicts == {"angles vs imu, tip inputs": INCONCLUSIVE, "angles vs both, tip inputs": INCONCLUSIVE,
                        "angles vs imu_orientation, tip inputs": NOT_SUPPORTED}
    # goal inputs are a family of their own (the default), or one family with tip when asked
    goal = [{**r, "task_inputs": "goal"} for r in _angles_rows(3) + _sensor_rows("imu", (0.1, 0.2, 0.3))]
    rows = _angles_rows(3) + _sensor_rows("imu", (0.1, 0.2, 0.3)) + goal
    apart = claims.sensor_tests(rows, tests=tests)
    assert [r.subject for r in apart] == ["angles vs imu, tip inputs", "angles vs imu, goal inputs"]
    assert [r.inputs for r in apart] == ["tip", "goal"]
    assert all(r.p_adjusted == pytest.approx(0.017549, abs=1e-6) for r in apart)  # Holm over 1: p itself
    # the correction is still said where it leaves p as it was, in the sentence and the report's p cell
    from analysis.experiments import report
    assert all(r.corrected and "p = 0.0175 (adjusted 0.0175)" in r.sentence() for r in apart)
    assert report._p_text(apart[0]) == "0.0175 (Holm 0.0175)"
    together = claims.sensor_tests(rows, families=(("tip", "goal"),), tests=tests)
    # the default margin, 0.2: imu's t = (0.2 + 0.2) / 0.057735 = 6.928203, p = 0.5 (1 - 6.928203 / sqrt(50))
    # = 0.010102
    assert claims.sensor_tests(rows)[0].p == pytest.approx(0.010102, abs=1e-6)
    assert all(r.p_adjusted == pytest.approx(0.035099, abs=1e-6) for r in together)  # 2 x 0.017549, tie kept


def test_a_planned_sensor_family_tests_only_complete_comparisons_with_holm_over_the_whole_plan():
    """A sweep still running: the plan has three comparisons; imu is complete, both has 4 of its 6 (level,
    seed) pairs (seeds 0 and 1), imu_orientation none. Only imu is tested, and Holm's m is the plan's 3 (the
    untested two enter with p = 1), so imu's adjusted p is the one the complete family can only raise."""
    tests = claims.ClaimTests(sensor_margin=0.1)
    plan = {(REACH, other, "tip"): frozenset((level, seed) for level in (0, 8) for seed in range(3))
            for other in ("imu", "both", "imu_orientation")}
    partial_both = [r for r in _sensor_rows("both", (-0.2, -0.1, 0.0)) if r["seed"] < 2]
    rows = _angles_rows(3) + _sensor_rows("imu", (0.1, 0.2, 0.3)) + partial_both
    imu, both, orientation = claims.sensor_tests(rows, tests=tests, planned=plan)
    # imu as in the test above: p = 0.017549; Holm over 3 with (0.017549, 1, 1): 3 x 0.017549 = 0.052648
    assert imu.p == pytest.approx(0.017549, abs=1e-6) and imu.p_adjusted == pytest.approx(0.052648, abs=1e-6)
    assert imu.verdict == INCONCLUSIVE and "Holm over the 3 comparisons with tip inputs" in imu.sentence()
    assert (both.subject, both.verdict, both.n, both.p) == ("angles vs both, tip inputs", claims.NOT_ALL_IN, 0,
                                                            None)
    assert both.notes == ("interim: 4 of 6 (level, seed) pairs in; tested when all are",)
    assert orientation.notes == ("interim: 0 of 6 (level, seed) pairs in; tested when all are",)
    assert (imu.pairs_in, both.pairs_in, orientation.pairs_in) == (None, (4, 6), (0, 6))
    assert {imu.inputs, both.inputs, orientation.inputs} == {"tip"}  # tested or not, each knows its inputs
    # without the plan the rows decide: imu and the partial both (d = (-0.2, -0.1): t = (-0.15 + 0.1) / 0.05
    # = -1 with 1 degree of freedom, p = 0.75), Holm over 2: imu's 2 x 0.017549 = 0.035099 passes, too early
    unplanned = claims.sensor_tests(rows, tests=tests)
    assert [r.subject for r in unplanned] == ["angles vs imu, tip inputs", "angles vs both, tip inputs"]
    assert unplanned[0].p_adjusted == pytest.approx(0.035099, abs=1e-6) and unplanned[0].verdict == SUPPORTED
    # complete, the plan gives the rows' own answer
    complete = _angles_rows(3) + _sensor_rows("imu", (0.1, 0.2, 0.3)) + _sensor_rows("both", (-0.2, -0.1, 0.0))
    two = {key: pairs for key, pairs in plan.items() if key[1] != "imu_orientation"}
    assert claims.sensor_tests(complete, tests=tests, planned=two) == claims.sensor_tests(complete, tests=tests)


def test_claim_iii_is_judged_against_the_comparisons_exp3_plans_before_any_result():
    """At laptop exp3 plans 9 comparisons with tip inputs (reach, stay, throw x imu, imu_orientation, both) and
    4 with goal inputs (reach, throw x imu, imu_orientation), each at levels 0 and 8 x seeds 0-7 beside an
    angles run; with no exp3 run in, every one reads interim and the claim is inconclusive."""
    from analysis.experiments import report
    from analysis.experiments.sweep import build_sweep

    sweep = build_sweep("exp3", "laptop")
    plan = report.planned_comparisons(sweep)
    pairs = frozenset((level, seed) for level in (0, 8) for seed in range(8))
    tip = [key for key in plan if key[2] == "tip"]
    assert len(tip) == 9 and len(plan) == 13 and set(plan.values()) == {pairs}
    assert {key[1] for key in plan} == {"imu", "imu_orientation", "both"}
    assert ("flex_reacher", "stay") not in {key[0] for key in plan if key[2] == "goal"}
    records = claims.sensor_tests([], planned=plan)
    assert len(records) == 13 and all(r.verdict == claims.NOT_ALL_IN and r.n == 0 for r in records)
    assert all(r.notes == ("interim: 0 of 16 (level, seed) pairs in; tested when all are",) for r in records)
    # the report's verdict cell says how far each has come
    assert {report._record_cells(r)[2] for r in records} == {
        "interim: 0 of 16 (level, seed) pairs in: inconclusive until all runs are in"}
