"""What a task computes, declared once: `TaskDeclaration`, read by the composer task and by `BatchedEnv` alike.

A task's observations, reward, terminal rule, success, diagnostics and end-effector are pure functions of
``(data, ids, episode)``:

* ``data``: anything with MjData's field names (``qpos``, ``qvel``, ``xpos``, ``xquat``, ``xmat``, ``site_xpos``,
  ``sensordata``, ``cfrc_ext``): one simulation's ``physics.data``, or the (N, ...) arrays a
  `mujoco.batch.Batch` binds (`flexsuite.batched`). The functions index the trailing, per-simulation axes only
  and use elementwise IEEE operations (`flexsuite.geometry`), so one simulation gives the same numbers in
  either.
* ``ids``: the task's MuJoCo indices, a dict: its robot's ``indices`` (`flexsuite.entities`) and the task's own
  (``FlexTask.task_indices``: the puck's body, the ant's root dofs), fixed once the model is compiled.
* ``episode``: the task's per-episode values, a dict of arrays (the reacher's ``goal``, the thrower's
  ``puck_start`` and ``success_displacement``, the ant's ``start_x`` and ``x_before_step``): shape ``(...)`` of
  each value's own shape in a composer task, ``(N, ...)`` in a batch. The composer task's episode
  initialisation sets them (``FlexTask.episode_values``); a batch copies them row by row after each reset, and a
  simulation's saved state carries them.

`FlexTask` interprets a declaration for one simulation (its observables, ``get_reward``, ``terminal``,
``success``, ``diagnostics``, ``end_effector``, ``before_step``); `flexsuite.batched.BatchedEnv` for N. A new
task declares one in its module and gets both.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

import numpy as np

# reader(data, ids, episode) -> array of shape (..., k), (...) or (..., k, 3)
Reader = Callable[[object, dict, Mapping[str, np.ndarray]], np.ndarray]
# reward(data, ids, episode, action, last_step) -> (...): `action` the applied (clipped) action, (..., A);
# `last_step` whether the control step was the episode's last by its time limit, (...) bool
Reward = Callable[[object, dict, Mapping[str, np.ndarray], np.ndarray, np.ndarray], np.ndarray]
# diagnostics(data, ids, episode) -> {name: (...) or (..., k)}
Diagnostics = Callable[[object, dict, Mapping[str, np.ndarray]], dict[str, np.ndarray]]
# robot reader(data, ids) -> (..., k): an entity module's ``READERS``
RobotReader = Callable[[object, dict], np.ndarray]


@dataclasses.dataclass(frozen=True)
class TaskDeclaration:
    """A task's computations as pure functions (the module docstring).

    Attributes:
      robot_readers: the robot's observable name -> reader(data, ids) (its entity module's ``READERS``); the
        sensor set decides which of them are observations.
      observations: the task's own observation key -> reader(data, ids, episode), shape (..., k); always on.
      reward: reward(data, ids, episode, action, last_step) -> (...).
      diagnostics: the task's diagnostics (units: the task's ``units()``); the episode's drawn spring and
        payload (``flex_<name>``) are added by the interpreter.
      end_effector: world positions, metres, (..., k, 3).
      terminal: whether a state ends the episode as a terminal state (discount 0), (...) bool; None: never.
      success: whether the episode, judged at its LAST timestep, achieved the task, (...) bool; None: the task
        has no notion of success.
      before_step: the episode values that change during an episode, from the state before a control step
        (the ant's ``x_before_step``): {name: (...)}; None: none change.
    """

    robot_readers: Mapping[str, RobotReader]
    observations: Mapping[str, Reader]
    reward: Reward
    diagnostics: Diagnostics
    end_effector: Reader
    # what a task may leave out (None): no terminal state, no notion of success, no values changing in an episode
    terminal: Reader | None = None
    success: Reader | None = None
    before_step: Diagnostics | None = None
