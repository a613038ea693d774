"""Random-policy rollouts for the information analysis (the paper's Fig. 4): `Rollouts` and the dm_env collector.

`collect_random_policy` steps a flexsuite environment through ``dm_env`` with uniformly random actions and
returns every step's observation (by key), reward, positions (from ``task.diagnostics``, and the end-effector
from `end_effector`) and episode label. `analysis.batched_rollouts.collect_random_policy_batched` collects the
same `Rollouts` through one `flexsuite.batched.BatchedEnv` (``flexsuite-mi``'s default), and
`analysis.rollouts_io` saves and loads them (``.npz``).

Constant channels: some observation channels are constant by construction (the planar arm's vertical
acceleration and its gyro about the horizontal axes, declared by the entity and listed by
`flexsuite.sensors.constant_channels`). They carry no information and make a bin width zero, so
`Rollouts.informative_matrix` drops them, and any other column without spread in the data, before binning.

Pairing: sample t holds the observation and reward of the timestep returned by ``env.step`` and the
diagnostics of the physics state that produced that observation; the reset timestep (no reward) is skipped.
"""

from __future__ import annotations

import dataclasses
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
      meta: domain, task, flex, sensors, seed, episodes, end_effector (the key of its positions), collector
        ("dm_env": `collect_random_policy`, "batched": `analysis.batched_rollouts`) and n_envs (simulations).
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


def observation_keys(domain: str, task: str, flex: int, sensors: str) -> list[str]:
    """The observation keys of a sensor set, in spec order (loads the environment, takes no step)."""
    from flexsuite import suite  # dm_control is imported only when data is collected

    env = suite.load(domain, task, task_kwargs=dict(flex=flex, sensors=sensors, random=0))
    try:
        return list(env.observation_spec())
    finally:
        env.close()


def collect_random_policy(
    domain: str,
    task: str,
    flex: int,
    sensors: str,
    episodes: int | None = None,
    seed: int = 0,
    *,
    max_samples: int | None = None,
    progress: bool = False,
) -> Rollouts:
    """Rolls out a uniformly random policy and records every step.

    Args:
      domain, task, flex, sensors: as for ``flexsuite.suite.load``.
      episodes: number of episodes (None: as many as ``max_samples`` needs).
      seed: seeds the task (``random=seed``) and the actions.
      max_samples: stop after the episode during which this many samples were reached (whole episodes only).
      progress: show a progress bar on stderr.

    Raises:
      ValueError: neither ``episodes`` nor ``max_samples`` given, or either < 1.
    """
    from flexsuite import suite
    from flexsuite.rollout import random_policy, run_episode
    from flexsuite.sensors import constant_channels

    check_budget(episodes, max_samples)
    env = suite.load(domain, task, task_kwargs=dict(flex=flex, sensors=sensors, random=seed))
    constant = constant_channels(env)
    spec = env.action_spec()
    obs: dict[str, list[np.ndarray]] = {k: [] for k in env.observation_spec()}
    pos: dict[str, list[np.ndarray]] = {}
    reward, episode, step = [], [], []
    bar = progress_bar(max_samples, f"{domain}/{task} flex={flex} {sensors}") if progress else None
    n = ep = 0
    ee_name = None
    policy = random_policy(spec, np.random.default_rng(seed))
    keys = position_keys(env)

    def record(ts, action) -> None:
        nonlocal ee_name
        if action is None:  # the reset: no step taken yet
            return
        for k, v in ts.observation.items():
            obs[k].append(np.asarray(v, dtype=np.float64).reshape(-1))
        diag = env.task.diagnostics(env.physics)
        row = {k: np.asarray(diag[k], dtype=np.float64).reshape(-1) for k in keys}
        ee_name, ee = end_effector(env)
        row.setdefault(ee_name, ee)
        for k, v in row.items():
            pos.setdefault(k, []).append(v)
        reward.append(float(ts.reward))
        episode.append(ep)
        step.append(len(step) - n)

    try:
        while (episodes is None or ep < episodes) and (max_samples is None or n < max_samples):
            t = run_episode(env, policy, record).length
            n += t
            ep += 1
            if bar is not None:
                bar.update(t)
    finally:
        if bar is not None:
            bar.close()
        env.close()
    meta = dict(domain=domain, task=task, flex=flex, sensors=sensors, seed=seed, episodes=ep,
                end_effector=ee_name, collector="dm_env", n_envs=1)
    return Rollouts({k: np.stack(v) for k, v in obs.items()}, {k: np.stack(v) for k, v in pos.items()},
                    np.asarray(reward), np.asarray(episode, dtype=np.int64), np.asarray(step, dtype=np.int64),
                    meta, constant)
