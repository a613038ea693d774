"""The vector environment the trainer steps: N simulations, one (N, ...) array per quantity.

`VectorEnv` is the interface (a `typing.Protocol`, Gymnasium's vector API in dm_env terms), implemented by
`flexsuite.batched.BatchedEnv` (N simulations of a flexsuite task in one `mujoco.batch.Batch`) and by
`SyncVectorEnv`, N `dm_env.Environment`s stepped one after another (any dm_control or suite task, any dm_env).
The trainer always steps one (a single run is N = 1), as CleanRL and Stable-Baselines3 do.

Semantics (`flexsuite.batched`'s, dm_env's per simulation): ``reset()`` starts every simulation's next episode
(all rows FIRST), ``reset(ids)`` only those (one row per id, in the order of ``ids``); ``step(actions)`` with
actions (N, *action_spec().shape) steps every simulation, and a simulation whose last timestep was LAST starts
its next episode instead (FIRST, its action row ignored). FIRST rows have reward and discount NaN (dm_env's
None). ``success()`` is each simulation's verdict on its current state (ask at LAST), None where the task has
none. A vector env that also has ``simulation_state(i)`` / ``set_simulation_state(i, state)`` (a simulation's
whole state as named arrays, mid-episode included) lets a trainer checkpoint mid-episode; one without (a
`SyncVectorEnv`: a dm_env's state is not generally readable) is checkpointed between episodes, from its random
states (`random_states`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import dm_env
import numpy as np

from agents.envs import get_random_states, set_random_states
from agents.policy import episode_success
from flexsuite.batched import BatchedTimeStep


@runtime_checkable
class VectorEnv(Protocol):
    """N simulations stepped together (module docstring)."""

    @property
    def num_simulations(self) -> int: ...

    def observation_spec(self): ...

    def action_spec(self): ...

    def reset(self, ids: Sequence[int] | np.ndarray | None = None) -> BatchedTimeStep: ...

    def step(self, actions: np.ndarray) -> BatchedTimeStep: ...

    def success(self) -> np.ndarray | None: ...

    def close(self) -> None: ...


def saves_mid_episode(env: VectorEnv) -> bool:
    """True where `env` gives each simulation's whole state (`simulation_state`), so a checkpoint may fall
    mid-episode."""
    return callable(getattr(env, "simulation_state", None)) and callable(getattr(env, "set_simulation_state", None))


class SyncVectorEnv:
    """N `dm_env.Environment`s as one `VectorEnv`, stepped in order. Row i of every result is environment i's,
    bit for bit what stepping it alone gives (the same calls, stacked)."""

    def __init__(self, envs: Sequence[dm_env.Environment]):
        if not envs:
            raise ValueError("a SyncVectorEnv needs at least one environment")
        self.envs = list(envs)
        self._obs_spec = self.envs[0].observation_spec()
        self._action_spec = self.envs[0].action_spec()
        self._needs_reset = np.ones(len(self.envs), dtype=bool)

    @classmethod
    def from_factory(cls, make_env: Callable[[int], dm_env.Environment], seeds: Sequence[int]) -> SyncVectorEnv:
        """One environment `make_env(seed)` per seed."""
        return cls([make_env(seed) for seed in seeds])

    @property
    def num_simulations(self) -> int:
        return len(self.envs)

    def observation_spec(self):
        return self._obs_spec

    def action_spec(self):
        return self._action_spec

    def reset(self, ids: Sequence[int] | np.ndarray | None = None) -> BatchedTimeStep:
        ids = range(len(self.envs)) if ids is None else [int(i) for i in ids]
        steps = []
        for i in ids:
            steps.append(self.envs[i].reset())
            self._needs_reset[i] = False
        return self._stack(steps)

    def step(self, actions: np.ndarray) -> BatchedTimeStep:
        if len(actions) != len(self.envs):
            raise ValueError(f"actions must have one row per environment ({len(self.envs)}), got {len(actions)}")
        steps = []
        for i, env in enumerate(self.envs):
            steps.append(env.reset() if self._needs_reset[i] else env.step(actions[i]))
            self._needs_reset[i] = steps[-1].last()
        return self._stack(steps)

    def success(self) -> np.ndarray | None:
        verdicts = [episode_success(env) for env in self.envs]
        return None if any(v is None for v in verdicts) else np.array(verdicts, dtype=bool)

    def random_states(self, i: int) -> list:
        """Environment i's random states (`agents.envs.get_random_states`): what a checkpoint between its
        episodes needs of it."""
        return get_random_states(self.envs[i])

    def set_random_states(self, i: int, states: list) -> None:
        set_random_states(self.envs[i], states)

    def close(self) -> None:
        for env in self.envs:
            env.close()

    def _stack(self, steps: list[dm_env.TimeStep]) -> BatchedTimeStep:
        def number(x) -> float:
            return np.nan if x is None else x

        step_type = np.array([int(ts.step_type) for ts in steps], np.int8)
        reward = np.array([number(ts.reward) for ts in steps], float)
        discount = np.array([number(ts.discount) for ts in steps], float)
        if isinstance(self._obs_spec, dict):
            observation = {k: np.stack([np.asarray(ts.observation[k]) for ts in steps]) for k in self._obs_spec}
        else:
            observation = np.stack([np.asarray(ts.observation) for ts in steps])
        return BatchedTimeStep(step_type, reward, discount, observation)
