"""dm_control.suite's wrappers over flexsuite environments: ``task.random`` is the environment's random state,
so ``action_noise`` draws from it; ``pixels`` explains where rendering is off; copies are refused clearly."""

from __future__ import annotations

import copy
import pickle

import mujoco
import numpy as np
import pytest
from dm_control.suite.wrappers import action_noise, action_scale, mujoco_profiling, pixels

from flexsuite import suite
from flexsuite._gl import rendering_status


def _load(seed: int = 0):
    return suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, random=seed))


def test_task_random_is_the_environment_s_random_state():
    env = _load()
    assert env.task.random is env.random_state  # before any episode
    env.reset()
    assert env.task.random is env.random_state
    other = np.random.RandomState(5)
    env.reset_with_random_state(other)
    assert env.task.random is other


def test_action_noise_draws_from_the_task_s_random_state():
    scale = 0.3
    noisy = action_noise.Wrapper(_load(), scale=scale)
    manual = _load()  # the same episode, stepped with the noise action_noise documents, drawn by hand
    spec = manual.action_spec()
    std = scale * (spec.maximum - spec.minimum)
    clean = _load()
    first = noisy.reset().observation
    np.testing.assert_array_equal(first["tip_to_goal"], manual.reset().observation["tip_to_goal"])
    clean.reset()
    action = np.array([0.2])
    for _ in range(20):
        got = noisy.step(action)
        expected = manual.step(np.clip(action + manual.task.random.normal(scale=std), spec.minimum, spec.maximum))
        unperturbed = clean.step(action)
        for key, value in expected.observation.items():
            np.testing.assert_array_equal(got.observation[key], value)
        assert got.reward == expected.reward
    assert not np.array_equal(got.observation["arm/base_angle"], unperturbed.observation["arm/base_angle"])


def test_action_scale_wraps_the_flexsuite_environments():
    env = action_scale.Wrapper(_load(), minimum=np.array([0.0]), maximum=np.array([2.0]))
    reference = _load()
    env.reset()
    reference.reset()
    np.testing.assert_array_equal(env.step(np.array([1.5])).observation["arm/base_velocity"],
                                  reference.step(np.array([0.5])).observation["arm/base_velocity"])


def test_mujoco_profiling_times_the_flexsuite_physics():
    try:
        env = mujoco_profiling.Wrapper(_load())
        env.reset()
        timing = env.step(np.array([0.1])).observation["step_timing"]
        assert np.all(np.isfinite(timing)) and float(np.max(timing)) > 0.0
    finally:
        # the wrapper installs a process-wide Python timer (mujoco.set_mjcb_time) and never removes it;
        # mujoco.batch refuses Python callbacks, so a BatchedEnv made later in this process would fail
        mujoco.set_mjcb_time(None)


def test_pixels_wrapper_explains_where_rendering_is_off():
    if rendering_status().available:
        pytest.skip("this process can render: tests/test_gym.py::test_rgb_array_rendering wraps with pixels")
    with pytest.raises(RuntimeError, match=r"(?s)MuJoCo rendering is off in this process.*MUJOCO_GL=egl"):
        pixels.Wrapper(_load())


def test_copies_and_pickles_are_refused_naming_the_factory():
    env = _load()
    for attempt in (copy.deepcopy, pickle.dumps):
        for target in (env, action_noise.Wrapper(env, scale=0.1)):
            with pytest.raises(TypeError, match=r"cannot be pickled or copied.*flexsuite.suite.load"):
                attempt(target)
