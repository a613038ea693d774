"""Physics of the flexible robots: the spring ladder, bending, stability, sensors at rest."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from flexsuite import suite, versions
from flexsuite.levels import VALID_LEVELS, ladder
from flexsuite.measure import dynamics
from flexsuite.measure.dynamics import pulse_response
from flexsuite.measure.report import compiled_arm_spring
from tests.helpers import bang_bang_actions, make, random_actions, rollout, warning_counts


@pytest.mark.parametrize(("version", "level"), [(v, level) for v in versions.VERSIONS for level in ladder(v)[1:]])
def test_compiled_spring_has_the_table_period(version, level):
    spring = compiled_arm_spring(level, version)
    assert spring.period == pytest.approx(level.period, rel=1e-6)
    # MuJoCo's springdamper convention: b = 2 I / timeconst
    assert spring.damping == pytest.approx(2 * spring.inertia / level.time_constant, rel=1e-6)
    assert spring.damping == pytest.approx(2 * level.damping_ratio * math.sqrt(spring.stiffness * spring.inertia))


def test_level_zero_has_no_pseudo_joint():
    env = make("flex_reacher", "stay", flex=0)
    assert env.task.arm.pseudo_joint is None
    assert env.physics.model.njnt == 1
    assert make("flex_reacher", "stay", flex=1).physics.model.njnt == 2


def test_tip_deflection_under_a_torque_pulse_grows_with_the_level_version_1():
    responses = [pulse_response(level, version=1) for level in VALID_LEVELS]
    deflections = [r["peak_tip_deflection"] for r in responses]
    bends = [r["peak_bend"] for r in responses]
    assert deflections[0] < 1e-12 and bends[0] == 0.0
    assert all(b > a for a, b in itertools.pairwise(deflections))
    assert 0.001 <= bends[1] <= 0.004  # level 1: a few thousandths of a radian, under 1 mm at the tip
    assert deflections[1] < 0.001
    assert 0.08 <= bends[8] <= 0.2  # level 8 bends, it does not fold


@pytest.mark.parametrize("flex", VALID_LEVELS)
@pytest.mark.parametrize(("domain", "task"), suite.ALL_TASKS)
@pytest.mark.usefixtures("shared_measurements")  # the worst bang-bang per level: once per session, not per task
def test_random_and_bang_bang_episodes_are_stable(domain, task, flex):
    """Random actions and bang-bang: for the arm at its worst (resonant) switching period, else every 7 steps."""
    env = make(domain, task, flex, "both")
    period = 7
    if domain != "flex_ant" and flex > 0:
        period = max(1, round(dynamics.worst_bang_bang(flex).half_period))
    for actions in (random_actions(env, 200, seed=flex), bang_bang_actions(env, 200, period)):
        timesteps = rollout(env, actions)
        for timestep in timesteps:
            for name, value in timestep.observation.items():
                assert np.all(np.isfinite(value)), name
        assert np.all(np.isfinite(env.physics.data.qpos)) and np.all(np.isfinite(env.physics.data.qvel))
        assert sum(warning_counts(env)) == 0, warning_counts(env)
        for name, value in env.task.diagnostics(env.physics).items():
            assert np.all(np.isfinite(value)), name


@pytest.mark.parametrize(("domain", "task"), [("flex_reacher", "stay"), ("flex_thrower", "throw")])
@pytest.mark.parametrize("flex", [0, 4, 8])
def test_tip_accelerometer_at_rest_reads_gravity_and_gyro_zero(domain, task, flex):
    env = make(domain, task, flex, "imu")
    env.reset()
    timestep = env.step(np.zeros(1))
    np.testing.assert_allclose(timestep.observation["arm/tip_accelerometer"], [0.0, 0.0, 9.81], atol=1e-6)
    np.testing.assert_allclose(timestep.observation["arm/tip_gyro"], 0.0, atol=1e-9)


def test_imu_and_diagnostics_describe_the_same_instant_as_the_joint_angles():
    """After a control step every position-derived quantity agrees with qpos (one mj_forward per step)."""
    env = make("flex_reacher", "stay", flex=0, sensors="both")
    env.reset()
    for action in bang_bang_actions(env, 20):
        env.step(action)
        diagnostics = env.task.diagnostics(env.physics)
        np.testing.assert_allclose(diagnostics["tip_position"], diagnostics["rigid_tip_position"], atol=1e-12)


def test_gravity_does_not_load_the_spring():
    """The arm lies in the horizontal plane: left alone at the floppiest level it stays straight."""
    env = make("flex_reacher", "stay", flex=8)
    env.reset()
    for _ in range(50):
        env.step(np.zeros(1))
    assert abs(env.task.diagnostics(env.physics)["pseudo_joint_angles"][0]) < 1e-9


def test_a_swing_throws_the_puck_and_the_puck_stays_on_the_floor():
    env = make("flex_thrower", "throw", flex=8, seed=0)
    env.reset()
    for i in range(200):
        env.step(np.array([1.0 if i < 40 else 0.0]))
    diagnostics = env.task.diagnostics(env.physics)
    assert diagnostics["puck_displacement"] > 0.1
    assert abs(diagnostics["puck_position"][2] - diagnostics["puck_start_position"][2]) < 1e-3
