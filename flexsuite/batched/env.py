"""`BatchedEnv`: N simulations of a flexsuite task stepped together through `mujoco.batch.Batch`."""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Sequence

import dm_env
import mujoco
import numpy as np
from dm_control.rl.control import PhysicsError
from mujoco import batch as mujoco_batch

from flexsuite import suite
from flexsuite.flexibility import resolve
from flexsuite.levels import FlexLevel
from flexsuite.seeding import check_random
from flexsuite.sensors import constant_channels
from flexsuite.tasks.base import EPISODE_STEPS, discount, time_limit_reached
from flexsuite.versions import TASKS_VERSION

FIRST, MID, LAST = (int(t) for t in (dm_env.StepType.FIRST, dm_env.StepType.MID, dm_env.StepType.LAST))
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_FORWARD = mujoco.mjtStage.mjSTAGE_ACC  # mj_forward at the new state, as FlexTask.after_step
# The MjData fields the declarations' readers use (`flexsuite.tasks.declaration`); bound before the batch's first
# call (a field bound later reads zero until the next call on a simulation).
FIELDS = ("qpos", "qvel", "xpos", "xquat", "xmat", "site_xpos", "sensordata", "cfrc_ext")


class Fields:
    """A batch's bound (n, ...) arrays under MjData's field names: the ``data`` of the readers."""

    def __init__(self, bound: dict[str, np.ndarray]) -> None:
        for name, array in bound.items():
            setattr(self, name, array)


@dataclasses.dataclass(frozen=True)
class BatchedTimeStep:
    """One control step of N simulations, row i for simulation i (the caller's order).

    ``step_type`` (N,) int8: `FIRST` (0), `MID` (1), `LAST` (2), dm_env's values. ``reward`` and ``discount``
    (N,) float64: NaN in FIRST rows (dm_env's None). ``observation``: the keys of the task's observation spec,
    each (N, *spec.shape) of the spec's dtype.
    """

    step_type: np.ndarray
    reward: np.ndarray
    discount: np.ndarray
    observation: dict[str, np.ndarray]

    def first(self) -> np.ndarray:
        return self.step_type == FIRST

    def mid(self) -> np.ndarray:
        return self.step_type == MID

    def last(self) -> np.ndarray:
        return self.step_type == LAST


class _Group:
    """The simulations of one model (one flexibility level): one composer environment that resets them, one
    `mujoco.batch.Batch` that steps them; group row j is the caller's simulation ``rows[j]``."""

    def __init__(self, domain: str, task: str, level: FlexLevel | None, sensors: str, task_kwargs: dict,
                 rows: np.ndarray, seeds: list[int], threads: int) -> None:
        self.rows = rows
        self.task_name = f"{domain}/{task}"
        flex = {} if level is None else {"flex": level}
        self.env = suite.load(domain, task, task_kwargs=dict(**flex, sensors=sensors, random=0, **task_kwargs))
        self.env.reset()  # composer compiles its physics on the first reset; the batch copies that model
        self.streams = [np.random.RandomState(seed) for seed in seeds]  # what suite.load(random=seed) draws from
        physics = self.env.physics
        self.batch = mujoco_batch.Batch(physics.model.ptr, len(rows), threads)
        self.data = Fields({name: self.batch.bind(name) for name in FIELDS})
        self.ctrl = self.batch.bind("ctrl")
        self.spec = self.env.action_spec()
        # The task's declaration (`flexsuite.tasks.declaration`), its indices, the robot observations the sensor
        # set enables (observation key -> the robot reader's name) and the episode values, (n, ...) each.
        task = self.env.task
        self.declaration = task.declaration
        self.ids = task.ids
        prefix = task.robot.mjcf_model.model + "/"
        self.robot_keys = {key: key[len(prefix):] for key in self.env.observation_spec() if key.startswith(prefix)}
        self.episode = {name: np.zeros((len(rows), *value.shape), value.dtype)
                        for name, value in task.episode_values().items()}
        self.n_substeps = self.env.task.physics_steps_per_control_step
        self.steps = np.zeros(len(rows), dtype=np.int64)
        self.action = np.zeros((len(rows), *self.spec.shape))  # the applied (clipped) action of each row
        # The model fields each episode's initialisation writes (the drawn spring and payload), per simulation,
        # and the drawn values the diagnostics carry.
        self.models = {name: self.batch.expand(name) for name in self.env.task.episode_model_fields()}
        self.parameters = {name: np.zeros((len(rows), *value.shape))
                           for name, value in self.env.task.episode_parameters().items()}

    def reset(self, ids: np.ndarray) -> None:
        """Starts simulations `ids` (group rows, sorted) on the next episode of their seed's stream."""
        if not ids.size:
            return
        physics = self.env.physics
        for j in ids:
            self.env.reset_with_random_state(self.streams[j])
            mujoco.mj_getState(physics.model.ptr, physics.data.ptr, self.batch.state[j], _STATE)
            for name, values in self.models.items():
                values[j] = getattr(physics.model, name)
            for name, value in self.env.task.episode_parameters().items():
                self.parameters[name][j] = value
            for name, value in self.env.task.episode_values().items():
                self.episode[name][j] = value
        self.steps[ids] = 0
        self.action[ids] = 0.0
        self._call(ids, lambda: self.batch.forward(ids))

    def diagnostics(self) -> dict[str, np.ndarray]:
        """The task's diagnostics of every group row, with the episode's drawn values (copies)."""
        return {**self.declaration.diagnostics(self.data, self.ids, self.episode),
                **{name: v.copy() for name, v in self.parameters.items()}}

    def end_effector(self) -> np.ndarray:
        """The task's end-effector of every group row, metres, (n, k, 3)."""
        return self.declaration.end_effector(self.data, self.ids, self.episode)

    def success(self) -> np.ndarray | None:
        """The task's success of every group row, (n,) bool; None where it has no notion of success."""
        rule = self.declaration.success
        return None if rule is None else rule(self.data, self.ids, self.episode)

    def _saved_names(self) -> set[str]:
        return {"task", "integration", "steps", "action", "stream_keys", "stream_position", "stream_gaussian",
                *("episode_" + name for name in self.episode),
                *("model_" + name for name in self.models), *("parameter_" + name for name in self.parameters)}

    def state_of(self, j: int) -> dict[str, np.ndarray]:
        """Group row j's whole state: MuJoCo's integration state, the control steps of its episode, the applied
        action, its seed stream, the task's episode values and the episode's drawn model fields and values
        (copies)."""
        _, keys, pos, has_gauss, cached = self.streams[j].get_state()
        state = {"task": np.array(self.task_name), "integration": self.batch.state[j].copy(),
                 "steps": np.array(self.steps[j]), "action": self.action[j].copy(),
                 "stream_keys": np.array(keys, dtype=np.uint32),
                 "stream_position": np.array([pos, has_gauss], dtype=np.int64),
                 "stream_gaussian": np.array(cached, dtype=np.float64)}
        for name, values in self.episode.items():
            state["episode_" + name] = np.array(values[j])
        for name, values in self.models.items():
            state["model_" + name] = values[j].copy()
        for name, values in self.parameters.items():
            state["parameter_" + name] = values[j].copy()
        return state

    def set_state_of(self, j: int, state: dict[str, np.ndarray]) -> None:
        """Puts group row j back in a state `state_of` returned, and recomputes its derived fields."""
        expected = self._saved_names()
        state = {"task": np.array(self.task_name), **state}  # states saved before they named their task
        if set(state) != expected:
            raise ValueError(f"a simulation state of this task has the entries {sorted(expected)}, got "
                             f"{sorted(state)}.")
        if str(state["task"]) != self.task_name:
            raise ValueError(f"a simulation state of {state['task']} cannot continue in a {self.task_name} "
                             "simulation: its goal and rewards are another task's.")
        if state["integration"].shape != self.batch.state[j].shape:
            raise ValueError(f"a simulation state of this model has an integration state of shape "
                             f"{self.batch.state[j].shape}, got {state['integration'].shape}: a state of another "
                             "task or flexibility level.")
        steps = np.asarray(state["steps"])
        if (steps.shape != () or steps.dtype.kind not in "iu" or not 0 <= int(steps) <= EPISODE_STEPS):
            raise ValueError(f"a simulation state's steps are the control steps of its episode so far, an integer "
                             f"in [0, {EPISODE_STEPS}] (an episode has {EPISODE_STEPS}), got {state['steps']!r}.")
        self.batch.state[j] = state["integration"]
        self.steps[j] = int(state["steps"])
        self.action[j] = state["action"]
        pos, has_gauss = (int(v) for v in state["stream_position"])
        self.streams[j].set_state(("MT19937", state["stream_keys"], pos, has_gauss, float(state["stream_gaussian"])))
        for name, values in self.episode.items():
            values[j] = state["episode_" + name]
        for name, values in self.models.items():
            values[j] = state["model_" + name]
        for name, values in self.parameters.items():
            values[j] = state["parameter_" + name]
        ids = np.array([j], dtype=np.int32)
        self._call(ids, lambda: self.batch.forward(ids))

    def step(self, ids: np.ndarray, action: np.ndarray) -> None:
        """One control step of simulations `ids` (group rows, sorted) under `action` ((len(ids), A))."""
        if not ids.size:
            return
        if self.declaration.before_step is not None:  # the episode values read from the state before the step
            for name, value in self.declaration.before_step(self.data, self.ids, self.episode).items():
                self.episode[name][ids] = value[ids]
        self.action[ids] = np.clip(action, self.spec.minimum, self.spec.maximum)
        self.ctrl[ids] = self.action[ids]
        self._call(ids, lambda: self.batch.step(ids, nstep=self.n_substeps, stage=_FORWARD))
        self.steps[ids] += 1

    def _call(self, ids: np.ndarray, call) -> None:
        """Runs a batch call; a MuJoCo error or a new MuJoCo warning (as dm_control's Physics checks) raises
        PhysicsError naming the caller's simulations."""
        before = self.batch.warning[ids, :, 1].copy()  # (lastinfo, number) per warning
        try:
            call()
        except mujoco_batch.SimulationError as error:
            raise PhysicsError(f"simulations {self.rows[error.ids].tolist()}: {error}") from error
        warned = (self.batch.warning[ids, :, 1] > before).any(axis=1)
        if warned.any():
            bad = ids[warned]
            names = [mujoco.mjtWarning(k).name for k in np.flatnonzero(
                self.batch.warning[bad[0], :, 1] > before[np.flatnonzero(warned)[0]])]
            raise PhysicsError(f"physics state is invalid in simulations {self.rows[bad].tolist()} "
                               f"(warnings: {', '.join(names)})")

    def outputs(self, reset: np.ndarray):
        """Observation, reward, discount and step type of every group row; `reset` marks the FIRST rows."""
        data, ids, episode, declared = self.data, self.ids, self.episode, self.declaration
        observation = {key: reader(data, ids, episode) for key, reader in declared.observations.items()}
        readers = declared.robot_readers
        observation.update({key: readers[name](data, ids) for key, name in self.robot_keys.items()})
        last_step = time_limit_reached(self.steps)
        reward = np.asarray(declared.reward(data, ids, episode, self.action, last_step), dtype=float)
        terminal = (np.zeros(len(self.rows), dtype=bool) if declared.terminal is None
                    else np.asarray(declared.terminal(data, ids, episode), dtype=bool))
        step_discount = discount(terminal)
        step_type = np.where(last_step | terminal, LAST, MID)
        step_type[reset] = FIRST
        reward[reset] = np.nan
        step_discount[reset] = np.nan
        return observation, reward, step_discount, step_type


def _group_order(level: FlexLevel | None) -> tuple:
    """Groups in level order (explicit springs by period after the ladder; the default last)."""
    if level is None:
        return (2, 0.0, 0.0)
    if level.level is None:
        return (1, level.period or 0.0, level.damping_ratio or 0.0)
    return (0, float(level.level), 0.0)


def _as_list(value) -> list | None:
    """A per-simulation list (a sequence or a 1-d array, not a string) as a list; else None."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        return value.tolist()
    if isinstance(value, Sequence) and not isinstance(value, str):
        return list(value)
    return None


def _simulation_count(flex, seeds, n) -> int:
    sized = {name: len(value) for name, value in (("flex", _as_list(flex)), ("seeds", _as_list(seeds)))
             if value is not None}
    if n is not None:
        if isinstance(n, bool) or not isinstance(n, numbers.Integral):
            raise ValueError(f"n must be a positive integer (the number of simulations), got {n!r}.")
        sized["n"] = int(n)
    if not sized:
        return 1
    if len(set(sized.values())) > 1:
        raise ValueError(f"the number of simulations is given inconsistently: {sized}; a flex or seeds list has "
                         "one entry per simulation and n, if given, must equal its length.")
    count = next(iter(sized.values()))
    if count < 1:
        raise ValueError(f"a BatchedEnv needs at least one simulation, got {sized}: give one seed (and level) per "
                         "simulation, or n >= 1.")
    return count


class BatchedEnv:
    """N simulations of one flexsuite task (see the `flexsuite.batched` docstring).

    Raises:
      ValueError: for N < 1 (empty seeds), a level or seed list whose length is not N, a seed
        `flexsuite.seeding.check_random` refuses (or None), ``threads`` < 0, and, with the suite's own
        messages, an unknown domain, task, sensor set, level or task_kwargs key.
    """

    def __init__(self, domain: str, task: str, flex: object = None, sensors: str = "angles",
                 seeds: Sequence[int] | int = 0, n: int | None = None, threads: int = 1, **task_kwargs) -> None:
        count = _simulation_count(flex, seeds, n)
        # Each simulation's compiled spring (`flexsuite.flexibility.resolve`); None: the suite's default (as
        # with flex_range, which draws the spring per episode).
        ladder = suite.ladder(domain, task_kwargs.get("version", TASKS_VERSION))  # the tasks version's levels
        levels = [None if spec is None else resolve(spec, ladder) for spec in (_as_list(flex) or [flex] * count)]
        seed_list = _as_list(seeds)
        if seed_list is None:
            first = check_random(seeds)
            if not isinstance(first, int):
                raise ValueError(f"seeds must be integer seeds, got {seeds!r}.")
            seed_list = [first + i for i in range(count)]
        for seed in seed_list:
            if not isinstance(check_random(seed), int):
                raise ValueError(f"seeds must be integer seeds (one per simulation), got {seed!r}.")
        if isinstance(threads, bool) or not isinstance(threads, numbers.Integral) or threads < 0:
            raise ValueError(f"threads must be an integer >= 1 (or 0: all CPUs), got {threads!r}.")
        if "random" in task_kwargs:
            raise ValueError("random is not a BatchedEnv argument: give seeds, one per simulation.")
        self._groups = []
        for level in sorted(set(levels), key=_group_order):
            rows = np.array([i for i, other in enumerate(levels) if other == level], dtype=np.int64)
            self._groups.append(_Group(domain, task, level, sensors, task_kwargs, rows,
                                       [seed_list[i] for i in rows], int(threads)))
        self._n = count
        level_numbers = [None if level is None else level.level for level in levels]
        self._levels = (np.array(level_numbers) if all(isinstance(v, int) for v in level_numbers)
                        else np.array([np.nan if v is None else v for v in level_numbers], dtype=float))
        self._seeds = tuple(int(s) for s in seed_list)
        env = self._groups[0].env
        self._observation_spec = env.observation_spec()
        self._action_spec = env.action_spec()
        self._needs_reset = np.ones(count, dtype=bool)
        self._closed = False

    # --- specs and sizes ----------------------------------------------------------------------------------
    @property
    def num_simulations(self) -> int:
        return self._n

    @property
    def levels(self) -> np.ndarray:
        """The flexibility level of each simulation, (N,): integers when every ``flex`` is an integer level,
        else floats, NaN for an explicit spring (``dict(period=...)``) or the default of ``flex=None``."""
        return self._levels.copy()

    @property
    def seeds(self) -> tuple[int, ...]:
        return self._seeds

    def observation_spec(self) -> dict:
        """Per simulation, as ``suite.load(...).observation_spec()``."""
        return self._observation_spec

    def action_spec(self):
        """Per simulation, as ``suite.load(...).action_spec()``; `step` takes (N, *shape)."""
        return self._action_spec

    # --- episodes -----------------------------------------------------------------------------------------
    def reset(self, ids: Sequence[int] | np.ndarray | None = None) -> BatchedTimeStep:
        """Starts the next episode of every simulation (all N rows FIRST), or with ``ids`` of those simulations
        only: then the timestep has one row per id, in the order of ``ids``, and the other simulations are left
        as they are (a trainer resets the simulations whose episode ended and steps them all on the next call).

        Raises:
          ValueError: for ids that are not distinct integers in [0, N).
        """
        self._check_open()
        if ids is None:
            self._needs_reset[:] = True
            return self._advance(np.zeros((self._n, *self._action_spec.shape)), check=False)
        ids = self._check_ids(ids)
        starting = np.zeros(self._n, dtype=bool)
        starting[ids] = True
        picked = {}  # caller's simulation -> (its group's outputs, its group row)
        for group in self._groups:
            reset = starting[group.rows]
            if reset.any():
                group.reset(np.flatnonzero(reset).astype(np.int32))
                outputs = group.outputs(reset)
                picked.update({int(group.rows[j]): (outputs, int(j)) for j in np.flatnonzero(reset)})
        self._needs_reset[ids] = False
        rows = [picked[int(i)] for i in ids]
        observation = {key: np.array([obs[key][j] for (obs, *_), j in rows], spec.dtype).reshape(-1, *spec.shape)
                       for key, spec in self._observation_spec.items()}
        reward, step_discount, step_type = (np.array([out[k][j] for out, j in rows]) for k in (1, 2, 3))
        return BatchedTimeStep(step_type.astype(np.int8), reward.astype(float), step_discount.astype(float),
                               observation)

    def _check_ids(self, ids) -> np.ndarray:
        """`ids` as a 1-d int array of distinct simulations; ValueError naming the valid range."""
        array = np.asarray(ids)
        valid = f"distinct integers in [0, {self._n}) (one per simulation)"
        if array.ndim != 1 or (array.size and not np.issubdtype(array.dtype, np.integer)):
            raise ValueError(f"ids must be a list of {valid}, got {ids!r}.")
        if array.size and (array.min() < 0 or array.max() >= self._n or len(set(array.tolist())) != array.size):
            raise ValueError(f"ids must be {valid}, got {array.tolist()}.")
        return array.astype(np.int64)

    def simulation_state(self, i: int) -> dict[str, np.ndarray]:
        """Simulation i's whole state as named arrays (copies), mid-episode included: MuJoCo's integration state
        (``mjSTATE_INTEGRATION``), the control steps of its episode, its last applied action, its seed stream,
        the task's episode values (goal, puck start, the ant's start x) and whether its next step resets it.
        `set_simulation_state` with these arrays continues it bit for bit (a trainer's checkpoint saves them)."""
        self._check_open()
        (i,) = self._check_ids([i])
        group, j = self._locate(i)
        return {**group.state_of(j), "needs_reset": np.array(self._needs_reset[i])}

    def set_simulation_state(self, i: int, state: dict[str, np.ndarray]) -> None:
        """Puts simulation i in a state `simulation_state` returned (of a simulation of the same task, sensors
        and level); ValueError for the state of another model, of another task on the same model (a ``stay``
        state in a ``reach`` simulation), or whose ``steps`` are not an integer in [0, `EPISODE_STEPS`]."""
        self._check_open()
        (i,) = self._check_ids([i])
        group, j = self._locate(i)
        state = dict(state)
        needs_reset = bool(state.pop("needs_reset", True))
        group.set_state_of(j, state)
        self._needs_reset[i] = needs_reset

    def _locate(self, i: int) -> tuple[_Group, int]:
        for group in self._groups:
            hit = np.flatnonzero(group.rows == i)
            if hit.size:
                return group, int(hit[0])
        raise AssertionError(i)  # every simulation is in a group

    def step(self, actions: np.ndarray) -> BatchedTimeStep:
        """One control step of every simulation under ``actions`` (N, *action shape); a simulation whose
        previous timestep was LAST (or that was never reset) instead starts its next episode (FIRST) and
        ignores its action row.

        Raises:
          ValueError: for actions of another shape (naming the expected one), of a dtype that is not real
            (complex, strings) or with non-finite entries in the rows of stepping simulations (naming the
            simulations).
          PhysicsError: if MuJoCo errs or warns in a simulation (naming them).
        """
        self._check_open()
        expected = (self._n, *self._action_spec.shape)
        raw = np.asarray(actions)
        if raw.dtype.kind not in "biuf":  # complex (its imaginary part would be dropped), strings, objects
            raise ValueError(f"actions must be real numbers (one row per simulation, shape {expected}), got an "
                             f"array of dtype {raw.dtype}.")
        actions = raw.astype(float)
        if actions.shape != expected:
            raise ValueError(f"actions must have shape (N, A) = {expected} (one row per simulation, the action "
                             f"spec's shape {self._action_spec.shape}), got {actions.shape}.")
        return self._advance(actions, check=True)

    def _advance(self, actions: np.ndarray, check: bool) -> BatchedTimeStep:
        stepping = ~self._needs_reset
        if check:
            bad = np.flatnonzero(stepping & ~np.isfinite(actions).reshape(self._n, -1).all(axis=1))
            if bad.size:
                raise ValueError(f"actions must be finite; non-finite in the rows of simulations {bad.tolist()}. "
                                 "Valid actions are finite and clipped to the action spec.")
        step_type = np.empty(self._n, dtype=np.int8)
        reward = np.empty(self._n)
        step_discount = np.empty(self._n)
        observation = {key: np.empty((self._n, *spec.shape), spec.dtype)
                       for key, spec in self._observation_spec.items()}
        for group in self._groups:
            reset = self._needs_reset[group.rows]
            group.reset(np.flatnonzero(reset).astype(np.int32))
            group.step(np.flatnonzero(~reset).astype(np.int32), actions[group.rows[~reset]])
            obs, rew, disc, kind = group.outputs(reset)
            for key in observation:
                observation[key][group.rows] = obs[key]
            reward[group.rows], step_discount[group.rows], step_type[group.rows] = rew, disc, kind
        self._needs_reset = step_type == LAST
        return BatchedTimeStep(step_type, reward, step_discount, observation)

    # --- the task's interface, per simulation ---------------------------------------------------------------
    def diagnostics(self) -> dict[str, np.ndarray]:
        """The task's diagnostics of every simulation's current state, (N, ...) each (units: the task's
        ``units()``)."""
        return self._gather(lambda group: group.diagnostics())

    def outcomes(self) -> dict[str, np.ndarray]:
        """The task's `OUTCOMES` diagnostics, (N,) each; ask at a simulation's LAST timestep."""
        names = type(self._groups[0].env.task).OUTCOMES
        diagnostics = self.diagnostics()
        return {name: diagnostics[name] for name in names}

    def end_effector(self) -> np.ndarray:
        """The task's end-effector (``task.end_effector``: the reacher's tip, the thrower's puck, the ant's feet)
        in every simulation's current state, metres, (N, k, 3); `end_effector_name` names it."""
        return self._gather(lambda group: {"end_effector": group.end_effector()})["end_effector"]

    @property
    def end_effector_name(self) -> str:
        """What `end_effector` returns, the task's ``END_EFFECTOR`` ("tip", "puck", "feet")."""
        return type(self._groups[0].env.task).END_EFFECTOR

    def units(self) -> dict[str, str]:
        """The unit of every diagnostic and observation key, as the task's ``units()``."""
        self._check_open()
        return self._groups[0].env.task.units()

    def constant_channels(self) -> dict[str, tuple[int, ...]]:
        """The observation channels constant by construction, as `flexsuite.sensors.constant_channels` of the
        suite's environment."""
        self._check_open()
        return constant_channels(self._groups[0].env)

    def success(self) -> np.ndarray | None:
        """(N,) bool: the task's verdict on each simulation's current state (ask at its LAST timestep); None
        where the task has no notion of success."""
        self._check_open()
        if self._groups[0].declaration.success is None:
            return None
        return self._gather(lambda group: {"success": group.success()})["success"]

    def _gather(self, per_group) -> dict[str, np.ndarray]:
        self._check_open()
        out: dict[str, np.ndarray] = {}
        for group in self._groups:
            for key, value in per_group(group).items():
                value = np.asarray(value)
                if key not in out:
                    out[key] = np.zeros((self._n, *value.shape[1:]), value.dtype)
                out[key][group.rows] = value
        return out

    def close(self) -> None:
        """Frees the composer environments and batches; later calls raise."""
        for group in self._groups:
            group.env.close()
        self._groups = []
        self._closed = True

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError("this BatchedEnv is closed.")
