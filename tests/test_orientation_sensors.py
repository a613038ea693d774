"""The ``imu_orientation`` sensor set: the IMU groups plus each IMU site's orientation quaternion."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from analysis.mi.spec import MI_SENSOR_SETS, MISpec, SpecError
from flexsuite import suite
from flexsuite.sensors import SENSOR_SETS, constant_channels, groups_for


def _site_quaternions(physics, site_ids) -> np.ndarray:
    """The sites' rotations from ``site_xmat`` (MuJoCo's own conversion), (n, 4), w >= 0."""
    out = []
    for site in site_ids:
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, physics.data.site_xmat[site])
        out.append(q if q[0] >= 0 else -q)
    return np.array(out)


def _sign_fixed(quaternions: np.ndarray) -> np.ndarray:
    return np.where(quaternions[:, :1] >= 0, quaternions, -quaternions)


def test_the_set_is_the_imu_groups_plus_orientation_and_is_listed():
    assert "imu_orientation" in SENSOR_SETS
    assert groups_for("imu_orientation") == ("imu", "orientation")


@pytest.mark.parametrize(("domain", "task"), [("flex_reacher", "reach"), ("flex_reacher", "stay"),
                                              ("flex_thrower", "throw")])
def test_arm_tip_orientation_is_the_tip_heading_base_angle_plus_bend(domain, task):
    env = suite.load(domain, task, task_kwargs=dict(flex=8, sensors="imu_orientation", random=2))
    env.reset()
    arm = env.task.robot
    headings = []
    for i in range(60):
        timestep = env.step([1.0 if i < 30 else -1.0])
        q = timestep.observation["arm/tip_orientation"]
        assert q.shape == (4,)
        np.testing.assert_allclose(np.linalg.norm(q), 1.0, atol=1e-12)
        assert q[1] == 0.0 and q[2] == 0.0  # the declared constant channels: rotation about z only
        heading = 2.0 * math.atan2(q[3], q[0])
        expected = arm.base_angle(env.physics) + float(arm.pseudo_joint_angles(env.physics)[0])
        assert math.remainder(heading - expected, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
        tip_site = arm.indices["tip_site"]
        np.testing.assert_allclose(_sign_fixed(q[None]), _site_quaternions(env.physics, [tip_site]), atol=1e-12)
        headings.append(heading)
    assert np.ptp(headings) > 0.5  # the swing turns the tip: the channel moves
    assert constant_channels(env)["arm/tip_orientation"] == (1, 2)


def test_ant_feet_orientations_are_the_foot_sites_rotations():
    env = suite.load("flex_ant", "walk", task_kwargs=dict(flex=8, sensors="imu_orientation", random=1))
    env.reset()
    rng = np.random.default_rng(0)
    feet = env.task.robot.indices["feet"]
    for _ in range(20):
        timestep = env.step(rng.uniform(-1, 1, 8))
        quaternions = timestep.observation["ant/feet_orientations"].reshape(4, 4)
        np.testing.assert_allclose(np.linalg.norm(quaternions, axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(_sign_fixed(quaternions), _site_quaternions(env.physics, feet), atol=1e-9)
    assert "ant/joint_angles" not in timestep.observation  # encoders stay out: imu + orientation only


def test_the_information_analysis_measures_the_sets_a_both_rollout_records():
    assert MI_SENSOR_SETS == ("angles", "imu", "both")
    assert MISpec().sensors == MI_SENSOR_SETS
    with pytest.raises(SpecError, match=r"'imu_orientation' is not valid; valid: angles, imu, both$"):
        MISpec(sensors=("imu_orientation",))


def test_a_robot_without_the_orientation_group_refuses_the_set_naming_what_it_declares(monkeypatch):
    from flexsuite.entities.arm import FlexArmObservables

    monkeypatch.setattr(FlexArmObservables, "GROUPS", {k: v for k, v in FlexArmObservables.GROUPS.items()
                                                       if k != "orientation"})
    with pytest.raises(ValueError, match=r"needs the sensor group 'orientation'.*its GROUPS: angles, imu"):
        suite.load("flex_reacher", "stay", task_kwargs=dict(sensors="imu_orientation", random=0))
    assert "arm/tip_gyro" in suite.load("flex_reacher", "stay", task_kwargs=dict(sensors="imu")).observation_spec()
