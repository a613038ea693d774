"""Vector environments: N simulations stepped as one, the path every evaluation and collection runs on.

    from flexsuite.vector import SyncVectorEnv, VectorEnv, as_vector
    vector = as_vector(suite.load("flex_reacher", "stay", task_kwargs=dict(random=0)))   # a vector of one
    timestep = vector.reset()                       # a `flexsuite.batched.BatchedTimeStep`, (N, ...) rows
    timestep = vector.step(np.zeros((1, 1)))        # (N, A) actions

`VectorEnv` is what `flexsuite.batched.BatchedEnv` offers (its docstring has the semantics): ``num_simulations``,
``observation_spec()`` / ``action_spec()`` per simulation, ``reset()`` (every row FIRST), ``step(actions)``
((N, A); a row whose previous timestep was LAST starts its next episode and ignores its action), ``success()``
((N,) bool or None), ``outcomes()`` ({name: (N,)}), ``close()``. `SyncVectorEnv` is the same over N
`dm_env.Environment` objects stepped one after another in Python (dm_control's tasks, a recording wrapper, any
dm_env): row i's episodes are exactly ``envs[i]``'s, through the same ``reset``/``step`` calls that
`flexsuite.rollout.run_episode` makes (a reset at each episode's start, steps until LAST), so a vector of one
gives an environment's episodes bit for bit and leaves its random stream where a loop of `run_episode` would.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import dm_env
import numpy as np

from flexsuite import rollout
from flexsuite.batched.env import FIRST, LAST, MID, BatchedTimeStep

_STEP_TYPES = {dm_env.StepType.FIRST: FIRST, dm_env.StepType.MID: MID, dm_env.StepType.LAST: LAST}


@runtime_checkable
class VectorEnv(Protocol):
    """N simulations of one task stepped as one (the module docstring); `flexsuite.batched.BatchedEnv` and
    `SyncVectorEnv` implement it."""

    @property
    def num_simulations(self) -> int: ...

    def observation_spec(self): ...

    def action_spec(self): ...

    def reset(self, ids: Sequence[int] | np.ndarray | None = None) -> BatchedTimeStep: ...

    def step(self, actions: np.ndarray) -> BatchedTimeStep: ...

    def success(self) -> np.ndarray | None: ...

    def outcomes(self) -> dict[str, np.ndarray]: ...

    def close(self) -> None: ...


class SyncVectorEnv:
    """N `dm_env.Environment` objects of one task as a `VectorEnv`, stepped one after another (module docstring).

    The environments stay the caller's: `close` closes them only with ``owns=True``. Observations keep each
    environment's own dtypes (stacked, not cast), rewards and discounts are float64 with NaN for dm_env's None.

    Raises:
      ValueError: for no environments, or environments whose action or observation specs differ.
    """

    def __init__(self, envs: Sequence[dm_env.Environment], owns: bool = False) -> None:
        self._envs = list(envs)
        if not self._envs:
            raise ValueError("a SyncVectorEnv needs at least one environment.")
        self._action_spec = self._envs[0].action_spec()
        self._observation_spec = self._envs[0].observation_spec()
        for i, env in enumerate(self._envs[1:], start=1):
            if env.action_spec() != self._action_spec or env.observation_spec() != self._observation_spec:
                raise ValueError(f"environment {i} has other specs than environment 0: a SyncVectorEnv holds "
                                 "environments of one task.")
        self._owns = owns
        self._needs_reset = np.ones(len(self._envs), dtype=bool)

    @property
    def num_simulations(self) -> int:
        return len(self._envs)

    @property
    def envs(self) -> tuple[dm_env.Environment, ...]:
        return tuple(self._envs)

    def observation_spec(self):
        return self._observation_spec

    def action_spec(self):
        return self._action_spec

    @classmethod
    def from_factory(cls, make_env: Callable[[int], dm_env.Environment], seeds: Sequence[int]) -> SyncVectorEnv:
        """One environment ``make_env(seed)`` per seed, owned (closed by `close`)."""
        return cls([make_env(seed) for seed in seeds], owns=True)

    def reset(self, ids: Sequence[int] | np.ndarray | None = None) -> BatchedTimeStep:
        """Every environment's ``reset()`` (all rows FIRST), or with `ids` only those environments' (one row per
        id, in the order of `ids`)."""
        if ids is None:
            return self._advance(None)
        rows = [int(i) for i in ids]
        timesteps = [self._envs[i].reset() for i in rows]
        self._needs_reset[rows] = False
        return self._stack(timesteps)

    def step(self, actions: np.ndarray) -> BatchedTimeStep:
        """``env.step(actions[i])`` for each environment i, or ``env.reset()`` where its previous timestep was
        LAST (that row's action is ignored).

        Raises:
          ValueError: for actions not of shape (N, *action spec shape).
        """
        actions = np.asarray(actions)
        expected = (len(self._envs), *self._action_spec.shape)
        if actions.shape != expected:
            raise ValueError(f"actions must have shape (N, A) = {expected} (one row per environment), got "
                             f"{actions.shape}.")
        return self._advance(actions)

    def _advance(self, actions: np.ndarray | None) -> BatchedTimeStep:
        timesteps = [env.reset() if actions is None or self._needs_reset[i] else env.step(actions[i])
                     for i, env in enumerate(self._envs)]
        stacked = self._stack(timesteps)
        self._needs_reset = stacked.step_type == LAST
        return stacked

    @staticmethod
    def _stack(timesteps: list[dm_env.TimeStep]) -> BatchedTimeStep:
        step_type = np.array([_STEP_TYPES[t.step_type] for t in timesteps], dtype=np.int8)
        reward = np.array([np.nan if t.reward is None else float(t.reward) for t in timesteps])
        discount = np.array([np.nan if t.discount is None else float(t.discount) for t in timesteps])
        keys = timesteps[0].observation
        observation = ({key: np.stack([np.asarray(t.observation[key]) for t in timesteps]) for key in keys}
                       if isinstance(keys, dict) else np.stack([np.asarray(t.observation) for t in timesteps]))
        return BatchedTimeStep(step_type, reward, discount, observation)

    def success(self) -> np.ndarray | None:
        """(N,) bool: each task's verdict (`flexsuite.rollout.success`); None where a task has none."""
        verdicts = [rollout.success(env) for env in self._envs]
        return None if any(v is None for v in verdicts) else np.array(verdicts, dtype=bool)

    def outcomes(self) -> dict[str, np.ndarray]:
        """Each task's result measures (`flexsuite.rollout.outcomes`), (N,) each; {} where a task has none."""
        measured = [rollout.outcomes(env) for env in self._envs]
        return {name: np.array([m[name] for m in measured]) for name in measured[0]}

    def close(self) -> None:
        if self._owns:
            for env in self._envs:
                env.close()


def saves_mid_episode(env: VectorEnv) -> bool:
    """True where `env` gives each simulation's whole state (``simulation_state(i)`` /
    ``set_simulation_state(i, state)``, as `flexsuite.batched.BatchedEnv` does), so a checkpoint may fall
    mid-episode; a `SyncVectorEnv` (a dm_env's state is not generally readable) is checkpointed between
    episodes, from its environments' random states."""
    return callable(getattr(env, "simulation_state", None)) and callable(getattr(env, "set_simulation_state", None))


def as_vector(env) -> VectorEnv:
    """`env` itself if it is a `VectorEnv`, else a `SyncVectorEnv` of the one dm_env environment (not owned)."""
    return env if isinstance(env, VectorEnv) else SyncVectorEnv([env])
