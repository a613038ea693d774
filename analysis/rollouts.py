"""Random-policy rollouts for the information analysis (the paper's Fig. 4): `Rollouts` and its collector.

    from analysis.rollouts import collect_random_policy
    data = collect_random_policy("flex_reacher", "stay", 4, "both", episodes=1000, seed=0, n_envs=64)

`collect_random_policy` steps ``n_envs`` simulations of a flexsuite task (one `flexsuite.batched.BatchedEnv`;
one by default) with uniformly random actions and returns every step's observation (by key), reward,
positions (the task's diagnostics in metres, and the end-effector, ``BatchedEnv.end_effector``, from the task's
own declaration) and episode label; `analysis.rollouts_io` saves and loads them (``.npz``).

Seeds and actions: simulation i (0 <= i < n_envs) is seeded with ``seed + i`` (its task's ``random``) and takes
its actions from its own ``flexsuite.rollout.random_policy(spec, np.random.default_rng(seed + i))``, one draw per
step it takes and none at a reset. Simulation i's episodes are therefore, bit for bit, those of
``suite.load(domain, task, task_kwargs=dict(flex=flex, sensors=sensors, random=seed + i))`` run back to back by
`flexsuite.rollout.run_episode` under that policy (`flexsuite.batched`'s equivalence; tests/test_mi_batched.py),
and with one simulation the rollouts are that environment's.

Episodes: ``episodes`` are dealt out, simulation i running k_i = episodes // n_envs + (i < episodes % n_envs).
With ``max_samples``, no simulation starts an episode once the samples recorded (counted after each batched
step) reach ``max_samples``; the episodes under way are finished (whole episodes only).

Order: rows are sorted by simulation, then its episode, then step; the episode labels 0, 1, ... count
simulation 0's episodes first, then simulation 1's, and so on.

Pairing: sample t holds the observation and reward of the timestep a step returned and the diagnostics of the
physics state that produced that observation; the reset timestep (no reward) is skipped.

Memory: one (capacity, width) float64 array per observation key and position, capacity ``episodes *
EPISODE_STEPS`` (at most ``max_samples - 1 + n_envs * EPISODE_STEPS`` with max_samples), filled in arrival
order; at the end each array in turn is put into order (one copy of one array at a time).

Constant channels: some observation channels are constant by construction (the planar arm's vertical
acceleration and its gyro about the horizontal axes, declared by the entity and listed by
`flexsuite.sensors.constant_channels`). They carry no information and make a bin width zero, so
`Rollouts.informative_matrix` drops them, and any other column without spread in the data, before binning.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import sys
from collections.abc import Sequence

import numpy as np


def default_task(domain: str) -> str:
    """The task a domain's information analysis samples (the domain module's ``MI_TASK``,
    `flexsuite.suite.mi_task`)."""
    from flexsuite import suite  # dm_control is imported only when it is needed

    return suite.mi_task(domain)


def position_keys(env) -> tuple[str, ...]:
    """The diagnostics of ``env``'s task that are positions in metres (their unit, from ``task.units()``, is
    "m" and their name ends in ``_position`` or ``_positions``): what ``--position`` may name."""
    return position_names(env.task.diagnostics(env.physics), env.task.units())


def position_names(diagnostics: Sequence[str], units: dict[str, str]) -> tuple[str, ...]:
    """The names among ``diagnostics`` that are positions in metres (unit "m", name ending in ``_position`` or
    ``_positions``), in their order."""
    return tuple(k for k in diagnostics if units.get(k) == "m" and k.endswith(("_position", "_positions")))


def end_effector_key(label: str) -> str:
    """The positions key of a task's end-effector, from its ``END_EFFECTOR`` label: ``<label>_position``."""
    return f"{label}_position"


def end_effector(env) -> tuple[str, np.ndarray]:
    """The end-effector of ``env``'s current physics state, as the task declares it: (name, position flattened
    to (width,), metres). The name is ``<task.END_EFFECTOR>_position`` ("tip_position", "puck_position",
    "feet_position"): about the thrower the paper's Fig. 4B reports "information about object position", the
    puck.

    Raises:
      ValueError: the task declares no ``end_effector(physics)``.
    """
    task, physics = env.task, env.physics
    if not callable(getattr(task, "end_effector", None)):
        raise ValueError(f"{type(task).__name__} has no end_effector(physics); a flexsuite task declares one "
                         "(see flexsuite.tasks.base.FlexTask).")
    name = end_effector_key(getattr(task, "END_EFFECTOR", "end_effector"))
    return name, np.asarray(task.end_effector(physics), dtype=np.float64).reshape(-1)


# The information analysis' end-effector, where it is not the whole of the task's `end_effector`: for the ant,
# one foot (the first of `flexsuite.entities.ant.LEG_NAMES`, x, y, z in metres). The paper adds its IMUs "at
# each end-effector" and names "the tip of the arm and feet of the robots" as the places that sense the
# flexing, so a foot, not the torso, is the ant's end-effector; one foot (3-D) rather than all four (12-D)
# keeps Y near the 1-2 dimensions the estimators are validated at (docs/mutual_information.md).
MI_END_EFFECTOR = {"flex_ant": "feet_position[0:3]"}


def mi_position(domain: str, declared: str) -> str:
    """The position spec (`parse_position`) the information analysis uses as ``domain``'s end-effector:
    `MI_END_EFFECTOR`'s entry, else the task's declared end-effector key ``declared``."""
    return MI_END_EFFECTOR.get(domain, declared)


def parse_position(spec: str) -> tuple[str, slice]:
    """``"key"`` or ``"key[a:b]"`` (columns a..b-1 of the flattened position) -> (key, column slice).

    Raises:
      ValueError: a malformed spec.
    """
    if "[" not in spec:
        return spec, slice(None)
    key, _, rest = spec.partition("[")
    a, sep, b = rest.rstrip("]").partition(":")
    if not rest.endswith("]") or not sep or not a.isdigit() or not b.isdigit() or int(b) <= int(a) or not key:
        raise ValueError(f"position {spec!r}: give KEY or KEY[a:b] with integers 0 <= a < b (columns a..b-1)")
    return key, slice(int(a), int(b))


@dataclasses.dataclass
class Rollouts:
    """Samples of random-policy rollouts, one row per environment step.

    Attributes:
      observations: observation key -> (N, width) float array, in ``observation_spec()`` order.
      positions: diagnostic key (`position_keys`) -> (N, width) float array (flattened, e.g. feet 4x3 -> 12),
        and the end-effector under the name `end_effector` gives it (``meta["end_effector"]``).
      reward: (N,) rewards.
      episode: (N,) integer episode labels 0, 1, ...
      step: (N,) step index within the episode (0 = first step after reset).
      meta: domain, task, flex, sensors, seed, episodes, end_effector (the key of its positions) and n_envs
        (simulations).
      constant: observation key -> indices of its channels that are constant by construction (declared).
    """

    observations: dict[str, np.ndarray]
    positions: dict[str, np.ndarray]
    reward: np.ndarray
    episode: np.ndarray
    step: np.ndarray
    meta: dict[str, object]
    constant: dict[str, tuple[int, ...]] = dataclasses.field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.reward.shape[0])

    def matrix(self, keys: Sequence[str]) -> np.ndarray:
        """The observation columns of ``keys`` side by side, (N, sum of widths)."""
        return np.concatenate([self.observations[k] for k in keys], axis=1)

    def column_names(self, keys: Sequence[str]) -> list[str]:
        return [f"{k}[{i}]" for k in keys for i in range(self.observations[k].shape[1])]

    def declared_constant_names(self, keys: Sequence[str]) -> list[str]:
        """Column names (as `column_names`) of the channels of ``keys`` declared constant by construction."""
        return [f"{k}[{i}]" for k in keys for i in self.constant.get(k, ())]

    def informative_matrix(self, keys: Sequence[str]) -> tuple[np.ndarray, list[str], list[str]]:
        """`matrix(keys)` without the declared-constant channels and any other column without spread:
        (matrix (N, kept), kept column names, dropped column names)."""
        return drop_constant_columns(self.matrix(keys), self.column_names(keys),
                                     declared=self.declared_constant_names(keys))

    def select_episodes(self, keep: np.ndarray) -> Rollouts:
        """The rollouts restricted to the episodes whose labels are in ``keep``."""
        mask = np.isin(self.episode, keep)
        return Rollouts({k: v[mask] for k, v in self.observations.items()},
                        {k: v[mask] for k, v in self.positions.items()}, self.reward[mask], self.episode[mask],
                        self.step[mask], dict(self.meta), dict(self.constant))


def constant_columns(a: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """True for each column of ``a`` (N, d) whose span is within ``rtol`` of its magnitude (plus 1)."""
    a = np.asarray(a, dtype=np.float64)
    span = a.max(axis=0) - a.min(axis=0)
    return span <= rtol * (1.0 + np.abs(a).max(axis=0))


def drop_constant_columns(a: np.ndarray, names: Sequence[str], declared: Sequence[str] = ()
                          ) -> tuple[np.ndarray, list[str], list[str]]:
    """Drops the columns named in ``declared`` and every column without spread (`constant_columns`):
    (kept matrix, kept names, dropped names)."""
    keep = ~constant_columns(a) & np.array([n not in set(declared) for n in names], dtype=bool)
    return (np.asarray(a)[:, keep], [n for n, k in zip(names, keep, strict=True) if k],
            [n for n, k in zip(names, keep, strict=True) if not k])


def check_budget(episodes: int | None, max_samples: int | None) -> None:
    """Raises ValueError unless at least one of ``episodes`` and ``max_samples`` is given and each given is >= 1."""
    if episodes is None and max_samples is None:
        raise ValueError("give episodes or max_samples.")
    if (episodes is not None and episodes < 1) or (max_samples is not None and max_samples < 1):
        raise ValueError(f"episodes and max_samples must be >= 1; got {episodes!r}, {max_samples!r}.")


def progress_bar(total: int | None, desc: str):
    """A tqdm bar of steps on stderr (``total`` None: open-ended)."""
    from tqdm import tqdm

    return tqdm(total=total, unit="step", file=sys.stderr, desc=desc, leave=False, mininterval=1.0)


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


def observation_keys(domain: str, task: str, flex: int, sensors: str) -> list[str]:
    """The observation keys of a sensor set, in spec order (loads the environment, takes no step)."""
    from flexsuite import suite  # dm_control is imported only when data is collected

    env = suite.load(domain, task, task_kwargs=dict(flex=flex, sensors=sensors, random=0))
    try:
        return list(env.observation_spec())
    finally:
        env.close()


def collect_random_policy(domain: str, task: str, flex: int, sensors: str, episodes: int | None = None, seed: int = 0,
                          *, max_samples: int | None = None, n_envs: int | None = 1, threads: int = 1,
                          progress: bool = False) -> Rollouts:
    """Rolls out a uniformly random policy in ``n_envs`` simulations at once and records every step (the module
    docstring: seeds, episodes, order).

    Args:
      domain, task, flex, sensors: as for ``flexsuite.suite.load`` (one level for every simulation).
      episodes: episodes in all (None: as many as ``max_samples`` needs).
      seed: simulation i uses ``seed + i`` for its task and its actions (module docstring).
      max_samples: no episode starts once this many samples are recorded (whole episodes only).
      n_envs: simulations (default 1: the environment ``suite.load(..., random=seed)``'s episodes back to back;
        None: `default_envs`); at most ``episodes``.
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
        if ee_key not in pos:  # a diagnostic of that name is the end-effector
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
                end_effector=ee_key, n_envs=n)
    return Rollouts({k: obs.pop(k)[order] for k in list(obs)}, {k: pos.pop(k)[order] for k in list(pos)},
                    reward[order], episode, step[:rows][order], meta, constant)
