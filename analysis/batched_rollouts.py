"""Random-policy rollouts through one `flexsuite.batched.BatchedEnv`: `collect_random_policy_batched`.

    from analysis.batched_rollouts import collect_random_policy_batched
    data = collect_random_policy_batched("flex_reacher", "stay", 4, "both", episodes=1000, seed=0, n_envs=64)

It returns the `analysis.rollouts.Rollouts` of `analysis.rollouts.collect_random_policy` (same keys, shapes,
dtypes and row order), so every estimator takes either.

Seeds and actions: simulation i (0 <= i < n_envs) is seeded with ``seed + i`` (its task's ``random``) and takes
its actions from its own ``flexsuite.rollout.random_policy(spec, np.random.default_rng(seed + i))``, one draw per
step it takes and none at a reset, as ``collect_random_policy(..., seed=seed + i)`` does. Simulation i's
episodes are therefore, bit for bit, those of ``collect_random_policy(domain, task, flex, sensors, k_i,
seed + i)`` (`flexsuite.batched`'s equivalence; tests/test_mi_batched.py).

Episodes: ``episodes`` are dealt out, simulation i running k_i = episodes // n_envs + (i < episodes % n_envs).
With ``max_samples``, no simulation starts an episode once the samples recorded (counted after each batched
step) reach ``max_samples``; the episodes under way are finished (whole episodes only). With n_envs = 1 these
are `collect_random_policy`'s rules.

Order: rows are sorted by simulation, then its episode, then step; the episode labels 0, 1, ... count
simulation 0's episodes first, then simulation 1's, and so on.

Memory: one (capacity, width) float64 array per observation key and position, capacity ``episodes *
EPISODE_STEPS`` (at most ``max_samples - 1 + n_envs * EPISODE_STEPS`` with max_samples), filled in arrival
order; at the end each array in turn is put into order (one copy of one array at a time).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from analysis.rollouts import Rollouts, check_budget, end_effector_key, position_names, progress_bar

DEFAULT_ENVS = 64  # simulations per BatchedEnv when n_envs is not given (fewer for fewer episodes)


def default_envs(episodes: int | None, max_samples: int | None = None, most: int = DEFAULT_ENVS) -> int:
    """``most`` simulations (`DEFAULT_ENVS`), or fewer where fewer episodes are asked for (``episodes``, or the
    200-step episodes ``max_samples`` needs)."""
    from flexsuite.tasks.base import EPISODE_STEPS

    wanted = [most]
    if episodes is not None:
        wanted.append(episodes)
    if max_samples is not None:
        wanted.append(math.ceil(max_samples / EPISODE_STEPS))
    return max(1, min(wanted))


def collect_random_policy_batched(domain: str, task: str, flex: int, sensors: str, episodes: int | None = None,
                                  seed: int = 0, *, max_samples: int | None = None, n_envs: int | None = None,
                                  threads: int = 1, progress: bool = False) -> Rollouts:
    """Rolls out a uniformly random policy in ``n_envs`` simulations at once and records every step.

    Args:
      domain, task, flex, sensors: as for ``flexsuite.suite.load`` (one level for every simulation).
      episodes: episodes in all (None: as many as ``max_samples`` needs).
      seed: simulation i uses ``seed + i`` for its task and its actions (module docstring).
      max_samples: no episode starts once this many samples are recorded (whole episodes only).
      n_envs: simulations (default `default_envs`); at most ``episodes``.
      threads: the batch's threads (`flexsuite.batched.BatchedEnv`; 0: all CPUs).
      progress: show a progress bar on stderr.

    Raises:
      ValueError: neither ``episodes`` nor ``max_samples`` given, either < 1, n_envs < 1 or more than
        ``episodes``, and `BatchedEnv`'s errors (a seed ``seed + n_envs - 1`` out of range, an unknown task).
    """
    from flexsuite.batched import BatchedEnv
    from flexsuite.rollout import random_policy
    from flexsuite.tasks.base import EPISODE_STEPS

    check_budget(episodes, max_samples)
    n = default_envs(episodes, max_samples) if n_envs is None else n_envs
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise ValueError(f"n_envs must be an integer >= 1 (simulations), got {n_envs!r}.")
    if episodes is not None and n > episodes:
        raise ValueError(f"n_envs {n} is more than the {episodes} episodes: every simulation runs at least one; "
                         f"give n_envs <= {episodes}.")
    n = int(n)
    quota = (np.full(n, np.iinfo(np.int64).max) if episodes is None else
             episodes // n + (np.arange(n) < episodes % n))
    capacity = min(episodes * EPISODE_STEPS if episodes is not None else math.inf,
                   max_samples - 1 + n * EPISODE_STEPS if max_samples is not None else math.inf)
    env = BatchedEnv(domain, task, flex, sensors, seeds=seed, n=n, threads=threads)
    bar = progress_bar(int(capacity), f"{domain}/{task} flex={flex} {sensors} x{n}") if progress else None
    try:
        timestep = env.reset()
        pos_keys = position_names(env.diagnostics(), env.units())
        ee_key = end_effector_key(env.end_effector_name)
        widths = {k: math.prod(spec.shape) for k, spec in env.observation_spec().items()}
        obs = {k: np.empty((capacity, w)) for k, w in widths.items()}
        pos = {k: np.empty((capacity, math.prod(v.shape[1:]))) for k, v in env.diagnostics().items()
               if k in pos_keys}
        if ee_key not in pos:  # as collect_random_policy: a diagnostic of that name is the end-effector
            pos[ee_key] = np.empty((capacity, math.prod(env.end_effector().shape[1:])))
        reward = np.empty(capacity)
        simulation, local_episode, step = (np.empty(capacity, dtype=np.int64) for _ in range(3))
        policies = [random_policy(env.action_spec(), np.random.default_rng(seed + i)) for i in range(n)]
        actions = np.zeros((n, *env.action_spec().shape), env.action_spec().dtype)
        done = np.zeros(n, dtype=np.int64)  # episodes completed per simulation
        length = np.zeros(n, dtype=np.int64)  # steps into the current episode
        active = np.ones(n, dtype=bool)
        rows = 0
        while active.any():
            stepping = np.flatnonzero(active & ~timestep.last())  # a LAST row resets now and takes no action
            for i in stepping:
                actions[i] = policies[i]()
            timestep = env.step(actions)
            at = slice(rows, rows + stepping.size)
            for k, v in timestep.observation.items():
                obs[k][at] = v[stepping].reshape(stepping.size, widths[k])
            diagnostics = env.diagnostics()
            for k in pos:
                value = diagnostics[k] if k in diagnostics else env.end_effector()
                pos[k][at] = value[stepping].reshape(stepping.size, pos[k].shape[1])
            reward[at] = timestep.reward[stepping]
            simulation[at], local_episode[at], step[at] = stepping, done[stepping], length[stepping]
            rows += stepping.size
            length[stepping] += 1
            ended = stepping[timestep.last()[stepping]]
            done[ended] += 1
            length[ended] = 0
            active[ended[(done[ended] >= quota[ended]) | (max_samples is not None and rows >= max_samples)]] = False
            if bar is not None:
                bar.update(stepping.size)
        constant = env.constant_channels()
    finally:
        if bar is not None:
            bar.close()
        env.close()
    order = np.lexsort((step[:rows], local_episode[:rows], simulation[:rows]))
    first_label = np.concatenate([[0], np.cumsum(done)[:-1]])  # simulation i's first episode label
    episode = (first_label[simulation[:rows]] + local_episode[:rows])[order]
    meta = dict(domain=domain, task=task, flex=flex, sensors=sensors, seed=seed, episodes=int(done.sum()),
                end_effector=ee_key, collector="batched", n_envs=n)
    return Rollouts({k: obs.pop(k)[order] for k in list(obs)}, {k: pos.pop(k)[order] for k in list(pos)},
                    reward[order], episode, step[:rows][order], meta, constant)
