"""flexsuite.vector: SyncVectorEnv rows are their environments' timesteps bit for bit, with dm_env's
semantics per row (reset of some rows, auto-reset after LAST); BatchedEnv and SyncVectorEnv are VectorEnvs."""

import numpy as np
import pytest

from agents.envs import ObsFlattener
from flexsuite import suite
from flexsuite.batched import BatchedEnv
from flexsuite.vector import SyncVectorEnv, VectorEnv, saves_mid_episode


def _env(seed):
    return suite.load("flex_reacher", "reach", task_kwargs=dict(flex=4, sensors="angles", random=seed))


def test_rows_are_their_environments_steps_bit_for_bit():
    seeds = (3, 4)
    vector, alone = SyncVectorEnv.from_factory(_env, seeds), [_env(s) for s in seeds]
    flatten = ObsFlattener(vector.observation_spec())
    first = vector.reset()
    assert first.first().all() and np.isnan(first.reward).all()
    for k, env in enumerate(alone):
        np.testing.assert_array_equal(flatten.batch(first.observation)[k], flatten(env.reset().observation))
    rng = np.random.default_rng(0)
    for _ in range(20):
        actions = rng.uniform(-1, 1, (2, *vector.action_spec().shape))
        ts = vector.step(actions)
        for k, env in enumerate(alone):
            single = env.step(actions[k])
            assert ts.reward[k] == single.reward and ts.discount[k] == single.discount
            np.testing.assert_array_equal(flatten.batch(ts.observation)[k], flatten(single.observation))
    assert vector.success().shape == (2,) and vector.num_simulations == 2


def test_reset_of_some_rows_and_the_step_after_last_starts_the_next_episode():
    vector = SyncVectorEnv.from_factory(_env, (0, 1))
    vector.reset()
    ts = vector.reset([1])
    assert ts.step_type.tolist() == [0] and len(ts.reward) == 1  # one row per id
    zero = np.zeros((2, *vector.action_spec().shape))
    steps = 0
    while not vector.step(zero).last()[0]:
        steps += 1
    assert steps < 200
    after = vector.step(zero)
    assert after.first()[0] and np.isnan(after.reward[0])  # its action row was ignored
    with pytest.raises(ValueError, match="one row per environment"):
        vector.step(np.zeros((3, *vector.action_spec().shape)))


def test_both_vector_envs_are_vector_envs_and_say_how_they_are_checkpointed():
    vector = SyncVectorEnv([_env(0)])
    batch = BatchedEnv("flex_reacher", "reach", flex=[4], seeds=[0])
    assert isinstance(vector, VectorEnv) and isinstance(batch, VectorEnv)
    assert saves_mid_episode(batch) and not saves_mid_episode(vector)
    batch.close()
    vector.close()
