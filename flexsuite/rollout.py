"""Running episodes: the one episode loop and the one random policy of flexsuite.

    from flexsuite import suite
    from flexsuite.rollout import random_policy, run_episode, run_episodes

    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, random=0))
    result = run_episode(env, random_policy(env.action_spec(), seed=0))
    result.episode_return, result.length, result.success

A policy is a callable from the current `dm_env.TimeStep` to the next action (it sees ``timestep.first()``,
so an open-loop policy can restart its clock); `observation_policy` adapts one that takes the observation
only. `on_step(timestep, action)` is called for the reset (action None) and after every step, which is what a
recorder (`flexsuite.recording.EpisodeRecorder.record_step`) or a data collector needs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

import dm_env
import numpy as np

Policy = Callable[[dm_env.TimeStep], np.ndarray]
OnStep = Callable[[dm_env.TimeStep, "np.ndarray | None"], None]


@dataclasses.dataclass(frozen=True)
class EpisodeResult:
    """One episode: its undiscounted return, length (control steps after the reset), `success` (the task's
    verdict at the LAST timestep, None where it has none), `outcomes` (the task's result measures at the LAST
    timestep, `FlexTask.OUTCOMES`; empty where it has none) and the LAST timestep itself."""

    episode_return: float
    length: int
    success: bool | None
    last: dm_env.TimeStep
    outcomes: Mapping[str, float] = dataclasses.field(default_factory=dict)


def success(env) -> bool | None:
    """The task's verdict on the episode (ask at its LAST timestep): ``env.task.success(env.physics)``, or
    None where the environment's task has no `success` (a dm_control task) or no notion of success."""
    verdict = getattr(getattr(env, "task", None), "success", None)
    if verdict is None:
        return None
    value = verdict(env.physics)
    return None if value is None else bool(value)


def outcomes(env) -> dict[str, float]:
    """The task's result measures of the current state (ask at an episode's LAST timestep):
    ``env.task.outcomes(env.physics)``, or {} where the environment's task declares none."""
    measure = getattr(getattr(env, "task", None), "outcomes", None)
    return {} if measure is None else dict(measure(env.physics))


def run_episode(env, policy: Policy, on_step: OnStep | None = None) -> EpisodeResult:
    """Runs one episode of `policy` from ``env.reset()`` to the LAST timestep; see the module docstring."""
    timestep = env.reset()
    if on_step is not None:
        on_step(timestep, None)
    total, length = 0.0, 0
    while not timestep.last():
        action = policy(timestep)
        timestep = env.step(action)
        total += float(timestep.reward)
        length += 1
        if on_step is not None:
            on_step(timestep, action)
    return EpisodeResult(episode_return=total, length=length, success=success(env), last=timestep,
                         outcomes=outcomes(env))


def run_episodes(env, policy: Policy, episodes: int, on_step: OnStep | None = None) -> list[EpisodeResult]:
    """`episodes` episodes of `policy` back to back (`run_episode`).

    Raises:
      ValueError: if `episodes` < 1.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    return [run_episode(env, policy, on_step) for _ in range(episodes)]


def random_policy(action_spec, seed: int | np.random.Generator | None = 0) -> Callable[..., np.ndarray]:
    """A policy drawing each action uniformly within `action_spec`'s bounds.

    The actions come from ``np.random.default_rng(seed)`` (an integer seed, None for fresh entropy, or
    a `np.random.Generator`, used and advanced in place): each action is one
    ``rng.uniform(minimum, maximum, size=shape)`` call, so a seed gives the same actions as that call did in
    every flexsuite module before. The policy takes any arguments (a timestep or an observation) and
    ignores them.
    """
    rng = np.random.default_rng(seed)
    low = np.broadcast_to(np.asarray(action_spec.minimum, dtype=float), action_spec.shape)
    high = np.broadcast_to(np.asarray(action_spec.maximum, dtype=float), action_spec.shape)

    def policy(*_) -> np.ndarray:
        return rng.uniform(low, high, size=action_spec.shape).astype(action_spec.dtype)

    return policy


def observation_policy(policy: Callable[[Mapping[str, np.ndarray]], np.ndarray]) -> Policy:
    """A timestep policy from one that takes the observation dict only."""
    return lambda timestep: policy(timestep.observation)
