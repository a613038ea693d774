"""The arm's measured dynamics are the level table's: damping, periods with the base free and held, and
no fold under the worst open-loop input (resonant full-torque bang-bang), in both tasks versions."""

from __future__ import annotations

import pytest

from flexsuite import versions
from flexsuite.levels import ladder
from flexsuite.measure import dynamics

FLEXIBLE = pytest.mark.parametrize(("version", "level"), [(v, level) for v in versions.VERSIONS
                                                          for level in ladder(v)[1:]],
                                   ids=lambda x: str(x) if isinstance(x, int) else f"level{x.level}")
HELD_OVER_FREE = {1: (1.0, 1.1), 2: (1.3, 1.5)}  # the held-base period over the table's, per version
pytestmark = pytest.mark.usefixtures("shared_measurements")  # computed once per session (tests/conftest.py)


@FLEXIBLE
def test_free_release_damping_ratio_and_period_are_the_tables(version, level):
    """Base free, motor off: the bending mode decays at the table's damping ratio (base friction would damp
    it too) and swings at the table's period."""
    release = dynamics.free_release(level.level, version=version)
    assert release.peaks >= 4
    assert release.damping_ratio == pytest.approx(level.damping_ratio, rel=0.05)
    assert release.period == pytest.approx(level.period, rel=0.02)


@FLEXIBLE
def test_held_base_period_and_damping(version, level):
    """With the base locked (as a stiff position controller holds it) the distal half swings alone: version
    1's heavy rotor kept that period within 10% of the table's; version 2's light rotor (half the link's
    inertia, so base torques reach the bend) lets the base swing in the free mode, and the held period is
    1.4 times the table's."""
    held = dynamics.held_release(level.level, version=version)
    low, high = HELD_OVER_FREE[version]
    assert low * level.period < held.period < high * level.period
    # the same damper on a larger inertia: zeta_held = zeta sqrt(I_free / I_held) = zeta T / T_held
    assert held.damping_ratio == pytest.approx(level.damping_ratio * level.period / held.period, rel=0.1)
    assert held.period > dynamics.free_release(level.level, version=version).period


@FLEXIBLE
def test_resonant_bang_bang_bends_but_never_folds(version, level):
    """Version 1: the worst switching period of full-torque bang-bang keeps every level well inside its stop.
    Version 2: it may reach the stop (the soft joint limit) but never passes it: the constraint engages
    `ArmDesign.stop_margin` inside the stop, so its give ends there (worst peak 1.65-1.66 of 1.7 rad)."""
    worst = dynamics.worst_bang_bang(level.level, version=version)
    stop = versions.design(version).arm.stop
    if version == 1:
        assert worst.past_stop == 0.0
        assert worst.near_stop <= 0.02
        assert worst.peak_bend < dynamics.NEAR_STOP_FRACTION * stop
    else:
        assert worst.past_stop == 0.0
        assert worst.peak_bend < stop
        assert worst.near_stop > 0.0  # it does reach the stop's neighbourhood: the worst input was found
    # the search found the resonance: switching at the bending period bends much more than a 0.1 s pulse, or
    # up to where the stop engages (version 2's level 8: a pulse bends it 0.85 rad, the stop holds it at 1.66)
    arm = versions.design(version).arm
    pulse = dynamics.pulse_response(level.level, version=version)["peak_bend"]
    assert worst.peak_bend > min(2 * pulse, arm.stop - arm.stop_margin)
    if version == 1:  # (version 2's stop bounds the bend before the resonance does)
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
