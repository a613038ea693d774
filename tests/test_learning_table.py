"""benchmarks.learning_table: the k-of-n counts of docs/agents.md's learning tables, from run directories."""

import json

import pytest

from benchmarks import learning_curves, learning_table


def _run(logdir, name, preset, best, success, evals):
    d = logdir / name
    d.mkdir(parents=True)
    rows = [{"kind": "train", "step": 1000, "return": -1.0}]
    rows += [{"kind": "eval", "step": step, "return": ret} for step, ret in evals]
    (d / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (d / "summary.json").write_text(json.dumps({
        "preset": preset, "best_eval_return": best, "best_step": evals[-1][0], "final_eval_return": best - 1,
        "final_eval_return_std": 0.5, "final_success_rate": success}))


def test_setting_rows_count_seeds_at_the_thresholds(tmp_path):
    for seed, rate in enumerate([1.0, 0.95, 0.89, 0.9, 0.2]):
        _run(tmp_path, f"flex_reacher-reach-flex4-angles-paper-s{seed}", "paper", -20.0 - seed, rate,
             [(10_000, -50.0), (100_000, -30.0)])
    for seed, best in enumerate([599.0, 600.0, 900.0]):
        _run(tmp_path, f"cartpole-balance-paper-s{seed}", "paper", best, None, [(5_000, 100.0)])
    _run(tmp_path, "unfinished-s0", "paper", 0.0, None, [(1, 0.0)])
    (tmp_path / "unfinished-s0" / "summary.json").unlink()
    rows = learning_table.per_setting_table(learning_table.load_runs(tmp_path))
    assert len(rows) == 4  # header, separator, two settings (the unfinished run is left out)
    cart, reach = rows[2].split(" | "), rows[3].split(" | ")
    assert cart[0] == "| cartpole-balance-paper" and cart[1] == "0, 1, 2"
    assert cart[5] == "2 of 3 (>= 600) |"
    assert reach[2] == "100%, 95%, 89%, 90%, 20%" and reach[3] == "3 of 5"
    assert reach[4] == "-20.0, -21.0, -22.0, -23.0, -24.0 (mean -22.0)"


def test_curve_takes_the_last_evaluation_of_each_window():
    rows = [{"kind": "eval", "step": s, "return": r} for s, r in [(5_000, 1.0), (9_000, 2.0), (10_001, 3.0),
                                                                  (100_000, 9.0)]]
    assert learning_table.curve(rows) == [2.0, 3.0, None, None, None, None, None, None, None, 9.0]


def test_missing_logdir_is_a_clear_error(tmp_path):
    with pytest.raises(SystemExit, match="not a directory of learning runs"):
        learning_table.main([str(tmp_path / "nope")])


def test_median_curve_holds_each_runs_last_evaluation():
    import numpy as np

    a = (np.array([10.0, 30.0]), np.array([1.0, 5.0]))
    b = (np.array([20.0]), np.array([3.0]))
    c = (np.array([10.0, 20.0]), np.array([0.0, 10.0]))
    out = learning_curves.median_curve([a, b, c], np.array([0.0, 10.0, 25.0, 30.0]))
    assert np.isnan(out[0])  # before any evaluation
    np.testing.assert_array_equal(out[1:], [0.5, 3.0, 5.0])  # median of (1, 0); of (1, 3, 10); of (5, 3, 10)
    assert learning_curves._title("flex_reacher-reach-flex4-angles") == "flex_reacher/reach, flex 4, angles"


def test_claim_rows_count_seeds_against_the_reference():
    results = {"flex_thrower-throw-flex4-angles-paper": {0: 1.5, 1: 1.59, 2: 1.6},
               "flex_reacher-stay-flex0-angles-paper": {0: -30.0, 1: -40.0}}
    references = {"flex_thrower-throw-flex4-angles-paper": 2.0, "flex_reacher-stay-flex0-angles-paper": -40.0}
    factors = {"flex_thrower-throw-flex4-angles-paper": 0.8, "flex_reacher-stay-flex0-angles-paper": 1.0}
    rows = learning_table.claim_rows(results, references, factors)
    stay, throw = rows[2].split(" | "), rows[3].split(" | ")
    assert stay[0] == "| flex_reacher-stay-flex0-angles-paper" and stay[-1] == "1 of 2 |"  # -40 is not above -40
    assert stay[4] == "> -40"
    assert throw[2] == "1.5, 1.59, 1.6" and throw[4] == ">= 0.8 x 2 = 1.6" and throw[-1] == "1 of 3 |"


def test_final_result_reads_the_summary_first(tmp_path):
    summary = {"final_eval_return": -12.5, "final_outcomes": {"puck_displacement": 1.25}}
    assert learning_table.final_result(tmp_path, summary, "return") == -12.5
    assert learning_table.final_result(tmp_path, summary, "puck_displacement") == 1.25
    assert learning_table.RUN_SETTING.fullmatch("flex_ant-walk-flex4-angles-modern-s2")["flex"] == "4"


def test_multiseed_members_are_named_as_their_single_runs(tmp_path):
    from agents.config import make_config

    cfg = make_config("modern", domain="flex_reacher", task="stay", flex=8, seed=3)
    _run(tmp_path, "multi/flex8/seed_3", "modern", -30.0, 1.0, [(100_000, -30.0)])
    (tmp_path / "multi" / "flex8" / "seed_3" / "config.json").write_text(cfg.to_json())
    _run(tmp_path, "flex_reacher-stay-flex0-angles-modern-s3", "modern", -31.0, 1.0, [(100_000, -31.0)])
    runs = learning_table.load_runs(tmp_path)
    assert [r.name for r in runs] == ["flex_reacher-stay-flex0-angles-modern-s3",
                                      "flex_reacher-stay-flex8-angles-modern-s3"]
    assert runs[1].path == tmp_path / "multi" / "flex8" / "seed_3"


REFS = {"random": {"return": -150.0, "puck_displacement": 0.1}, "pd": {"return": -50.0},
        "push_plus": {"puck_displacement": 0.30}, "push_minus": {"puck_displacement": 0.45}}


def test_the_learnability_bar_is_the_share_of_the_pd_margin_or_the_best_constant_action():
    bar, how = learning_table.learnability_bar("margin", "return", REFS)
    assert bar == pytest.approx(-150.0 + 0.8 * 100.0) and how.endswith("= -70.0")
    bar, how = learning_table.learnability_bar("constants", "puck_displacement", REFS)
    assert bar == 0.45 and "-1: 0.450" in how
    with pytest.raises(ValueError, match="valid: margin, constants"):
        learning_table.learnability_bar("best", "return", REFS)


def test_learnability_rows_count_seeds_and_need_two_of_three_on_the_arm_three_of_three_on_the_thrower():
    results = {("flex_reacher", "stay", 0): {0: -70.0, 1: -69.9, 2: -70.1},  # -70.0 is at the bar: it meets it
               ("flex_reacher", "stay", 8): {0: -60.0, 1: -80.0, 2: -90.0},
               ("flex_thrower", "throw", 4): {0: 0.46, 1: 0.9, 2: 0.45}}  # 0.45 equals a constant: not beaten
    rows = learning_table.learnability_rows(results, {key: REFS for key in results})
    stay0, stay8, throw4 = (r.split(" | ") for r in rows[2:])
    assert stay0[5] == "2 of 3" and stay0[6].startswith("yes")  # -70.1 misses; 2 of 3 suffice
    assert stay8[5] == "1 of 3" and stay8[6].startswith("no")
    assert throw4[5] == "2 of 3" and throw4[6] == "no (needs 3 of 3) |"


def test_the_learnability_table_reads_version_2_runs_only(tmp_path):
    for version, seed in ((2, 0), (2, 1), (None, 2)):
        d = tmp_path / f"flex_reacher-reach-flex4-angles-paper-s{seed}"
        d.mkdir()
        (d / "metrics.jsonl").write_text("")
        env = {"domain": "flex_reacher"} | ({"tasks_version": version} if version else {})
        (d / "summary.json").write_text(json.dumps({"env": env, "final_eval_return": -60.0 - seed}))
    asked = []
    rows = learning_table.learnability_table(learning_table.load_runs(tmp_path),
                                             reference=lambda *key: asked.append(key) or REFS)
    assert asked == [("flex_reacher", "reach", 4, 2)]  # one reference per level, of the runs' version
    assert rows[2].split(" | ")[3:6] == ["-60.0, -61.0 (return)", ">= -150.0 + 0.8 x (-50.0 - -150.0) = -70.0",
                                         "2 of 2"]
