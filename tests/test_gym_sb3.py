"""Third-party tools on flexsuite's Gymnasium ids, where they are installed (they pull PyTorch, which no
flexsuite extra installs; `pip install stable-baselines3 sbx-rl shimmy` in an environment of your own):
Stable-Baselines3's make_vec_env and env checker, sbx's DDPG built from the id string, and shimmy's view of
the dm_env, whose flattened observations equal flexsuite's. tests/test_gym.py runs the same id-string path
with Gymnasium alone."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="gymnasium is not installed (pip install -e '.[gym]')")

import flexsuite.gym  # noqa: E402
from flexsuite import suite  # noqa: E402
from flexsuite._gl import rendering_status  # noqa: E402

ID = "flexsuite/FlexReacherReach-v0"
NO_SHIMMY = "shimmy with its dm-control extra is not importable (pip install 'shimmy[dm-control]')"
NO_SB3 = "Stable-Baselines3 is not installed (it pulls PyTorch, which no flexsuite extra installs)"


def test_sb3_make_vec_env_from_the_id_string():
    pytest.importorskip("stable_baselines3", reason=NO_SB3)
    from stable_baselines3.common.env_util import make_vec_env

    vec = make_vec_env(ID, n_envs=2, seed=0)  # gymnasium.make(ID, render_mode="rgb_array") inside
    observations = vec.reset()
    assert observations.shape == (2, 5) and observations.dtype == np.float32
    observations, rewards, dones, _ = vec.step(np.zeros((2, 1), np.float32))
    assert rewards.shape == (2,) and not dones.any()
    if not rendering_status().available:  # asked for rgb_array frames, it explains at render()
        with pytest.raises(RuntimeError, match="MUJOCO_GL=egl"):
            vec.env_method("render", indices=0)
    vec.close()


def test_sb3_env_checker_has_no_warning():
    pytest.importorskip("stable_baselines3", reason=NO_SB3)
    from stable_baselines3.common.env_checker import check_env

    for name in flexsuite.gym.register_envs():
        env = gymnasium.make(name)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env)  # float64 actions used to warn here
        assert not [str(w.message) for w in caught if "float32" in str(w.message) or "dtype" in str(w.message)]
        env.close()


def test_sbx_ddpg_trains_from_the_id_string():
    pytest.importorskip("stable_baselines3", reason=NO_SB3)
    sbx = pytest.importorskip("sbx", reason="sbx (sbx-rl) is not installed")
    model = sbx.DDPG("MlpPolicy", ID, learning_starts=100, batch_size=32, seed=0,
                     policy_kwargs=dict(net_arch=[32, 32]))
    model.learn(total_timesteps=300)
    assert model.get_env().envs[0].spec.max_episode_steps == 200
    assert model.num_timesteps == 300 and model._n_updates > 0
    action, _ = model.predict(np.zeros(5, np.float32), deterministic=True)
    assert action.shape == (1,) and -1.0 <= float(action[0]) <= 1.0


@pytest.mark.parametrize(("domain", "task"), list(suite.ALL_TASKS), ids=[f"{d}/{t}" for d, t in suite.ALL_TASKS])
def test_shimmy_s_flattened_view_equals_flexsuite_s_observation(domain, task):
    shimmy = pytest.importorskip("shimmy", reason=NO_SHIMMY)
    from gymnasium.wrappers import FlattenObservation

    kwargs = dict(flex=8, sensors="both")
    theirs = FlattenObservation(shimmy.DmControlCompatibilityV0(
        suite.load(domain, task, task_kwargs=dict(kwargs, random=3))))
    ours = gymnasium.make(flexsuite.gym.env_id(domain, task), **kwargs)
    observation, _ = ours.reset(seed=3)
    theirs_observation, _ = theirs.reset()
    np.testing.assert_array_equal(observation, theirs_observation.astype(np.float32))
    rng = np.random.default_rng(0)
    for _ in range(20):
        action = rng.uniform(-1, 1, ours.action_space.shape).astype(np.float32)
        np.testing.assert_array_equal(ours.step(action)[0], theirs.step(action.astype(np.float64))[0]
                                      .astype(np.float32))
