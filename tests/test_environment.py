"""FlexEnvironment's fused substeps are bit-identical to composer's own substep loop."""

from __future__ import annotations

import numpy as np
import pytest
from dm_control import composer

from flexsuite import suite
from flexsuite.environment import FlexEnvironment
from tests.helpers import random_actions


def _run(domain, task, stock: bool, episodes: int = 2):
    env = suite.load(domain, task, task_kwargs=dict(flex=7, sensors="both", random=4),
                     environment_kwargs={"stock_composer_stepping": stock})
    actions = random_actions(env, 450, seed=9)
    timesteps = [env.reset()]
    for action in actions:
        timesteps.append(env.step(action))
    return env, timesteps


@pytest.mark.parametrize(("domain", "task"), suite.ALL_TASKS)
def test_fused_substeps_match_composer_stepping_bit_for_bit(domain, task):
    fused_env, fused = _run(domain, task, stock=False)
    stock_env, stock = _run(domain, task, stock=True)
    assert type(fused_env) is FlexEnvironment and type(stock_env) is composer.Environment
    assert fused_env._fuse_substeps
    for a, b in zip(fused, stock, strict=True):
        assert a.step_type == b.step_type and a.reward == b.reward and a.discount == b.discount
        for name in a.observation:
            np.testing.assert_array_equal(a.observation[name], b.observation[name])
    np.testing.assert_array_equal(fused_env.physics.data.qpos, stock_env.physics.data.qpos)


def test_an_observable_with_a_longer_buffer_falls_back_to_composer_stepping():
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(sensors="imu", random=0))
    env.task.observables["arm/tip_accelerometer"].buffer_size = 3
    timestep = env.reset()
    assert not env._fuse_substeps
    assert timestep.observation["arm/tip_accelerometer"].shape == (3, 3)
    timestep = env.step(np.ones(1))
    assert not np.allclose(timestep.observation["arm/tip_accelerometer"][0],
                           timestep.observation["arm/tip_accelerometer"][-1])
