"""Evaluating saved policies at many flexibility levels at once through `flexsuite.batched.BatchedEnv`.

    from agents.batched_eval import evaluate_batched
    rows = evaluate_batched(["logs/run-a", "logs/run-b"], levels=range(9), episodes=100)   # 2 x 9 rows
    rows[0].level, rows[0].returns, rows[0].summary()   # {"flex", "return", "return_std", "success_rate", ...}

The robustness matrix of the paper's second experiment (a policy trained at one level, evaluated at every
level) is one call: all levels x episodes of a policy are simulations of one batch.

* Seeds: episode k (0-based) at every level runs from seed ``seed + k``: the first episode of
  ``suite.load(domain, task, task_kwargs=dict(flex=L, sensors=..., random=seed + k))``, so every level sees
  the same seeds (paired comparisons across levels) and each episode is reproducible on its own. (The
  one-level `agents.policy.evaluate` runs its episodes back to back on one environment seeded once, so its
  second and later episodes start from other states.)
* Batches: the policies of one task (domain, task, sensors, task inputs) share one BatchedEnv, each policy's
  simulations a contiguous block of rows; a policy acts on its whole block in one NumPy call per control step
  (`Policy.act_batch`, row for row bit-identical to ``Policy.__call__``).
* One episode per simulation (`agents.evaluation.run_episodes`, the loop `agents.policy.evaluate` runs too): a
  simulation's return, length, success and outcomes are taken up to its first LAST timestep; BatchedEnv then
  auto-resets it and steps it on with the others, and those rows are ignored.

Equivalence: each episode's return, length, success and outcomes are bit for bit those of running
``Policy.__call__`` through `flexsuite.rollout.run_episode` on that one-episode environment
(tests/test_batched_eval.py checks the reacher, the thrower and the ant at several levels).
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from agents import envs
from agents import run_dir as rundir
from agents.config import Config
from agents.evaluation import run_episodes
from agents.policy import CHECKPOINTS, Policy, load_policy
from flexsuite.batched import BatchedEnv
from flexsuite.levels import get_level
from flexsuite.seeding import MAX_SEED


@dataclasses.dataclass(frozen=True)
class LevelResult:
    """The episodes of one policy at one level.

    ``source``: the run directory (or "policy i" for the i-th given (Policy, Config) pair); ``level``: the
    flexibility level; ``seed``: episode k ran from seed ``seed + k``; ``returns`` (E,) float64 undiscounted
    returns; ``lengths`` (E,) control steps; ``successes`` (E,) bool, None where the task has no notion of
    success; ``outcomes``: each of the task's result measures (`FlexTask.OUTCOMES`, in its units, e.g. metres)
    at each episode's LAST timestep, (E,) each.
    """

    source: str
    level: int
    seed: int
    returns: np.ndarray
    lengths: np.ndarray
    successes: np.ndarray | None
    outcomes: dict[str, np.ndarray]

    def summary(self) -> dict:
        """JSON-ready: flex, episodes, mean/std return, success rate (None without success), the mean of each
        outcome, and the per-episode returns (episode k from seed ``seed + k``)."""
        return {"flex": self.level, "episodes": len(self.returns), "return": float(np.mean(self.returns)),
                "return_std": float(np.std(self.returns)),
                "success_rate": None if self.successes is None else float(np.mean(self.successes)),
                "outcomes": {k: float(np.mean(v)) for k, v in self.outcomes.items()},
                "returns": self.returns.tolist()}


@dataclasses.dataclass(frozen=True)
class _Subject:
    name: str
    cfg: Config
    run_dir: Path | None
    policy: Policy | None

    def task_key(self) -> tuple:
        options = envs.flexsuite_task_options(self.cfg)
        return self.cfg.domain, self.cfg.task, self.cfg.sensors, tuple(sorted(options.items()))


def _subject(index: int, item) -> _Subject:
    if isinstance(item, (str, Path)):
        cfg = rundir.read_config(item)
        subject = _Subject(str(item), cfg, Path(item), None)
    elif isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], Policy) and isinstance(item[1], Config):
        subject = _Subject(f"policy {index}", item[1], None, item[0])
    else:
        raise ValueError(f"policies_or_run_dirs[{index}] must be a run directory (str or Path) or a (Policy, Config) "
                         f"pair, got {type(item).__name__}")
    if subject.cfg.suite != "flexsuite":
        raise ValueError(f"batched evaluation runs flexsuite tasks only; {subject.name} is a {subject.cfg.suite} "
                         f"run ({subject.cfg.domain}/{subject.cfg.task})")
    return subject


def _check_arguments(levels, episodes, seed, which) -> tuple[int, ...]:
    levels = tuple(get_level(level).level for level in levels)
    if not levels:
        raise ValueError("no levels given; valid levels are the integers 0..8")
    if len(set(levels)) != len(levels):
        raise ValueError(f"levels must not repeat, got {list(levels)}")
    if isinstance(episodes, bool) or not isinstance(episodes, numbers.Integral) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed <= MAX_SEED - episodes + 1:
        raise ValueError(f"seed must be an integer in [0, {MAX_SEED - episodes + 1}] (episode k runs from seed "
                         f"seed + k, at most {MAX_SEED}), got {seed!r}")
    if which not in CHECKPOINTS:
        raise ValueError(f"unknown checkpoint {which!r}; valid: {', '.join(CHECKPOINTS)}")
    return levels


def evaluate_batched(policies_or_run_dirs: Iterable, levels: Iterable[int], episodes: int, seed: int = 0,
                     threads: int = 1, which: str = "best") -> list[LevelResult]:
    """Noise-free episodes of each policy at each level, all of one task in one BatchedEnv (module docstring).

    policies_or_run_dirs: run directories (their `which` checkpoint: "best" or "latest") and/or (Policy, Config)
    pairs (the Config names the task; its flex is not used); flexsuite tasks only. levels: distinct levels
    0..8. episodes: per policy and level; episode k runs from seed ``seed + k``. threads: the batch's threads
    (0: all CPUs); the results do not depend on it.

    Returns one `LevelResult` per (policy, level), policies in the order given, then levels in the order
    given. Raises ValueError (naming the valid choices) for a bad argument, run directory or checkpoint.
    """
    levels = _check_arguments(tuple(levels), episodes, seed, which)
    subjects = [_subject(i, item) for i, item in enumerate(policies_or_run_dirs)]
    if not subjects:
        raise ValueError("no policies given: pass run directories or (Policy, Config) pairs")
    cells: dict[tuple[int, int], LevelResult] = {}
    for key in dict.fromkeys(s.task_key() for s in subjects):
        members = [i for i, s in enumerate(subjects) if s.task_key() == key]
        cells.update(_evaluate_task(subjects, members, levels, episodes, seed, threads, which))
    return [cells[i, level] for i in range(len(subjects)) for level in levels]


def _evaluate_task(subjects, members, levels, episodes, seed, threads, which) -> dict:
    """The cells of the policies `members` (indices into `subjects`, all of one task) in one BatchedEnv."""
    per_policy = len(levels) * episodes
    cfg = subjects[members[0]].cfg
    env = BatchedEnv(cfg.domain, cfg.task, flex=np.tile(np.repeat(levels, episodes), len(members)),
                     sensors=cfg.sensors, seeds=np.tile(seed + np.arange(episodes), len(members) * len(levels)),
                     threads=threads, **envs.flexsuite_task_options(cfg))
    try:
        blocks = []
        for b, i in enumerate(members):
            subject = subjects[i]
            policy = subject.policy or load_policy(subject.run_dir, which, action_spec=env.action_spec(),
                                                   obs_spec=env.observation_spec())
            blocks.append((slice(b * per_policy, (b + 1) * per_policy), policy))
        result = run_episodes(env, blocks, episodes=1)
    finally:
        env.close()
    cells = {}
    for b, i in enumerate(members):
        for c, level in enumerate(levels):
            rows = slice(b * per_policy + c * episodes, b * per_policy + (c + 1) * episodes)
            successes = result.successes
            cells[i, level] = LevelResult(
                source=subjects[i].name, level=level, seed=seed, returns=result.returns[rows, 0],
                lengths=result.lengths[rows, 0], successes=None if successes is None else successes[rows, 0],
                outcomes={k: v[rows, 0] for k, v in result.outcomes.items()})
    return cells
