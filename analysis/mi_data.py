"""The rollout collector's former import path: it lives in `analysis.rollouts` (re-exported here unchanged)."""

from analysis.rollouts import (  # noqa: F401
    END_EFFECTOR_DIAGNOSTICS,
    POSITION_KEYS,
    Rollouts,
    collect_random_policy,
    constant_columns,
    default_task,
    drop_constant_columns,
    end_effector,
    observation_keys,
)
