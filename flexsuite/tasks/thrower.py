"""The `flex_thrower` domain: strike a puck so it slides as far as possible."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable
from dm_control.utils import containers

from flexsuite.drawables import Camera, Drawable
from flexsuite.entities import FlexArena, FlexArm, Puck, arm
from flexsuite.entities.puck import PUCK_HALF_HEIGHT, position_of
from flexsuite.environment import make_environment
from flexsuite.flexibility import EpisodeDraws, with_payload
from flexsuite.levels import FlexLevel
from flexsuite.sensors import DEFAULT_TASK_INPUTS, TIP, check_task_inputs
from flexsuite.tasks import observations, rewards
from flexsuite.tasks.base import FlexTask
from flexsuite.tasks.reacher import arm_camera, start_angle, target_in_base, tip_to_target

SUITE = containers.TaggedTasks()
MI_TASK = "throw"  # the task the information analysis samples

# Ours (the paper says only "a fixed position"): a quarter turn counter-clockwise from the arm's reference,
# under the distal half of the link, so a swing of about 1.4 rad reaches it.
PUCK_START = np.array([0.0, 0.15, PUCK_HALF_HEIGHT])  # metres, relative to the arm's base
SUCCESS_DISPLACEMENT = 0.1  # metres: ours, a throw that moves the puck at least this far "succeeds"


def horizontal_displacement(start: np.ndarray, now: np.ndarray) -> np.ndarray:
    """Distance in the horizontal plane between positions of shape (..., 3), metres, shape (...)."""
    return observations.planar_norm(observations.planar_offset(start, now))


def throw_success(displacement: np.ndarray) -> np.ndarray:
    """True where the puck moved at least `SUCCESS_DISPLACEMENT` metres (horizontal displacement)."""
    return np.asarray(displacement) >= SUCCESS_DISPLACEMENT


def thrower_diagnostics(data, ids: dict, puck_body: int, puck_start: np.ndarray) -> dict[str, np.ndarray]:
    """The arm's diagnostics (`flexsuite.entities.arm.diagnostics`), the puck's position and start (m,
    (..., 3)) and its horizontal displacement from the start (m, (...))."""
    puck = position_of(data, puck_body)
    return {**arm.diagnostics(data, ids), "puck_position": puck, "puck_start_position": np.array(puck_start),
            "puck_displacement": horizontal_displacement(puck_start, puck)}


def puck_end_effector(data, puck_body: int) -> np.ndarray:
    """The thrower's end-effector (`Thrower.end_effector`): the puck's centre, metres, (..., 1, 3)."""
    return position_of(data, puck_body)[..., None, :]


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

    def __init__(self, level: FlexLevel, sensors: str, task_inputs: str = DEFAULT_TASK_INPUTS,
                 draws: EpisodeDraws | None = None) -> None:
        self._task_inputs = check_task_inputs(task_inputs)
        self._arena = FlexArena()
        self._robot = FlexArm(level, payload=draws is not None and draws.has_payload)
        self._arena.attach(self._robot)
        self._puck = Puck()
        self._arena.add_free_entity(self._puck)
        self._puck_start = PUCK_START.copy()
        super().__init__(sensors, draws=draws)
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

    @property
    def task_inputs(self) -> str:
        return self._task_inputs

    def puck_start(self, physics) -> np.ndarray:
        """Where the puck started this episode, metres, shape (3,)."""
        return np.array(self._puck_start)

    def tip_to_puck(self, physics) -> np.ndarray:
        """Puck minus tip in the horizontal plane, metres, shape (2,)."""
        return tip_to_target(physics.data, self._robot.indices, self._puck.position(physics))

    def puck_in_base(self, physics) -> np.ndarray:
        """The puck in the arm's base frame (x along the straight arm), metres, shape (2,); no bend in it."""
        return target_in_base(physics.data, self._robot.indices, self._puck.position(physics))

    def puck_displacement(self, physics) -> float:
        """Horizontal distance of the puck from where it started this episode, metres."""
        return float(horizontal_displacement(self._puck_start, self._puck.position(physics)))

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
        return bool(throw_success(self.puck_displacement(physics)))

    def end_effector(self, physics) -> np.ndarray:
        """The puck's centre, metres, shape (1, 3) (`puck_end_effector`)."""
        return puck_end_effector(physics.data, self._puck.body_id)

    def scene(self, physics) -> tuple[Drawable, ...]:
        """The arm (`FlexArm.drawables`) and the puck (`Puck.drawables`)."""
        return (*self._robot.drawables(), *self._puck.drawables(lambda physics: self._puck_start))

    def camera(self, physics) -> Camera:
        return arm_camera(self._robot, physics)

    def diagnostics(self, physics) -> dict[str, np.ndarray]:
        return {**thrower_diagnostics(physics.data, self._robot.indices, self._puck.body_id, self._puck_start),
                **self.episode_parameters()}


@SUITE.add("benchmarking")
def throw(level: FlexLevel, sensors: str, random=None, environment_kwargs=None,
          task_inputs: str = DEFAULT_TASK_INPUTS, draws: EpisodeDraws | None = None, payload: float | None = None,
          payload_range: tuple[float, float] | None = None) -> composer.Environment:
    """Strike the puck as far as possible; 200 steps; energy penalty per step, distance reward at the end."""
    task = Thrower(level, sensors, task_inputs=task_inputs, draws=with_payload(level, draws, payload, payload_range))
    return make_environment(task, random, environment_kwargs)
