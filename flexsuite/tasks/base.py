"""`FlexTask`: what every flexsuite composer task shares.

Episodes are counted in control steps (exactly `EPISODE_STEPS`), since composer's float time limit can give
one extra step. A time-limit end is a LAST timestep with discount 1; a task that terminates early (reach)
returns discount 0 there.

Actions: the energy and control costs of the rewards use the action as the motors apply it, clipped to the
action spec (MuJoCo clamps ``ctrl`` to the actuators' ``ctrlrange``, so ``[5.0]`` moves the arm exactly as
``[1.0]`` does and costs the same). A non-finite action (NaN, inf) raises ValueError before it reaches the
physics, unless the environment was made with ``raise_exception_on_physics_error=False``: then, as dm_control
does, the (clipped) action is passed on: an infinite entry is the bound MuJoCo would clamp it to, while a NaN
makes MuJoCo's bad-control warning, which the environment logs as a physics error, ending the episode (LAST,
reward 0, discount 0; the next ``step`` resets).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import ClassVar

import mujoco
import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable

from flexsuite import flexibility, versions
from flexsuite.drawables import Camera, Drawable, geom_drawables
from flexsuite.flexibility import EpisodeDraws
from flexsuite.sensors import groups_for
from flexsuite.tasks.declaration import TaskDeclaration

EPISODE_STEPS = 200  # control steps per episode (the paper's)
CONTROL_TIMESTEP = 0.02  # seconds: 10 physics substeps of 0.002 s


def time_limit_reached(steps: np.ndarray) -> np.ndarray:
    """True where an episode has taken its `EPISODE_STEPS` control steps; broadcasts over `steps`."""
    return np.asarray(steps) >= EPISODE_STEPS


def discount(terminal: np.ndarray) -> np.ndarray:
    """dm_env's discount of a step: 0.0 where the episode terminated (a terminal state, such as the
    reacher's goal or a fallen ant), else 1.0 (a time limit included); broadcasts over `terminal`."""
    return np.where(terminal, 0.0, 1.0)


class FlexTask(composer.Task):
    """Base class: step counting, the energy term's action, sensor-set selection, and the interface through
    which recordings, rollouts and the information analysis ask a task about itself (they guess nothing).

    Subclasses set ``self._arena`` and ``self._robot`` (an entity whose observables class has ``GROUPS``)
    before calling ``super().__init__`` with the task's `TaskDeclaration` (its observations, reward, terminal
    rule, success, diagnostics and end-effector as pure functions, `flexsuite.tasks.declaration`) and its
    episode values' initial values; their episode initialisation sets the episode values (`_set_episode`) and
    ``task_indices`` adds the task's own MuJoCo indices. The base class interprets the declaration for one
    simulation (observables, ``get_reward``, ``terminal``, ``success``, ``diagnostics``, ``end_effector``), as
    `flexsuite.batched.BatchedEnv` does for N.

    Interface (everything about a task is declared here, in its own module):

    * ``robot`` (property): the robot entity (`FlexArm`, `FlexAnt`, ...); its ``level`` is the `FlexLevel`.
    * ``version`` (property): the tasks version it was built to (`flexsuite.versions`).
    * ``flexibility(physics)``: the robot's current spring (and payload) read from the compiled model
      (`flexsuite.flexibility.UNITS`). With per-episode draws (`flexsuite.flexibility.EpisodeDraws`, given to
      the constructor) the episode's initialisation draws them first from its random state and writes them
      into the model (the robot's ``set_spring``, ``set_payload``); the diagnostics then carry them as
      ``flex_<name>`` (``flex_period``, ``flex_damping_ratio``, ``flex_stiffness``, ``flex_damping``,
      ``flex_payload``), never the observations.
    * ``diagnostics(physics) -> dict[str, np.ndarray]``: quantities for logging that are never observations.
    * ``units() -> dict[str, str]``: the unit of every diagnostic and every observation key ("m", "rad",
      "m/s", "rad/s", "m/s^2", "cos, sin", ...): the robot's (``robot.units()``) plus the task's own
      (`UNITS`, declared beside the quantities in the task module).
    * ``success(physics) -> bool | None``: whether the episode, judged at its LAST timestep, achieved the
      task; None where the task has no notion of success (`flexsuite.rollout.success` asks it).
    * ``OUTCOMES``: the scalar diagnostics that measure an episode's result at its LAST timestep (the
      reacher's final tip-to-goal distance, the thrower's puck displacement, the ant's forward progress, in
      metres); ``outcomes(physics) -> dict[str, float]`` reads them (`flexsuite.rollout.run_episode` records
      them, evaluations average them).
    * ``end_effector(physics) -> np.ndarray``: world positions, metres, shape (k, 3), of what the
      information analysis calls the end-effector (the paper's Fig. 4 top row: the reacher's tip, the
      thrower's puck, the ant's feet); ``END_EFFECTOR`` names it for figure labels.
    * ``scene(physics) -> tuple[Drawable, ...]``: what a recording draws (`flexsuite.drawables`; the default:
      every capsule, cylinder and sphere geom of the model); ``camera(physics) -> Camera | None``: where the
      recording's 3D view looks from (None: the viewer's default).

    The domain module holds the registry (``SUITE = TaggedTasks()`` of factories
    ``(level, sensors, random=None, environment_kwargs=None, **task_specific) -> Environment``) and
    ``MI_TASK``, the task the information analysis samples for the domain (`flexsuite.suite.mi_task`).
    """

    UNITS: ClassVar[dict[str, str]] = {}  # units of the task's own diagnostics and observations
    END_EFFECTOR: ClassVar[str] = "end-effector"  # what `end_effector` returns, for labels
    OUTCOMES: ClassVar[tuple[str, ...]] = ()  # scalar diagnostics that measure an episode's result

    def __init__(self, sensors: str, declaration: TaskDeclaration, episode: Mapping[str, object] | None = None,
                 control_timestep: float = CONTROL_TIMESTEP, physics_timestep: float | None = None,
                 draws: EpisodeDraws | None = None, version: int = versions.TASKS_VERSION) -> None:
        self._version = versions.check_version(version)
        self._declaration = declaration
        self._episode: dict[str, np.ndarray] = {}
        self._set_episode(**(episode or {}))  # the values until the first episode sets its own
        self._ids: dict | None = None
        self._sensors = sensors
        self._draws = draws
        self._episode_level = None if draws is None else draws.fixed  # the spring of the current episode
        self._episode_parameters: dict[str, np.ndarray] = {}
        self._task_observables: dict[str, observable.Observable] = {}
        self._steps = 0
        self._random: np.random.RandomState | None = None
        self._last_action = np.zeros(0)
        self._action_bounds = (np.zeros(0), np.zeros(0))  # the action spec's (minimum, maximum), per episode
        # Set by `flexsuite.environment.make_environment` from the environment's flag of the same name.
        self.raise_exception_on_physics_error = True
        physics_timestep = physics_timestep or self._arena.mjcf_model.option.timestep
        self.set_timesteps(control_timestep=control_timestep, physics_timestep=physics_timestep)
        self._enable_sensors(sensors)
        self._set_task_observables({key: observable.Generic(self._task_reader(reader))
                                    for key, reader in declaration.observations.items()})

    def _task_reader(self, reader):
        return lambda physics: reader(physics.data, self.ids, self._episode)

    def _enable_sensors(self, sensors: str) -> None:
        robot_observables = self._robot.observables
        robot_observables.disable_all()
        declared = type(robot_observables).GROUPS
        for group in groups_for(sensors):
            if group not in declared:
                raise ValueError(f"sensor set {sensors!r} needs the sensor group {group!r}, which "
                                 f"{type(robot_observables).__name__} does not declare (its GROUPS: "
                                 f"{', '.join(declared)}); choose another sensor set or declare the group")
            for name in declared[group]:
                robot_observables.get_observable(name).enabled = True

    def _set_task_observables(self, observables: dict[str, observable.Observable]) -> None:
        """The task's own observations (tip-to-goal and the like): always on, under every sensor set."""
        for obs in observables.values():
            obs.enabled = True
        self._task_observables = observables

    @property
    def declaration(self) -> TaskDeclaration:
        """What the task computes, as pure functions (`flexsuite.tasks.declaration`)."""
        return self._declaration

    @property
    def ids(self) -> dict:
        """The ``ids`` of the declaration's functions (after compiling): the robot's ``indices`` and the
        task's own (`task_indices`)."""
        if self._ids is None:
            self._ids = {**self._robot.indices, **self.task_indices()}
        return self._ids

    def task_indices(self) -> dict:
        """The task's own MuJoCo indices beside the robot's (the puck's body, the ant's root dofs); none here."""
        return {}

    def after_compile(self, physics, random_state) -> None:
        super().after_compile(physics, random_state)
        self._ids = None  # the entities cache their indices after this hook

    def episode_values(self) -> dict[str, np.ndarray]:
        """The current episode's values the declaration reads (copies; `flexsuite.tasks.declaration`)."""
        return {name: value.copy() for name, value in self._episode.items()}

    def _set_episode(self, **values) -> None:
        """Sets episode values (copied, so a view into ``physics.data`` does not change with the state)."""
        self._episode.update({name: np.array(value) for name, value in values.items()})

    @property
    def task_observables(self) -> dict[str, observable.Observable]:
        return self._task_observables

    @property
    def root_entity(self) -> composer.Entity:
        return self._arena

    @property
    def robot(self) -> composer.Entity:
        """The robot entity; ``robot.level`` is its `FlexLevel`."""
        return self._robot

    @property
    def sensors(self) -> str:
        return self._sensors

    @property
    def version(self) -> int:
        """The tasks version this task was built to (`flexsuite.versions`)."""
        return self._version

    @property
    def steps(self) -> int:
        """Control steps taken in the current episode."""
        return self._steps

    @property
    def last_step(self) -> bool:
        return bool(time_limit_reached(self._steps))

    @property
    def random(self) -> np.random.RandomState:
        """The random state of the environment running this task (dm_control.suite's ``Task.random``, which
        ``dm_control.suite.wrappers.action_noise`` draws from): the one handed to the latest episode's
        initialisation, or the environment's own before the first episode (`make_environment` sets it)."""
        if self._random is None:
            raise AttributeError(f"{type(self).__name__}.random: the task is not part of an environment yet.")
        return self._random

    @random.setter
    def random(self, random_state: np.random.RandomState) -> None:
        self._random = random_state

    def initialize_episode(self, physics, random_state) -> None:
        self._random = random_state
        self._steps = 0
        spec = self.action_spec(physics)
        self._last_action = np.zeros(spec.shape)
        self._action_bounds = (spec.minimum, spec.maximum)
        self._draw_episode(physics, random_state)

    def _draw_episode(self, physics, random_state) -> None:
        """Draws the episode's spring and payload (`draws`) from `random_state` and writes them into the
        model; records what the model now holds for the diagnostics."""
        draws = self._draws
        if draws is None:
            return
        if draws.draws_spring:
            self._episode_level = draws.spring(random_state)
            self._robot.set_spring(physics, self._episode_level)
        if draws.has_payload:
            self._robot.set_payload(physics, draws.payload_mass(random_state))
        # NaN for the spring of a rigid robot (no pseudo-joint), so every level has the same diagnostics.
        self._episode_parameters = {"flex_" + name: np.array(np.nan if value is None else value, dtype=float)
                                    for name, value in self._robot.flexibility(physics).items()}

    @property
    def draws(self) -> EpisodeDraws | None:
        """What each episode draws (spring, payload), or None."""
        return self._draws

    def flexibility(self, physics) -> dict:
        """The robot's current pseudo-joint spring and payload, from the compiled model: ``period`` (s),
        ``damping_ratio``, ``stiffness`` (N m/rad), ``damping`` (N m s/rad), the arm's ``payload`` (kg)."""
        return self._robot.flexibility(physics)

    def episode_parameters(self) -> dict[str, np.ndarray]:
        """The episode's drawn values as the diagnostics carry them (``flex_<name>``, copies; empty without
        draws)."""
        return {name: value.copy() for name, value in self._episode_parameters.items()}

    def episode_model_fields(self) -> tuple[str, ...]:
        """The model fields an episode's initialisation writes (empty without draws): what `flexsuite.batched`
        copies per simulation."""
        return () if self._draws is None else type(self._robot).EPISODE_MODEL_FIELDS

    def before_step(self, physics, action, random_state) -> None:
        """Stores the applied action (clipped to the action spec) for the rewards and sets the controls.

        Raises:
          ValueError: for a non-finite action, naming the offending entries, unless
            ``raise_exception_on_physics_error`` is False (see the module docstring).
        """
        if self._declaration.before_step is not None:  # the episode values read from the state before the step
            self._set_episode(**self._declaration.before_step(physics.data, self.ids, self._episode))
        action = np.asarray(action, dtype=float)
        # math.isfinite over a list and np.minimum/np.maximum: the same checks as np.isfinite and np.clip at
        # a third of their cost for a handful of actuators (this runs every control step).
        if not all(map(math.isfinite, action.ravel().tolist())) and self.raise_exception_on_physics_error:
            raise ValueError(f"the action must be finite; got {action.tolist()} (non-finite at indices "
                             f"{np.flatnonzero(~np.isfinite(action)).tolist()}). Valid actions are finite, and "
                             "clipped to the action spec; environment_kwargs=dict(raise_exception_on_physics_error"
                             "=False) hands it to the physics as dm_control does.")
        low, high = self._action_bounds
        self._last_action = np.minimum(np.maximum(action, low), high)

        super().before_step(physics, self._last_action, random_state)

    def after_step(self, physics, random_state) -> None:
        # With legacy_step=False, mj_step leaves positions and sensors one substep behind qpos/qvel; one
        # mj_forward makes every observation, reward and diagnostic describe the same instant. With
        # raise_exception_on_physics_error=False, a state the step found invalid has been reported by the
        # environment (logged, episode ended), so here the forward pass runs unchecked instead of raising.
        if self.raise_exception_on_physics_error:
            physics.forward()
        else:
            mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
        self._steps += 1

    def get_reward(self, physics) -> float:
        """The declaration's reward of the control step just taken, under the applied (clipped) action."""
        return float(self._declaration.reward(physics.data, self.ids, self._episode, self._last_action,
                                              self.last_step))

    def terminal(self, physics) -> bool:
        """Whether the current state ends the episode as a terminal state (discount 0): the declaration's
        ``terminal`` (never where it declares none)."""
        rule = self._declaration.terminal
        return False if rule is None else bool(rule(physics.data, self.ids, self._episode))

    def episode_end(self, physics) -> tuple[float, bool]:
        """(discount, whether the episode ends) after a control step, from one `terminal` call: what
        `get_discount` and `should_terminate_episode` answer, and what `FlexEnvironment`'s step asks once."""
        terminal = self.terminal(physics)
        return (float(discount(terminal)) if terminal else 1.0), (terminal or self.last_step)

    def should_terminate_episode(self, physics) -> bool:
        return self.episode_end(physics)[1]

    def get_discount(self, physics) -> float:
        return self.episode_end(physics)[0]

    def diagnostics(self, physics) -> dict[str, np.ndarray]:
        """Quantities for logging that are never observations (units: `units`): the declaration's, and the
        episode's drawn spring and payload."""
        return {**self._declaration.diagnostics(physics.data, self.ids, self._episode), **self.episode_parameters()}

    def units(self) -> dict[str, str]:
        """The unit of every diagnostic and observation key: the robot's and the task's own `UNITS`."""
        drawn = ({} if self._draws is None else
                 {"flex_" + name: flexibility.UNITS[name] for name in type(self._robot).FLEXIBILITY_KEYS})
        return {**self._robot.units(), **self.UNITS, **drawn}

    def success(self, physics) -> bool | None:
        """Whether the episode (judged at its LAST step) achieved the task; None where the task has no
        notion of success (the declaration declares none)."""
        rule = self._declaration.success
        return None if rule is None else bool(rule(physics.data, self.ids, self._episode))

    def outcomes(self, physics) -> dict[str, float]:
        """The `OUTCOMES` diagnostics (units: `units`) of the current state; ask at an episode's LAST step."""
        diagnostics = self.diagnostics(physics)
        return {name: float(diagnostics[name]) for name in self.OUTCOMES}

    def end_effector(self, physics) -> np.ndarray:
        """World positions (metres, shape (k, 3)) of the task's end-effector (`END_EFFECTOR`)."""
        return np.array(self._declaration.end_effector(physics.data, self.ids, self._episode))

    def scene(self, physics) -> tuple[Drawable, ...]:
        """What a recording draws (default: every capsule, cylinder and sphere geom of the model)."""
        return geom_drawables(physics)

    def camera(self, physics) -> Camera | None:
        """Where a recording's 3D view looks from; None: the viewer's default."""
        return None
