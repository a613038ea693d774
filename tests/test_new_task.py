"""A worked example: a fifth task added from this file alone, with one registry call.

`flex_spinner/spin` turns the flexible arm's base a quarter turn from where it starts. This module is the
whole domain (a composer task on `FlexArm` declaring the `FlexTask` interface, a `SUITE` registry and
`MI_TASK`); ``suite.registered(DOMAIN, this module)`` adds it. The tests load it through `suite.load`, roll
it out with `flexsuite.rollout`, record it with `flexsuite.recording` (reading the `.rrd` back) and sample it
for the information analysis with `analysis.rollouts.collect_random_policy`, editing no other module.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from dm_control.composer.observation import observable
from dm_control.utils import containers

from flexsuite import rollout, suite
from flexsuite.drawables import Camera
from flexsuite.entities import FlexArena, FlexArm
from flexsuite.environment import make_environment
from flexsuite.recording import record_episodes
from flexsuite.tasks.base import EPISODE_STEPS, FlexTask
from tests.test_recording import SCALARS, read_recording

DOMAIN = "flex_spinner"
GOAL_TURN = math.pi / 2  # radians of base rotation that count as success
SUITE = containers.TaggedTasks()
MI_TASK = "spin"


class Spin(FlexTask):
    """Reward 1 per step while the base has turned at least `GOAL_TURN` counter-clockwise from its start."""

    UNITS = {"turned": "rad"}  # noqa: RUF012 - the task's own diagnostic and observation
    END_EFFECTOR = "tip"

    def __init__(self, level, sensors) -> None:
        self._arena = FlexArena()
        self._robot = FlexArm(level)
        self._arena.attach(self._robot)
        self._start = 0.0
        super().__init__(sensors)
        self._set_task_observables({"turned": observable.Generic(lambda physics: np.array([self.turned(physics)]))})

    def turned(self, physics) -> float:
        """Base rotation since the episode started, radians."""
        return self._robot.base_angle(physics) - self._start

    def initialize_episode(self, physics, random_state) -> None:
        super().initialize_episode(physics, random_state)
        self._robot.set_state(physics, random_state.uniform(-0.1, 0.1))
        physics.forward()
        self._start = self._robot.base_angle(physics)

    def get_reward(self, physics) -> float:
        return float(self.success(physics))

    def success(self, physics) -> bool:
        return self.turned(physics) >= GOAL_TURN

    def diagnostics(self, physics) -> dict[str, np.ndarray]:
        return {**self._robot.diagnostics(physics), "turned": np.asarray(self.turned(physics))}

    def end_effector(self, physics) -> np.ndarray:
        return self._robot.tip_position(physics)[None]

    def scene(self, physics):
        return self._robot.drawables()

    def camera(self, physics) -> Camera:
        base = self._robot.base_position(physics)
        return Camera(position=base + np.array([0.0, -0.3, 0.4]), look_target=base)


@SUITE.add("benchmarking")
def spin(level, sensors, random=None, environment_kwargs=None):
    """Turn the base a quarter turn; 200 steps, reward 1 per step past the quarter turn."""
    return make_environment(Spin(level, sensors), random, environment_kwargs)


@pytest.fixture
def spinner():
    with suite.registered(DOMAIN, sys.modules[__name__]):
        yield


def push(direction: float):
    return lambda timestep: np.array([direction])


def test_registration_adds_the_domain_and_removes_it_on_exit():
    assert DOMAIN not in suite.TASKS_BY_DOMAIN
    with suite.registered(DOMAIN, sys.modules[__name__]):
        assert (DOMAIN, "spin") in suite.ALL_TASKS and (DOMAIN, "spin") in suite.BENCHMARKING
        assert suite.TASKS_BY_DOMAIN[DOMAIN] == ("spin",)
        assert suite.mi_task(DOMAIN) == "spin"
        assert "quarter turn" in suite.describe(DOMAIN, "spin")
        with pytest.raises(ValueError, match="already registered"):
            suite.register(DOMAIN, sys.modules[__name__])
    assert DOMAIN not in suite.TASKS_BY_DOMAIN and (DOMAIN, "spin") not in suite.ALL_TASKS
    with pytest.raises(ValueError, match="unknown domain 'flex_spinner'"):
        suite.load(DOMAIN, "spin")
    with pytest.raises(ValueError, match="cannot unregister 'flex_reacher'"):
        suite.unregister("flex_reacher")
    with pytest.raises(ValueError, match="non-empty SUITE"):
        suite.register(DOMAIN, object())


def test_load_validates_and_builds_the_new_task(spinner):
    env = suite.load(DOMAIN, "spin", task_kwargs=dict(flex=6, sensors="both", random=0))
    timestep = env.reset()
    assert set(timestep.observation) == {"arm/base_angle", "arm/base_velocity", "arm/tip_accelerometer",
                                         "arm/tip_gyro", "turned"}
    assert env.task.robot.level.level == 6
    units = env.task.units()
    assert set(timestep.observation) | set(env.task.diagnostics(env.physics)) <= set(units)
    with pytest.raises(ValueError, match="task_inputs"):
        suite.load(DOMAIN, "spin", task_kwargs=dict(task_inputs="goal"))


def test_rollout_success_and_return(spinner):
    env = suite.load(DOMAIN, "spin", task_kwargs=dict(flex=4, random=0))
    rewards = []
    forward = rollout.run_episode(env, push(1.0), on_step=lambda ts, a: rewards.append(ts.reward))
    assert forward.length == EPISODE_STEPS and forward.last.last()
    assert forward.success is True and forward.episode_return == sum(rewards[1:]) > 100  # the reset has no reward
    assert env.task.turned(env.physics) > GOAL_TURN
    backward = rollout.run_episode(env, push(-1.0))
    assert backward.success is False and backward.episode_return == 0.0
    results = rollout.run_episodes(env, rollout.random_policy(env.action_spec(), seed=0), 2)
    assert [r.length for r in results] == [EPISODE_STEPS, EPISODE_STEPS]


def test_recording_draws_the_declared_scene(spinner, tmp_path):
    env = suite.load(DOMAIN, "spin", task_kwargs=dict(flex=8, random=0))
    turned = []
    summaries = record_episodes(env, lambda observation: (turned.append(observation["turned"][0]), [1.0])[1],
                                tmp_path / "spin.rrd", metadata={"task": f"{DOMAIN}/spin"})
    assert summaries[0].steps == EPISODE_STEPS and summaries[0].success is True
    temporal, static, _ = read_recording(tmp_path / "spin.rrd")
    expected = {"/scene/arm", "/scene/tip", "/scene/tip_path", "/diagnostics/turned", "/observations/turned"}
    assert expected <= set(temporal)
    assert "/diagnostics/tip_position" not in temporal  # drawn by the scene, not plotted
    logged = np.array(temporal["/observations/turned"][SCALARS])[:, 0]
    np.testing.assert_array_equal(logged[:-1], turned)  # the policy saw every timestep but the last
    assert static["/metadata"]["flex"] == ["8"] and static["/metadata"]["task"] == [f"{DOMAIN}/spin"]


def test_information_analysis_samples_the_new_task(spinner):
    from analysis import rollouts

    data = rollouts.collect_random_policy(DOMAIN, suite.mi_task(DOMAIN), flex=4, sensors="angles", episodes=2,
                                          seed=0)
    assert len(data) == 2 * EPISODE_STEPS
    assert set(data.observations) == {"arm/base_angle", "arm/base_velocity", "turned"}
    assert data.positions["tip_position"].shape == (2 * EPISODE_STEPS, 3)
    # the end-effector the task declares is what the analysis sampled as the tip, at the last step
    env = suite.load(DOMAIN, "spin", task_kwargs=dict(flex=4, random=0))
    rollout.run_episodes(env, rollout.random_policy(env.action_spec(), seed=0), 2)
    np.testing.assert_allclose(env.task.end_effector(env.physics)[0], data.positions["tip_position"][-1])
