"""The arm's measured dynamics are the level table's: damping, periods with the base free and held, and
no fold under the worst open-loop input (resonant full-torque bang-bang)."""

from __future__ import annotations

import pytest

from flexsuite import dynamics
from flexsuite.entities.arm import PSEUDO_JOINT_RANGE
from flexsuite.levels import LEVELS

FLEXIBLE = pytest.mark.parametrize("level", LEVELS[1:], ids=lambda level: f"level{level.level}")


@FLEXIBLE
def test_free_release_damping_ratio_and_period_are_the_tables(level):
    """Base free, motor off: the bending mode decays at the table's damping ratio (base friction would damp
    it too) and swings at the table's period."""
    release = dynamics.free_release(level.level)
    assert release.peaks >= 4
    assert release.damping_ratio == pytest.approx(level.damping_ratio, rel=0.05)
    assert release.period == pytest.approx(level.period, rel=0.02)


@FLEXIBLE
def test_held_base_period_and_damping_are_close_to_the_tables(level):
    """With the base locked (as a stiff position controller holds it) the period stays within 10% of the
    table's, thanks to the motor's rotor inertia; without it the held period was twice the table's."""
    held = dynamics.held_release(level.level)
    assert held.period == pytest.approx(level.period, rel=0.1)
    assert held.damping_ratio == pytest.approx(level.damping_ratio, rel=0.1)
    assert held.period > dynamics.free_release(level.level).period  # the base no longer swings with the bend


@FLEXIBLE
def test_resonant_bang_bang_bends_but_never_folds(level):
    """The worst switching period of full-torque bang-bang keeps every level well inside its stop."""
    worst = dynamics.worst_bang_bang(level.level)
    assert worst.past_stop == 0.0
    assert worst.near_stop <= 0.02
    assert worst.peak_bend < dynamics.NEAR_STOP_FRACTION * PSEUDO_JOINT_RANGE
    # the search found the resonance: switching at the bending period bends much more than a 0.1 s pulse
    assert worst.peak_bend > 2 * dynamics.pulse_response(level.level)["peak_bend"]
    step = dynamics.CONTROL_TIMESTEP
    assert worst.half_period * step == pytest.approx(level.period / 2, abs=1.5 * step)


def test_bang_bang_schedule_alternates_whole_steps_for_a_fractional_half_period():
    controls = dynamics.bang_bang_controls(2.5, steps=10)
    assert controls.tolist() == [1, 1, 1, -1, -1, 1, 1, 1, -1, -1]
    assert dynamics.bang_bang_controls(2, steps=6).tolist() == [1, 1, -1, -1, 1, 1]


def test_release_measurement_recovers_a_known_decay():
    import math

    import numpy as np

    dt, period, zeta = 0.002, 0.3, 0.1
    omega = 2 * math.pi / period
    t = np.arange(0, 3, dt)
    signal = np.exp(-zeta * omega * t) * np.cos(omega * math.sqrt(1 - zeta**2) * t)
    release = dynamics._decay(signal, dt)
    assert release.damping_ratio == pytest.approx(zeta, rel=1e-3)
    assert release.period == pytest.approx(period / math.sqrt(1 - zeta**2), rel=1e-3)
