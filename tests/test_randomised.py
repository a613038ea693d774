"""Training across flexibility: Config.flex_range and --flex-range (checks, names, round trip), the training
environment's per-episode levels, loading and evaluating such a run at fixed levels, exp4 (definition, versions,
the paired table and its summary) and exp4 end to end at scale ci on an embedded local Ray."""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from agents import envs
from agents.config import OPTIONAL_FIELDS, Config, make_config
from agents.train import main as train_main
from agents.trainer import Trainer, run_name, seeds
from analysis.experiments import randomised, tables
from analysis.experiments.definitions import ALL_LEVELS, ARM_TASKS, SCALES
from analysis.experiments.sweep import build_sweep

TINY = dict(steps=400, heatup_steps=100, checkpoint_every_steps=200, actor_hidden=(16, 16), critic_hidden=(16, 16),
            batch_size=16, eval_episodes=1, eval_every_episodes=1, final_eval_episodes=2)


# ---- the Config field and the flag --------------------------------------------------------------------------------

def test_flex_range_replaces_flex_names_the_run_and_round_trips_through_config_json():
    cfg = make_config(flex_range=(1, 8), seed=3)
    assert (cfg.flex, cfg.flex_range) == (None, (1, 8))
    assert run_name(cfg) == "flex_reacher-reach-flex1to8-angles-paper-s3"
    assert run_name(make_config(flex_range=(2.5, 6), seed=0)) == "flex_reacher-reach-flex2.5to6-angles-paper-s0"
    assert run_name(make_config(flex=4, seed=3)) == "flex_reacher-reach-flex4-angles-paper-s3"  # as before
    assert Config.from_dict(json.loads(cfg.to_json())) == cfg
    assert cfg.env_key()["flex_range"] == [1, 8] and "flex_range" not in make_config().env_key()
    assert "flex_range" in OPTIONAL_FIELDS and Config().flex_range is None


@pytest.mark.parametrize("values, message", [
    (dict(flex_range=(0, 8)), "--flex-range (0, 8) is out of bounds"),
    (dict(flex_range=(6, 2)), "is reversed"),
    (dict(flex_range=(1, math.inf)), "must be a finite number"),
    (dict(flex_range=(1,)), "must be a pair of numbers or none"),
    (dict(flex_range=(1, 8), flex=4), "it replaces --flex: give --flex none"),
    (dict(suite="dm_control", domain="cartpole", task="balance", flex=None, sensors=None, task_inputs=None,
          flex_range=(1, 8)), "apply to flexsuite tasks only"),
])
def test_a_bad_flex_range_is_one_value_error_naming_the_valid_ones(values, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        Config(**values)


@pytest.mark.parametrize("args, message", [
    (["--flex-range", "0", "8"], "out of bounds"),
    (["--flex-range", "1"], "argument --flex-range: expected 2 arguments"),
    (["--flex-range", "x", "8"], "argument --flex-range: expected a pair of numbers or none, got 'x'"),
    (["--flex", "3", "--flex-range", "1", "8"], "it replaces --flex"),
    (["--flex-range", "1", "8", "--seeds", "0-1", "--flex", "2,3"], "--flex-range draws every episode's level"),
])
def test_flexsuite_train_refuses_a_bad_flex_range_in_one_line_writing_nothing(args, message, tmp_path, capsys):
    assert train_main([*args, "--steps", "10", "--logdir", str(tmp_path / "logs"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexsuite-train: error: ") and message in err and err.count("\n") == 1
    assert not (tmp_path / "logs").exists()


# ---- the environments -----------------------------------------------------------------------------------------------

def _levels_of_episodes(env, episodes: int) -> list[float]:
    periods = []
    for _ in range(episodes):
        env.reset()
        periods.append(env.task.flexibility(env.physics)["period"])
    return periods


def test_a_randomised_env_draws_a_level_every_episode_within_the_range_reproducibly():
    from flexsuite import suite
    from flexsuite.flexibility import interpolate

    cfg = make_config(flex_range=(2, 6))
    ladder = suite.ladder(cfg.domain, cfg.tasks_version)
    periods = _levels_of_episodes(envs.make_env(cfg, 11), 8)
    assert len(set(periods)) == 8  # a new spring every episode
    assert all(interpolate(2, ladder).period <= p <= interpolate(6, ladder).period for p in periods)
    assert _levels_of_episodes(envs.make_env(cfg, 11), 8) == periods  # the seed reproduces them
    assert _levels_of_episodes(envs.make_env(cfg, 12), 8) != periods
    # a fixed level given (an evaluation at that level) overrides the draws
    fixed = _levels_of_episodes(envs.make_env(cfg, 11, flex=8), 3)
    assert fixed == pytest.approx([interpolate(8, ladder).period] * 3, rel=1e-12)


def test_a_randomised_run_trains_and_evaluates_on_drawn_levels_and_evaluates_at_any_fixed_level(tmp_path):
    from agents.batched_eval import evaluate_batched
    from agents.evaluate import evaluate_run
    from agents.policy import load_policy

    cfg = make_config(flex_range=(1, 8), seed=0, **TINY)
    trainer = Trainer(cfg, tmp_path / "run", progress=False, log=lambda msg: None)
    train_periods = _levels_of_episodes(trainer.make_env(seeds(0)["train_env"]), 3)
    eval_periods = _levels_of_episodes(trainer.make_env(seeds(0)["eval_env"]), 3)
    assert len(set(train_periods)) == 3 and len(set(eval_periods)) == 3 and train_periods != eval_periods
    summary = trainer.train()
    assert summary["env"]["flex_range"] == [1, 8] and summary["steps"] == 400
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert Config.from_dict(saved) == cfg
    load_policy(tmp_path / "run")  # specs from the run's own (randomised) environment
    at_zero = evaluate_run(tmp_path / "run", flex=0, episodes=2)
    assert at_zero["flex"] == 0 and math.isfinite(at_zero["return"])
    rows = evaluate_batched([tmp_path / "run"], ALL_LEVELS, episodes=2)
    assert [r.level for r in rows] == list(ALL_LEVELS)
    assert all(np.isfinite(r.returns).all() for r in rows)


# ---- exp4: definition, versions, tables ---------------------------------------------------------------------------

def test_exp4_trains_each_arm_task_once_per_seed_across_the_ladder_and_keeps_the_other_versions():
    version_1 = dataclasses.replace(SCALES["laptop"], tasks_version=1)  # the committed laptop results' tasks
    versions = {e: build_sweep(e, version_1).version for e in ("exp1", "exp2", "exp3")}
    # exp3's is its current definition's (three robots' information jobs, the decoder bound, imu_orientation among
    # its variants), not the committed folder's
    assert versions == {"exp1": "3b8e2d5032", "exp2": "d8b6d0dba2", "exp3": "64376b2fbd"}
    for scale in ("ci", "smoke", "laptop"):
        sweep = build_sweep("exp4", scale)
        exp2 = build_sweep("exp2", scale)
        own = [r for r in sweep.runs if r.experiment == "exp4"]
        arm = [t for t in SCALES[scale].levels_for("exp4") if t in ARM_TASKS]  # none at laptop: left to paper
        assert [r.task for r in own] == [t for t in arm for _ in SCALES[scale].seeds]
        assert bool(own) == (scale != "laptop")
        assert all(r.cfg.flex is None and r.cfg.flex_range == (1, 8) for r in own)
        assert all(r.cfg.steps == SCALES[scale].budgets[r.task].steps for r in own)
        assert sweep.evaluations == tuple(own) and sweep.eval_levels == ALL_LEVELS
        # exp1's runs and exp2's evaluations are read from their folders, never repeated in exp4's
        assert [r for r in sweep.runs if r.experiment != "exp4"] == list(exp2.runs)
        assert sweep.inherited == tuple(("exp2", r) for r in exp2.evaluations)
        assert sweep.versions["exp2"] == exp2.version


def _row(seed: int, level, eval_level: int, best: float, experiment: str = "exp2") -> dict:
    return {"experiment": experiment, "domain": "flex_reacher", "task": "reach", "level": level,
            "sensors": "angles", "task_inputs": "tip", "seed": seed, "eval_level": eval_level,
            "best_policy_return": best, "final_policy_return": best - 1.0}


def test_paired_sets_the_on_level_policy_and_the_mean_over_trained_levels_beside_a_cell():
    fixed = [_row(0, 0, 0, -10.0), _row(0, 8, 0, -30.0), _row(1, 0, 0, -99.0), _row(0, 8, 8, -5.0)]
    out = tables.paired(_row(0, None, 0, -12.0, "exp4"), fixed)
    assert out == {"on_level_best_policy_return": -10.0, "on_level_final_policy_return": -11.0,
                   "fixed_mean_best_policy_return": -20.0, "fixed_mean_final_policy_return": -21.0}
    missing = tables.paired(_row(0, None, 4, -12.0, "exp4"), fixed)  # no run trained at level 4
    assert missing["on_level_best_policy_return"] is None and missing["fixed_mean_best_policy_return"] is None


def test_summary_lines_give_the_mean_difference_over_levels_with_a_t_interval_over_seeds():
    rows = []
    # seed s: randomised - on-level = 1 + s at level 0 and 3 + s at level 8 (mean 2 + s); fixed mean 4 below
    for seed in range(3):
        for level, gap in ((0, 1.0), (8, 3.0)):
            rows.append({**_row(seed, None, level, 10.0, "exp4"), "on_level_best_policy_return": 10.0 - gap - seed,
                         "fixed_mean_best_policy_return": 6.0})
    diffs = randomised.seed_differences(rows, "on_level")
    assert diffs == {0: 2.0, 1: 3.0, 2: 4.0}
    mean, ci = randomised.t_interval(list(diffs.values()))
    assert mean == 3.0 and ci == pytest.approx(4.302653 * 1.0 / math.sqrt(3), rel=1e-6)  # t(0.975, 2), sd 1
    (line,) = randomised.summary_lines(rows)
    assert line == (f"- flex_reacher/reach, best policy: randomised minus the on-level fixed policy +3.0 +- {ci:.1f} "
                    "(n = 3 seeds, 2 levels); minus the fixed-level average +4.0 +- 0.0 (n = 3 seeds, 2 levels)")
    with pytest.raises(ValueError, match="unknown policy 'worst'; valid: best, final"):
        randomised.summary_lines(rows, "worst")
    with pytest.raises(ValueError, match="unknown baseline 'x'; valid: on_level, fixed_mean"):
        randomised.seed_differences(rows, "x")


def test_a_scale_that_leaves_exp4_out_refuses_to_run_it_and_its_report_says_why(tmp_path, capsys):
    """laptop leaves exp4 to paper: `run` is one line naming the scales where it runs, with nothing written,
    and the report says there is nothing to run (not "run it")."""
    from analysis.experiments import cli, report

    laptop = build_sweep("exp4", "laptop")
    assert laptop.runs_nothing and laptop.references == () and not build_sweep("exp4", "ci").runs_nothing
    assert cli.main(["run", "exp4", "--scale", "laptop", "--root", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err == ("flexsuite-experiment: error: exp4 has no runs at scale laptop: the scale leaves it out "
                   "(docs/experiments.md says why); it runs at ci, smoke, paper\n")
    assert not (tmp_path / "r").exists()
    text = report.write_report(laptop, tmp_path / "r").read_text()
    assert "**Nothing to run:** exp4 has no runs at scale laptop" in text and "run `flexsuite-experiment" not in text
