"""Reward functions on hand-built values, and the tasks' rewards, terminations and episode lengths."""

from __future__ import annotations

import numpy as np
import pytest

from flexsuite.tasks import rewards
from flexsuite.tasks.base import EPISODE_STEPS
from tests.helpers import make, random_actions, rollout


def test_reacher_reward_at_goal_off_goal_and_on_the_threshold():
    zero = np.zeros(1)
    assert rewards.reacher_reward(0.0, zero) == 0.0
    assert rewards.reacher_reward(0.049, zero) == 0.0
    assert rewards.reacher_reward(0.05, zero) == 0.0  # within means <= 0.05 m
    assert rewards.reacher_reward(0.0501, zero) == -1.0
    assert rewards.reacher_reward(0.3, zero) == -1.0


def test_energy_term_is_a_tenth_of_the_squared_action():
    assert rewards.reacher_reward(0.0, np.array([0.5])) == pytest.approx(-0.025)
    assert rewards.reacher_reward(1.0, np.array([-1.0])) == pytest.approx(-1.1)
    assert rewards.energy_penalty(np.array([0.3, 0.4])) == pytest.approx(0.1 * 0.25)


def test_reacher_reward_broadcasts_over_a_batch():
    distance = np.array([0.0, 0.1, 0.04])
    action = np.array([[0.0], [1.0], [0.5]])
    np.testing.assert_allclose(rewards.reacher_reward(distance, action), [0.0, -1.1, -0.025])


def test_thrower_reward_is_energy_only_until_the_last_step_then_proportional_to_displacement():
    action = np.array([0.5])
    assert rewards.thrower_reward(action, 0.3, last_step=False) == pytest.approx(-0.025)
    final = rewards.thrower_reward(action, 0.3, last_step=True)
    assert final == pytest.approx(rewards.THROW_REWARD_PER_METRE * 0.3 - 0.025)
    bonus = lambda d: rewards.thrower_reward(np.zeros(1), d, True)  # noqa: E731
    assert bonus(0.4) == pytest.approx(2 * bonus(0.2))
    assert bonus(0.0) == 0.0


def test_ant_reward_terms():
    action = np.full(8, 0.5)
    contact = np.zeros(10)
    healthy = rewards.ant_reward(1.5, action, contact, torso_height=0.55, torso_up=1.0)
    assert healthy == pytest.approx(1.5 - 0.02 * 8 * 0.25 + 1.0)
    fallen = rewards.ant_reward(1.5, action, contact, torso_height=0.1, torso_up=1.0)
    assert fallen == pytest.approx(healthy - 1.0)
    lying = rewards.ant_reward(1.5, action, contact, torso_height=0.25, torso_up=1.0)  # on the torso sphere
    assert lying == pytest.approx(healthy - 1.0)
    flipped = rewards.ant_reward(1.5, action, contact, torso_height=0.55, torso_up=-1.0)
    assert flipped == pytest.approx(healthy - 1.0)
    too_high = rewards.ant_reward(0.0, np.zeros(8), contact, torso_height=1.2, torso_up=1.0)
    assert too_high == 0.0
    big_contacts = np.array([5.0, -3.0, 0.5])  # clipped to 1, -1, 0.5
    assert rewards.ant_reward(0.0, np.zeros(8), big_contacts, 0.5, 1.0) == pytest.approx(1.0 - 5e-4 * 2.25)
    backwards = rewards.ant_reward(-0.5, np.zeros(8), contact, 0.5, 1.0)
    assert backwards == pytest.approx(0.5)


def test_ant_control_weight_charges_gymnasiums_cost_per_squared_torque():
    from flexsuite.entities import ant

    # Gymnasium: 0.5 per squared ctrl at 150 N m; ours: the same per squared N m of torque at 30 N m.
    assert rewards.ant_control_weight(150.0) == pytest.approx(0.5)
    assert rewards.ANT_CONTROL_WEIGHT == pytest.approx(rewards.ant_control_weight(ant.GEAR)) == pytest.approx(0.02)
    for gear in (15.0, 30.0, 75.0):
        ctrl = 0.7
        assert rewards.ant_control_weight(gear) * ctrl**2 / (ctrl * gear) ** 2 == pytest.approx(0.5 / 150.0**2)
    # The reward charges it: full ctrl on the 8 motors costs 8 * 0.02.
    assert rewards.ant_reward(0.0, np.ones(8), np.zeros(6), 0.5, 1.0) == pytest.approx(1.0 - 8 * 0.02)


# --- the tasks use these functions on their own state -----------------------------------------------------
def test_stay_reward_equals_the_pure_function_of_the_diagnostics():
    env = make("flex_reacher", "stay", flex=5)
    env.reset()
    for action in random_actions(env, 50):
        timestep = env.step(action)
        distance = env.task.diagnostics(env.physics)["tip_to_goal_distance"]
        assert timestep.reward == pytest.approx(float(rewards.reacher_reward(distance, action)), abs=1e-12)
        np.testing.assert_allclose(np.linalg.norm(timestep.observation["tip_to_goal"]), distance)


def _aim_at_goal_policy(env):
    """A hand-written PD controller on the angle of the goal: reaches the goal at every level."""
    def act(timestep):
        cos_sin = timestep.observation["arm/base_angle"]
        velocity = timestep.observation["arm/base_velocity"][0]
        angle = np.arctan2(cos_sin[1], cos_sin[0])
        goal = env.task.goal_position(env.physics)
        error = np.angle(np.exp(1j * (np.arctan2(goal[1], goal[0]) - angle)))
        return np.clip([2.0 * error - 0.6 * velocity], -1.0, 1.0)
    return act


@pytest.mark.parametrize("flex", [0, 4, 8])
def test_reach_ends_with_discount_zero_on_reaching_the_goal(flex):
    env = make("flex_reacher", "reach", flex=flex, seed=1)
    act = _aim_at_goal_policy(env)
    timestep = env.reset()
    steps = 0
    while not timestep.last():
        timestep = env.step(act(timestep))
        steps += 1
    assert steps < EPISODE_STEPS
    assert timestep.discount == 0.0
    assert env.task.success(env.physics)
    # reward on the reaching step: 0 for being at the goal, minus the energy of the last action
    assert -0.1 <= timestep.reward <= 0.0


@pytest.mark.parametrize("flex", [0, 8])
def test_stay_keeps_going_after_the_goal_and_the_controller_scores_zero_there(flex):
    env = make("flex_reacher", "stay", flex=flex, seed=1)
    act = _aim_at_goal_policy(env)
    timesteps = [env.reset()]
    while not timesteps[-1].last():
        timesteps.append(env.step(act(timesteps[-1])))
    assert len(timesteps) - 1 == EPISODE_STEPS
    assert timesteps[-1].discount == 1.0
    assert env.task.success(env.physics)
    late = [t.reward for t in timesteps[-50:]]
    assert max(late) <= 0.0 and min(late) > -0.1  # at the goal: only a small energy term


@pytest.mark.parametrize(("domain", "task"), [("flex_reacher", "reach"), ("flex_reacher", "stay"),
                                              ("flex_thrower", "throw"), ("flex_ant", "walk")])
def test_episodes_without_early_termination_last_exactly_200_steps(domain, task):
    env = make(domain, task, flex=3)
    actions = np.zeros((EPISODE_STEPS + 20, *env.action_spec().shape))
    timesteps = rollout(env, actions)
    assert len(timesteps) - 1 == EPISODE_STEPS
    assert [t.last() for t in timesteps].index(True) == EPISODE_STEPS
    assert timesteps[-1].discount == 1.0
    assert env.task.steps == EPISODE_STEPS
    assert env.step(actions[0]).first()  # after LAST, the next step resets


def test_thrower_pays_only_at_the_end_for_the_puck_distance():
    env = make("flex_thrower", "throw", flex=4, seed=0)
    env.reset()
    rewards_seen = []
    for i in range(EPISODE_STEPS):
        action = np.array([1.0 if i < 40 else 0.0])
        timestep = env.step(action)
        rewards_seen.append(timestep.reward)
    displacement = float(env.task.diagnostics(env.physics)["puck_displacement"])
    assert displacement > 0.1  # the swing struck the puck
    assert rewards_seen[-1] == pytest.approx(rewards.THROW_REWARD_PER_METRE * displacement)
    np.testing.assert_allclose(rewards_seen[:40], -0.1)
    np.testing.assert_allclose(rewards_seen[40:-1], 0.0)
    # success is the level's share of its best scripted throw (metres), not any strike
    assert env.task.success(env.physics) == (displacement >= env.task.success_displacement)
