"""A short single run of each preset ends with the metrics rows, summary and checkpoints recorded from the
code before the trainer was reworked (tests/helpers/pinned_runs.py says what is compared and within which tolerance)."""

import pytest

from agents.config import PRESETS, make_config
from tests.helpers import pinned_runs


@pytest.fixture(scope="module")
def recorded():
    data = pinned_runs.load()
    assert data["settings"] == pinned_runs.SETTINGS, "the recording is of other settings: record it again"
    return data


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_single_run_matches_its_recording(recorded, preset, tmp_path):
    fresh = pinned_runs.snapshot(pinned_runs.train(preset, tmp_path / "run"))
    tolerance = pinned_runs.tolerances(recorded["sensitivity"][preset])
    assert pinned_runs.differences(recorded["runs"][preset], fresh, tolerance) == []


def test_the_tolerances_see_a_one_percent_change_of_the_learning_rates(recorded, tmp_path):
    """The recording is not vacuous: with the learning rates 1% higher, each preset's run is told apart."""
    paper = make_config("paper")
    changed = pinned_runs.record(actor_lr=1.01 * paper.actor_lr, critic_lr=1.01 * paper.critic_lr)
    for preset in PRESETS:
        tolerance = pinned_runs.tolerances(recorded["sensitivity"][preset])
        assert pinned_runs.differences(recorded["runs"][preset], changed[preset], tolerance), preset
