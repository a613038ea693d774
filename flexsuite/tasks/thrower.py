"""The `flex_thrower` domain: strike a puck so it slides as far as possible.

Where the puck lies and what counts as a success are the tasks version's `flexsuite.versions.ThrowerDesign`:
version 1 a fixed puck a quarter turn counter-clockwise from the arm's reference and success at 0.1 m;
version 2 the puck's angle drawn every episode within +-2 rad of the half turn opposite the reference (so
no fixed schedule of torques strikes every puck well: the arm must aim its back-swing), and success at 80%
of the distance the level's best scripted throw reaches (`flexsuite.measure.baselines`, docs/baselines.md)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from dm_control import composer
from dm_control.utils import containers

from flexsuite import geometry
from flexsuite.drawables import Camera, Drawable
from flexsuite.entities import FlexArena, FlexArm, Puck, arm
from flexsuite.entities.puck import PUCK_HALF_HEIGHT, position_of
from flexsuite.environment import make_environment
from flexsuite.flexibility import EpisodeDraws, with_payload
from flexsuite.levels import FlexLevel
from flexsuite.levels import ladder as arm_ladder
from flexsuite.sensors import DEFAULT_TASK_INPUTS, check_task_inputs
from flexsuite.tasks import rewards
from flexsuite.tasks.base import FlexTask
from flexsuite.tasks.declaration import TaskDeclaration
from flexsuite.tasks.reacher import arm_camera, start_angle, target_in_base, target_observations, tip_to_target
from flexsuite.versions import TASKS_VERSION, ThrowerDesign, design

SUITE = containers.TaggedTasks()
MI_TASK = "throw"  # the task the information analysis samples
ladder = arm_ladder  # the flexibility levels of each tasks version, as the reacher's

# Ours (the paper says only "a fixed position"): version 1's puck, a quarter turn counter-clockwise from the
# arm's reference, under the distal half of the link (`ThrowerDesign`).
PUCK_START = np.array([0.0, 0.15, PUCK_HALF_HEIGHT])  # metres, relative to the arm's base


def puck_position(thrower_design: ThrowerDesign, angle: float) -> np.ndarray:
    """The puck's centre at `angle` radians about the base, metres relative to the base, shape (3,); rounded
    to a picometre, so that a quarter turn lies exactly on the axis (version 1's `PUCK_START`)."""
    horizontal = thrower_design.puck_distance * np.array([np.cos(angle), np.sin(angle)])
    return np.array([*np.round(horizontal, 12), PUCK_HALF_HEIGHT])


def puck_angle(thrower_design: ThrowerDesign, random_state: np.random.RandomState) -> float:
    """The episode's puck angle, radians: uniform within the design's spread (no draw for a fixed puck, so a
    fixed-puck version's episodes use the random state as they always did)."""
    spread = thrower_design.puck_angle_spread
    if spread == 0:
        return thrower_design.puck_angle
    return float(thrower_design.puck_angle + random_state.uniform(-spread, spread))


def success_displacement(thrower_design: ThrowerDesign, level: FlexLevel, levels: tuple[FlexLevel, ...]) -> float:
    """Metres the puck must travel at `level` for a success: the design's value at an integer level, linear
    in the level between two, and for an explicit spring (``level.level`` None) the value at its period on
    the ladder `levels` (log-period linear, clamped to levels 1..8)."""
    table = np.asarray(thrower_design.success_displacements, dtype=float)
    if level.rigid:
        return float(table[0])
    if level.level is not None:
        return float(np.interp(level.level, np.arange(len(table)), table))
    periods = np.log([entry.period for entry in levels[1:]])
    return float(np.interp(np.log(level.period), periods, table[1:]))


def horizontal_displacement(start: np.ndarray, now: np.ndarray) -> np.ndarray:
    """Distance in the horizontal plane between positions of shape (..., 3), metres, shape (...)."""
    return geometry.planar_norm(geometry.planar_offset(start, now))


def throw_success(displacement: np.ndarray, threshold: np.ndarray) -> np.ndarray:
    """True where the puck moved at least `threshold` metres (horizontal displacement; broadcasts)."""
    return np.asarray(displacement) >= np.asarray(threshold)


def thrower_diagnostics(data, ids: dict, puck_body: int, puck_start: np.ndarray) -> dict[str, np.ndarray]:
    """The arm's diagnostics (`flexsuite.entities.arm.diagnostics`), the puck's position and start (m,
    (..., 3)) and its horizontal displacement from the start (m, (...))."""
    puck = position_of(data, puck_body)
    return {**arm.diagnostics(data, ids), "puck_position": puck, "puck_start_position": np.array(puck_start),
            "puck_displacement": horizontal_displacement(puck_start, puck)}


def puck_end_effector(data, puck_body: int) -> np.ndarray:
    """The thrower's end-effector (`Thrower.end_effector`): the puck's centre, metres, (..., 1, 3)."""
    return position_of(data, puck_body)[..., None, :]


# --- the task's declaration (`flexsuite.tasks.declaration`): ids ``puck_body``; episode values ``puck_start``
# (world, metres, (..., 3)) and ``success_displacement`` (metres, (...))
def puck(data, ids: dict, episode) -> np.ndarray:
    """The puck's centre, world, metres, (..., 3)."""
    return position_of(data, ids["puck_body"])


def displacement(data, ids: dict, episode) -> np.ndarray:
    """The puck's horizontal distance from its start this episode, metres, (...)."""
    return horizontal_displacement(episode["puck_start"], puck(data, ids, episode))


def throw_reward(data, ids: dict, episode, action: np.ndarray, last_step: np.ndarray) -> np.ndarray:
    """`rewards.thrower_reward`: the energy penalty of the applied action, and at the last step the puck's
    displacement, (...)."""
    return rewards.thrower_reward(action, displacement(data, ids, episode), last_step)


def declaration(task_inputs: str) -> TaskDeclaration:
    """`throw`, observing the puck as `task_inputs` says; success is the puck past the episode's success
    displacement."""
    return TaskDeclaration(
        robot_readers=arm.READERS,
        observations=target_observations(task_inputs, puck, "tip_to_puck", "puck_in_base"),
        reward=throw_reward,
        diagnostics=lambda data, ids, episode: thrower_diagnostics(data, ids, ids["puck_body"], episode["puck_start"]),
        end_effector=lambda data, ids, episode: puck_end_effector(data, ids["puck_body"]),
        success=lambda data, ids, episode: throw_success(displacement(data, ids, episode),
                                                         episode["success_displacement"]))


class Thrower(FlexTask):
    """Throw the puck: only the energy penalty per step, and at the last of 200 steps a reward of
    `rewards.THROW_REWARD_PER_METRE` per metre of horizontal puck displacement. ``task_inputs``
    (`flexsuite.sensors.TASK_INPUTS`): ``"tip"`` observes ``tip_to_puck`` (the paper's), ``"goal"``
    observes ``puck_in_base`` (hides the bend). The puck's place and the success distance are the tasks
    `version`'s (`flexsuite.versions.ThrowerDesign`; the module docstring)."""

    UNITS: ClassVar[dict[str, str]] = {  # the task's own diagnostics and observations
        "puck_position": "m", "puck_start_position": "m", "puck_displacement": "m", "tip_to_puck": "m",
             "puck_in_base": "m"}
    END_EFFECTOR = "puck"  # the paper's Fig. 4 panel B is about the object the arm throws
    OUTCOMES = ("puck_displacement",)  # the episode's result, metres

    def __init__(self, level: FlexLevel, sensors: str, task_inputs: str = DEFAULT_TASK_INPUTS,
                 draws: EpisodeDraws | None = None, version: int = TASKS_VERSION) -> None:
        self._task_inputs = check_task_inputs(task_inputs)
        self._design = design(version)
        self._arena = FlexArena()
        self._robot = FlexArm(level, payload=draws is not None and draws.has_payload, design=self._design.arm)
        self._arena.attach(self._robot)
        self._puck = Puck(sliding_friction=self._design.thrower.puck_friction)
        if self._design.thrower.puck_upright:
            self._puck.attach_upright(self._arena)
        else:
            self._arena.add_free_entity(self._puck)
        self._levels = arm_ladder(version)
        super().__init__(sensors, declaration(self._task_inputs), version=version, draws=draws, episode=dict(
            puck_start=puck_position(self._design.thrower, self._design.thrower.puck_angle),
            success_displacement=success_displacement(self._design.thrower, level, self._levels)))

    def task_indices(self) -> dict:
        """The puck's body (``puck_body``)."""
        return {"puck_body": self._puck.body_id}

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
        return self._episode["puck_start"].copy()

    @property
    def success_displacement(self) -> float:
        """Metres the puck must travel this episode for a success (`success_displacement`)."""
        return float(self._episode["success_displacement"])

    def tip_to_puck(self, physics) -> np.ndarray:
        """Puck minus tip in the horizontal plane, metres, shape (2,)."""
        return tip_to_target(physics.data, self.ids, self._puck.position(physics))

    def puck_in_base(self, physics) -> np.ndarray:
        """The puck in the arm's base frame (x along the straight arm), metres, shape (2,); no bend in it."""
        return target_in_base(physics.data, self.ids, self._puck.position(physics))

    def puck_displacement(self, physics) -> float:
        """Horizontal distance of the puck from where it started this episode, metres."""
        return float(displacement(physics.data, self.ids, self._episode))

    def initialize_episode(self, physics, random_state) -> None:
        super().initialize_episode(physics, random_state)
        if self._draws is not None and self._draws.draws_spring:  # the episode's spring sets the success distance
            self._set_episode(success_displacement=success_displacement(self._design.thrower, self._episode_level,
                                                                        self._levels))
        self._robot.set_state(physics, start_angle(random_state))
        position = puck_position(self._design.thrower, puck_angle(self._design.thrower, random_state))
        self._puck.set_pose(physics, position=position, quaternion=np.array([1.0, 0.0, 0.0, 0.0]))
        self._puck.set_velocity(physics, velocity=np.zeros(3), angular_velocity=np.zeros(3))
        physics.forward()
        self._set_episode(puck_start=self._puck.position(physics))

    def scene(self, physics) -> tuple[Drawable, ...]:
        """The arm (`FlexArm.drawables`) and the puck (`Puck.drawables`)."""
        return (*self._robot.drawables(), *self._puck.drawables(self.puck_start))

    def camera(self, physics) -> Camera:
        return arm_camera(self._robot, physics)


@SUITE.add("benchmarking")
def throw(level: FlexLevel, sensors: str, random=None, environment_kwargs=None,
          task_inputs: str = DEFAULT_TASK_INPUTS, draws: EpisodeDraws | None = None, payload: float | None = None,
          payload_range: tuple[float, float] | None = None, version: int = TASKS_VERSION) -> composer.Environment:
    """Strike the puck as far as possible; 200 steps; energy penalty per step, distance reward at the end."""
    task = Thrower(level, sensors, task_inputs=task_inputs, draws=with_payload(level, draws, payload, payload_range),
                   version=version)
    return make_environment(task, random, environment_kwargs)
