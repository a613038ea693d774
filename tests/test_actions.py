"""Actions as the motors apply them: out-of-range actions are clipped for the rewards as MuJoCo clamps ctrl;
non-finite actions raise ValueError, or with raise_exception_on_physics_error=False follow dm_control."""

from __future__ import annotations

import numpy as np
import pytest

from flexsuite import suite

TASKS = [("flex_reacher", "reach"), ("flex_thrower", "throw"), ("flex_ant", "walk")]


def _env(domain, task, **environment_kwargs):
    return suite.load(domain, task, task_kwargs=dict(flex=4, random=0), environment_kwargs=environment_kwargs)


def _steps(make, action, n=3):
    """Rewards of n steps of one action from the first reset of a fresh environment, and the final qpos."""
    env = make()
    env.reset()
    timesteps = [env.step(action) for _ in range(n)]
    return [ts.reward for ts in timesteps], env.physics.data.qpos.copy()


@pytest.mark.parametrize(("domain", "task"), TASKS)
@pytest.mark.parametrize("scale", [5.0, 1e30, -5.0])
def test_an_action_beyond_the_bounds_moves_and_costs_as_the_bound(domain, task, scale):
    spec = _env(domain, task).action_spec()
    bound = spec.maximum if scale > 0 else spec.minimum
    beyond_rewards, beyond_qpos = _steps(lambda: _env(domain, task), np.full(spec.shape, scale))
    bound_rewards, bound_qpos = _steps(lambda: _env(domain, task), np.broadcast_to(bound, spec.shape))
    np.testing.assert_array_equal(beyond_qpos, bound_qpos)  # MuJoCo clamps ctrl: identical physics
    assert beyond_rewards == bound_rewards
    assert all(np.isfinite(beyond_rewards))


def test_the_reacher_energy_term_is_that_of_the_clipped_action():
    env = _env("flex_reacher", "reach")
    env.reset()
    far = env.step([5.0]).reward  # off the goal at the first step: -1 - 0.1 * 1^2
    assert far == pytest.approx(-1.1)


@pytest.mark.parametrize("stock", [False, True])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_action_raises_before_the_physics(bad, stock):
    env = _env("flex_ant", "walk", stock_composer_stepping=stock)
    env.reset()
    action = np.zeros(env.action_spec().shape)
    action[3] = bad
    before = env.physics.get_state().copy()
    with pytest.raises(ValueError, match=r"the action must be finite; .*non-finite at indices \[3\]"):
        env.step(action)
    np.testing.assert_array_equal(env.physics.get_state(), before)
    assert env.step(np.zeros_like(action)).reward is not None  # the environment goes on


@pytest.mark.parametrize("stock", [False, True])
def test_a_nan_action_ends_the_episode_as_dm_control_does_without_raising(stock):
    env = _env("flex_reacher", "stay", raise_exception_on_physics_error=False, stock_composer_stepping=stock)
    env.reset()
    env.step([0.5])
    ts = env.step([np.nan])
    assert ts.last() and ts.reward == 0.0 and ts.discount == 0.0
    assert env.step([0.5]).first()  # the next step resets, as after any physics error


def test_an_infinite_action_without_raising_is_the_bound():
    def make():
        return _env("flex_reacher", "reach", raise_exception_on_physics_error=False)

    inf_rewards, inf_qpos = _steps(make, [np.inf])
    one_rewards, one_qpos = _steps(make, [1.0])
    assert inf_rewards == one_rewards
    np.testing.assert_array_equal(inf_qpos, one_qpos)
