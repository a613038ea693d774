"""Small helpers shared by the environment tests."""

from __future__ import annotations

import numpy as np

from flexsuite import suite


def make(domain: str, task: str, flex: int = 4, sensors: str = "angles", seed: int = 0):
    return suite.load(domain, task, task_kwargs=dict(flex=flex, sensors=sensors, random=seed))


def random_actions(env, steps: int, seed: int = 0) -> np.ndarray:
    spec = env.action_spec()
    rng = np.random.RandomState(seed)
    return rng.uniform(spec.minimum, spec.maximum, size=(steps, *spec.shape))


def bang_bang_actions(env, steps: int, period: int = 7) -> np.ndarray:
    """Full actuation, flipping sign every `period` control steps (excites the springs hard)."""
    spec = env.action_spec()
    signs = np.where((np.arange(steps) // period) % 2 == 0, 1.0, -1.0)
    return signs[:, None] * np.broadcast_to(spec.maximum, (steps, *spec.shape))


def rollout(env, actions: np.ndarray):
    """Runs one episode from reset (stopping early at LAST); returns the list of timesteps, reset first."""
    timesteps = [env.reset()]
    for action in actions:
        timesteps.append(env.step(action))
        if timesteps[-1].last():
            break
    return timesteps


def warning_counts(env) -> list[int]:
    return [int(w.number) for w in env.physics.data.warning]
