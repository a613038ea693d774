"""What `BatchedEnv` asks of a task, for the N simulations of one model at once.

One adapter per composer task class. It holds the per-episode values of each simulation (the goal, the puck's
start, the ant's start x), taken from the composer task right after that simulation's reset, and evaluates
observations, rewards, terminal states, success, diagnostics and the end-effector by calling the same readers and pure
functions as the composer task (`flexsuite.geometry`, `flexsuite.tasks.rewards`, the readers of
`flexsuite.entities` and `flexsuite.tasks`), on the batch's (n, ...) fields instead of ``physics.data``.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from flexsuite.entities import ant, arm, puck
from flexsuite.tasks import ant as walk_task
from flexsuite.tasks import reacher, rewards, thrower
from flexsuite.tasks.base import FlexTask

# The MjData fields the readers use; bound before the batch's first call (a field bound later reads zero until
# the next call on a simulation).
FIELDS = ("qpos", "qvel", "xpos", "xmat", "site_xpos", "sensordata", "cfrc_ext")


class Fields:
    """A batch's bound (n, ...) arrays under MjData's field names: the ``data`` of the readers."""

    def __init__(self, bound: dict[str, np.ndarray]) -> None:
        for name, array in bound.items():
            setattr(self, name, array)


class TaskAdapter:
    """Base: the robot's observations through its entity module's ``READERS``; no terminal state; no notion
    of success. Subclasses declare the task's own observations, reward, diagnostics and per-episode values."""

    robot_readers: ClassVar[dict] = {}
    # The adapter's per-simulation arrays ((n, ...) attributes) that hold an episode's values: what a simulation's
    # saved state (`BatchedEnv.simulation_state`) carries besides MuJoCo's integration state.
    EPISODE_VALUES: ClassVar[tuple[str, ...]] = ()

    def __init__(self, task: FlexTask, n: int, observation_keys: tuple[str, ...]) -> None:
        self.task = task
        self.ids = task.robot.indices
        prefix = task.robot.mjcf_model.model + "/"
        self.robot_keys = {key: key[len(prefix):] for key in observation_keys if key.startswith(prefix)}
        self.n = n

    def capture(self, row: int, task: FlexTask, physics) -> None:
        """Stores simulation `row`'s per-episode values from the composer task just after its reset."""

    def before_step(self, data: Fields, rows: np.ndarray) -> None:
        """Called with the state before the control step of simulations `rows`."""

    def observation(self, data: Fields) -> dict[str, np.ndarray]:
        return {key: self.robot_readers[name](data, self.ids) for key, name in self.robot_keys.items()}

    def reward(self, data: Fields, action: np.ndarray, last_step: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def terminal(self, data: Fields) -> np.ndarray:
        return np.zeros(self.n, dtype=bool)

    def success(self, data: Fields) -> np.ndarray | None:
        return None

    def diagnostics(self, data: Fields) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def end_effector(self, data: Fields) -> np.ndarray:
        """The task's end-effector (``task.end_effector``), metres, (n, k, 3)."""
        raise NotImplementedError


class ReacherAdapter(TaskAdapter):
    """`reach` and `stay`: the goal per simulation."""

    robot_readers = arm.READERS
    EPISODE_VALUES = ("goal",)

    def __init__(self, task: reacher.Reacher, n: int, observation_keys: tuple[str, ...]) -> None:
        super().__init__(task, n, observation_keys)
        self.goal = np.zeros((n, 3))

    def capture(self, row: int, task: reacher.Reacher, physics) -> None:
        self.goal[row] = task.goal_position(physics)

    def observation(self, data: Fields) -> dict[str, np.ndarray]:
        if self.task.task_inputs == "tip":
            own = {"tip_to_goal": reacher.tip_to_target(data, self.ids, self.goal)}
        else:
            own = {"goal_in_base": reacher.target_in_base(data, self.ids, self.goal)}
        return {**own, **super().observation(data)}

    def _distance(self, data: Fields) -> np.ndarray:
        return reacher.tip_to_target_distance(data, self.ids, self.goal)

    def reward(self, data: Fields, action: np.ndarray, last_step: np.ndarray) -> np.ndarray:
        return rewards.reacher_reward(self._distance(data), action)

    def terminal(self, data: Fields) -> np.ndarray:
        return reacher.reached(self._distance(data), self.task.terminate_at_goal)

    def success(self, data: Fields) -> np.ndarray:
        return rewards.at_goal(self._distance(data))

    def diagnostics(self, data: Fields) -> dict[str, np.ndarray]:
        return reacher.reacher_diagnostics(data, self.ids, self.goal)

    def end_effector(self, data: Fields) -> np.ndarray:
        return reacher.tip_end_effector(data, self.ids)


class ThrowerAdapter(TaskAdapter):
    """`throw`: the puck's start and the success distance per simulation."""

    robot_readers = arm.READERS
    EPISODE_VALUES = ("puck_start", "success_displacement")

    def __init__(self, task: thrower.Thrower, n: int, observation_keys: tuple[str, ...]) -> None:
        super().__init__(task, n, observation_keys)
        self.puck_body = task.puck.body_id
        self.puck_start = np.zeros((n, 3))
        self.success_displacement = np.zeros(n)

    def capture(self, row: int, task: thrower.Thrower, physics) -> None:
        self.puck_start[row] = task.puck_start(physics)
        self.success_displacement[row] = task.success_displacement

    def observation(self, data: Fields) -> dict[str, np.ndarray]:
        position = puck.position_of(data, self.puck_body)
        if self.task.task_inputs == "tip":
            own = {"tip_to_puck": reacher.tip_to_target(data, self.ids, position)}
        else:
            own = {"puck_in_base": reacher.target_in_base(data, self.ids, position)}
        return {**own, **super().observation(data)}

    def _displacement(self, data: Fields) -> np.ndarray:
        return thrower.horizontal_displacement(self.puck_start, puck.position_of(data, self.puck_body))

    def reward(self, data: Fields, action: np.ndarray, last_step: np.ndarray) -> np.ndarray:
        return rewards.thrower_reward(action, self._displacement(data), last_step)

    def success(self, data: Fields) -> np.ndarray:
        return thrower.throw_success(self._displacement(data), self.success_displacement)

    def diagnostics(self, data: Fields) -> dict[str, np.ndarray]:
        return thrower.thrower_diagnostics(data, self.ids, self.puck_body, self.puck_start)

    def end_effector(self, data: Fields) -> np.ndarray:
        return thrower.puck_end_effector(data, self.puck_body)


class WalkAdapter(TaskAdapter):
    """`walk`: the torso's x at the episode's start and before each step, per simulation."""

    robot_readers = ant.READERS
    EPISODE_VALUES = ("start_x", "x_before_step")

    def __init__(self, task: walk_task.Walk, n: int, observation_keys: tuple[str, ...]) -> None:
        super().__init__(task, n, observation_keys)
        self.root_dofs = task.root_dofs
        self.start_x = np.zeros(n)
        self.x_before_step = np.zeros(n)

    def capture(self, row: int, task: walk_task.Walk, physics) -> None:
        self.start_x[row] = task.start_x
        self.x_before_step[row] = task.start_x

    def before_step(self, data: Fields, rows: np.ndarray) -> None:
        self.x_before_step[rows] = ant.torso_position(data, self.ids)[rows, 0]

    def observation(self, data: Fields) -> dict[str, np.ndarray]:
        own = {key: reader(data, self.ids, self.root_dofs) for key, reader in walk_task.OBSERVATIONS.items()}
        return {**own, **super().observation(data)}

    def reward(self, data: Fields, action: np.ndarray, last_step: np.ndarray) -> np.ndarray:
        return walk_task.walk_reward(data, self.ids, self.root_dofs, self.x_before_step,
                                     self.task.control_timestep, action)

    def terminal(self, data: Fields) -> np.ndarray:
        return walk_task.fell(walk_task.healthy(data, self.ids), self.task.terminate_when_unhealthy)

    def diagnostics(self, data: Fields) -> dict[str, np.ndarray]:
        return walk_task.walk_diagnostics(data, self.ids, self.x_before_step, self.start_x,
                                          self.task.control_timestep)

    def end_effector(self, data: Fields) -> np.ndarray:
        return ant.feet_positions(data, self.ids)


ADAPTERS: dict[type, type[TaskAdapter]] = {  # composer task class -> its adapter
    reacher.Reacher: ReacherAdapter,
    thrower.Thrower: ThrowerAdapter,
    walk_task.Walk: WalkAdapter,
}


def adapter_for(task: FlexTask, n: int, observation_keys: tuple[str, ...]) -> TaskAdapter:
    """The adapter of `task`'s class for `n` simulations.

    Raises:
      ValueError: for a task class without one, naming those that have one.
    """
    adapter = ADAPTERS.get(type(task))
    if adapter is None:
        raise ValueError(f"no batched version of {type(task).__name__}; batched task classes are "
                         f"{[cls.__name__ for cls in ADAPTERS]}.")
    return adapter(task, n, observation_keys)
