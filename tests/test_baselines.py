"""Reference scores (flexsuite.measure.baselines): the scripted controllers beat doing nothing and acting at random."""

from __future__ import annotations

from pathlib import Path

import pytest

from flexsuite.measure import baselines
from flexsuite.measure.doc_tables import table_cells
from tests.helpers.cli import in_process

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("version", [1, 2])
@pytest.mark.parametrize("level", [0, 8])
def test_pd_stay_beats_random_and_zero(level, version):
    scores = baselines.reference_scores("flex_reacher", "stay", level, episodes=5, seed=0, version=version)
    assert set(scores) == ({"zero", "random", "pd"} if version == 1 else {"zero", "random", "pd", "pd_rigid"})
    assert scores["pd"]["return"] > scores["random"]["return"] + 50
    assert scores["pd"]["return"] > scores["zero"]["return"] + 50
    assert scores["pd"]["success"] == 1.0 and scores["zero"]["success"] == 0.0
    assert scores["zero"]["return"] == -200.0  # no episode starts at the goal, and nothing moves


@pytest.mark.parametrize("level", [0, 4, 8])
def test_best_open_loop_throw_goes_further_than_30_cm_in_version_1(level):
    scores = baselines.reference_scores("flex_thrower", "throw", level, episodes=3, seed=0, version=1)
    assert list(scores) == ["zero", "random", "open_loop_throw"]  # version 1's references, as they were
    assert scores["open_loop_throw"]["puck_displacement"] > 0.3
    assert scores["open_loop_throw"]["success"] == 1.0
    assert scores["open_loop_throw"]["return"] > scores["random"]["return"] + 20
    assert scores["zero"]["puck_displacement"] < 1e-3 and scores["zero"]["return"] == pytest.approx(
        100 * scores["zero"]["puck_displacement"])


def test_scores_are_seeded():
    first = baselines.reference_scores("flex_reacher", "reach", 3, episodes=2, seed=7)
    assert baselines.reference_scores("flex_reacher", "reach", 3, episodes=2, seed=7) == first
    assert baselines.reference_scores("flex_reacher", "reach", 3, episodes=2, seed=8) != first


def test_version_2s_thrower_references_come_in_order_with_the_aimed_throw_first():
    names = list(baselines.BASELINES["flex_thrower", "throw"].for_version(2))
    assert names[:3] == ["zero", "random", "aimed_throw"]  # the first scripted one is the task's reference
    assert {"aimed_throw_level0", "single_switch", "push_minus", "push_plus", "open_loop_throw"} <= set(names)


def test_the_aimed_throw_stops_its_back_swing_short_of_the_puck_and_strikes_it():
    """Rigid arm, one episode: the base never turns past the puck's angle (counter-clockwise from the start)
    while swinging back, then the puck moves."""
    import math

    from flexsuite import rollout

    env = baselines._load("flex_thrower", "throw", 0, 3)
    angles = []
    result = rollout.run_episode(env, baselines.aimed_throw(env, *baselines.AIMED_THROWS[2][0]),
                                 on_step=lambda ts, a: angles.append(env.task.arm.base_angle(env.physics)))
    puck = env.task.puck_start(env.physics)
    to_puck = (math.atan2(puck[1], puck[0]) - angles[0]) % (2 * math.pi)
    assert max(angles) - angles[0] < to_puck  # the back-swing stops short of the puck (no touch)
    assert result.outcomes["puck_displacement"] > 0.3


@pytest.mark.parametrize("version", [1, 2])
def test_pd_gains_cover_every_level_and_the_schedule_is_as_documented(version):
    assert set(baselines.PD_GAINS[version]) == set(range(9))
    schedule = baselines.throw_schedule(2, 3, steps=7)[:, 0].tolist()
    assert schedule == [1, 1, -1, -1, -1, 0, 0]


@pytest.mark.parametrize(("args", "message"), [
    (("flex_ant", "run", 0, 1),
     "valid tasks are ['flex_reacher/reach', 'flex_reacher/stay', 'flex_thrower/throw', 'flex_ant/walk']"),
    (("flex_reacher", "stay", 9, 1), "valid levels are the integers 0..8"),
    (("flex_reacher", "stay", 1.0, 1), "valid levels"),
    (("flex_reacher", "stay", 1, 0), "positive integer"),
])
def test_bad_arguments_name_the_valid_choices(args, message):
    with pytest.raises(ValueError, match=r"valid|positive") as info:
        baselines.reference_scores(*args)
    assert message in str(info.value)


def _cli(*args):
    return in_process(baselines.main, args, "flexsuite-baselines")


@pytest.mark.parametrize(("args", "message"), [
    (["--tasks", "flex_reacher/throw"], "unknown task 'flex_reacher/throw'; valid tasks are"),
    (["--flex", "9"], "argument --flex: unknown flex level 9 (in '9'); valid levels are the integers 0..8"),
    (["--episodes", "0"], "must be a positive integer"),
    (["--seed", "-1"], "argument --seed: must be an integer in [0, 4294967295]"),
    (["--flex", "3-1"], "argument --flex: the level range '3-1' is empty"),
    (["--levels", "0", "8"], "argument --levels: flexsuite-baselines takes the levels as --flex, in "
                             "flexsuite-train's syntax: --flex 0-8, --flex 0,4,8"),
])
def test_cli_errors_are_one_line_with_exit_code_2(args, message, tmp_path):
    target = tmp_path / "out.md"
    result = _cli(*args, "--write", str(target))
    assert result.returncode == 2 and message in result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith("flexsuite-baselines: error:")
    assert "Traceback" not in result.stderr and not target.exists()


def test_cli_prints_and_writes_the_table(tmp_path):
    args = ["--tasks", "flex_reacher/reach", "--flex", "0", "--episodes", "1"]
    printed = _cli(*args)
    assert printed.returncode == 0, printed.stderr
    assert "| flex_reacher/reach | 0 | pd |" in printed.stdout and baselines.GENERATED_START in printed.stdout
    target = tmp_path / "b.md"
    target.write_text("# Baselines\n\nintro\n", encoding="utf-8")
    assert _cli(*args, "--write", str(target)).returncode == 0
    assert _cli(*args, "--write", str(target)).returncode == 0  # rewriting replaces the block
    text = target.read_text(encoding="utf-8")
    assert text.startswith("# Baselines\n\nintro\n") and text.count(baselines.GENERATED_START) == 1
    assert printed.stdout.strip() in text


def test_writing_some_tasks_keeps_the_other_rows_of_the_same_settings(tmp_path):
    target = tmp_path / "b.md"
    common = ["--flex", "0", "--episodes", "1", "--write", str(target)]
    assert _cli("--tasks", "flex_reacher/stay", *common).returncode == 0
    stay = [line for line in target.read_text(encoding="utf-8").splitlines() if "| flex_reacher/stay |" in line]
    target.write_text(target.read_text(encoding="utf-8").replace(stay[0], stay[0].replace("| zero |", "| old |")),
                      encoding="utf-8")
    assert _cli("--tasks", "flex_reacher/reach", *common).returncode == 0
    text = target.read_text(encoding="utf-8")
    names = [cells[:3] for line in text.splitlines() if (cells := table_cells(line)) and "/" in cells[0]]
    assert names == [("flex_reacher/reach", "0", p) for p in ("zero", "random", "pd", "pd_rigid")] + [
        ("flex_reacher/stay", "0", p) for p in ("old", "random", "pd", "pd_rigid")]  # kept as recorded, in task order
    assert "--version 2 --tasks flex_reacher/reach flex_reacher/stay --episodes 1 --seed 0`" in text
    assert _cli("--tasks", "flex_reacher/stay", *common).returncode == 0  # the task's rows replaced
    assert "| old |" not in target.read_text(encoding="utf-8")
    other = _cli("--tasks", "flex_reacher/reach", "--flex", "0", "--episodes", "2", "--write", str(target))
    assert other.returncode == 0 and "made with other settings" in other.stderr  # never mixed: all replaced
    text = target.read_text(encoding="utf-8")
    assert "flex_reacher/stay |" not in text and "; 2 episodes per row, seed 0" in text


def test_every_task_has_references_and_each_row_carries_its_result_measure():
    from flexsuite import suite

    assert set(baselines.BASELINES) == set(suite.ALL_TASKS)
    ant = baselines.reference_scores("flex_ant", "walk", 0, episodes=1, seed=0)
    assert set(ant) == {"zero", "random", "trot"}
    assert set(ant["trot"]) == {"return", "return_std", "return_se", "length", "forward_progress"}  # no success
    assert ant["trot"]["forward_progress"] > 1.0 > abs(ant["zero"]["forward_progress"])
    row = baselines.table_rows("flex_ant", "walk", 0, 1, 0)[2]
    assert row.startswith("| flex_ant/walk | 0 | trot |") and "| - | forward_progress " in row


@pytest.mark.slow
def test_the_tables_are_what_the_tuners_find_at_level_0():
    """`PD_GAINS`, `AIMED_THROWS` and `SINGLE_SWITCHES` of version 2 are the searches' results (minutes)."""
    assert baselines.tune_pd_gains(0, version=2) == baselines.PD_GAINS[2][0]
    assert baselines.best_aimed_throw(0, version=2) == baselines.AIMED_THROWS[2][0]
    assert baselines.best_single_switch(0, version=2) == baselines.SINGLE_SWITCHES[2][0]
