"""An experiment at a scale expanded into the work it needs: training runs, robustness evaluations, reference
scores, information analyses (exp3); and its version, a hash of all of it.

    sweep = build_sweep("exp1", "smoke")
    sweep.version, len(sweep.runs), sweep.folder(Path("logs"))   # logs/exp1/smoke-<version>

Every training run is an ordinary run directory (`agents.trainer.Trainer`) under its own experiment's results
folder, `<root>/<experiment>/<scale>-<version>/runs/<run name>/`; an experiment that reads another's runs
(exp2 evaluates exp1's policies) finds them in that experiment's folder, so they are trained once. The version
hashes the experiment's whole content (every run's Config, the evaluation sizes and seeds, the reference
cells), so a results folder never mixes results of two definitions: a changed budget is a new folder.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from agents.config import OPTIONAL_FIELDS, Config, make_config
from agents.trainer import run_name
from analysis.experiments.definitions import (
    ALL_LEVELS,
    INFORMATION_SEED,
    OPTIONAL_EXPERIMENT_FIELDS,
    REFERENCE_SEED,
    ROBUSTNESS_SEED,
    SCORE_SEED,
    Experiment,
    Scale,
    Task,
    get_experiment,
    get_scale,
)
from flexsuite.versions import UNVERSIONED

VERSION_CHARS = 10
InformationCell = tuple[str, str, int]  # (robot, the task its rollouts sample, level)


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One training run: the experiment whose folder holds it and its Config (task, level, sensors, task
    inputs, seed, budget)."""

    experiment: str
    cfg: Config

    @property
    def name(self) -> str:
        return run_name(self.cfg)

    @property
    def task(self) -> Task:
        return self.cfg.domain, self.cfg.task


@dataclasses.dataclass(frozen=True)
class Sweep:
    """An experiment at a scale: `runs` it trains (its own and those of the experiments it requires, in
    order), `evaluations` (runs whose best and final policies are evaluated at `eval_levels`), `references`
    ((domain, task, level) cells scored by `flexsuite.measure.baselines.reference_scores`), and `versions` (the
    version of this and of every required experiment: where each one's results live)."""

    experiment: Experiment
    scale: Scale
    runs: tuple[RunSpec, ...]
    evaluations: tuple[RunSpec, ...]
    eval_levels: tuple[int, ...]
    references: tuple[tuple[str, str, int], ...]
    versions: dict[str, str]
    contents: dict[str, dict]  # what each version hashes (written to its folder as definition.json)
    # (experiment, run): the required experiments' evaluations this one reads, each in its experiment's folder
    # (exp4 sets its runs beside exp2's evaluations of exp1's); run where missing, never twice.
    inherited: tuple[tuple[str, RunSpec], ...] = ()
    information: tuple[InformationCell, ...] = ()  # exp3: one information job per (robot, level)
    # (experiment, cell): the required experiments' reference cells, scored in their folders where missing, so
    # that every experiment's table a sweep reads has its references (exp2's sweep fills exp1's too).
    inherited_references: tuple[tuple[str, tuple[str, str, int]], ...] = ()
    # the runs whose chosen policy gets the primary score (`Scale.score_episodes`), each in its experiment's
    # folder: every fixed-level run the sweep reads, the required experiments' included
    scores: tuple[RunSpec, ...] = ()

    @property
    def version(self) -> str:
        return self.versions[self.experiment.name]

    @property
    def runs_nothing(self) -> bool:
        """Whether the experiment itself has no training run, evaluation or information job at this scale (the
        scale leaves it out, as ``laptop`` does exp4); its required experiments' jobs are theirs to run."""
        return not (any(r.experiment == self.experiment.name for r in self.runs) or self.evaluations
                    or self.information)

    def folder(self, root: Path, experiment: str | None = None) -> Path:
        """`<root>/<experiment>/<scale>-<version>`: this sweep's results, or a required experiment's."""
        name = experiment or self.experiment.name
        return Path(root) / name / f"{self.scale.name}-{self.versions[name]}"

    def run_dir(self, root: Path, run: RunSpec) -> Path:
        return self.folder(root, run.experiment) / "runs" / run.name


def run_config(scale: Scale, task: Task, level: int | None, sensors: str, task_inputs: str, seed: int,
               flex_range: tuple[float, float] | None = None) -> Config:
    """The Config of one training run at a scale (its task's budget, the scale's evaluation sizes): at `level`,
    or (level None) on a level drawn every episode from `flex_range`."""
    budget = scale.budget_for(task, level)
    flex = {"flex": level} if flex_range is None else {"flex": None, "flex_range": tuple(flex_range)}
    return make_config(budget.preset, suite="flexsuite", domain=task[0], task=task[1], **flex, sensors=sensors,
                       task_inputs=task_inputs, seed=seed, steps=budget.steps, eval_episodes=scale.eval_episodes,
                       eval_every_episodes=scale.eval_every_episodes,
                       final_eval_episodes=scale.final_eval_episodes, tasks_version=scale.tasks_version,
                       **dict(budget.overrides))


def own_runs(experiment: Experiment, scale: Scale) -> tuple[RunSpec, ...]:
    """The training runs an experiment itself adds (task, then variant, then level, then seed: the scale's
    variants, levels, seeds and budgets of the task, `Scale.variants_for`, `seeds_for`, `budget_for`; one run
    per task, variant and seed for an experiment with a `flex_range`)."""
    levels = scale.levels_for(experiment.name)
    if experiment.flex_range is not None:
        levels = {task: (None,) for task in levels}
    return tuple(RunSpec(experiment.name, run_config(scale, task, level, sensors, inputs, seed,
                                                     experiment.flex_range))
                 for task, task_levels in levels.items() for sensors, inputs in scale.variants_for(experiment, task)
                 for level in task_levels for seed in scale.seeds_for(task))


def experiment_content(experiment: Experiment) -> dict:
    """What a version hashes of an experiment's definition: its fields but the title, less the optional ones
    left unused, at None or False (`definitions.OPTIONAL_EXPERIMENT_FIELDS`)."""
    return {k: v for k, v in dataclasses.asdict(experiment).items()
            if k != "title" and not (k in OPTIONAL_EXPERIMENT_FIELDS and (v is None or v is False))}


def information_cells(experiment: Experiment, scale: Scale) -> tuple[InformationCell, ...]:
    """The information jobs of an experiment at a scale: one per robot of its tasks there (in TASKS' order;
    reach and stay share flex_reacher) and level any of the robot's tasks runs at, or the robots and levels
    the scale's information size names (`InformationSize.cells`), sampling the robot's
    `flexsuite.suite.mi_task`; none unless the experiment has them and the scale sizes them."""
    if not experiment.information or scale.information is None:
        return ()
    from flexsuite.suite import mi_task

    levels: dict[str, set[int]] = {domain: set(lv) for domain, lv in scale.information.cells}
    for (domain, _), task_levels in () if levels else scale.levels_for(experiment.name).items():
        levels.setdefault(domain, set()).update(task_levels)
    return tuple((domain, mi_task(domain), level) for domain, lv in levels.items() for level in sorted(lv))


def versioned_config(cfg: Config) -> dict:
    """What a version hashes of a run's Config: every field, less the optional ones left at None (a feature
    added later and not used changes no version: agents.config.OPTIONAL_FIELDS) and less the tasks version
    where it is 1 (so the hashes of results measured before versions existed stay theirs, while every
    version-2 experiment hashes differently from its version-1 twin)."""
    return {k: v for k, v in cfg.to_dict().items()
            if not (k in OPTIONAL_FIELDS and v is None) and not (k == "tasks_version" and v == UNVERSIONED)}


def _hash(content: dict) -> str:
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()[:VERSION_CHARS]


def build_sweep(experiment: str, scale: str | Scale) -> Sweep:
    """The sweep of `experiment` at `scale` (names, ValueError naming the valid ones; or a Scale of one's
    own, as benchmarks/sweep_throughput.py builds)."""
    exp, sc = get_experiment(experiment), scale if isinstance(scale, Scale) else get_scale(scale)
    sc = sc.sized()  # tasks version 1: the sizes its results were measured with
    versions: dict[str, str] = {}
    contents: dict[str, dict] = {}
    runs: list[RunSpec] = []
    evaluated: set[RunSpec] = set()  # runs a required experiment evaluates already (in its own folder)
    inherited: list[tuple[str, RunSpec]] = []
    inherited_references: list[tuple[str, tuple[str, str, int]]] = []
    for name in exp.requires:
        required = build_sweep(name, sc)
        versions.update(required.versions)
        contents.update(required.contents)
        runs += [r for r in required.runs if r not in runs]
        evaluated.update(required.evaluations)
        inherited += [e for e in (*required.inherited, *((name, r) for r in required.evaluations))
                      if e not in inherited]
        inherited_references += [e for e in (*required.inherited_references, *((name, c) for c in required.references))
                                 if e not in inherited_references]
    runs += own_runs(exp, sc)
    evaluations = tuple(r for r in runs if r not in evaluated) if exp.robustness else ()
    eval_levels = ALL_LEVELS if exp.robustness else ()
    # the references at each level a run is scored or evaluated at (an experiment evaluating nothing has none)
    levels = {(r.cfg.domain, r.cfg.task, lv) for r in (evaluations if exp.robustness else runs)
              for lv in (eval_levels or (r.cfg.flex,))}
    references = tuple(sorted(levels))
    information = information_cells(exp, sc)
    content = {"experiment": experiment_content(exp), "scale": sc.name,
               "runs": [{"experiment": r.experiment, "config": versioned_config(r.cfg)} for r in runs],
               "required_versions": {k: versions[k] for k in exp.requires},
               "robustness": {"runs": [r.name for r in evaluations], "levels": list(eval_levels),
                              "episodes": sc.robustness_episodes, "seed": ROBUSTNESS_SEED},
               "references": {"cells": [list(c) for c in references], "episodes": sc.reference_episodes,
                              "seed": REFERENCE_SEED}}
    if sc.tasks_version != UNVERSIONED:  # version 1's content (and so its hash) stays what it was
        content["references"]["tasks_version"] = sc.tasks_version
        # episode k from seed SCORE_SEED + k: the primary score's episodes (`analysis.experiments.kinds`)
        content["references"].update(seed=SCORE_SEED, episode_seeds="seed + k")
    if sc.score_episodes:
        content["scores"] = {"episodes": sc.score_episodes, "seed": SCORE_SEED, "policy": "best"}
    scores = tuple(r for r in runs if r.cfg.flex is not None) if sc.score_episodes else ()
    if information:
        size = {k: v for k, v in dataclasses.asdict(sc.information).items() if k != "reason"}
        content["information"] = {"cells": [list(c) for c in information], **size, "seed": INFORMATION_SEED}
    versions[exp.name], contents[exp.name] = _hash(content), content
    return Sweep(exp, sc, tuple(runs), evaluations, eval_levels, references, versions, contents, tuple(inherited),
                 information, tuple(inherited_references), scores)
