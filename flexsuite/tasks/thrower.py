"""The `flex_thrower` domain: strike a puck so it slides as far as possible."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable
from dm_control.utils import containers

from flexsuite.drawables import Camera, Drawable
from flexsuite.entities import FlexArena, FlexArm, Puck
from flexsuite.entities.puck import PUCK_HALF_HEIGHT
from flexsuite.environment import make_environment
from flexsuite.levels import FlexLevel
from flexsuite.sensors import DEFAULT_TASK_INPUTS, TIP, check_task_inputs
from flexsuite.tasks import rewards
from flexsuite.tasks.base import FlexTask
from flexsuite.tasks.reacher import arm_camera, start_angle

SUITE = containers.TaggedTasks()
MI_TASK = "throw"  # the task the information analysis samples

# Ours (the paper says only "a fixed position"): a quarter turn counter-clockwise from the arm's reference,
# under the distal half of the link, so a swing of about 1.4 rad reaches it.
PUCK_START = np.array([0.0, 0.15, PUCK_HALF_HEIGHT])  # metres, relative to the arm's base
SUCCESS_DISPLACEMENT = 0.1  # metres: ours, a throw that moves the puck at least this far "succeeds"


def horizontal_displacement(start: np.ndarray, now: np.ndarray) -> float:
    """Distance in the horizontal plane between two positions of shape (3,), metres."""
    return float(np.linalg.norm((np.asarray(now) - np.asarray(start))[:2]))


class Thrower(FlexTask):
    """Throw the puck: only the energy penalty per step, and at the last of 200 steps a reward of
    `rewards.THROW_REWARD_PER_METRE` per metre of horizontal puck displacement. ``task_inputs``
    (`flexsuite.sensors.TASK_INPUTS`): ``"tip"`` observes ``tip_to_puck`` (the paper's), ``"goal"``
    observes ``puck_in_base`` (hides the bend)."""

    UNITS: ClassVar[dict[str, str]] = {  # the task's own diagnostics and observations
        "puck_position": "m", "puck_start_position": "m", "puck_displacement": "m", "tip_to_puck": "m",
             "puck_in_base": "m"}
    END_EFFECTOR = "puck"  # the paper's Fig. 4 panel B is about the object the arm throws
    OUTCOMES = ("puck_displacement",)  # the episode's result, metres

    def __init__(self, level: FlexLevel, sensors: str, task_inputs: str = DEFAULT_TASK_INPUTS) -> None:
        self._task_inputs = check_task_inputs(task_inputs)
        self._arena = FlexArena()
        self._robot = FlexArm(level)
        self._arena.attach(self._robot)
        self._puck = Puck()
        self._arena.add_free_entity(self._puck)
        self._puck_start = PUCK_START.copy()
        super().__init__(sensors)
        if task_inputs == TIP:
            self._set_task_observables({"tip_to_puck": observable.Generic(self.tip_to_puck)})
        else:
            self._set_task_observables({"puck_in_base": observable.Generic(self.puck_in_base)})

    @property
    def arm(self) -> FlexArm:
        return self._robot

    @property
    def puck(self) -> Puck:
        return self._puck

    def tip_to_puck(self, physics) -> np.ndarray:
        """Puck minus tip in the horizontal plane, metres, shape (2,)."""
        return (self._puck.position(physics) - self._robot.tip_position(physics))[:2]

    def puck_in_base(self, physics) -> np.ndarray:
        """The puck in the arm's base frame (x along the straight arm), metres, shape (2,); no bend in it."""
        return self._robot.in_base_frame(physics, self._puck.position(physics))

    def puck_displacement(self, physics) -> float:
        """Horizontal distance of the puck from where it started this episode, metres."""
        return horizontal_displacement(self._puck_start, self._puck.position(physics))

    def initialize_episode(self, physics, random_state) -> None:
        super().initialize_episode(physics, random_state)
        self._robot.set_state(physics, start_angle(random_state))
        self._puck.set_pose(physics, position=PUCK_START, quaternion=np.array([1.0, 0.0, 0.0, 0.0]))
        self._puck.set_velocity(physics, velocity=np.zeros(3), angular_velocity=np.zeros(3))
        physics.forward()
        self._puck_start = self._puck.position(physics)

    def get_reward(self, physics) -> float:
        return float(rewards.thrower_reward(self._last_action, self.puck_displacement(physics), self.last_step))

    def success(self, physics) -> bool:
        return self.puck_displacement(physics) >= SUCCESS_DISPLACEMENT

    def end_effector(self, physics) -> np.ndarray:
        """The puck's centre, metres, shape (1, 3)."""
        return self._puck.position(physics)[None]

    def scene(self, physics) -> tuple[Drawable, ...]:
        """The arm (`FlexArm.drawables`) and the puck (`Puck.drawables`)."""
        return (*self._robot.drawables(), *self._puck.drawables(lambda physics: self._puck_start))

    def camera(self, physics) -> Camera:
        return arm_camera(self._robot, physics)

    def diagnostics(self, physics) -> dict[str, np.ndarray]:
        return {
            **self._robot.diagnostics(physics),
            "puck_position": self._puck.position(physics),
            "puck_start_position": np.array(self._puck_start),
            "puck_displacement": np.asarray(self.puck_displacement(physics)),
        }


@SUITE.add("benchmarking")
def throw(level: FlexLevel, sensors: str, random=None, environment_kwargs=None,
          task_inputs: str = DEFAULT_TASK_INPUTS) -> composer.Environment:
    """Strike the puck as far as possible; 200 steps; energy penalty per step, distance reward at the end."""
    return make_environment(Thrower(level, sensors, task_inputs=task_inputs), random, environment_kwargs)
