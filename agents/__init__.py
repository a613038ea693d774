"""JAX DDPG for flexsuite (and any dm_env.Environment): see docs/agents.md.

    from agents import load_policy
    policy = load_policy("logs/flex_reacher-reach-flex4-angles-paper-s0")   # obs -> action
"""

from agents.config import PRESETS, Config, make_config

__all__ = ["PRESETS", "Config", "load_policy", "make_config"]


def load_policy(run_dir, which: str = "best", action_spec=None, obs_spec=None):
    """The saved policy of a training run as a callable obs (dm_env observation or flat array) -> action
    (`agents.policy.load_policy`; imported here on first use, so `import agents` does not import JAX)."""
    from agents.policy import load_policy as _load

    return _load(run_dir, which, action_spec=action_spec, obs_spec=obs_spec)
