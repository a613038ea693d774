"""The one evaluation loop: noise-free episodes of policies on a vector environment (`flexsuite.vector`).

    from agents.evaluation import run_episodes
    episodes = run_episodes(vector, [(slice(0, n), policy)], episodes=10)
    episodes.returns, episodes.lengths, episodes.successes, episodes.outcomes   # (N, 10) each

`run_episodes` runs ``episodes`` episodes in every row of a `flexsuite.vector.VectorEnv` from its ``reset()``,
each block of rows acted on by its policy: a `agents.policy.Policy` acts on the whole block in one NumPy pass
(``act_batch``, row for row bit-identical to one observation at a time), any other callable obs -> action row by
row. Row i's k-th episode is that row's k-th episode after the reset: for a `flexsuite.vector.SyncVectorEnv` of one
environment the back-to-back episodes `flexsuite.rollout.run_episode` would run on it, for a
`flexsuite.batched.BatchedEnv` row i's seed stream's. A row that has played its episodes is stepped on (its
simulation auto-resets) until every row has, and those steps are ignored; a vector of one stops at its last
LAST timestep, so the environment is left where a loop of `run_episode` leaves it.

Both evaluations are this loop: `agents.policy.evaluate` (one environment, a vector of one) and
`agents.batched_eval.evaluate_batched` (policies x levels x episodes in one `BatchedEnv`, one episode per row).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from flexsuite.vector import VectorEnv

Act = Callable[[object], np.ndarray]


@dataclasses.dataclass(frozen=True)
class Episodes:
    """Every row's episodes, (N, E) each: ``returns`` float64 undiscounted returns, ``lengths`` control steps,
    ``successes`` bool (None where the task has no notion of success), ``outcomes`` the task's result measures
    (`FlexTask.OUTCOMES`, its units) at each episode's LAST timestep."""

    returns: np.ndarray
    lengths: np.ndarray
    successes: np.ndarray | None
    outcomes: dict[str, np.ndarray]


def batch_policy(policy) -> Act:
    """The act-on-a-block function of a policy: a `Policy`'s ``act_batch``; for any other callable obs ->
    action, one call per row (the observation of row i as the dict or array one environment gives)."""
    act_batch = getattr(policy, "act_batch", None)
    if act_batch is not None:
        return act_batch

    def act_rows(observations) -> np.ndarray:
        if isinstance(observations, dict):
            n = len(next(iter(observations.values())))
            rows = [{key: value[i] for key, value in observations.items()} for i in range(n)]
        else:
            rows = list(observations)
        return np.stack([np.asarray(policy(row)) for row in rows])

    return act_rows


def run_episodes(env: VectorEnv, blocks: Sequence[tuple[slice, object]], episodes: int = 1,
                 progress: bool | None = False) -> Episodes:
    """`episodes` episodes in every row of `env` from ``env.reset()``, block ``rows`` acted on by its policy
    (module docstring). `progress`: a bar over the episodes (None: on a terminal only).

    Raises:
      ValueError: if `episodes` < 1.
    """
    from tqdm import tqdm

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    n = env.num_simulations
    acts = [(rows, batch_policy(policy)) for rows, policy in blocks]
    returns, lengths = np.zeros((n, episodes)), np.zeros((n, episodes), dtype=np.int64)
    finished = np.zeros(n, dtype=np.int64)  # episodes each row has completed
    successes: np.ndarray | None = None
    outcomes: dict[str, np.ndarray] = {}
    actions: np.ndarray | None = None
    bar = tqdm(total=n * episodes, unit="episode", dynamic_ncols=True,
               disable=None if progress is None else not progress)
    try:
        timestep = env.reset()
        while (finished < episodes).any():
            for rows, act in acts:
                observation = (timestep.observation[rows] if not isinstance(timestep.observation, dict)
                               else {k: v[rows] for k, v in timestep.observation.items()})
                chosen = act(observation)
                if actions is None:  # the policies' own dtype, as one environment would be given it
                    actions = np.zeros((n, *np.shape(chosen)[1:]), np.asarray(chosen).dtype)
                actions[rows] = chosen
            timestep = env.step(actions)
            stepped = (finished < episodes) & ~timestep.first()  # a FIRST row was reset, not stepped
            rows_now, episode_now = np.flatnonzero(stepped), finished[stepped]
            returns[rows_now, episode_now] += timestep.reward[stepped]
            lengths[rows_now, episode_now] += 1
            ended = stepped & timestep.last()
            if ended.any():
                where = (np.flatnonzero(ended), finished[ended])
                verdict = env.success()
                if verdict is not None:
                    successes = np.zeros((n, episodes), dtype=bool) if successes is None else successes
                    successes[where] = verdict[ended]
                for name, value in env.outcomes().items():
                    value = np.asarray(value)
                    outcomes.setdefault(name, np.zeros((n, episodes), dtype=value.dtype))[where] = value[ended]
                finished[ended] += 1
                bar.update(int(ended.sum()))
    finally:
        bar.close()
    return Episodes(returns, lengths, successes, outcomes)
