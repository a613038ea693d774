"""Reference scores for the flexsuite tasks: what doing nothing, acting at random and a simple scripted
controller score, per task and flexibility level, with the task's result measure (metres: the final
tip-to-goal distance, the throw's puck displacement, the ant's forward progress).

    from flexsuite.measure.baselines import reference_scores
    reference_scores("flex_reacher", "stay", level=4, episodes=20, seed=0)
    # {"zero": {"return": ..., "success": ...}, "random": {...}, "pd": {...}}

    flexsuite-baselines --tasks flex_reacher/stay --flex 0,8 --episodes 20
    flexsuite-baselines --write docs/baselines.md      # rewrites the generated table of that file
    flexsuite-baselines --tasks flex_ant/walk --episodes 100 --write docs/baselines.md   # the ant's rows only

`BASELINES` holds the built-in tasks' references: (domain, task) -> `TaskBaselines` (its policies and
per-episode metrics); a domain added with ``flexsuite.suite.register(..., references={task: TaskBaselines(...)})``
brings its own (`registry` has both). Every policy of a task plays the same episodes (the environment is seeded with
`seed`), so the scores compare.

The scripted controllers (all **ours**), per tasks version (`flexsuite.versions`; the environment's
``env.task.version`` picks the tables):

* ``pd`` (reach, stay): ``ctrl = clip(kp * (goal angle - base angle) - kd * base velocity, -1, 1)``, the
  angle error wrapped to [-pi, pi), with the per-level gains of `PD_GAINS` (found by `tune_pd_gains`: the
  best mean `stay` return over a small grid at that level): the controller that knows the level. It reads
  the base angle, its velocity and the goal's angle about the base from the task; it never sees the bend.
* ``pd_rigid`` (reach, stay; version 2): the same PD with level 0's gains at every level: tuned once on the
  rigid arm, it ignores the flexibility.
* ``trot`` (walk): the open-loop trot of `flexsuite.tasks.ant_gait` (the same gait at every level).
* ``open_loop_throw`` (throw): a bang-bang schedule, ``+1`` for ``m`` steps (a back-swing towards the puck),
  then ``-1`` (the long way round, clockwise) for ``n`` steps, then 0, with ``(m, n)`` the best mean return
  of `THROW_SEARCH` on `SEARCH_EPISODES` episodes of another seed (`best_throw_schedule`).
* ``aimed_throw`` (throw; version 2): the best scripted throw, with feedback. ``+swing`` (a back-swing
  counter-clockwise towards the puck at a share of full torque) while the angle left to ``margin`` radians
  short of the puck (counter-clockwise) exceeds the stopping distance ``v^2 / (2 a) + v dt`` (``v`` the base
  velocity, ``a`` the rigid arm's acceleration at full torque, ``dt`` one control step), then ``-1``
  (braking, then the run-up the long way round) until ``follow`` control steps after the puck first moves,
  then 0; ``(margin, follow, swing)`` per level from `AIMED_THROWS` (found by `best_aimed_throw` over
  `AIMED_SEARCH`). It reads the base angle and velocity and the puck's position.
* ``aimed_throw_level0`` (throw; version 2): the aimed throw with level 0's parameters at every level.
* ``push_plus``, ``push_minus`` (throw; version 2): the constant actions +1 and -1 for the whole episode.
* ``single_switch`` (throw; version 2): ``s`` (+1 or -1) for ``m`` steps, then ``-s`` to the end, with the
  best ``(m, s)`` of `SWITCH_SEARCH` per level (`best_single_switch`, `SINGLE_SWITCHES`).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import sys
from collections.abc import Callable, Mapping, Sequence

import mujoco
import numpy as np

from flexsuite import atomic, rollout
from flexsuite.argtypes import add_flex, seed
from flexsuite.levels import VALID_LEVELS
from flexsuite.measure import doc_tables
from flexsuite.tasks import ant_gait
from flexsuite.versions import TASKS_VERSION, VERSIONS, check_version

Policy = Callable[[object], np.ndarray]  # a dm_env.TimeStep -> an action
PolicyFactory = Callable[[object, int, int], Policy]  # (environment, level, seed) -> a policy

# PD gains per tasks version and level: (kp per radian of angle error, kd per rad/s of base velocity), from
# `tune_pd_gains` (`flexsuite-baselines --tune`). Version 1: stiff levels take the stiffest gains of the grid
# (a near bang-bang move with braking); from level 5 on the softest win (a gentle approach excites the
# bending less).
PD_GAINS: Mapping[int, Mapping[int, tuple[float, float]]] = {
    1: {0: (16.0, 4.0), 1: (16.0, 4.0), 2: (16.0, 4.0), 3: (16.0, 4.0), 4: (16.0, 4.0),
        5: (1.0, 0.5), 6: (1.0, 0.5), 7: (1.0, 0.5), 8: (1.0, 0.5)},
    2: {0: (2.0, 0.5), 1: (8.0, 2.0), 2: (1.0, 0.5), 3: (1.0, 0.5), 4: (1.0, 0.5),
        5: (1.0, 0.5), 6: (1.0, 0.5), 7: (1.0, 0.5), 8: (1.0, 0.5)},
}
PD_GRID = {"kp": (0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0), "kd": (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)}
TUNE_EPISODES = {1: 5, 2: 20}  # per tasks version
THROW_SEARCH = {"back_swing": (0, 4, 8, 12), "swing": tuple(range(30, 201, 10))}  # control steps
SEARCH_EPISODES = 2
SEARCH_SEED_OFFSET = 1000  # the schedule search plays episodes of seed + this, not the scored ones
# The aimed throw's search (version 2): margin (radians short of the puck where the back-swing stops), follow
# (control steps of full torque after the puck first moves: 6, 0.12 s; holding on to the episode's end never won
# at any level in a first search) and swing (the back-swing's share of full torque).
AIMED_SEARCH = {"margin": (0.1, 0.3, 0.5, 0.7, 0.9, 1.2, 1.5, 1.8, 2.1), "follow": (6,),
                "swing": (1.0, 0.5, 0.25, 0.125)}
SWITCH_SEARCH = {"steps": tuple(range(2, 41, 2)), "first": (1.0, -1.0)}
THROW_SEARCH_EPISODES = 6  # the aimed throw and the single switch (the puck's angle is drawn per episode)
# Per level (version 2), found by `best_aimed_throw` and `best_single_switch` (`flexsuite-baselines --tune`).
AIMED_THROWS: Mapping[int, Mapping[int, tuple[float, int, float]]] = {
    2: {0: (0.3, 6, 0.125), 1: (0.3, 6, 0.125), 2: (0.3, 6, 0.125), 3: (2.1, 6, 0.125), 4: (1.8, 6, 0.125),
        5: (1.5, 6, 0.125), 6: (1.5, 6, 0.125), 7: (1.5, 6, 0.125), 8: (1.5, 6, 0.125)},
}
SINGLE_SWITCHES: Mapping[int, Mapping[int, tuple[int, float]]] = {
    2: {0: (22, 1.0), 1: (20, 1.0), 2: (16, 1.0), 3: (18, -1.0), 4: (22, -1.0), 5: (10, -1.0), 6: (4, 1.0),
        7: (8, -1.0), 8: (2, 1.0)},
}
MOVED = 0.002  # metres: the puck has been struck once it moved this far


def _load(domain: str, task: str, level: int, seed: int, version: int = TASKS_VERSION):
    from flexsuite import suite

    return suite.load(domain, task, task_kwargs=dict(flex=level, random=seed, version=version))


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


def tables_version(env) -> int:
    """The tasks version whose tables (`PD_GAINS`, `AIMED_THROWS`, `SINGLE_SWITCHES`) an environment's
    references use: its own, or for a candidate design (`flexsuite.versions.registered`) the default's."""
    version = env.task.version
    return version if version in PD_GAINS else TASKS_VERSION


def pd_policy(env, level: int, seed: int) -> Policy:
    """`pd_controller` with the gains of `PD_GAINS` for the environment's tasks version and `level`."""
    return pd_controller(env, *PD_GAINS[tables_version(env)][level])


def pd_rigid_policy(env, level: int, seed: int) -> Policy:
    """`pd_controller` with level 0's gains (tuned on the rigid arm) at every level."""
    return pd_controller(env, *PD_GAINS[tables_version(env)][0])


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


def _best(level: int, seed: int, episodes: int, version: int, candidates, policy_of, domain: str = "flex_thrower",
          task: str = "throw"):
    """The candidate whose policy (``policy_of(env, candidate)``) has the best mean return on `episodes`
    episodes of seed ``seed + SEARCH_SEED_OFFSET`` (the same episodes for every candidate; ties: the first)."""
    env = _load(domain, task, level, seed + SEARCH_SEED_OFFSET, version)
    best, best_return = None, -math.inf
    for candidate in candidates:
        env.random_state.seed(seed + SEARCH_SEED_OFFSET)
        mean = float(np.mean([r for r, _ in _play(env, policy_of(env, candidate), episodes, _no_metrics)]))
        if mean > best_return:
            best, best_return = candidate, mean
    return best


def best_throw_schedule(level: int, seed: int = 0, episodes: int = SEARCH_EPISODES,
                        version: int = TASKS_VERSION) -> tuple[int, int]:
    """The (back_swing, swing) of `THROW_SEARCH` with the best mean throw return on `episodes` episodes of
    seed ``seed + SEARCH_SEED_OFFSET``."""
    return _best(level, seed, episodes, version, itertools.product(THROW_SEARCH["back_swing"], THROW_SEARCH["swing"]),
                 lambda env, c: open_loop(throw_schedule(*c)))


def open_loop_throw_policy(env, level: int, seed: int) -> Policy:
    """The best bang-bang throw schedule for `level` (`best_throw_schedule`)."""
    return open_loop(throw_schedule(*best_throw_schedule(level, seed, version=env.task.version)))


def constant_policy(value: float) -> PolicyFactory:
    """A factory of the policy that holds the action at `value` for the whole episode."""
    def factory(env, level: int, seed: int) -> Policy:
        action = np.full(env.action_spec().shape, value)
        return lambda timestep: action
    return factory


def single_switch(first: float, steps: int) -> np.ndarray:
    """`first` for `steps` control steps, then ``-first`` to the episode's end; shape (200, 1)."""
    return np.where(np.arange(200) < steps, first, -first)[:, None]


def best_single_switch(level: int, seed: int = 0, episodes: int = THROW_SEARCH_EPISODES,
                       version: int = TASKS_VERSION) -> tuple[int, float]:
    """The (steps, first) of `SWITCH_SEARCH` with the best mean throw return (`single_switch`)."""
    return _best(level, seed, episodes, version, itertools.product(SWITCH_SEARCH["steps"], SWITCH_SEARCH["first"]),
                 lambda env, c: open_loop(single_switch(c[1], c[0])))


def single_switch_policy(env, level: int, seed: int) -> Policy:
    """The level's best single switch (`SINGLE_SWITCHES`)."""
    steps, first = SINGLE_SWITCHES[tables_version(env)][level]
    return open_loop(single_switch(first, steps))


def rigid_acceleration(env) -> float:
    """The arm's angular acceleration (rad/s^2) at full torque, turning as one rigid body: the motor's gear
    over the arm's inertia about the base (the arm's block of the joint-space inertia matrix, summed)."""
    physics, arm = env.physics, env.task.arm
    model, data = physics.model.ptr, physics.data.ptr
    dofs = [int(physics.bind(arm.base_joint).dofadr)]
    if arm.pseudo_joint is not None:
        dofs.append(int(physics.bind(arm.pseudo_joint).dofadr))
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    return float(arm.design.motor_gear / inertia[np.ix_(dofs, dofs)].sum())


def aimed_throw(env, margin: float, follow: int, swing: float = 1.0) -> Policy:
    """The aimed throw (the module docstring) with `margin` radians, `follow` control steps and a back-swing
    at `swing` (0 < swing <= 1) of full torque."""
    task = env.task
    state = {"phase": 0, "since_hit": None, "acceleration": None}
    dt = env.control_timestep()

    def act(timestep) -> np.ndarray:
        physics, arm = env.physics, task.arm
        if timestep.first():
            state.update(phase=0, since_hit=None, acceleration=rigid_acceleration(env))
        if state["since_hit"] is None and task.puck_displacement(physics) > MOVED:
            state["since_hit"] = 0
        if state["since_hit"] is not None:
            state["since_hit"] += 1
            return np.array([-1.0 if state["since_hit"] <= follow else 0.0])
        if state["phase"] == 0:
            puck = task.puck_start(physics) - arm.base_position(physics)
            angle, velocity = arm.base_angle(physics), float(physics.bind(arm.base_joint).qvel[0])
            left = (math.atan2(puck[1], puck[0]) - angle) % (2 * math.pi) - margin  # counter-clockwise
            speed = max(velocity, 0.0)
            if left > speed**2 / (2 * state["acceleration"]) + speed * dt:
                return np.array([swing])
            state["phase"] = 1
        return np.array([-1.0])

    return act


def best_aimed_throw(level: int, seed: int = 0, episodes: int = THROW_SEARCH_EPISODES,
                     version: int = TASKS_VERSION) -> tuple[float, int, float]:
    """The (margin, follow, swing) of `AIMED_SEARCH` with the best mean throw return (`aimed_throw`)."""
    return _best(level, seed, episodes, version,
                 itertools.product(AIMED_SEARCH["margin"], AIMED_SEARCH["follow"], AIMED_SEARCH["swing"]),
                 lambda env, c: aimed_throw(env, *c))


def aimed_throw_policy(env, level: int, seed: int) -> Policy:
    """The level's aimed throw (`AIMED_THROWS`)."""
    return aimed_throw(env, *AIMED_THROWS[tables_version(env)][level])


def aimed_throw_level0_policy(env, level: int, seed: int) -> Policy:
    """Level 0's aimed throw at any level."""
    return aimed_throw(env, *AIMED_THROWS[tables_version(env)][0])


# --- scoring ----------------------------------------------------------------------------------------------
def _no_metrics(env) -> dict[str, float]:
    return {}


def episode_metrics(env) -> dict[str, float]:
    """Ask at an episode's LAST timestep: ``success`` (1 or 0, where the task has a notion of success) and the
    task's result measures (`FlexTask.OUTCOMES`, metres: the reacher's final ``tip_to_goal_distance``, the
    thrower's ``puck_displacement``, the ant's ``forward_progress``)."""
    verdict = rollout.success(env)
    return {**({} if verdict is None else {"success": float(verdict)}), **rollout.outcomes(env)}


def _play(env, policy: Policy, episodes: int, metrics: Callable, seed: int | None = None
          ) -> list[tuple[float, dict[str, float]]]:
    """(return, {"length": control steps, **metrics(env) at the LAST timestep}) of each episode: back to back
    on `env`'s own stream, or (`seed` given) episode k from seed ``seed + k``."""
    out = []
    for k in range(episodes):
        if seed is not None:
            env.random_state.seed(seed + k)  # the stream of suite.load(random=seed + k), from its first episode
        result = rollout.run_episode(env, policy)
        out.append((result.episode_return, {"length": float(result.length), **metrics(env)}))
    return out


@dataclasses.dataclass(frozen=True)
class TaskBaselines:
    """One task's reference policies (name -> factory), its per-episode metrics (environment -> dict) and the
    tasks version each policy was added in (`since`: name -> version; absent: every version)."""

    policies: Mapping[str, PolicyFactory]
    metrics: Callable[[object], dict[str, float]] = episode_metrics
    since: Mapping[str, int] = dataclasses.field(default_factory=dict)

    def for_version(self, version: int) -> dict[str, PolicyFactory]:
        """The policies of a tasks version, in order (the first scripted one is the task's own reference)."""
        return {name: f for name, f in self.policies.items() if self.since.get(name, VERSIONS[0]) <= version}


_COMMON = {"zero": zero_policy, "random": random_policy}
_ARM = {**_COMMON, "pd": pd_policy, "pd_rigid": pd_rigid_policy}
BASELINES: dict[tuple[str, str], TaskBaselines] = {
    ("flex_reacher", "reach"): TaskBaselines(_ARM, since={"pd_rigid": 2}),
    ("flex_reacher", "stay"): TaskBaselines(_ARM, since={"pd_rigid": 2}),
    ("flex_thrower", "throw"): TaskBaselines(
        {**_COMMON, "aimed_throw": aimed_throw_policy, "aimed_throw_level0": aimed_throw_level0_policy,
         "single_switch": single_switch_policy, "push_minus": constant_policy(-1.0),
         "push_plus": constant_policy(1.0), "open_loop_throw": open_loop_throw_policy},
        since={name: 2 for name in ("aimed_throw", "aimed_throw_level0", "single_switch", "push_minus",
                                    "push_plus")}),
    ("flex_ant", "walk"): TaskBaselines({  # the ant's own references (`flexsuite.tasks.ant_gait`)
        "zero": lambda env, level, seed: ant_gait.zero_policy(level),
        "random": lambda env, level, seed: ant_gait.random_policy(level, seed),
        "trot": lambda env, level, seed: ant_gait.trot_policy(level),
    }),
}


def registry() -> dict[tuple[str, str], TaskBaselines]:
    """Every task's references: the built-in tasks' (`BASELINES`) and those of the domains added with
    `flexsuite.suite.register` (its ``references``)."""
    from flexsuite import suite

    return {**BASELINES, **suite.registered_references()}


def _check(domain: str, task: str, level: object, episodes: object, version: object = TASKS_VERSION
           ) -> TaskBaselines:
    known = registry()
    if (domain, task) not in known:
        valid = [f"{d}/{t}" for d, t in known]
        raise ValueError(f"no reference scores for {domain}/{task}; valid tasks are {valid}.")
    if isinstance(level, bool) or not isinstance(level, int) or level not in VALID_LEVELS:
        raise ValueError(f"unknown flex level {level!r}; valid levels are the integers 0..8.")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}.")
    check_version(version)
    return known[domain, task]


def reference_scores(domain: str, task: str, level: int, episodes: int = 20, seed: int = 0,
                     version: int = TASKS_VERSION) -> dict[str, dict[str, float]]:
    """Mean scores of every reference policy of a task at a level of a tasks version over `episodes` seeded
    episodes.

    Returns: policy name -> {"return": mean episode return, "return_std": its standard deviation,
    "return_se": the mean's standard error (std / sqrt(episodes)), "length":
    mean episode length (control steps), plus the mean of each of `episode_metrics` (``success`` rate where
    the task has one; its result measure in metres: ``tip_to_goal_distance``, ``puck_displacement``,
    ``forward_progress``)}.

    Raises:
      ValueError: an unknown task, level or a non-positive episode count, naming the valid choices.
    """
    return {name: {"return": float(returns.mean()), "return_std": float(returns.std()),
                   "return_se": float(returns.std() / math.sqrt(episodes)), **means}
            for name, (returns, means) in _played(domain, task, level, episodes, seed, version, False).items()}


def _played(domain: str, task: str, level: int, episodes: int, seed: int, version: int, paired: bool
            ) -> dict[str, tuple[np.ndarray, dict[str, float]]]:
    """Every reference policy of the task played on `episodes` episodes (`_play`: back to back from `seed`, or
    `paired`, episode k from seed + k): name -> (the returns, shape (episodes,); the mean of each metric)."""
    baselines = _check(domain, task, level, episodes, version)
    out = {}
    for name, factory in baselines.for_version(version).items():
        env = _load(domain, task, level, seed, version)
        played = _play(env, factory(env, level, seed), episodes, baselines.metrics, seed=seed if paired else None)
        means = {key: float(np.mean([metrics[key] for _, metrics in played])) for key in played[0][1]}
        out[name] = (np.array([total for total, _ in played]), means)
    return out


def paired_reference_scores(domain: str, task: str, level: int, episodes: int = 20, seed: int = 0,
                            version: int = TASKS_VERSION) -> dict[str, dict]:
    """Every reference policy of a task at a level of a tasks version on episodes seeded one by one: episode k
    runs from seed ``seed + k``, the first episode of ``suite.load(..., random=seed + k)``, as
    `agents.batched_eval.evaluate_batched` seeds a learned policy's episode k, so that references and learned
    policies scored with the same `seed` play the same episodes (paired; the sensors and task inputs of a
    learned policy's environment change what it observes, not the episodes).

    Returns: policy name -> `reference_scores`' fields, with "return_std" the standard deviation with ddof 1
    and "return_se" that over sqrt(episodes) (None for one episode), and "returns": the per-episode returns
    (episodes,), episode k from seed ``seed + k``.

    Raises:
      ValueError: as `reference_scores`.
    """
    scores = {}
    for name, (returns, means) in _played(domain, task, level, episodes, seed, version, True).items():
        std = float(returns.std(ddof=1)) if episodes > 1 else None
        scores[name] = {"return": float(returns.mean()), "return_std": std,
                        "return_se": None if std is None else std / math.sqrt(episodes),
                        "returns": returns.tolist(), **means}
    return scores


def tune_pd_gains(level: int, episodes: int | None = None, seed: int = 0, version: int = TASKS_VERSION
                  ) -> tuple[float, float]:
    """The (kp, kd) of `PD_GRID` with the best mean `stay` return (seed ``seed + SEARCH_SEED_OFFSET``;
    `TUNE_EPISODES` of the version by default)."""
    episodes = TUNE_EPISODES[version] if episodes is None else episodes
    return _best(level, seed, episodes, version, itertools.product(PD_GRID["kp"], PD_GRID["kd"]),
                 lambda env, gains: pd_controller(env, *gains), "flex_reacher", "stay")


# --- the table and the command line -----------------------------------------------------------------------
GENERATED_START = "<!-- generated by `flexsuite-baselines --write docs/baselines.md`: do not edit below -->"
GENERATED_END = "<!-- end of generated table -->"


def table_rows(domain: str, task: str, level: int, episodes: int, seed: int, version: int = TASKS_VERSION
               ) -> list[str]:
    """The Markdown rows of one task and level: one per policy."""
    rows = []
    for name, row in reference_scores(domain, task, level, episodes, seed, version).items():
        success = f"{100 * row['success']:.0f}" if "success" in row else "-"
        measures = [key for key in row if key not in ("return", "return_std", "return_se", "length", "success")]
        results = ", ".join(f"{key} {row[key]:.3f}" for key in measures)
        rows.append(f"| {domain}/{task} | {level} | {name} | {row['return']:.1f} | {row['return_se']:.1f}"
                    f" | {row['return_std']:.1f} | {success} | {results or '-'} |")
    return rows


TABLE_HEADER = ("| task | level | policy | mean return | standard error | return std | success (%)"
                " | mean result (m) |\n|---|---|---|---|---|---|---|---|")


def _settings(version: int, episodes: int, seed: int) -> str:
    return f"Tasks version {version}; {episodes} episodes per row, seed {seed} (every policy plays the same episodes)"


def recorded_rows(document: str, version: int, episodes: int, seed: int) -> list[str]:
    """The table rows of `document`'s generated block if it was made with these settings (`generated_block`'s
    line), else none: rows of other settings are never mixed into a table."""
    if GENERATED_START not in document or GENERATED_END not in document:
        return []
    lines = doc_tables.block(document, GENERATED_START, GENERATED_END).splitlines()
    if not any(line.startswith(_settings(version, episodes, seed) + ";") for line in lines):
        return []
    header = doc_tables.table_cells(TABLE_HEADER.splitlines()[0])
    return [line for line in lines if (cells := doc_tables.table_cells(line)) and cells != header
            and not set("".join(cells)) <= set("-")]


def _row_key(row: str) -> tuple[str, int]:
    cells = doc_tables.table_cells(row)
    return cells[0], int(cells[1])


def merge_rows(kept: Sequence[str], fresh: Sequence[str]) -> list[str]:
    """The `fresh` table rows with those of `kept` whose task and level `fresh` has not (a task no longer known
    is dropped), in the order of `registry`'s tasks, then levels; a task and level's rows keep their order."""
    order = {f"{domain}/{task}": i for i, (domain, task) in enumerate(registry())}
    replaced = {_row_key(row) for row in fresh}
    rows = [row for row in kept if _row_key(row) not in replaced and _row_key(row)[0] in order] + list(fresh)
    return sorted(rows, key=lambda row: (order[_row_key(row)[0]], _row_key(row)[1]))


def generated_block(tasks: Sequence[tuple[str, str]], levels: Sequence[int], episodes: int, seed: int,
                    version: int = TASKS_VERSION, kept: Sequence[str] = ()) -> str:
    """The generated block: the rows of `tasks` at `levels`, merged with the rows `kept` of other tasks or levels
    (`merge_rows`; `recorded_rows` of the same settings), under the line of settings that makes them all."""
    fresh = [row for (domain, task), level in itertools.product(tasks, levels)
             for row in table_rows(domain, task, level, episodes, seed, version)]
    rows = merge_rows(kept, fresh)
    present = list(dict.fromkeys(_row_key(row)[0] for row in rows))
    chosen = "" if present == [f"{d}/{t}" for d, t in BASELINES] else " --tasks " + " ".join(present)
    settings = (f"{_settings(version, episodes, seed)}; `flexsuite-baselines --version {version}{chosen}"
                f" --episodes {episodes} --seed {seed}`.")
    return "\n\n".join([GENERATED_START, settings, "\n".join([TABLE_HEADER, *rows]), GENERATED_END])


def _task(text: str) -> tuple[str, str]:
    domain, _, task = text.partition("/")
    known = registry()
    if (domain, task) not in known:
        valid = ", ".join(f"{d}/{t}" for d, t in known)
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
    parser.add_argument("--tasks", nargs="+", type=_task, default=list(registry()), metavar="DOMAIN/TASK",
                        help=f"tasks (default all: {', '.join(f'{d}/{t}' for d, t in registry())})")
    add_flex(parser, "flexibility levels 0..8, as flexsuite-train takes them (0-8, 0,4,8); default all")
    parser.add_argument("--episodes", type=_positive, default=20, help="episodes per task, level and policy")
    parser.add_argument("--seed", type=seed(), default=0, help="seeds the environments and the random policy")
    parser.add_argument("--version", type=int, choices=VERSIONS, default=TASKS_VERSION,
                        help=f"the tasks version (default {TASKS_VERSION})")
    parser.add_argument("--tune", action="store_true",
                        help="print the tuned tables (PD gains, aimed throws, single switches) of --flex for "
                             "--version instead of scores")
    parser.add_argument("--write", metavar="FILE",
                        help="rewrite the generated block of this Markdown file (created if missing): the rows of "
                             "--tasks at --flex; its other rows stay if made with the same --version, --episodes "
                             "and --seed")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    levels = VALID_LEVELS if args.flex is None else args.flex
    if args.write:
        try:
            with open(args.write, encoding="utf-8") as f:
                document = f.read()
        except FileNotFoundError:
            document = ""
        except OSError as e:
            parser.error(f"cannot read {args.write}: {e.strerror}")
    if args.tune:
        for level in levels:
            print(f"level {level}: pd {tune_pd_gains(level, version=args.version)}"
                  + (f", aimed_throw {best_aimed_throw(level, version=args.version)}, single_switch "
                     f"{best_single_switch(level, version=args.version)}" if args.version >= 2 else ""), flush=True)
        return 0
    if not args.write:
        print(generated_block(args.tasks, levels, args.episodes, args.seed, args.version))
        return 0
    kept = recorded_rows(document, args.version, args.episodes, args.seed)
    if GENERATED_START in document and not kept:
        print(f"flexsuite-baselines: {args.write}'s table was made with other settings than --version "
              f"{args.version} --episodes {args.episodes} --seed {args.seed}: all of it is replaced", file=sys.stderr)
    block = generated_block(args.tasks, levels, args.episodes, args.seed, args.version, kept)
    try:
        atomic.write_text(args.write, doc_tables.splice(document, block, GENERATED_START, GENERATED_END))
    except OSError as e:
        print(f"flexsuite-baselines: error: cannot write {args.write}: {e.strerror}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
