"""Tasks version 2's criteria, on the compiled tasks (`flexsuite.measure.control_effects`): flexibility costs a
controller tuned on the rigid arm, a level-aware one recovers it, the thrower must aim. Few episodes each
(the seeded first episodes of the 100 the generated tables of docs/tasks.md average, whose figures are quoted
beside each bound); the bounds leave the margin that few episodes need."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from flexsuite import versions
from flexsuite.measure import control_effects
from flexsuite.measure.control_effects import Estimate, difference, equal_share_periods, ratio
from tests.helpers.cli import in_process

ARM_EPISODES = 20
THROW_EPISODES = 10
PROG = "python -m flexsuite.measure.control_effects"


@pytest.fixture(scope="module")
def stay():
    return {row["level"]: row for row in control_effects.arm_effects("stay", (2, 4, 6, 8), ARM_EPISODES)}


def test_the_rigid_tuned_pd_loses_a_quarter_of_its_margin_at_level_8(stay):
    """On these 20 episodes it keeps 0.70 +- 0.06 (on 100: 0.66 +- 0.02, the slow test below)."""
    assert stay[8]["keep"].mean <= 0.75


@pytest.mark.slow
def test_the_rigid_tuned_pd_keeps_at_most_70_percent_of_its_margin_at_level_8_on_100_episodes():
    row = control_effects.arm_effects("stay", (8,), episodes=100)[0]
    assert row["keep"].mean <= 0.70


def test_the_loss_is_spread_across_the_ladder(stay):
    """Every level loses more than the one before, and the first half of the ladder already loses a
    sizable part of level 8's loss (the periods were chosen for equal shares)."""
    keeps = [stay[level]["keep"].mean for level in (2, 4, 6, 8)]
    assert all(a > b for a, b in itertools.pairwise(keeps))
    loss = {level: 1 - stay[level]["keep"].mean for level in (2, 4, 6, 8)}
    assert 0.1 <= loss[2] / loss[8] <= 0.5
    assert 0.3 <= loss[4] / loss[8] <= 0.75


def test_the_level_aware_pd_recovers_at_least_half_of_the_loss_at_level_8(stay):
    assert stay[8]["recovers"].mean >= 0.5


def test_the_references_stay_inside_the_stop(stay):
    """The level-aware PD bends the link to about half the stop at level 8, the rigid-tuned one further,
    neither reaches it (resonant bang-bang may: tests/test_arm_dynamics.py)."""
    stop = versions.design().arm.stop
    assert stay[8]["pd"]["peak_bend"].mean <= 0.55 * stop
    assert stay[8]["pd_rigid"]["peak_bend"].mean < 0.8 * stop


def test_a_reach_bends_the_tip_by_more_than_25_mm_at_level_8():
    effects = control_effects.policy_effects("flex_reacher", "reach", 8, "pd_rigid", episodes=5)
    assert effects["peak_deflection"].mean >= 0.025


THROW_LEVELS = (0, 4, 8)


@pytest.fixture(scope="module")
def throws():
    return {row["level"]: row for row in control_effects.thrower_effects(THROW_LEVELS, THROW_EPISODES)}


@pytest.mark.parametrize("level", [0, 4])
def test_the_aimed_throw_beats_every_fixed_action_by_30_percent(throws, level):
    """Held +1, held -1 and the level's best single switch (`over_fixed`); on 100 episodes 1.63 at level 0 and
    2.8 at level 4 (docs/tasks.md). On these 10 the ratio's standard error is about 0.06 at level 0, so the
    bound is the criterion itself. (Level 8's best switch whips the puck far in a few episodes, a return
    spread of 45 points: 10 episodes cannot bound it; the slow test below checks every level on 100.)"""
    assert throws[level]["over_fixed"].mean >= 1.3


@pytest.mark.slow
def test_the_thrower_criteria_hold_at_every_level_on_100_episodes():
    """The generated table's figures (minutes): the aimed throw beats every fixed action by 30%, level 0's
    replayed at level 8 loses at least 20%, success is 80% of the aimed throw's distance (within 2%, about one
    standard error of the mean distance: room for another CPU's rounding of chaotic strikes)."""
    rows = control_effects.thrower_effects(episodes=100)
    design = versions.design().thrower
    for row in rows:
        assert row["over_fixed"].mean >= 1.3, row["level"]
        distance = row["aimed_throw"]["puck_displacement"].mean
        assert design.success_displacements[row["level"]] == pytest.approx(0.8 * distance, rel=0.02)
    assert rows[8]["replay_keeps"].mean <= 0.8


def test_level_0s_best_throw_replayed_at_level_8_loses_at_least_20_percent(throws):
    """Level 0's margin (0.3 rad) makes the floppy arm's tip strike the puck on its back-swing: on 100
    episodes it keeps 0.02 of level 8's own (0.86 +- 0.28 against 38.5 +- 0.7)."""
    assert throws[8]["replay_keeps"].mean <= 0.8
    assert throws[0]["replay_keeps"].mean == pytest.approx(1.0)  # the same policy at its own level


@pytest.mark.parametrize("level", THROW_LEVELS)
def test_success_is_80_percent_of_the_levels_best_scripted_throw(throws, level):
    """The design's success distances are 80% of the aimed throw's mean distance on 100 episodes; these 10
    episodes' mean is within 15% of it, three of their standard errors (about 5%; level 8's first 10 fall 9%
    short of its 100)."""
    design = versions.design().thrower
    distance = throws[level]["aimed_throw"]["puck_displacement"].mean
    assert design.success_displacements[level] == pytest.approx(0.8 * distance, rel=0.15)


def test_the_command_takes_levels_as_flex_and_refuses_levels(monkeypatch):
    measured = []
    monkeypatch.setattr(control_effects, "thrower_effects", lambda levels, *args: measured.append(levels) or [])
    monkeypatch.setattr(control_effects, "thrower_markdown", lambda rows: "")
    assert in_process(control_effects.main, ["--tasks", "throw", "--flex", "0,2-3"], PROG).returncode == 0
    assert measured == [(0, 2, 3)]
    refused = in_process(control_effects.main, ["--tasks", "throw", "--levels", "0", "8"], PROG)
    assert refused.returncode == 2 and measured == [(0, 2, 3)]  # refused before any work
    assert refused.stderr.strip().splitlines()[-1] == (
        f"{PROG}: error: argument --levels: {PROG} takes the levels as --flex, in flexsuite-train's syntax: "
        "--flex 0-8, --flex 0,4,8")


def test_ratios_propagate_standard_errors():
    assert ratio(Estimate(2.0, 0.2), Estimate(4.0, 0.4)) == pytest.approx(Estimate(0.5, 0.5 * np.hypot(0.1, 0.1)))
    assert difference(Estimate(3.0, 0.3), Estimate(1.0, 0.4)) == Estimate(2.0, 0.5)
    assert Estimate.of([1.0, 3.0]) == Estimate(2.0, 1.0 / np.sqrt(2))


def test_equal_share_periods_invert_the_loss_curve():
    periods = np.linspace(0.1, 0.9, 9)
    keeps = 1 - 0.5 * (periods - 0.1) / 0.8  # linear: equal shares at equal steps of the period
    np.testing.assert_allclose(equal_share_periods(periods, keeps, count=8), periods[1:])
    noisy = keeps.copy()
    noisy[3] += 0.2  # a bump cannot make the ladder go back
    assert np.all(np.diff(equal_share_periods(periods, noisy, count=8)) >= 0)
