"""The primary score: each run's chosen policy re-evaluated on fresh episodes whose seeds are disjoint from its
training and selection streams, the episodes its references play (paired), with the standard errors in the
per-run table; and tasks version 1's definitions untouched by it. One ci run, trained and scored in this
process (seconds), no Ray."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from agents.member import seeds
from analysis.experiments import layout, results, tables
from analysis.experiments.definitions import REACH, REFERENCE_SEED, SCALES, SCORE_SEED
from analysis.experiments.registry import get_kind
from analysis.experiments.sweep import build_sweep
from flexsuite import rollout, suite
from flexsuite.measure.baselines import SEARCH_SEED_OFFSET, paired_reference_scores, pd_policy


def test_the_scored_episodes_seeds_are_disjoint_from_training_selection_and_the_references_tuning():
    for scale in SCALES.values():
        episodes = max(scale.score_episodes, scale.robustness_episodes, scale.reference_episodes)
        scored = set(range(SCORE_SEED, SCORE_SEED + episodes))
        # every run's training, in-training evaluation (selection) and final streams, at every seed of the scale
        streams = {seeds(seed)[name] for seed in scale.seeds for name in ("train_env", "eval_env", "final_env")}
        assert len(streams) == 3 * len(scale.seeds) and not scored & streams, scale.name
        # the scripted references' parameters were tuned (and the open-loop throw is searched) on other episodes
        assert REFERENCE_SEED + SEARCH_SEED_OFFSET not in scored and SCORE_SEED + SEARCH_SEED_OFFSET not in scored
    assert SCALES["laptop"].score_episodes == SCALES["paper"].score_episodes == 100
    assert SCALES["laptop"].robustness_episodes == SCALES["laptop"].reference_episodes == 100
    assert SCALES["ci"].score_episodes == SCALES["smoke"].score_episodes == 2  # the small scales stay small


def test_a_reference_plays_the_episodes_a_learned_policy_with_other_sensors_is_scored_on():
    # episode k of the paired references is the first episode of suite.load(random=seed + k), whatever the
    # sensors: the PD on stay at level 4 returns the same, episode for episode, in an `imu` environment
    paired = paired_reference_scores("flex_reacher", "stay", 4, episodes=3, seed=7)
    fresh = []
    for k in range(3):
        env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, random=7 + k, sensors="imu"))
        fresh.append(rollout.run_episode(env, pd_policy(env, 4, 7)).episode_return)
    assert paired["pd"]["returns"] == fresh and len(set(fresh)) == 3  # three different episodes
    returns = np.array(fresh)
    assert paired["pd"]["return_se"] == pytest.approx(returns.std(ddof=1) / math.sqrt(3))
    assert paired_reference_scores("flex_reacher", "stay", 4, episodes=1, seed=7)["pd"]["return_se"] is None


def _run_all(sweep, root) -> None:
    layout.prepare_folders(sweep, root)
    for job in layout.jobs(sweep, root):
        if not job.done:
            get_kind(job.kind).run(job, sweep)


def test_a_runs_primary_score_is_paired_with_its_references_and_in_the_table(tmp_path, monkeypatch):
    monkeypatch.setitem(SCALES, "ci", dataclasses.replace(SCALES["ci"], levels={REACH: (0,)}, seeds=(0,)))
    exp2 = build_sweep("exp2", "ci")
    (run,) = exp2.scores
    _run_all(exp2, tmp_path)  # exp1's reference, run and score; exp2's references and robustness evaluation
    exp1 = build_sweep("exp1", "ci")
    score = json.loads(layout.score_path(exp1.folder(tmp_path), run).read_text())
    assert score["episodes"] == len(score["returns"]) == 2 and score["seed"] == SCORE_SEED
    # the same policy (best/) at its level on the same episodes as exp2's robustness evaluation: the same returns
    robust = json.loads(layout.robustness_path(exp2.folder(tmp_path), run).read_text())
    assert robust["best"][0]["flex"] == 0 and robust["best"][0]["returns"] == score["returns"]
    reference = json.loads(layout.reference_path(exp1.folder(tmp_path), (*REACH, 0)).read_text())
    assert reference["paired"] and reference["seed"] == SCORE_SEED
    (row,) = tables.rows(exp1, tmp_path)
    assert row["score_return"] == score["return"] and row["score_return_se"] == score["return_se"]
    assert row["ref_random_return_se"] == reference["scores"]["random"]["return_se"]
    d = np.array(score["returns"]) - np.array(reference["scores"]["random"]["returns"])
    assert row["score_minus_random_se"] == pytest.approx(d.std(ddof=1) / math.sqrt(2))
    d = np.array(score["returns"]) - np.array(reference["scores"]["pd"]["returns"])
    assert row["score_minus_scripted_se"] == pytest.approx(d.std(ddof=1) / math.sqrt(2))
    # written and read back with every column
    per_run, _ = tables.write_tables(exp1, tmp_path)
    (back,) = tables.read_csv(per_run)
    assert {k: back[k] for k in tables.NEW_COLUMNS} == pytest.approx({k: row[k] for k in tables.NEW_COLUMNS})
    # a damaged score is named and not done
    path = layout.score_path(exp1.folder(tmp_path), run)
    path.write_text(json.dumps({**score, "returns": []}))
    assert results.problem(path, "score") == "not a run's primary score: 'returns' must be a non-empty list of numbers"
    assert not next(j for j in layout.jobs(exp1, tmp_path) if j.kind == "score").done


def test_tasks_version_1_definitions_have_no_primary_score_and_their_own_sizes():
    version_1 = dataclasses.replace(SCALES["laptop"], tasks_version=1)
    sweep = build_sweep("exp2", version_1)
    assert sweep.scores == () and sweep.scale.score_episodes == 0
    assert (sweep.scale.robustness_episodes, sweep.scale.reference_episodes) == (20, 20)  # as measured
    assert [job.kind for job in layout.jobs(sweep, "r")].count("score") == 0
    version_2 = build_sweep("exp2", "laptop")
    assert len(version_2.scores) == len([r for r in version_2.runs if r.cfg.flex is not None]) > 0
    assert version_2.contents["exp1"]["scores"] == {"episodes": 100, "seed": SCORE_SEED, "policy": "best"}
