"""Reference scores for the flexsuite tasks: what doing nothing, acting at random and a simple scripted
controller score, per task and flexibility level, with the task's result measure (metres: the final
tip-to-goal distance, the throw's puck displacement, the ant's forward progress).

    from flexsuite.baselines import reference_scores
    reference_scores("flex_reacher", "stay", level=4, episodes=20, seed=0)
    # {"zero": {"return": ..., "success": ...}, "random": {...}, "pd": {...}}

    flexsuite-baselines --tasks flex_reacher/stay --levels 0 8 --episodes 20
    flexsuite-baselines --write docs/baselines.md      # rewrites the generated table of that file

`BASELINES` is the registry: (domain, task) -> `TaskBaselines` (its policies and per-episode metrics). A task
is added with one entry. Every policy of a task plays the same episodes (the environment is seeded with
`seed`), so the scores compare.

The scripted controllers (all **ours**):

* ``pd`` (reach, stay): ``ctrl = clip(kp * (goal angle - base angle) - kd * base velocity, -1, 1)``, the
  angle error wrapped to [-pi, pi), with the per-level gains of `PD_GAINS` (found by `tune_pd_gains`: the
  best mean `stay` return over a small grid). It reads the base angle, its velocity and the goal's angle
  about the base from the task; it never sees the bend.
* ``trot`` (walk): the open-loop trot of `flexsuite.tasks.ant_gait` (the same gait at every level).
* ``open_loop_throw`` (throw): a bang-bang schedule, ``+1`` for ``m`` steps (a back-swing towards the puck),
  then ``-1`` (the long way round, clockwise) for ``n`` steps, then 0, with ``(m, n)`` the best mean return
  of `THROW_SEARCH` on `SEARCH_EPISODES` episodes of another seed (`best_throw_schedule`).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import sys
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from flexsuite import atomic, rollout
from flexsuite.argtypes import seed
from flexsuite.levels import VALID_LEVELS, parse_levels
from flexsuite.tasks import ant_gait

Policy = Callable[[object], np.ndarray]  # a dm_env.TimeStep -> an action
PolicyFactory = Callable[[object, int, int], Policy]  # (environment, level, seed) -> a policy

# PD gains per level: (kp per radian of angle error, kd per rad/s of base velocity), from `tune_pd_gains`.
# Stiff levels take the stiffest gains of the grid (a near bang-bang move with braking); from level 5 on the
# softest win (a gentle approach excites the bending less).
PD_GAINS: Mapping[int, tuple[float, float]] = {
    0: (16.0, 4.0), 1: (16.0, 4.0), 2: (16.0, 4.0), 3: (16.0, 4.0), 4: (16.0, 4.0),
    5: (1.0, 0.5), 6: (1.0, 0.5), 7: (1.0, 0.5), 8: (1.0, 0.5),
}
PD_GRID = {"kp": (0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0), "kd": (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)}
TUNE_EPISODES = 5
THROW_SEARCH = {"back_swing": (0, 4, 8, 12), "swing": tuple(range(30, 201, 10))}  # control steps
SEARCH_EPISODES = 2
SEARCH_SEED_OFFSET = 1000  # the schedule search plays episodes of seed + this, not the scored ones


def _load(domain: str, task: str, level: int, seed: int):
    from flexsuite import suite

    return suite.load(domain, task, task_kwargs=dict(flex=level, random=seed))


# --- policies ---------------------------------------------------------------------------------------------
def zero_policy(env, level: int, seed: int) -> Policy:
    """Always ctrl = 0."""
    shape = env.action_spec().shape
    return lambda timestep: np.zeros(shape)


def random_policy(env, level: int, seed: int) -> Policy:
    """Uniform in the action spec, from `np.random.default_rng(seed)` (`flexsuite.rollout.random_policy`)."""
    return rollout.random_policy(env.action_spec(), seed)


def wrap_angle(angle: float) -> float:
    """An angle in radians wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def pd_controller(env, kp: float, kd: float) -> Policy:
    """PD on the base angle towards the goal's angle about the base (see the module docstring)."""
    task = env.task

    def act(timestep) -> np.ndarray:
        physics, arm = env.physics, task.arm  # composer may rebuild the physics at a reset
        goal = task.goal_position(physics) - arm.base_position(physics)
        error = wrap_angle(math.atan2(goal[1], goal[0]) - arm.base_angle(physics))
        velocity = float(physics.bind(arm.base_joint).qvel[0])
        return np.array([np.clip(kp * error - kd * velocity, -1.0, 1.0)])

    return act


def pd_policy(env, level: int, seed: int) -> Policy:
    """`pd_controller` with the gains of `PD_GAINS` for `level`."""
    return pd_controller(env, *PD_GAINS[level])


def throw_schedule(back_swing: int, swing: int, steps: int = 200) -> np.ndarray:
    """+1 for `back_swing` control steps, -1 for `swing` steps, then 0; shape (steps, 1)."""
    i = np.arange(steps)
    return np.where(i < back_swing, 1.0, np.where(i < back_swing + swing, -1.0, 0.0))[:, None]


def open_loop(schedule: np.ndarray) -> Policy:
    """Plays `schedule` (steps, action dims) from the first step of each episode; 0 after its end."""
    state = {"step": 0}

    def act(timestep) -> np.ndarray:
        if timestep.first():
            state["step"] = 0
        i = state["step"]
        state["step"] += 1
        return schedule[i] if i < len(schedule) else np.zeros(schedule.shape[1:])

    return act


def best_throw_schedule(level: int, seed: int = 0, episodes: int = SEARCH_EPISODES) -> tuple[int, int]:
    """The (back_swing, swing) of `THROW_SEARCH` with the best mean throw return on `episodes` episodes of
    seed ``seed + SEARCH_SEED_OFFSET``."""
    env = _load("flex_thrower", "throw", level, seed + SEARCH_SEED_OFFSET)
    best, best_return = (0, 0), -math.inf
    for back_swing, swing in itertools.product(THROW_SEARCH["back_swing"], THROW_SEARCH["swing"]):
        env.random_state.seed(seed + SEARCH_SEED_OFFSET)  # the same episodes for every schedule
        returns = [episode[0] for episode in _play(env, open_loop(throw_schedule(back_swing, swing)), episodes,
                                                      _no_metrics)]
        if np.mean(returns) > best_return:
            best, best_return = (back_swing, swing), float(np.mean(returns))
    return best


def open_loop_throw_policy(env, level: int, seed: int) -> Policy:
    """The best bang-bang throw schedule for `level` (`best_throw_schedule`)."""
    return open_loop(throw_schedule(*best_throw_schedule(level, seed)))


# --- scoring ----------------------------------------------------------------------------------------------
def _no_metrics(env) -> dict[str, float]:
    return {}


def episode_metrics(env) -> dict[str, float]:
    """Ask at an episode's LAST timestep: ``success`` (1 or 0, where the task has a notion of success) and the
    task's result measures (`FlexTask.OUTCOMES`, metres: the reacher's final ``tip_to_goal_distance``, the
    thrower's ``puck_displacement``, the ant's ``forward_progress``)."""
    verdict = rollout.success(env)
    return {**({} if verdict is None else {"success": float(verdict)}), **rollout.outcomes(env)}


def _play(env, policy: Policy, episodes: int, metrics: Callable) -> list[tuple[float, dict[str, float]]]:
    """(return, {"length": control steps, **metrics(env) at the LAST timestep}) of each episode."""
    out = []
    for _ in range(episodes):
        result = rollout.run_episode(env, policy)
        out.append((result.episode_return, {"length": float(result.length), **metrics(env)}))
    return out


@dataclasses.dataclass(frozen=True)
class TaskBaselines:
    """One task's reference policies (name -> factory) and its per-episode metrics (environment -> dict)."""

    policies: Mapping[str, PolicyFactory]
    metrics: Callable[[object], dict[str, float]] = episode_metrics


_COMMON = {"zero": zero_policy, "random": random_policy}
BASELINES: dict[tuple[str, str], TaskBaselines] = {
    ("flex_reacher", "reach"): TaskBaselines({**_COMMON, "pd": pd_policy}),
    ("flex_reacher", "stay"): TaskBaselines({**_COMMON, "pd": pd_policy}),
    ("flex_thrower", "throw"): TaskBaselines({**_COMMON, "open_loop_throw": open_loop_throw_policy}),
    ("flex_ant", "walk"): TaskBaselines({  # the ant's own references (`flexsuite.tasks.ant_gait`)
        "zero": lambda env, level, seed: ant_gait.zero_policy(level),
        "random": lambda env, level, seed: ant_gait.random_policy(level, seed),
        "trot": lambda env, level, seed: ant_gait.trot_policy(level),
    }),
}


def _check(domain: str, task: str, level: object, episodes: object) -> TaskBaselines:
    if (domain, task) not in BASELINES:
        valid = [f"{d}/{t}" for d, t in BASELINES]
        raise ValueError(f"no reference scores for {domain}/{task}; valid tasks are {valid}.")
    if isinstance(level, bool) or not isinstance(level, int) or level not in VALID_LEVELS:
        raise ValueError(f"unknown flex level {level!r}; valid levels are the integers 0..8.")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}.")
    return BASELINES[domain, task]


def reference_scores(domain: str, task: str, level: int, episodes: int = 20, seed: int = 0
                     ) -> dict[str, dict[str, float]]:
    """Mean scores of every reference policy of a task at a level over `episodes` seeded episodes.

    Returns: policy name -> {"return": mean episode return, "return_std": its standard deviation, "length":
    mean episode length (control steps), plus the mean of each of `episode_metrics` (``success`` rate where
    the task has one; its result measure in metres: ``tip_to_goal_distance``, ``puck_displacement``,
    ``forward_progress``)}.

    Raises:
      ValueError: an unknown task, level or a non-positive episode count, naming the valid choices.
    """
    baselines = _check(domain, task, level, episodes)
    scores = {}
    for name, factory in baselines.policies.items():
        env = _load(domain, task, level, seed)
        played = _play(env, factory(env, level, seed), episodes, baselines.metrics)
        returns = np.array([total for total, _ in played])
        row = {"return": float(returns.mean()), "return_std": float(returns.std())}
        for key in played[0][1]:
            row[key] = float(np.mean([metrics[key] for _, metrics in played]))
        scores[name] = row
    return scores


def tune_pd_gains(level: int, episodes: int = TUNE_EPISODES, seed: int = 0) -> tuple[float, float]:
    """The (kp, kd) of `PD_GRID` with the best mean `stay` return (seed ``seed + SEARCH_SEED_OFFSET``)."""
    best, best_return = (0.0, 0.0), -math.inf
    env = _load("flex_reacher", "stay", level, seed + SEARCH_SEED_OFFSET)
    for kp, kd in itertools.product(PD_GRID["kp"], PD_GRID["kd"]):
        env.random_state.seed(seed + SEARCH_SEED_OFFSET)  # the same episodes for every pair of gains
        mean = float(np.mean([r for r, _ in _play(env, pd_controller(env, kp, kd), episodes, _no_metrics)]))
        if mean > best_return:
            best, best_return = (kp, kd), mean
    return best


# --- the table and the command line -----------------------------------------------------------------------
GENERATED_START = "<!-- generated by `flexsuite-baselines --write docs/baselines.md`: do not edit below -->"
GENERATED_END = "<!-- end of generated table -->"


def table_rows(domain: str, task: str, level: int, episodes: int, seed: int) -> list[str]:
    """The Markdown rows of one task and level: one per policy."""
    rows = []
    for name, row in reference_scores(domain, task, level, episodes, seed).items():
        success = f"{100 * row['success']:.0f}" if "success" in row else "-"
        measures = [key for key in row if key not in ("return", "return_std", "length", "success")]
        results = ", ".join(f"{key} {row[key]:.3f}" for key in measures)
        rows.append(f"| {domain}/{task} | {level} | {name} | {row['return']:.1f} | {row['return_std']:.1f}"
                    f" | {success} | {results or '-'} |")
    return rows


TABLE_HEADER = ("| task | level | policy | mean return | return std | success (%) | mean result (m) |\n"
                "|---|---|---|---|---|---|---|")


def table_markdown(tasks: Sequence[tuple[str, str]], levels: Sequence[int], episodes: int, seed: int) -> str:
    rows = [TABLE_HEADER]
    for (domain, task), level in itertools.product(tasks, levels):
        rows += table_rows(domain, task, level, episodes, seed)
    return "\n".join(rows)


def generated_block(tasks: Sequence[tuple[str, str]], levels: Sequence[int], episodes: int, seed: int) -> str:
    settings = (f"{episodes} episodes per row, seed {seed} (every policy plays the same episodes);"
                f" `flexsuite-baselines --episodes {episodes} --seed {seed}`.")
    return "\n\n".join([GENERATED_START, settings, table_markdown(tasks, levels, episodes, seed), GENERATED_END])


def _task(text: str) -> tuple[str, str]:
    domain, _, task = text.partition("/")
    if (domain, task) not in BASELINES:
        valid = ", ".join(f"{d}/{t}" for d, t in BASELINES)
        raise argparse.ArgumentTypeError(f"unknown task {text!r}; valid tasks are {valid}")
    return domain, task


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="flexsuite-baselines",
                                     description="Reference scores (zero, random, scripted) per task and level.")
    parser.add_argument("--tasks", nargs="+", type=_task, default=list(BASELINES), metavar="DOMAIN/TASK",
                        help=f"tasks (default all: {', '.join(f'{d}/{t}' for d, t in BASELINES)})")
    parser.add_argument("--levels", nargs="+", default=None, metavar="LEVEL",
                        help="levels 0..8, as a list (0 4 8) or ranges (0-8); default all")
    parser.add_argument("--episodes", type=_positive, default=20, help="episodes per task, level and policy")
    parser.add_argument("--seed", type=seed(), default=0, help="seeds the environments and the random policy")
    parser.add_argument("--write", metavar="FILE",
                        help="rewrite the generated block of this Markdown file (created if missing)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.levels = VALID_LEVELS if args.levels is None else parse_levels(args.levels)
    except ValueError as e:
        parser.error(f"argument --levels: {e}")
    if args.write:
        try:
            with open(args.write, encoding="utf-8") as f:
                document = f.read()
        except FileNotFoundError:
            document = ""
        except OSError as e:
            parser.error(f"cannot read {args.write}: {e.strerror}")
    block = generated_block(args.tasks, args.levels, args.episodes, args.seed)
    if not args.write:
        print(block)
        return 0
    from flexsuite.report import splice

    try:
        atomic.write_text(args.write, splice(document, block, GENERATED_START, GENERATED_END))
    except OSError as e:
        print(f"flexsuite-baselines: error: cannot write {args.write}: {e.strerror}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
