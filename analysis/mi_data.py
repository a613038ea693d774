"""The rollout collector's former import path: it lives in `analysis.rollouts` (re-exported here unchanged)."""

from analysis.rollouts import (  # noqa: F401
    Rollouts,
    collect_random_policy,
    constant_columns,
    default_task,
    drop_constant_columns,
    end_effector,
    observation_keys,
    position_keys,
)
