"""The paper's three experiments and the scales they run at, as data: the one place they are defined.

    from analysis.experiments.definitions import EXPERIMENTS, SCALES
    EXPERIMENTS["exp1"].variants_for(("flex_ant", "walk"))      # (("angles", "tip"),)
    SCALES["laptop"].budgets[("flex_reacher", "stay")].steps    # 200000
    SCALES["laptop"].levels_for("exp3")                         # reach, stay and throw at levels 0 and 8

The paper's Experiments section:

* **exp1, performance vs flexibility**: every task at every level, 20 seeds, joint-angle sensors. A run's
  representative score is its best mean evaluation return over training (the paper's rule: "the maximum
  mean evaluation reward ... across training time"); beside it the best policy's final re-evaluation on
  ``final_eval_episodes`` episodes (`summary.json`'s ``final_eval_return``, ``final_success_rate``).
* **exp2, robustness**: every exp1 policy, the best one and the final one (`best/`, `latest/`), evaluated at
  all 9 levels (`agents.batched_eval.evaluate_batched`): a 9 x 9 matrix per task and seed.
* **exp3, sensor choice**: exp1 with the ``imu`` and ``both`` sensor sets, and (ours) ``imu_orientation``
  (the IMU with its orientation quaternion, what a 9-axis IMU reports: docs/tasks.md); and for the arm tasks
  each sensor set again with ``task_inputs="goal"`` (the base-frame goal / puck, which hides the bend that the default
  tip-to-goal vector gives away: docs/tasks.md). Its table carries exp1's ``angles`` rows beside its own.
  Its information jobs are the paper's Fig. 4: per robot of its tasks and level, the mutual information
  between each sensor set's observations and the end-effector position / the reward under a random policy
  (`flexsuite-mi`'s analysis, sized by the scale's `information`).

Beyond the paper:

* **exp4, training across flexibility**: each arm task trained once per seed on a level drawn every episode
  from ``flex_range`` (1, 8) (`agents.config.Config.flex_range`: the flexible ladder; level 0 has no
  pseudo-joint whose spring could be drawn), then its best and final policies evaluated at all 9 levels with
  exp2's episodes and seeds, so each cell pairs with exp2's fixed-level policies of that task, seed and
  evaluation level (`analysis.experiments.randomised`).

A scale says which tasks, levels and seeds run, each task's training budget and the evaluation sizes.
`analysis.experiments.sweep.build_sweep(experiment, scale)` expands the two into runs and evaluations. A task
of a domain added with `flexsuite.suite.register` runs at the scales its ``budgets`` name (a `TaskScale` per
scale: its levels and budget; `get_scale` adds them), with every variant of an experiment, the arm variants
(``task_inputs="goal"``) where its factory takes ``task_inputs``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from flexsuite.levels import VALID_LEVELS
from flexsuite.sensors import SENSOR_SETS
from flexsuite.versions import TASKS_VERSION

Task = tuple[str, str]  # (domain, task)
Variant = tuple[str, str]  # (sensors, task_inputs)

REACH, STAY, THROW, WALK = ("flex_reacher", "reach"), ("flex_reacher", "stay"), ("flex_thrower", "throw"), \
    ("flex_ant", "walk")
TASKS: tuple[Task, ...] = (REACH, STAY, THROW, WALK)  # the built-in tasks (`registered_tasks` adds the others)
ARM_TASKS: tuple[Task, ...] = (REACH, STAY, THROW)  # the built-in tasks that take task_inputs="goal"
ALL_LEVELS: tuple[int, ...] = VALID_LEVELS
# Episode k of a robustness evaluation runs from seed ROBUSTNESS_SEED + k at every level (paired levels).
# Tasks version 1's reference policies played `reference_episodes` episodes of one environment seeded
# REFERENCE_SEED, as docs/baselines.md's table does; from tasks version 2 each reference's episode k runs from
# seed SCORE_SEED + k, the episodes of the primary score (`Scale.score_episodes`) and of the robustness
# evaluations, so that every policy and reference is scored on the same episodes (paired). These seeds are
# disjoint from every run's training, selection (in-training evaluation) and final streams
# (`agents.member.seeds`: 32-bit values drawn by `np.random.SeedSequence`) and from the references' tuning
# episodes (`flexsuite.measure.baselines.SEARCH_SEED_OFFSET`): tests/test_primary_score.py checks it.
ROBUSTNESS_SEED = 0
REFERENCE_SEED = 0
SCORE_SEED = ROBUSTNESS_SEED
# The information jobs' --seed: level L's simulation i is seeded INFORMATION_SEED + L * envs + i, as
# `flexsuite-mi --seed 0` seeds it, so a job's rows are that command's rows for its robot and level.
INFORMATION_SEED = 0


@dataclasses.dataclass(frozen=True)
class Budget:
    """How one task trains at a scale: `steps` environment steps (heat-up included) with `preset`
    (agents.config.PRESETS), other Config fields in `overrides` (name, value) pairs, and why."""

    steps: int
    preset: str
    reason: str
    overrides: tuple[tuple[str, object], ...] = ()


@dataclasses.dataclass(frozen=True)
class InformationSize:
    """How an information job is sized (`flexsuite-mi`'s arguments of the same names, every other one at its
    default: 50 bins, ASH nreps 3 and 1, KSG k = 3, batched collection): `samples` random-policy steps per
    (robot, level), whole 200-step episodes; `null` / `boot` whole-episode shuffles / episode-block bootstrap
    resamples of each binned (ASH) estimate; KSG on at most `ksg_samples` of them (every m-th step of every
    episode) with `ksg_null` shuffles and `ksg_boot` half-samples; and why."""

    samples: int
    null: int
    boot: int
    ksg_samples: int
    ksg_null: int
    ksg_boot: int
    reason: str
    decoder_steps: int = 3000
    # (domain, levels) pairs: the robots and levels of the information jobs; empty: the robots of the
    # experiment's own tasks at their levels
    cells: tuple[tuple[str, tuple[int, ...]], ...] = ()
    # (domain, ((field, value), ...)) pairs: a robot's own values of the fields above
    per_robot: tuple[tuple[str, tuple[tuple[str, int], ...]], ...] = ()

    def for_robot(self, domain: str) -> InformationSize:
        """This size with `domain`'s own values of `per_robot` (the ant's smaller KSG subsample)."""
        return dataclasses.replace(self, **dict(dict(self.per_robot).get(domain, ())))

    def __post_init__(self):
        # flexsuite-mi's own checks, here so that a bad size is refused when defined, not in a worker
        if self.samples <= 200:
            raise ValueError(f"information samples {self.samples}: need more than one 200-step episode")
        if min(self.null, self.boot, self.ksg_null, self.ksg_boot) < 0 or self.ksg_samples <= 4:
            raise ValueError(f"information size {self}: counts must be >= 0 and ksg_samples > 4 (k = 3)")


@dataclasses.dataclass(frozen=True)
class TaskScale:
    """How a task added with `flexsuite.suite.register` runs at one scale (its ``budgets``): at `levels`, with
    `budget`. The scale's seeds and evaluation sizes are the scale's."""

    levels: tuple[int, ...]
    budget: Budget


def registered_tasks() -> dict[Task, dict[str, TaskScale]]:
    """The tasks of the domains added with `flexsuite.suite.register` that name experiment budgets: task ->
    {scale name: `TaskScale`}.

    Raises:
      ValueError: a budget that is not a `TaskScale`, naming the task and scale.
    """
    from flexsuite import suite

    tasks = suite.registered_budgets()
    for task, scales in tasks.items():
        for name, entry in scales.items():
            if not isinstance(entry, TaskScale):
                raise ValueError(f"the budget of {task[0]}/{task[1]} at scale {name!r} must be an analysis."
                                 f"experiments.definitions.TaskScale (levels and budget), got {entry!r}")
    return tasks


def takes_task_inputs(task: Task) -> bool:
    """Whether a task takes ``task_inputs`` (its factory's signature: `flexsuite.suite.valid_task_kwargs`), so
    an experiment's arm variants (``task_inputs="goal"``) apply to it; a built-in task's as a registered one's,
    so a new built-in task is not left out by a list (`ARM_TASKS` names the built-in ones it is true of)."""
    from flexsuite import suite

    return "task_inputs" in suite.valid_task_kwargs(*task)


@dataclasses.dataclass(frozen=True)
class Scale:
    """What runs: per task its levels (a task absent from `levels` does not run), the seeds, each task's
    budget; how evaluations are sized (episodes). `experiment_levels` narrows the tasks and levels of an
    experiment's own runs at this scale (exp3 at ``laptop``: reach and stay at three levels), `levels` being
    every other experiment's. `about` says what it contains and its expected wall time. `information` sizes
    the information jobs of an experiment that has them (exp3); None: none at this scale."""

    name: str
    levels: Mapping[Task, tuple[int, ...]]
    seeds: tuple[int, ...]
    budgets: Mapping[Task, Budget]
    eval_episodes: int  # per evaluation during training
    eval_every_episodes: int  # training episodes between evaluations
    final_eval_episodes: int  # the best policy's re-evaluation at the end of training
    robustness_episodes: int  # exp2: per policy and level
    reference_episodes: int  # the zero / random / scripted references, per task and level
    about: str
    experiment_levels: Mapping[str, Mapping[Task, tuple[int, ...]]] = dataclasses.field(default_factory=dict)
    information: InformationSize | None = None
    # The tasks version every run and reference of the scale is on (`flexsuite.versions`); the committed laptop
    # results are version 1's (`flexsuite-experiment ... --tasks-version 1` reads them).
    tasks_version: int = TASKS_VERSION
    # The primary score (tasks version 2 on): each run's chosen policy, its best in-training evaluation (the
    # paper's rule), re-evaluated at its level on this many fresh episodes, episode k from seed SCORE_SEED + k,
    # the episodes its references play; 0: no primary score (version 1's results have none).
    score_episodes: int = 0
    # A task's own seeds where they are not `seeds` (the laptop's ant: 3 seeds beside the arm's 8).
    task_seeds: Mapping[Task, tuple[int, ...]] = dataclasses.field(default_factory=dict)
    # A task's budget at a level where it is not `budgets`' (the laptop's ant: longer at the flexible levels).
    level_budgets: Mapping[Task, Mapping[int, Budget]] = dataclasses.field(default_factory=dict)
    # experiment -> task -> the variants its runs of that task train with at this scale, where fewer than the
    # experiment's own (`Experiment.variants_for`); a task absent keeps them all.
    experiment_variants: Mapping[str, Mapping[Task, tuple[Variant, ...]]] = dataclasses.field(default_factory=dict)
    # (field, value) pairs: what tasks version 1's results were measured with, where it differs (its grid and
    # evaluation sizes: `sized`), so that their definitions keep their versions
    version_1: tuple[tuple[str, object], ...] = ()

    def sized(self) -> Scale:
        """This scale as its tasks version runs it: on tasks version 1, the fields of `version_1` and no primary
        score; else itself."""
        if self.tasks_version != 1:
            return self
        return dataclasses.replace(self, **dict(self.version_1), score_episodes=0, version_1=())

    def seeds_for(self, task: Task) -> tuple[int, ...]:
        """The seeds `task` trains with at this scale (`task_seeds`, else `seeds`)."""
        return tuple(self.task_seeds.get(task, self.seeds))

    def budget_for(self, task: Task, level: int | None) -> Budget:
        """`task`'s budget at `level` (`level_budgets`, else `budgets`; None, a run on drawn levels: `budgets`)."""
        return self.level_budgets.get(task, {}).get(level, self.budgets[task])

    def variants_for(self, experiment: Experiment, task: Task) -> tuple[Variant, ...]:
        """The variants `experiment`'s runs of `task` train with at this scale: `experiment_variants`' where it
        names them, else all of the experiment's. ValueError for a variant the experiment does not have."""
        own = experiment.variants_for(task)
        chosen = tuple(self.experiment_variants.get(experiment.name, {}).get(task, own))
        if extra := [v for v in chosen if v not in own]:
            raise ValueError(f"scale {self.name!r} gives {experiment.name} variants it does not have for "
                             f"{task[0]}/{task[1]}: {extra}; its variants: {list(own)}")
        return chosen

    @property
    def tasks(self) -> tuple[Task, ...]:
        return tuple(t for t in self._order() if t in self.levels)

    def _order(self) -> tuple[Task, ...]:
        """The built-in tasks in TASKS' order, then the registered ones this scale has, as registered."""
        return (*TASKS, *(t for t in self.levels if t not in TASKS))

    def levels_for(self, experiment: str) -> Mapping[Task, tuple[int, ...]]:
        """The tasks (in TASKS' order, then the registered ones) and levels of `experiment`'s own runs at this
        scale."""
        levels = self.experiment_levels.get(experiment, self.levels)
        return {t: levels[t] for t in self._order() if t in levels}

    def with_registered(self) -> Scale:
        """This scale with the registered tasks that name it (`registered_tasks`) added, at their levels and
        budgets (in every experiment: an `experiment_levels` entry narrows the built-in tasks only)."""
        own = {task: scales[self.name] for task, scales in registered_tasks().items() if self.name in scales}
        if not own:
            return self
        narrowed = {name: {**levels, **{t: entry.levels for t, entry in own.items()}}
                    for name, levels in self.experiment_levels.items()}
        return dataclasses.replace(self, levels={**self.levels, **{t: e.levels for t, e in own.items()}},
                                   budgets={**self.budgets, **{t: e.budget for t, e in own.items()}},
                                   experiment_levels=narrowed)


@dataclasses.dataclass(frozen=True)
class Experiment:
    """`variants`: the (sensors, task_inputs) pairs every task trains with; `arm_variants`: more pairs for
    the arm tasks only. `robustness`: evaluate the runs at every level (exp2). `requires`: experiments whose
    runs this one reads (exp2 evaluates exp1's policies; exp3's table sets exp1's rows beside its own).
    `flex_range`: (a, b): the experiment's own runs train on a level drawn every episode from [a, b]
    (`agents.config.Config.flex_range`), one run per task, variant and seed; None: one per level."""

    name: str
    title: str
    variants: tuple[Variant, ...] = ()
    arm_variants: tuple[Variant, ...] = ()
    robustness: bool = False
    requires: tuple[str, ...] = ()
    flex_range: tuple[float, float] | None = None
    information: bool = False  # the Fig. 4 information jobs, per robot of its tasks and level

    def variants_for(self, task: Task) -> tuple[Variant, ...]:
        return self.variants + (self.arm_variants if takes_task_inputs(task) else ())


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (
    Experiment("exp1", "performance vs flexibility", variants=(("angles", "tip"),)),
    Experiment("exp2", "robustness to other levels of flexibility", robustness=True, requires=("exp1",)),
    Experiment("exp3", "sensor choice", variants=(("imu", "tip"), ("imu_orientation", "tip"), ("both", "tip")),
               arm_variants=tuple((s, "goal") for s in SENSOR_SETS), requires=("exp1",),
               information=True),
    Experiment("exp4", "robustness of training across flexibility", arm_variants=(("angles", "tip"),),
               robustness=True, requires=("exp2",), flex_range=(1, 8)),
)}
# Experiment fields added after the paper's three definitions: left out of a version when unused (None or
# False), as agents.config's OPTIONAL_FIELDS are at None, so the experiments that do not use them keep theirs.
OPTIONAL_EXPERIMENT_FIELDS = ("flex_range", "information")

# ---- budgets ------------------------------------------------------------------------------------------------

# Tiny: enough steps for heat-up, one update chunk and two evaluations, so every file of a run is written.
_TINY = (("heatup_steps", 100), ("checkpoint_every_steps", 200), ("actor_hidden", (32, 32)),
         ("critic_hidden", (32, 32)), ("batch_size", 16))
_CI_BUDGET = Budget(400, "paper", "the smallest run that writes every file (heat-up, updates, evaluations, "
                    "checkpoints, summary); small networks so a run takes seconds", _TINY)
_SMOKE_BUDGET = Budget(1000, "paper", "5 episodes of 200 steps: heat-up, 800 updates of the paper's networks, "
                       "evaluations and checkpoints; tests the machinery, learns nothing",
                       (("heatup_steps", 200), ("checkpoint_every_steps", 500)))
_ARM_50K = Budget(50_000, "paper", "docs/agents.md's 100k-step runs with the paper's settings: each of the 9 "
                  "throw runs made its best evaluation (within 0.5%) in its first 50k steps, the 3 reach runs came "
                  "within 1.3-4.7 of their best (-20 to -23) by 50k, and stay's 4 runs all made their best "
                  "evaluation at 50k; 50k fits exp1's 81 arm runs into about 3 hours on 2 cores")
_ARM_100K = Budget(100_000, "paper", "docs/agents.md: reach and throw reach their best within 100k steps with "
                   "the paper's settings at levels 0, 4 and 8 (stay is still rising there)")
_STAY_300K = Budget(300_000, "paper", "docs/agents.md: stay's curves still rise at 100k steps; "
                    "benchmarks/learning_runs.sh trains it 300k")
_ANT_300K = Budget(300_000, "modern", "docs/agents.md: at level 0 the ant walks past the trot in 3 of 3 seeds "
                   "within 300k steps with the modern preset (tau 0.005, Gaussian noise; the paper's tau 0.001 "
                   "learns several times slower); seeds stand still for their first 100k-250k steps")
_ANT_500K = Budget(500_000, "modern", "benchmarks/learning_runs.sh trains the ant 500k steps with the modern "
                   "preset (tau 0.005, Gaussian noise), which learns several times faster than paper's; at "
                   "level 4 300k steps were not enough for seed 0 (docs/agents.md)")

# Tasks version 2's laptop budgets, from its learnability runs (docs/agents.md, "Learnability on tasks version
# 2": the paper preset, levels 0, 4 and 8, 3 seeds, 100-episode re-evaluations) and docs/experiments.md's
# compute plan.
_REACH_50K, _STAY_200K, _THROW_50K = (Budget(steps, "paper", reason) for steps, reason in (
    (50_000, "version 2's reach curves reach the level-aware PD's return by 30-40k steps at levels 0, 4 and 8 "
             "(docs/agents.md, 100k-step runs)"),
    (200_000, "version 2's stay curve at level 0 rises until about 150k steps and then holds; at levels 4 and 8 "
              "it is flat from about 50k to 300k (docs/agents.md, 300k-step runs): 200k is the flattening point "
              "and a third more"),
    (50_000, "version 2's thrower curves are flat after their first 10-20k steps at levels 0, 4 and 8 "
             "(docs/agents.md, 100k-step runs)")))

# ---- information sizes --------------------------------------------------------------------------------------

# Measured with flexsuite-mi on the shared 2-core machine (docs/mutual_information.md): 2,000 reacher or ant
# samples with these counts take 2-3 s per level, collection included.
_MI_TINY = InformationSize(2000, 2, 2, 500, 1, 2, "10 episodes, 2 shuffles and resamples, 200 decoder steps: "
                           "every file and column of an information job in seconds; the numbers mean nothing",
                           decoder_steps=200)
# flexsuite-mi's defaults. The paper does not state its sample size; 200,000 samples (1,000 episodes) of the
# reacher at levels 0, 4, 8 took 4 minutes in all on 2 shared cores (docs/mutual_information.md), the
# thrower's 100,000 5 minutes, and the ant 300-600 steps/s to collect.
_MI_FULL = InformationSize(200_000, 20, 20, 50_000, 3, 6, "flexsuite-mi's defaults (the paper does not state "
                           "its sample size): 1,000 episodes per level, KSG and the decoder bound on 50,000 of "
                           "them (docs/mutual_information.md's validation table); the ant's KSG on 5,000, since "
                           "a k-d tree in its 41-71 dimensions searches nearly every sample "
                           "(benchmarks/RESULTS.md has the cost of a job)",
                           per_robot=(("flex_ant", (("ksg_samples", 5_000),)),))
# the laptop's Fig. 4: all three robots at the rigid, middle and floppiest levels
_MI_LAPTOP = dataclasses.replace(_MI_FULL, cells=tuple((robot, (0, 4, 8)) for robot in
                                                       ("flex_reacher", "flex_thrower", "flex_ant")))

# ---- scales -------------------------------------------------------------------------------------------------

# exp3's variants at laptop (docs/experiments.md's compute plan): the three IMU sets with the tip inputs (the
# paper's comparison, every arm task), then with goal inputs angles and the two IMU sets (reach and throw only:
# stay with goal inputs and both with goal inputs are left to paper)
_EXP3_LAPTOP = (("imu", "tip"), ("imu_orientation", "tip"), ("both", "tip"),
                ("angles", "goal"), ("imu", "goal"), ("imu_orientation", "goal"))

SCALES: dict[str, Scale] = {s.name: s for s in (
    Scale("ci", levels={REACH: (0, 8)}, seeds=(0, 1), budgets={REACH: _CI_BUDGET},
          eval_episodes=1, eval_every_episodes=1, final_eval_episodes=2, robustness_episodes=2,
          reference_episodes=2, score_episodes=2, information=_MI_TINY,
          about="flex_reacher/reach at levels 0 and 8, seeds 0 and 1, 400-step runs: the end-to-end test "
                "(about a minute on 2 cores for exp1)"),
    Scale("smoke", levels={t: (0, 8) for t in TASKS}, seeds=(0,), budgets={t: _SMOKE_BUDGET for t in TASKS},
          eval_episodes=2, eval_every_episodes=2, final_eval_episodes=5, robustness_episodes=2,
          reference_episodes=2, score_episodes=2, information=_MI_TINY,
          about="all four tasks at levels 0 and 8, seed 0, 1000-step runs: a few minutes on 2 cores for exp1"),
    Scale("laptop", levels={t: (0, 4, 8) for t in TASKS}, seeds=tuple(range(8)),
          budgets={REACH: _REACH_50K, STAY: _STAY_200K, THROW: _THROW_50K, WALK: _ANT_300K},
          eval_episodes=5, eval_every_episodes=10, final_eval_episodes=100, robustness_episodes=100,
          reference_episodes=100, score_episodes=100,
          task_seeds={WALK: (0, 1, 2)}, level_budgets={WALK: {4: _ANT_500K, 8: _ANT_500K}},
          experiment_levels={"exp3": {t: (0, 8) for t in ARM_TASKS}, "exp4": {}},
          experiment_variants={"exp3": {REACH: _EXP3_LAPTOP, STAY: _EXP3_LAPTOP[:3], THROW: _EXP3_LAPTOP}},
          information=_MI_LAPTOP,
          version_1=(("levels", {REACH: ALL_LEVELS, STAY: ALL_LEVELS, THROW: ALL_LEVELS, WALK: (0,)}),
                     ("seeds", (0, 1, 2)),
                     ("budgets", {REACH: _ARM_50K, STAY: _ARM_50K, THROW: _ARM_50K, WALK: _ANT_300K}),
                     ("task_seeds", {}), ("level_budgets", {}), ("experiment_variants", {}),
                     ("experiment_levels", {"exp3": {REACH: (0, 8), STAY: (0, 8)}}),
                     ("robustness_episodes", 20), ("reference_episodes", 20)),
          about="docs/experiments.md's compute plan on tasks version 2 (about 20 hours of 2 cores, resumable): "
                "exp1: reach (50k steps), stay (200k) and throw (50k) at levels 0, 4 and 8, seeds 0-7 (72 runs), "
                "and the ant at levels 0, 4 and 8, seeds 0-2 (300k at level 0, 500k at 4 and 8); exp2: their "
                "best and final policies at all 9 levels, 100 episodes each; exp3: reach, stay and throw at "
                "levels 0 and 8 with imu, imu_orientation and both, and reach and throw with goal inputs "
                "(angles, imu, imu_orientation), seeds 0-7 (240 runs), and the information jobs of the reacher, "
                "thrower and ant at levels 0, 4 and 8; exp4 is left to paper. Version 1's grid "
                "(--tasks-version 1): every arm task at all 9 levels and the ant at level 0, seeds 0-2"),
    Scale("paper", levels={t: ALL_LEVELS for t in TASKS}, seeds=tuple(range(20)),
          budgets={REACH: _ARM_100K, STAY: _STAY_300K, THROW: _ARM_100K, WALK: _ANT_500K},
          eval_episodes=100, eval_every_episodes=50, final_eval_episodes=100, robustness_episodes=100,
          reference_episodes=100, score_episodes=100, information=_MI_FULL,
          about="the paper's grid: every task at all 9 levels, 20 seeds, 100-episode evaluations (the paper: "
                "the maximum mean evaluation reward from 100 evaluation trials), every 50 training episodes "
                "(10k steps of 200-step episodes, so evaluation costs about twice the training); 720 runs for "
                "exp1 and 4,320 for exp3: a cluster's job"),
)}


def get_experiment(name: str) -> Experiment:
    """The experiment `name`; ValueError naming the valid ones."""
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; valid: {', '.join(EXPERIMENTS)}")
    return EXPERIMENTS[name]


def get_scale(name: str) -> Scale:
    """The scale `name`, with the registered tasks that name it (`Scale.with_registered`); ValueError naming the
    valid ones."""
    if name not in SCALES:
        raise ValueError(f"unknown scale {name!r}; valid: {', '.join(SCALES)}")
    return SCALES[name].with_registered()
