"""What every built-in task declares about itself (`FlexTask`'s interface) and the one episode loop
(`flexsuite.rollout`) that the demo, the baselines, the ant references, the leak measurement and the
recorder share."""

from __future__ import annotations

import numpy as np
import pytest

from flexsuite import rollout, suite
from flexsuite.drawables import KINDS, Drawable
from flexsuite.tasks.base import EPISODE_STEPS

END_EFFECTOR_SHAPES = {"flex_reacher": (1, 3), "flex_thrower": (1, 3), "flex_ant": (4, 3)}


@pytest.mark.parametrize(("domain", "task"), suite.ALL_TASKS)
def test_every_task_declares_its_robot_units_scene_and_end_effector(domain, task):
    env = suite.load(domain, task, task_kwargs=dict(flex=3, sensors="both", random=0))
    timestep = env.reset()
    physics, t = env.physics, env.task
    assert t.robot.level.level == 3
    diagnostics = t.diagnostics(physics)
    units = t.units()
    missing = (set(diagnostics) | set(timestep.observation)) - set(units)
    assert not missing, f"{domain}/{task} declares no unit for {sorted(missing)}"
    assert all(isinstance(u, str) and u for u in units.values())
    drawables = t.scene(physics)
    assert drawables and all(isinstance(d, Drawable) and d.kind in KINDS for d in drawables)
    assert len({d.path for d in drawables}) == len(drawables)
    for d in drawables:
        assert set(d.sources) <= set(diagnostics), d.path
        assert np.all(np.isfinite(np.asarray(d.read(physics), dtype=float)))
    # every position diagnostic is drawn by the scene (so a recording plots only the other quantities)
    positions = {k for k in diagnostics if k.endswith(("_position", "_positions"))}
    assert positions <= {s for d in drawables for s in d.sources}
    effector = t.end_effector(physics)
    assert effector.shape == END_EFFECTOR_SHAPES[domain]
    assert t.camera(physics) is not None
    assert suite.mi_task(domain) in suite.TASKS_BY_DOMAIN[domain]


def test_end_effectors_are_the_tip_the_puck_and_the_feet():
    for domain, task, key in (("flex_reacher", "stay", "tip_position"), ("flex_thrower", "throw", "puck_position"),
                              ("flex_ant", "walk", "feet_positions")):
        env = suite.load(domain, task, task_kwargs=dict(random=0))
        env.reset()
        env.step(np.full(env.action_spec().shape, 0.5))
        np.testing.assert_array_equal(env.task.end_effector(env.physics),
                                      np.reshape(env.task.diagnostics(env.physics)[key], (-1, 3)))


def test_random_policy_is_the_default_rng_stream():
    """Seeded results (docs/baselines.md, docs/mutual_information.md) rest on this exact stream."""
    env = suite.load("flex_ant", "walk", task_kwargs=dict(random=0))
    spec = env.action_spec()
    policy = rollout.random_policy(spec, seed=7)
    rng = np.random.default_rng(7)
    for _ in range(3):
        np.testing.assert_array_equal(policy(None), rng.uniform(spec.minimum, spec.maximum, size=spec.shape))
    shared = np.random.default_rng(1)
    first = rollout.random_policy(spec, shared)(None)
    assert not np.array_equal(rollout.random_policy(spec, shared)(None), first)  # a Generator is advanced in place
    actions = np.array([policy(None) for _ in range(500)])
    assert actions.min() >= -1.0 and actions.max() <= 1.0 and actions.std() > 0.5


def test_run_episode_matches_a_hand_written_loop():
    env = suite.load("flex_reacher", "reach", task_kwargs=dict(flex=2, random=5))
    seen = []
    result = rollout.run_episode(env, rollout.random_policy(env.action_spec(), seed=3),
                                 on_step=lambda ts, action: seen.append((ts.step_type, action)))
    assert seen[0][1] is None and seen[0][0] == 0 and all(a is not None for _, a in seen[1:])
    env2 = suite.load("flex_reacher", "reach", task_kwargs=dict(flex=2, random=5))
    rng = np.random.default_rng(3)
    spec = env2.action_spec()
    ts, total, steps = env2.reset(), 0.0, 0
    while not ts.last():
        ts = env2.step(rng.uniform(spec.minimum, spec.maximum, size=spec.shape))
        total += ts.reward
        steps += 1
    assert (result.episode_return, result.length) == (total, steps) and len(seen) == steps + 1
    assert result.success == env2.task.success(env2.physics) and result.last.last()
    assert steps <= EPISODE_STEPS
    with pytest.raises(ValueError, match="episodes must be >= 1"):
        rollout.run_episodes(env, rollout.random_policy(spec), 0)


def test_success_is_none_without_a_notion_of_success():
    class NoSuccess:
        task = object()
        physics = None

    assert rollout.success(NoSuccess()) is None
    env = suite.load("flex_ant", "walk", task_kwargs=dict(random=0))
    env.reset()
    assert rollout.success(env) is None
    env = suite.load("flex_thrower", "throw", task_kwargs=dict(random=0))
    env.reset()
    assert rollout.success(env) is False


@pytest.mark.parametrize(("domain", "task", "outcome"), [("flex_reacher", "reach", "tip_to_goal_distance"),
                                                         ("flex_reacher", "stay", "tip_to_goal_distance"),
                                                         ("flex_thrower", "throw", "puck_displacement"),
                                                         ("flex_ant", "walk", "forward_progress")])
def test_each_task_measures_its_episode_result_and_run_episode_records_it(domain, task, outcome):
    env = suite.load(domain, task, task_kwargs=dict(flex=4, random=1))
    assert env.task.OUTCOMES == (outcome,)
    assert env.task.units()[outcome] == "m"
    result = rollout.run_episode(env, rollout.random_policy(env.action_spec(), seed=1))
    diagnostics = env.task.diagnostics(env.physics)  # the LAST timestep's state: nothing was reset since
    assert result.outcomes == {outcome: float(diagnostics[outcome])}
    assert rollout.outcomes(env) == result.outcomes


def test_evaluate_averages_the_outcomes_over_episodes():
    from agents.policy import evaluate

    env = suite.load("flex_thrower", "throw", task_kwargs=dict(flex=4, random=2))
    push = lambda obs: np.array([-1.0])  # noqa: E731  full torque the long way round: the puck moves
    res = evaluate(env, push, episodes=2)
    again = suite.load("flex_thrower", "throw", task_kwargs=dict(flex=4, random=2))
    distances = [rollout.run_episode(again, rollout.observation_policy(push)).outcomes["puck_displacement"]
                 for _ in range(2)]
    assert res["outcomes"]["puck_displacement"] == pytest.approx(np.mean(distances), rel=0, abs=1e-12)
    assert min(distances) > 0.1  # a real throw, so the test would see a wrong average


def test_a_task_without_outcomes_gives_none():
    class Plain:
        task = object()
        physics = None

    assert rollout.outcomes(Plain()) == {}



def test_the_entities_and_the_geometry_import_no_task():
    """The layers of the environment package: `flexsuite.geometry` (pure array maths) below the entities,
    the entities below the tasks: importing the lower layers in a fresh interpreter loads no task module."""
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys, flexsuite.geometry, flexsuite.entities; "
            "print(sorted(m for m in sys.modules if m.startswith(('flexsuite.tasks', 'flexsuite.batched'))))")
    out = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[1], capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == "[]"
