"""The `task_inputs` keyword: the paper's tip-relative inputs leak the hidden bend, the base-frame goal
inputs do not."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from flexsuite import suite
from flexsuite.measure import leak
from flexsuite.sensors import TASK_INPUTS
from flexsuite.tasks.thrower import PUCK_START

ARM_TASKS = [("flex_reacher", "reach"), ("flex_reacher", "stay"), ("flex_thrower", "throw")]
INPUT_KEYS = {("flex_reacher", "tip"): "tip_to_goal", ("flex_reacher", "goal"): "goal_in_base",
              ("flex_thrower", "tip"): "tip_to_puck", ("flex_thrower", "goal"): "puck_in_base"}


@pytest.mark.parametrize(("domain", "task"), ARM_TASKS)
@pytest.mark.parametrize("task_inputs", TASK_INPUTS)
def test_task_inputs_choose_the_observation(domain, task, task_inputs):
    env = suite.load(domain, task, task_kwargs=dict(flex=3, task_inputs=task_inputs, random=0))
    spec = env.observation_spec()
    assert INPUT_KEYS[domain, task_inputs] in spec and spec[INPUT_KEYS[domain, task_inputs]].shape == (2,)
    other = INPUT_KEYS[domain, "goal" if task_inputs == "tip" else "tip"]
    assert other not in spec
    default = suite.load(domain, task, task_kwargs=dict(flex=3, random=0)).observation_spec()
    assert INPUT_KEYS[domain, "tip"] in default  # the paper's inputs by default


@pytest.mark.parametrize("bad", ["tips", "", None, 1])
def test_bad_task_inputs_name_the_valid_choices(bad):
    with pytest.raises(ValueError, match=r"valid task_inputs are \['tip', 'goal'\]"):
        suite.load("flex_reacher", "stay", task_kwargs=dict(task_inputs=bad))


def test_task_inputs_are_refused_for_the_ant():
    with pytest.raises(ValueError, match=r"does not apply to flex_ant/walk.*flex_thrower/throw"):
        suite.load("flex_ant", "walk", task_kwargs=dict(task_inputs="tip"))


def test_goal_inputs_are_the_goal_and_puck_in_the_base_frame():
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=8, task_inputs="goal", random=2))
    env.reset()
    for action in ([1.0] * 10 + [-1.0] * 5):
        timestep = env.step([action])
    angle = env.task.arm.base_angle(env.physics)
    goal = env.task.goal_position(env.physics) - env.task.arm.base_position(env.physics)
    rotation = np.array([[math.cos(angle), math.sin(angle)], [-math.sin(angle), math.cos(angle)]])
    np.testing.assert_allclose(timestep.observation["goal_in_base"], rotation @ goal[:2], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(timestep.observation["goal_in_base"]), 0.2, atol=1e-9)
    env = suite.load("flex_thrower", "throw", task_kwargs=dict(flex=8, task_inputs="goal", random=2))
    timestep = env.reset()
    angle = env.task.arm.base_angle(env.physics)
    rotation = np.array([[math.cos(angle), math.sin(angle)], [-math.sin(angle), math.cos(angle)]])
    puck = env.task.puck_start(env.physics) - env.task.arm.base_position(env.physics)  # drawn per episode
    np.testing.assert_allclose(timestep.observation["puck_in_base"], rotation @ puck[:2], atol=1e-6)
    assert np.linalg.norm(puck[:2]) == pytest.approx(0.15, abs=1e-6)
    env = suite.load("flex_thrower", "throw", task_kwargs=dict(flex=8, task_inputs="goal", random=2, version=1))
    timestep = env.reset()
    angle = env.task.arm.base_angle(env.physics)
    rotation = np.array([[math.cos(angle), math.sin(angle)], [-math.sin(angle), math.cos(angle)]])
    np.testing.assert_allclose(timestep.observation["puck_in_base"], rotation @ PUCK_START[:2], atol=1e-6)


@pytest.mark.parametrize(("domain", "task"), [("flex_reacher", "stay"), ("flex_thrower", "throw")])
def test_bending_the_arm_in_place_moves_tip_inputs_only(domain, task):
    assert leak.input_bend_sensitivity(domain, task, "tip", bend=0.1) == pytest.approx(0.1 * 0.1, rel=0.01)
    assert leak.input_bend_sensitivity(domain, task, "goal", bend=0.1) == 0.0


def test_the_bend_is_recovered_in_closed_form_from_the_papers_inputs():
    """Base angle plus tip_to_puck give the bend while the puck rests; base angle plus tip_to_goal leave one
    candidate in most steps and two (one right) in the others."""
    thrower = leak.closed_form_recovery("flex_thrower", "throw", level=8, episodes=3, seed=1)
    assert thrower.samples > 300 and thrower.pinned == 1.0 and thrower.median_error < 1e-4
    reacher = leak.closed_form_recovery("flex_reacher", "stay", level=8, episodes=3, seed=1)
    # version 2's bends (up to the 1.7 rad stop) leave two candidates about as often as one
    assert reacher.pinned > 0.4 and reacher.pinned + reacher.two_candidates > 0.99
    assert reacher.median_error < 1e-6 < 0.01 < reacher.bend_std


def _knn_rmse(features: np.ndarray, target: np.ndarray, train: np.ndarray, k: int = 5) -> float:
    mean, std = features[train].mean(axis=0), features[train].std(axis=0)
    z = (features - mean) / np.where(std > 0, std, 1.0)
    _, idx = cKDTree(z[train]).query(z[~train], k=k)
    return float(np.sqrt(np.mean((target[train][idx].mean(axis=1) - target[~train]) ** 2)))


@pytest.mark.parametrize(("domain", "task"), [("flex_reacher", "stay"), ("flex_thrower", "throw")])
def test_no_regression_recovers_the_bend_from_the_goal_inputs(domain, task):
    """A nearest-neighbour regression of the bend on the goal-variant observation (base angle, velocity,
    goal or puck in the base frame) does no better than guessing the mean; the same regression on the bend
    itself does far better (control)."""
    obs, bends, *_ = leak.random_rollout(domain, task, 8, "goal", episodes=10, seed=0)
    features = np.concatenate(list(obs.values()), axis=1)
    train = np.arange(len(bends)) < len(bends) // 2
    spread = float(np.std(bends[~train]))
    assert _knn_rmse(features, bends, train) > 0.9 * spread
    assert _knn_rmse(bends[:, None], bends, train) < 0.3 * spread  # the regression itself works


def test_agents_config_carries_task_inputs_to_the_environment(tmp_path, capsys):
    from agents import envs, train
    from agents.config import Config

    old = Config().to_dict()
    del old["task_inputs"]  # a config.json written before the field existed
    assert Config.from_dict(old).task_inputs == "tip"
    args = train.build_parser().parse_args(["--domain", "flex_thrower", "--task", "throw", "--task-inputs", "goal"])
    cfg = train.config_from_args(args)
    assert cfg.task_inputs == "goal" and cfg.env_key()["task_inputs"] == "goal"
    assert "puck_in_base" in envs.make_env(cfg, seed=0).observation_spec()
    assert "tip_to_puck" in envs.make_env(Config(domain="flex_thrower", task="throw"), seed=0).observation_spec()
    ant = Config(domain="flex_ant", task="walk")  # the default "tip" needs no choice from the ant
    assert "torso_height" in envs.make_env(ant, seed=0).observation_spec()
    run_dir = tmp_path / "run"
    assert train.main(["--task-inputs", "tips", "--run-dir", str(run_dir), "--steps", "10", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexsuite-train: error:") and "valid task_inputs are ['tip', 'goal']" in err
    assert len(err.strip().splitlines()) == 1 and not run_dir.exists()
