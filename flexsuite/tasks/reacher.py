"""The `flex_reacher` domain: move the flexible arm's tip to a goal (`reach`) and keep it there (`stay`)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from dm_control import composer
from dm_control.utils import containers

from flexsuite import geometry
from flexsuite.drawables import Camera, Drawable
from flexsuite.entities import FlexArena, FlexArm, arm
from flexsuite.entities.arm import LINK_LENGTH
from flexsuite.environment import make_environment
from flexsuite.flexibility import EpisodeDraws, with_payload
from flexsuite.levels import FlexLevel
from flexsuite.levels import ladder as arm_ladder
from flexsuite.sensors import DEFAULT_TASK_INPUTS, TIP, check_task_inputs
from flexsuite.tasks import rewards
from flexsuite.tasks.base import FlexTask
from flexsuite.tasks.declaration import Reader, TaskDeclaration
from flexsuite.versions import TASKS_VERSION, design

SUITE = containers.TaggedTasks()
# The flexibility levels of each tasks version (`flexsuite.suite.load` resolves ``flex`` on them).
ladder = arm_ladder
# The task the information analysis samples: the reacher's two tasks share the robot and the reward function
# (the paper's Fig. 4 shows one column for both); "stay" always lasts 200 steps, so every episode can be
# shuffled against another of equal length, while "reach" ends at the goal and leaves episodes of odd lengths.
MI_TASK = "stay"
GOAL_COLOUR = (0.2, 0.8, 0.2, 0.35)  # a recording's goal: a sphere of the goal threshold
# The arm's camera for a recording: above and in front of the base, metres.
ARM_CAMERA_OFFSET = np.array([0.0, -0.33, 0.38])


def arm_camera(arm: FlexArm, physics) -> Camera:
    """A recording's view of an arm task: from `ARM_CAMERA_OFFSET` above the base, looking at it."""
    base = arm.base_position(physics)
    return Camera(position=base + ARM_CAMERA_OFFSET, look_target=base)

REFERENCE_ANGLE = 0.0  # radians: the arm's reference position points along +x
START_ANGLE_RANGE = 0.2  # radians: the arm starts uniformly within +-0.2 rad of the reference (the paper's)
GOAL_RADIUS = LINK_LENGTH  # metres: goals lie on the circle the straight arm's tip sweeps


def start_angle(random_state: np.random.RandomState) -> float:
    """A start angle (radians) uniform within `START_ANGLE_RANGE` of `REFERENCE_ANGLE`."""
    return REFERENCE_ANGLE + random_state.uniform(-START_ANGLE_RANGE, START_ANGLE_RANGE)


# --- readers (`flexsuite.geometry`): one simulation's ``physics.data`` or a batch's (N, ...) fields,
# with the arm's `FlexArm.indices` and a target (the goal, the puck) of shape (..., 3), metres.
def tip_to_target(data, ids: dict, target: np.ndarray) -> np.ndarray:
    """Target minus tip in the horizontal plane, metres, shape (..., 2)."""
    return geometry.planar_offset(arm.site_position(data, ids, "tip_site", copy=False), target)


def target_in_base(data, ids: dict, target: np.ndarray) -> np.ndarray:
    """The target in the arm's base frame (x along the straight arm), metres, shape (..., 2); no bend in it."""
    return geometry.in_base_frame(arm.base_angle(data, ids), arm.site_position(data, ids, "base_site", copy=False),
                                      target)


def tip_to_target_distance(data, ids: dict, target: np.ndarray) -> np.ndarray:
    """Horizontal tip-to-target distance, metres, shape (...)."""
    return geometry.planar_norm(tip_to_target(data, ids, target))


def reacher_diagnostics(data, ids: dict, goal: np.ndarray) -> dict[str, np.ndarray]:
    """The arm's diagnostics (`flexsuite.entities.arm.diagnostics`), the goal (m, (..., 3)) and the
    horizontal tip-to-goal distance (m, (...))."""
    return {**arm.diagnostics(data, ids), "goal_position": np.array(goal),
            "tip_to_goal_distance": tip_to_target_distance(data, ids, goal)}


def tip_end_effector(data, ids: dict) -> np.ndarray:
    """The reacher's end-effector (`Reacher.end_effector`): the arm's tip, metres, (..., 1, 3)."""
    return arm.site_position(data, ids, "tip_site")[..., None, :]


def reached(distance: np.ndarray, terminate_at_goal: bool) -> np.ndarray:
    """Whether a tip-to-goal distance (metres) ends a `reach` episode (a terminal state: discount 0)."""
    return np.logical_and(terminate_at_goal, rewards.at_goal(distance))


def target_observations(task_inputs: str, target: Reader, tip_key: str, base_key: str) -> dict[str, Reader]:
    """An arm task's own observation of a target (`target(data, ids, episode)`, metres, (..., 3)): with
    ``task_inputs`` ``"tip"`` the target minus the tip under `tip_key`, with ``"goal"`` the target in the base
    frame under `base_key` (`flexsuite.sensors.TASK_INPUTS`)."""
    if task_inputs == TIP:
        return {tip_key: lambda data, ids, episode: tip_to_target(data, ids, target(data, ids, episode))}
    return {base_key: lambda data, ids, episode: target_in_base(data, ids, target(data, ids, episode))}


# --- the task's declaration (`flexsuite.tasks.declaration`): episode values ``goal`` (world, metres, (..., 3))
def goal(data, ids: dict, episode) -> np.ndarray:
    """The episode's goal, world, metres, (..., 3)."""
    return episode["goal"]


def goal_distance(data, ids: dict, episode) -> np.ndarray:
    """Horizontal tip-to-goal distance, metres, (...)."""
    return tip_to_target_distance(data, ids, episode["goal"])


def reach_reward(data, ids: dict, episode, action: np.ndarray, last_step: np.ndarray) -> np.ndarray:
    """`rewards.reacher_reward` of the tip-to-goal distance and the applied action, (...)."""
    return rewards.reacher_reward(goal_distance(data, ids, episode), action)


def declaration(task_inputs: str, terminate_at_goal: bool) -> TaskDeclaration:
    """`reach` (`terminate_at_goal`: the goal is a terminal state) or `stay`, observing the goal as
    `task_inputs` says; success is the tip within the goal threshold."""
    return TaskDeclaration(
        robot_readers=arm.READERS,
        observations=target_observations(task_inputs, goal, "tip_to_goal", "goal_in_base"),
        reward=reach_reward,
        diagnostics=lambda data, ids, episode: reacher_diagnostics(data, ids, episode["goal"]),
        end_effector=lambda data, ids, episode: tip_end_effector(data, ids),
        terminal=(lambda data, ids, episode: reached(goal_distance(data, ids, episode), True)) if terminate_at_goal
        else None,
        success=lambda data, ids, episode: rewards.at_goal(goal_distance(data, ids, episode)))


class Reacher(FlexTask):
    """Reach a goal on the tip's circle; `terminate_at_goal` makes it `reach`, otherwise `stay`.

    The goal angle is uniform on the full circle, redrawn while the start tip is already within the goal
    threshold, so no episode starts solved. ``task_inputs`` (`flexsuite.sensors.TASK_INPUTS`): ``"tip"``
    observes ``tip_to_goal`` (the paper's), ``"goal"`` observes ``goal_in_base`` (hides the bend).
    """

    UNITS: ClassVar[dict[str, str]] = {  # the task's own diagnostics and observations
        "goal_position": "m", "tip_to_goal_distance": "m", "tip_to_goal": "m", "goal_in_base": "m"}
    END_EFFECTOR = "tip"
    OUTCOMES = ("tip_to_goal_distance",)  # the episode's result, metres

    def __init__(self, level: FlexLevel, sensors: str, terminate_at_goal: bool,
                 task_inputs: str = DEFAULT_TASK_INPUTS, draws: EpisodeDraws | None = None,
                 version: int = TASKS_VERSION) -> None:
        self._task_inputs = check_task_inputs(task_inputs)
        self._arena = FlexArena()
        self._robot = FlexArm(level, payload=draws is not None and draws.has_payload, design=design(version).arm)
        self._arena.attach(self._robot)
        self._goal = self._arena.mjcf_model.worldbody.add(
            "site", name="goal", type="sphere", size=(rewards.GOAL_THRESHOLD,), rgba=(0.2, 0.8, 0.2, 0.3),
            pos=(GOAL_RADIUS, 0, 0),
        )
        self._terminate_at_goal = terminate_at_goal
        super().__init__(sensors, declaration(self._task_inputs, terminate_at_goal),
                         episode=dict(goal=[GOAL_RADIUS, 0.0, 0.0]),  # until the first episode places it
                         draws=draws, version=version)

    @property
    def arm(self) -> FlexArm:
        return self._robot

    # --- quantities the task talks about --------------------------------------------------------------
    def goal_position(self, physics) -> np.ndarray:
        """World position of the goal, metres, shape (3,)."""
        return self._episode["goal"].copy()

    def tip_to_goal(self, physics) -> np.ndarray:
        """Goal minus tip in the horizontal plane, metres, shape (2,)."""
        return tip_to_target(physics.data, self.ids, self._episode["goal"])

    def goal_in_base(self, physics) -> np.ndarray:
        """The goal in the arm's base frame (x along the straight arm), metres, shape (2,); no bend in it."""
        return target_in_base(physics.data, self.ids, self._episode["goal"])

    def tip_to_goal_distance(self, physics) -> float:
        """Horizontal tip-to-goal distance, metres."""
        return float(goal_distance(physics.data, self.ids, self._episode))

    @property
    def terminate_at_goal(self) -> bool:
        """True for `reach` (the episode ends at the goal), False for `stay`."""
        return self._terminate_at_goal

    @property
    def task_inputs(self) -> str:
        return self._task_inputs

    # --- episode -------------------------------------------------------------------------------------
    def initialize_episode(self, physics, random_state) -> None:
        super().initialize_episode(physics, random_state)
        self._robot.set_state(physics, start_angle(random_state))
        physics.forward()
        base = self._robot.base_position(physics)
        tip = self._robot.tip_position(physics)
        while True:
            goal_angle = random_state.uniform(-np.pi, np.pi)
            goal = base + GOAL_RADIUS * np.array([np.cos(goal_angle), np.sin(goal_angle), 0.0])
            if not rewards.at_goal(geometry.planar_norm(geometry.planar_offset(tip, goal))):
                break
        physics.bind(self._goal).pos = goal
        physics.forward()
        self._set_episode(goal=physics.bind(self._goal).xpos)  # the goal is fixed within an episode

    def scene(self, physics) -> tuple[Drawable, ...]:
        """The arm (`FlexArm.drawables`) and the goal as a sphere of the goal threshold."""
        return (*self._robot.drawables(),
                Drawable("goal", "points", lambda physics: self.goal_position(physics)[None], colours=(GOAL_COLOUR,),
                         radii=(rewards.GOAL_THRESHOLD,), sources=("goal_position",)))

    def camera(self, physics) -> Camera:
        return arm_camera(self._robot, physics)


# The arm factories take, besides the suite's arguments, ``draws`` (`flexsuite.flexibility.EpisodeDraws`: the
# spring drawn per episode), a tip ``payload`` (kg) or ``payload_range`` (kg, drawn per episode) and the tasks
# ``version`` (`flexsuite.versions`: the arm's motor, rotor, spring ladder and stop).
@SUITE.add("benchmarking")
def reach(level: FlexLevel, sensors: str, random=None, environment_kwargs=None,
          task_inputs: str = DEFAULT_TASK_INPUTS, draws: EpisodeDraws | None = None, payload: float | None = None,
          payload_range: tuple[float, float] | None = None, version: int = TASKS_VERSION) -> composer.Environment:
    """Reach the goal as soon as possible; the episode ends (discount 0) on reaching it, else at 200 steps."""
    task = Reacher(level, sensors, terminate_at_goal=True, task_inputs=task_inputs,
                   draws=with_payload(level, draws, payload, payload_range), version=version)
    return make_environment(task, random, environment_kwargs)


@SUITE.add("benchmarking")
def stay(level: FlexLevel, sensors: str, random=None, environment_kwargs=None,
         task_inputs: str = DEFAULT_TASK_INPUTS, draws: EpisodeDraws | None = None, payload: float | None = None,
         payload_range: tuple[float, float] | None = None, version: int = TASKS_VERSION) -> composer.Environment:
    """Reach the goal and stay there; episodes always last 200 steps."""
    task = Reacher(level, sensors, terminate_at_goal=False, task_inputs=task_inputs,
                   draws=with_payload(level, draws, payload, payload_range), version=version)
    return make_environment(task, random, environment_kwargs)
