"""A saved or current actor as a policy obs -> action, loading one from a run directory, and evaluating one.

    from agents.policy import evaluate, load_policy
    policy = load_policy("logs/flex_reacher-reach-flex4-angles-paper-s0")    # the best/ checkpoint
    result = evaluate(env, policy, episodes=10)    # {"return", "return_std", "success", "episodes"}
    actions = policy.act_batch(batched_timestep.observation)    # (N, ...) observations -> (N, A) actions
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from agents import checkpoint, ddpg, envs, networks
from agents import run_dir as rundir
from agents.evaluation import run_episodes
from flexsuite import rollout
from flexsuite.vector import as_vector

CHECKPOINTS = ("best", "latest")


class Policy:
    """A deterministic policy obs -> action (scaled to the action spec), evaluated with NumPy."""

    def __init__(self, params, stats, action_spec, obs_spec):
        self.params = networks.to_numpy(params)
        self.stats = networks.to_numpy(stats)
        self.scale, self.offset = networks.action_scaling(action_spec)
        self.flatten = envs.ObsFlattener(obs_spec)
        self._act = networks.numpy_actor(self.params, self.stats)
        self._act_batch = networks.numpy_actor_batch(self.params, self.stats)

    def __call__(self, obs) -> np.ndarray:
        """obs: a dm_env observation (dict or array, flattened in spec order) or an already flat 1-D array."""
        if isinstance(obs, np.ndarray) and obs.ndim == 1 and obs.size == self.flatten.dim:
            flat = obs.astype(np.float32, copy=False)
        else:
            flat = self.flatten(obs)
        return networks.scale_action(self._act(flat), self.scale, self.offset)

    def act_batch(self, observations) -> np.ndarray:
        """N observations -> (N, *action shape) actions in one NumPy forward pass; row i is bit for bit
        ``self(observation i)`` (`networks.numpy_actor_batch`).

        observations: a dict of (N, *spec.shape) arrays (`flexsuite.batched.BatchedTimeStep.observation`) or an
        already flat (N, obs_dim) array."""
        flat_given = isinstance(observations, np.ndarray) and observations.ndim == 2
        if flat_given and observations.shape[1] == self.flatten.dim:
            flat = observations.astype(np.float32, copy=False)
        else:
            flat = self.flatten.batch(observations)
        return networks.scale_action(self._act_batch(flat), self.scale, self.offset)


def episode_success(env) -> bool | None:
    """`env.task.success(env.physics)` (call it on an episode's last timestep) where the task has a `success`
    (flexsuite's tasks), else None (dm_control's, any other dm_env): `flexsuite.rollout.success`."""
    return rollout.success(env)


def evaluate(env, policy, episodes: int, progress: bool | None = False) -> dict:
    """Noise-free episodes of `policy` (`agents.evaluation.run_episodes`): mean/std return, success rate (None
    where the task has no `success`) and the mean of each of the task's result measures (``outcomes``, e.g. the
    thrower's ``puck_displacement`` in metres; {} where the task declares none).

    env: one `dm_env.Environment`, run as a vector of one (its episodes back to back from its current random
    stream, as `flexsuite.rollout.run_episode` runs them), or a `flexsuite.vector.VectorEnv` (`episodes`
    episodes in each row, all averaged). policy: a `Policy` or any callable obs -> action. `progress`: a bar
    over the episodes (None: on a terminal only)."""
    if episodes < 1:
        return {"return": float("nan"), "return_std": float("nan"), "success": None, "episodes": episodes,
                "outcomes": {}}
    vector = as_vector(env)
    result = run_episodes(vector, [(slice(0, vector.num_simulations), policy)], episodes, progress=progress)
    returns = result.returns.ravel()
    return {"return": float(np.mean(returns)), "return_std": float(np.std(returns)),
            "success": None if result.successes is None else float(np.mean(result.successes.ravel())),
            "episodes": episodes, "outcomes": {k: float(np.mean(v.ravel())) for k, v in result.outcomes.items()}}


def load_policy(run_dir, which: str = "best", action_spec=None, obs_spec=None) -> Policy:
    """A saved policy as a callable obs -> action. `which`: "best" or "latest"; specs default to the run's env
    (seed 0). ValueError (RunDirError, CheckpointError) naming the problem."""
    run_dir = Path(run_dir)
    cfg = rundir.read_config(run_dir)
    if which not in CHECKPOINTS:
        raise ValueError(f"unknown checkpoint {which!r}; valid: {', '.join(CHECKPOINTS)}")
    arrays, meta = checkpoint.read(run_dir, which)
    if action_spec is None or obs_spec is None:
        env = envs.make_env(cfg, 0)
        action_spec, obs_spec = env.action_spec(), env.observation_spec()
    obs_dim, act_dim = meta["obs_dim"], meta["act_dim"]
    hp = ddpg.DDPGHyperparams.from_config(cfg)
    if which == "best":
        actor = checkpoint.arrays_to_tree(arrays["actor"], ddpg.init_actor(jax.random.PRNGKey(0), obs_dim, act_dim,
                                                                           hp), "actor")
    else:
        full = ddpg.init(jax.random.PRNGKey(0), obs_dim, act_dim, hp)
        actor = checkpoint.arrays_to_tree(arrays["agent"], full, "state").actor
    if envs.ObsFlattener(obs_spec).dim != obs_dim:
        raise ValueError(f"the policy in {run_dir} takes {obs_dim} observation values, the environment gives "
                         f"{envs.ObsFlattener(obs_spec).dim} (other sensors?)")
    return Policy(actor.params, actor.stats, action_spec, obs_spec)
