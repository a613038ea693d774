"""How every flexsuite task becomes a `dm_env.Environment` (a composer Environment with fixed settings)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from dm_control import composer

# Settings we fix: all sensors describe the same instant (legacy_step=False), observation shapes without the
# singleton buffer axis, the MJCF compiled once (it does not change between episodes), and episodes ended by
# the task's own step count (no float time limit).
FIXED_ENVIRONMENT_KWARGS = {
    "legacy_step": False,
    "strip_singleton_obs_buffer_dim": True,
    "recompile_mjcf_every_episode": False,
    "time_limit": float("inf"),
}
ALLOWED_ENVIRONMENT_KWARGS = ("raise_exception_on_physics_error", "max_reset_attempts", "fixed_initial_state",
                              "strip_singleton_obs_buffer_dim")


def make_environment(
    task: composer.Task,
    random: int | np.random.RandomState | None,
    environment_kwargs: Mapping[str, object] | None = None,
) -> composer.Environment:
    """Wraps a flexsuite task in a composer Environment.

    Args:
      task: a `flexsuite.tasks.base.FlexTask`.
      random: an integer seed, a `np.random.RandomState`, or None (fresh entropy).
      environment_kwargs: optional overrides among `ALLOWED_ENVIRONMENT_KWARGS`.

    Raises:
      ValueError: for an environment_kwargs key outside `ALLOWED_ENVIRONMENT_KWARGS`.
    """
    kwargs = dict(FIXED_ENVIRONMENT_KWARGS)
    for key, value in dict(environment_kwargs or {}).items():
        if key not in ALLOWED_ENVIRONMENT_KWARGS:
            raise ValueError(
                f"unknown environment_kwargs key {key!r}; valid keys are {list(ALLOWED_ENVIRONMENT_KWARGS)}."
            )
        kwargs[key] = value
    return composer.Environment(task, random_state=random, **kwargs)
