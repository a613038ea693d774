"""Numbers recorded on another machine: the checks against them hold when the start moves by 1 ulp (as
another CPU moves it) and fail for a real change of the physics or of a reward (docs/reliability.md,
"Numbers recorded on another machine")."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flexsuite import suite
from flexsuite.entities.ant import ball_period
from flexsuite.levels import LEVELS
from flexsuite.measure import doc_tables, report
from flexsuite.measure.doc_tables import Tolerance
from flexsuite.measure.reproducibility import nudged_starts
from flexsuite.tasks import rewards
from tests.helpers import fingerprints
from tests.helpers.fingerprints import assert_matches_the_recording

DOCS = Path(__file__).resolve().parents[1] / "docs"
TOLERANCES = {"return": Tolerance(1.0, "test", rows={"policy": frozenset({"trot"})})}
HEADER = ("level", "policy", "return")


# --- the comparison of generated tables ---------------------------------------------------------------------
def test_a_number_agrees_within_its_columns_tolerance_and_one_printed_digit():
    assert doc_tables.row_differences(HEADER, ("4", "trot", "298.4"), ("4", "trot", "299.5"), TOLERANCES) == []
    [problem] = doc_tables.row_differences(HEADER, ("4", "trot", "298.4"), ("4", "trot", "299.6"), TOLERANCES)
    assert "'return'" in problem and "299.6" in problem


def test_rows_of_another_kind_and_other_columns_are_compared_exactly():
    [problem] = doc_tables.row_differences(HEADER, ("4", "zero", "198.6"), ("4", "zero", "198.7"), TOLERANCES)
    assert "'return'" in problem and "compared exactly" in problem
    [problem] = doc_tables.row_differences(HEADER, ("4", "trot", "298.4"), ("5", "trot", "298.4"), TOLERANCES)
    assert "'level'" in problem


def test_the_text_around_a_tolerated_number_must_match():
    tolerances = {"result": Tolerance(0.1, "test")}
    header = ("policy", "result")
    assert doc_tables.row_differences(header, ("pd", "distance 0.232"), ("pd", "distance 0.301"), tolerances) == []
    [problem] = doc_tables.row_differences(header, ("pd", "distance 0.232"), ("pd", "height 0.232"), tolerances)
    assert "not the same text" in problem
    assert doc_tables.row_differences(header, ("pd", "3%"), ("pd", "3.05%"), tolerances) == []


def test_prose_headers_and_the_number_of_lines_are_compared_exactly():
    table = "intro\n\n| level | policy | return |\n|---|---|---|\n| 4 | trot | 298.4 |"
    assert doc_tables.differences(table, table.replace("298.4", "298.9"), TOLERANCES) == []
    assert doc_tables.differences(table, table.replace("intro", "outro"), TOLERANCES) == [
        "line 1: 'intro' != 'outro'"]
    assert doc_tables.differences(table, table.replace("| return |", "| score |"), TOLERANCES)
    assert doc_tables.differences(table, table + "\n| 8 | trot | 310.9 |", TOLERANCES) == [
        "5 lines recorded, 6 regenerated"]


def test_missing_rows_finds_each_recomputed_row_among_the_recorded_ones():
    document = "| level | policy | return |\n|---|---|---|\n| 4 | zero | 198.6 |\n| 4 | trot | 298.4 |\n"
    assert doc_tables.missing_rows(document, ["| 4 | trot | 297.6 |", "| 4 | zero | 198.6 |"], HEADER,
                                   TOLERANCES) == []
    assert doc_tables.missing_rows(document, ["| 4 | zero | 200.6 |"], HEADER, TOLERANCES) == [
        "| 4 | zero | 200.6 |"]
    assert doc_tables.missing_rows(document, ["| 4 | trot | 298.4 |"], ("level", "policy", "score"),
                                   TOLERANCES) == ["| 4 | trot | 298.4 |"]


def test_every_declared_tolerance_names_a_generated_column_and_says_why():
    """A renamed column would silently lose its tolerance's meaning (and be compared exactly)."""
    generated = (DOCS / "tasks.md").read_text(encoding="utf-8")
    headers = {cell for line in generated.splitlines() if (cells := doc_tables.table_cells(line)) for cell in cells}
    for column, tolerance in doc_tables.COLUMN_TOLERANCES.items():
        assert column in headers, column
        assert tolerance.absolute > 0 and len(tolerance.why) > 20
        assert set(tolerance.rows) <= headers


# --- nudged starts ----------------------------------------------------------------------------------------------
def _start(env) -> np.ndarray:
    env.reset()
    return env.physics.data.qpos.copy()


def test_nudged_starts_move_every_coordinate_by_one_ulp_only_within_the_block():
    plain = suite.load("flex_ant", "walk", task_kwargs=dict(flex=4, random=0))
    env = suite.load("flex_ant", "walk", task_kwargs=dict(flex=4, random=0))
    first = _start(plain)
    with nudged_starts(0):
        nudged = _start(env)
    up, down = nudged == np.nextafter(first, np.inf), nudged == np.nextafter(first, -np.inf)
    assert np.all(up | down) and up.any() and down.any()
    np.testing.assert_array_equal(_start(env), _start(plain))  # after the block: the next episodes, unnudged


# --- recorded models and rollouts -------------------------------------------------------------------------------
@pytest.mark.parametrize(("domain", "task", "level"), fingerprints.CASES)
def test_the_recordings_hold_for_nudged_starts(domain, task, level):
    kwargs = fingerprints.RECORDED_TASK_KWARGS
    with nudged_starts(1):
        nudged = fingerprints.record(domain, task, level, **kwargs)
    assert not np.array_equal(nudged.start, fingerprints.record(domain, task, level, **kwargs).start)
    assert_matches_the_recording(fingerprints.load(domain, task, level), nudged)


@pytest.mark.parametrize(("domain", "task", "period"), [
    ("flex_reacher", "stay", LEVELS[8].period),
    ("flex_thrower", "throw", LEVELS[8].period),
    ("flex_ant", "walk", ball_period(LEVELS[8])),
])
def test_a_one_percent_stiffer_spring_fails_the_recordings(domain, task, period):
    stiffer = dict(period=period / math.sqrt(1.01), damping_ratio=LEVELS[8].damping_ratio)
    recorded = fingerprints.load(domain, task, 8)
    fresh = fingerprints.record(domain, task, stiffer, **fingerprints.RECORDED_TASK_KWARGS)
    assert any(problem.startswith("jnt_stiffness") for problem in
               fingerprints.model_differences(recorded.model, fresh.model))
    if domain != "flex_ant":  # the arm's rollout alone would tell it too
        moved = np.abs(fresh.stable()["arm_positions"] - recorded.stable["arm_positions"]).max()
        assert moved > 1e4 * fingerprints.ROLLOUT_ATOL


def test_a_model_some_ulps_off_matches_and_one_a_billionth_off_does_not():
    recorded = fingerprints.load("flex_ant", "walk", 8)
    model = fingerprints.record("flex_ant", "walk", 8, **fingerprints.RECORDED_TASK_KWARGS).model
    stiffness = model.jnt_stiffness.copy()
    model.jnt_stiffness[:] = stiffness + 16 * np.spacing(stiffness)
    assert fingerprints.model_differences(recorded.model, model) == []
    model.jnt_stiffness[:] = stiffness * (1 + 1e-9)
    [problem] = fingerprints.model_differences(recorded.model, model)
    assert problem.startswith("jnt_stiffness")


# --- the generated docs -----------------------------------------------------------------------------------------
ANT_REFERENCES = "Reference scores of the ant"


def _chaotic_sections(recorded: str) -> list[tuple[str, object]]:
    """(heading, function) of the generated sections whose tables have a column with a declared tolerance
    (`doc_tables.COLUMN_TOLERANCES`): those whose numbers come from rollouts that a 1-ulp nudge of the start
    moves. The others are read from the compiled models or measured from starts they set themselves (the arm's
    measured dynamics, minutes to compute, regenerate bit for bit from nudged starts)."""
    chaotic = []
    for heading, make in (*report.ARM_SECTIONS, *report.ANT_SECTIONS, *report.TASK_SECTIONS):
        headers = {cell for line in doc_tables.section(recorded, heading).splitlines()
                   if (cells := doc_tables.table_cells(line)) for cell in cells}
        if headers & set(doc_tables.COLUMN_TOLERANCES):
            chaotic.append((heading, make))
    return chaotic


def test_the_generated_tables_from_nudged_starts_still_match_docs_tasks_md():
    """The generated sections with chaotic columns, regenerated from 1-ulp nudged starts (another CPU's kind of
    change), move (the ant's trot by many printed digits) and still pass: every column that a nudge moves has
    a tolerance, so a chaotic column added to them later without one fails here, on the machine that adds it."""
    document = (DOCS / "tasks.md").read_text(encoding="utf-8")
    recorded = doc_tables.block(document, report.GENERATED_START, report.GENERATED_END)
    chaotic = _chaotic_sections(recorded)
    assert {heading for heading, _ in chaotic} >= {ANT_REFERENCES, "Ball-joint dynamics of the ant (measured)"}
    with nudged_starts(0):
        nudged = {heading: make() for heading, make in chaotic}
    assert nudged[ANT_REFERENCES] != doc_tables.section(recorded, ANT_REFERENCES)
    for heading, markdown in nudged.items():
        assert doc_tables.differences(doc_tables.section(recorded, heading), markdown) == [], heading


def test_a_one_percent_larger_healthy_reward_makes_the_ant_references_stale(monkeypatch):
    """1% more healthy reward moves the zero policy's rows (a standing ant: not chaotic, compared exactly) by
    2.0, and the check fails there; the chaotic rows move by 2.0 too, inside their tolerance."""
    document = (DOCS / "tasks.md").read_text(encoding="utf-8")
    recorded = doc_tables.section(doc_tables.block(document, report.GENERATED_START, report.GENERATED_END),
                                  ANT_REFERENCES)
    monkeypatch.setattr(rewards, "ANT_HEALTHY_REWARD", 1.01 * rewards.ANT_HEALTHY_REWARD)
    problems = doc_tables.differences(recorded, report.ant_references_markdown())
    assert len(problems) == 3 and all("'return'" in problem and "compared exactly" in problem
                                      for problem in problems), problems
