"""suite.load, the registries, observation/action specs, sensor sets, determinism and bad input."""

from __future__ import annotations

import dm_env
import numpy as np
import pytest

from flexsuite import suite
from flexsuite.levels import VALID_LEVELS
from flexsuite.sensors import SENSOR_SETS
from tests.helpers import make, random_actions, rollout

ARM_TASKS = [("flex_reacher", "reach"), ("flex_reacher", "stay"), ("flex_thrower", "throw")]
ARM_OBSERVATIONS = {
    "angles": {"arm/base_angle": (2,), "arm/base_velocity": (1,)},
    "imu": {"arm/tip_accelerometer": (3,), "arm/tip_gyro": (3,)},
}
ARM_OBSERVATIONS["both"] = {**ARM_OBSERVATIONS["angles"], **ARM_OBSERVATIONS["imu"]}
ARM_OBSERVATIONS["imu_orientation"] = {**ARM_OBSERVATIONS["imu"], "arm/tip_orientation": (4,)}
TASK_OBSERVATIONS = {"flex_reacher": {"tip_to_goal": (2,)}, "flex_thrower": {"tip_to_puck": (2,)}}


def test_registries_have_the_four_tasks_in_dm_control_shape():
    assert set(suite.ALL_TASKS) >= {*ARM_TASKS, ("flex_ant", "walk")}
    assert set(suite.BENCHMARKING) == set(suite.ALL_TASKS)
    assert suite.TASKS_BY_DOMAIN["flex_reacher"] == ("reach", "stay")
    assert suite.TASKS_BY_DOMAIN["flex_thrower"] == ("throw",)
    assert suite.TASKS_BY_DOMAIN["flex_ant"] == ("walk",)


def _check_observation_matches_spec(env, observation):
    spec = env.observation_spec()
    assert list(observation) == list(spec)
    for name, array_spec in spec.items():
        value = observation[name]
        assert value.shape == array_spec.shape, name
        assert value.dtype == array_spec.dtype, name
        array_spec.validate(value)
        assert np.all(np.isfinite(value)), name


@pytest.mark.parametrize("sensors", SENSOR_SETS)
@pytest.mark.parametrize("flex", VALID_LEVELS)
@pytest.mark.parametrize(("domain", "task"), suite.ALL_TASKS)
def test_every_task_level_and_sensor_set_builds_resets_and_steps(domain, task, flex, sensors):
    env = make(domain, task, flex, sensors)
    assert isinstance(env, dm_env.Environment)
    timesteps = rollout(env, random_actions(env, 5))
    assert timesteps[0].first()
    for timestep in timesteps:
        _check_observation_matches_spec(env, timestep.observation)
    for timestep in timesteps[1:]:
        assert np.isfinite(timestep.reward)
        assert timestep.discount in (0.0, 1.0)


@pytest.mark.parametrize("sensors", SENSOR_SETS)
@pytest.mark.parametrize(("domain", "task"), ARM_TASKS)
def test_arm_observation_names_and_shapes_are_exactly_the_documented_ones(domain, task, sensors):
    env = make(domain, task, 3, sensors)
    expected = {**TASK_OBSERVATIONS[domain], **ARM_OBSERVATIONS[sensors]}
    spec = env.observation_spec()
    assert {name: s.shape for name, s in spec.items()} == expected
    assert all(s.dtype == np.float64 for s in spec.values())


@pytest.mark.parametrize(("domain", "task"), suite.ALL_TASKS)
def test_action_spec_is_the_motor_ctrlrange(domain, task):
    env = make(domain, task)
    spec = env.action_spec()
    assert spec.dtype == np.float64
    np.testing.assert_array_equal(spec.minimum, -np.ones(spec.shape))
    np.testing.assert_array_equal(spec.maximum, np.ones(spec.shape))
    expected_actuators = 1 if domain != "flex_ant" else 8
    assert spec.shape == (expected_actuators,)


@pytest.mark.parametrize("sensors", SENSOR_SETS)
@pytest.mark.parametrize(("domain", "task"), suite.ALL_TASKS)
def test_changing_only_the_level_does_not_change_the_observation_spec(domain, task, sensors):
    specs = [make(domain, task, flex, sensors).observation_spec() for flex in VALID_LEVELS]
    assert all(spec == specs[0] for spec in specs[1:])


@pytest.mark.parametrize("sensors", SENSOR_SETS)
@pytest.mark.parametrize(("domain", "task"), suite.ALL_TASKS)
def test_no_observation_names_a_pseudo_joint(domain, task, sensors):
    names = list(make(domain, task, 8, sensors).observation_spec())
    assert not [n for n in names if "pseudo" in n or "ball" in n or "stiff" in n]


@pytest.mark.parametrize(("domain", "task"), ARM_TASKS)
def test_joint_angle_sensors_do_not_see_the_pseudo_joint(domain, task):
    """Bending the pseudo-joint (angle and velocity) leaves every angle-group observation unchanged."""
    env = make(domain, task, 6, "angles")
    env.reset()
    physics = env.physics
    arm = env.task.arm
    before = {k: np.array(obs(physics)) for k, obs in env.task.observables.items()
              if k.startswith("arm/") and obs.enabled}
    physics.bind(arm.pseudo_joint).qpos = 0.3
    physics.bind(arm.pseudo_joint).qvel = -2.0
    physics.forward()
    after = {k: np.array(env.task.observables[k](physics)) for k in before}
    assert set(before) == {"arm/base_angle", "arm/base_velocity"}
    for name in before:
        np.testing.assert_array_equal(before[name], after[name])


@pytest.mark.parametrize("sensors", SENSOR_SETS)
@pytest.mark.parametrize(("domain", "task"), suite.ALL_TASKS)
def test_stiffness_is_not_observed_at_reset(domain, task, sensors):
    """At reset the robot is at rest and unbent: the same seed gives the same observation at every level."""
    first = [make(domain, task, flex, sensors, seed=3).reset().observation for flex in (1, 5, 8)]
    for observation in first[1:]:
        for name, value in observation.items():
            np.testing.assert_allclose(value, first[0][name], atol=1e-9, err_msg=name)


@pytest.mark.parametrize(("domain", "task"), suite.ALL_TASKS)
def test_same_seed_and_actions_are_bit_identical(domain, task):
    def run():
        env = make(domain, task, 5, "both", seed=11)
        return rollout(env, random_actions(env, 60, seed=2))

    first, second = run(), run()
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        assert a.reward == b.reward and a.discount == b.discount
        for name in a.observation:
            np.testing.assert_array_equal(a.observation[name], b.observation[name])


@pytest.mark.parametrize(("domain", "task"), suite.ALL_TASKS)
def test_different_seeds_give_different_starts(domain, task):
    starts = [make(domain, task, 4, "both", seed=seed).reset().observation for seed in range(4)]
    flat = [np.concatenate([v.ravel() for v in obs.values()]) for obs in starts]
    for i in range(len(flat)):
        for j in range(i + 1, len(flat)):
            assert not np.array_equal(flat[i], flat[j])


def test_a_random_state_object_is_accepted_and_advanced():
    """The RandomState passed is the one the episodes draw from: it advances, and an identical copy gives the
    same episodes while another seed does not."""

    def starts(random, episodes=3):
        env = suite.load("flex_reacher", "stay", task_kwargs=dict(random=random))
        assert random is None or not isinstance(random, np.random.RandomState) or env.random_state is random
        return [env.reset().observation["tip_to_goal"].copy() for _ in range(episodes)]

    rng = np.random.RandomState(5)
    before = rng.get_state()[1].copy()
    episodes = starts(rng)
    assert not np.array_equal(rng.get_state()[1], before)  # drawn from this very object
    assert not np.array_equal(episodes[0], episodes[1])
    np.testing.assert_array_equal(episodes, starts(np.random.RandomState(5)))
    assert not np.array_equal(episodes, starts(np.random.RandomState(6)))


def test_numpy_integer_seeds_equal_python_integer_seeds():
    def start(random):
        return suite.load("flex_reacher", "stay", task_kwargs=dict(random=random)).reset().observation["tip_to_goal"]

    np.testing.assert_array_equal(start(np.int64(7)), start(7))
    np.testing.assert_array_equal(start(np.uint32(2**32 - 1)), start(2**32 - 1))


def test_defaults_are_documented_level_and_sensor_set():
    env = suite.load("flex_reacher", "reach")
    assert env.task.arm.level.level == 4
    assert env.task.sensors == "angles"


# --- bad input -----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("args", "kwargs", "fragments"),
    [
        (("flex_snake", "reach"), {}, ["unknown domain", "flex_reacher", "flex_thrower", "flex_ant"]),
        (("flex_reacher", "throw"), {}, ["unknown task", "reach", "stay"]),
        (("flex_reacher", "reach"), {"flex": -1}, ["flex level", "0..8"]),
        (("flex_reacher", "reach"), {"flex": 9}, ["flex level", "0..8"]),
        (("flex_reacher", "reach"), {"flex": 0.5}, ["no pseudo-joint", "0..8", "dict(period"]),
        (("flex_reacher", "reach"), {"flex": 8.5}, ["outside [0, 8]", "0..8", "float level in [1, 8]"]),
        (("flex_reacher", "reach"), {"flex": "x"}, ["integer", "0..8"]),
        (("flex_reacher", "reach"), {"flex": True}, ["integer", "0..8"]),
        (("flex_reacher", "reach"), {"sensors": "lidar"},
         ["unknown sensor set", "angles", "imu", "both", "imu_orientation"]),
        (("flex_reacher", "reach"), {"sensor": "imu"}, ["unknown task_kwargs", "flex", "sensors", "random"]),
        *[(("flex_reacher", "reach"), {"random": bad}, ["random", "seed in [0, 4294967295]", "RandomState", "None"])
          for bad in (2.5, "abc", -1, True, False, 2**32, np.float64(3.0), [1, 2])],
    ],
)
def test_bad_input_raises_value_error_naming_the_valid_choices(args, kwargs, fragments):
    with pytest.raises(ValueError) as error:
        suite.load(*args, task_kwargs=kwargs)
    for fragment in fragments:
        assert fragment in str(error.value)


def test_unknown_environment_kwargs_are_rejected_with_the_valid_keys():
    with pytest.raises(ValueError, match="raise_exception_on_physics_error"):
        suite.load("flex_reacher", "reach", environment_kwargs={"time_limit": 3})


def test_numpy_integer_levels_are_accepted():
    env = suite.load("flex_reacher", "reach", task_kwargs={"flex": np.int64(2)})
    assert env.task.arm.level.level == 2
