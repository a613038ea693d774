"""flexsuite.gym: the Gymnasium environments equal the dm_env ones (observations, rewards, ends) bit for bit,
seed as Gymnasium prescribes, pass Gymnasium's checker (its default call too, without a display), flatten
observations as Gymnasium's Dict spaces do, leave truncation to the registered TimeLimit, make with any render
mode and explain at render() why they cannot render, refuse copies clearly, and the vector environment equals
the single ones row by row."""

from __future__ import annotations

import copy
import os
import pickle
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="gymnasium is not installed (pip install -e '.[gym]')")

from gymnasium.error import ResetNeeded  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

from flexsuite import suite  # noqa: E402
from flexsuite._gl import rendering_status  # noqa: E402
from flexsuite.gym import FlexEnv, FlexVectorEnv, env_id, register_envs  # noqa: E402
from flexsuite.tasks import reacher  # noqa: E402
from flexsuite.tasks.base import EPISODE_STEPS  # noqa: E402
from tests.helpers.rendering import run_with_egl  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TASKS = list(suite.ALL_TASKS)
IDS = [f"{d}/{t}" for d, t in TASKS]
UNBOUNDED_BOX = ("observation space minimum value is -infinity", "observation space maximum value is infinity")


def _make(domain: str, task: str, **kwargs):
    return gymnasium.make(env_id(domain, task), **kwargs)


def _flat(observation: dict, spec: dict) -> np.ndarray:
    """The dm_env observation flattened as the documented order says: keys sorted, each raveled."""
    return np.concatenate([np.ravel(observation[key]) for key in sorted(spec)]).astype(np.float32)


def test_ids_are_the_suite_registry_s_tasks():
    ids = register_envs()
    assert ids == ("flexsuite/FlexReacherReach-v0", "flexsuite/FlexReacherStay-v0", "flexsuite/FlexThrowerThrow-v0",
                   "flexsuite/FlexAntWalk-v0")
    assert all(name in gymnasium.registry for name in ids)
    with suite.registered("flex_twin", reacher):  # a domain added later gets its ids on the next call
        try:
            assert "flexsuite/FlexTwinStay-v0" in register_envs()
            env = gymnasium.make("flexsuite/FlexTwinStay-v0", flex=0)
            assert env.unwrapped.dm_env.task.robot.level.level == 0
            env.close()
        finally:
            for name in ("flexsuite/FlexTwinReach-v0", "flexsuite/FlexTwinStay-v0"):
                gymnasium.registry.pop(name, None)


@pytest.mark.parametrize(("domain", "task"), TASKS, ids=IDS)
def test_gymnasium_env_checker_passes(domain, task):
    env = _make(domain, task, flex=4, sensors="angles")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # with its render checks: none where this process cannot render (metadata["render_modes"] is empty),
        # rgb_array frames where it can (test_rgb_array_rendering switches an OpenGL backend on)
        check_env(env.unwrapped)
    # the only warnings: the observation Box is unbounded (velocities, accelerations have no bound)
    messages = [str(w.message) for w in caught]
    assert all(any(text in m for text in UNBOUNDED_BOX) for m in messages), messages
    env.close()


def _play(domain, task, kwargs, seed, episodes, rng):
    """Plays `episodes` episodes of random actions in the Gymnasium environment and in suite.load(random=seed)
    side by side, asserting they agree at every step; returns (terminated, truncated) episode counts."""
    env = _make(domain, task, **kwargs)
    reference = suite.load(domain, task, task_kwargs=dict(kwargs, random=seed))
    spec = reference.observation_spec()
    ends = {"terminated": 0, "truncated": 0}
    for episode in range(episodes):
        observation, info = env.reset(seed=seed if episode == 0 else None)
        timestep = reference.reset()
        np.testing.assert_array_equal(observation, _flat(timestep.observation, spec))
        steps = 0
        while True:
            action = rng.uniform(-1.0, 1.0, env.action_space.shape)
            observation, reward, terminated, truncated, info = env.step(action)
            timestep = reference.step(action)
            steps += 1
            assert observation.dtype == np.float32
            np.testing.assert_array_equal(observation, _flat(timestep.observation, spec))
            assert reward == timestep.reward
            assert terminated == (timestep.last() and timestep.discount == 0.0)
            assert truncated == (timestep.last() and timestep.discount == 1.0)
            diagnostics = reference.task.diagnostics(reference.physics)
            for key, value in diagnostics.items():
                np.testing.assert_array_equal(info[key], value)
            success = reference.task.success(reference.physics)
            assert info.get("is_success") == success
            if timestep.last():
                assert terminated != truncated
                assert truncated == (steps == EPISODE_STEPS)
                ends["terminated" if terminated else "truncated"] += 1
                break
    env.close()
    return ends


@pytest.mark.parametrize("sensors", ["both", "imu_orientation"])
@pytest.mark.parametrize(("domain", "task"), [t for t in TASKS if t != ("flex_reacher", "reach")],
                         ids=[i for i in IDS if i != "flex_reacher/reach"])
def test_same_episodes_as_the_dm_env_bit_for_bit(domain, task, sensors):
    kwargs = dict(flex=8, sensors=sensors)
    if task == "walk":
        kwargs["terminate_when_unhealthy"] = True
    ends = _play(domain, task, kwargs, seed=3, episodes=1, rng=np.random.default_rng(0))
    assert ends == {"terminated": 0, "truncated": 1}  # 200 steps, then truncated (discount 1)


def test_reach_terminates_at_the_goal_and_truncates_at_the_time_limit():
    # The rigid arm under random actions reaches the goal in about a quarter of its episodes.
    ends = _play("flex_reacher", "reach", dict(flex=0, sensors="angles"), seed=0, episodes=8,
                 rng=np.random.default_rng(1))
    assert ends["terminated"] > 0 and ends["truncated"] > 0, ends


def _rollout(env, seed, steps, rng):
    observations = [env.reset(seed=seed)[0]]
    for _ in range(steps):
        observations.append(env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))[0])
    return np.array(observations)


def test_reset_seed_is_deterministic_and_later_resets_continue_the_stream():
    env = _make("flex_reacher", "stay", flex=4)
    first = _rollout(env, 5, 10, np.random.default_rng(0))
    second = _rollout(env, None, 10, np.random.default_rng(0))  # the seed's next episode: another goal
    assert not np.array_equal(first[0], second[0])
    np.testing.assert_array_equal(_rollout(env, 5, 10, np.random.default_rng(0)), first)
    np.testing.assert_array_equal(_rollout(env, None, 10, np.random.default_rng(0)), second)
    other = _make("flex_reacher", "stay", flex=4)  # a new environment, same seed: the same episodes
    np.testing.assert_array_equal(_rollout(other, 5, 10, np.random.default_rng(0)), first)
    assert not np.array_equal(_rollout(other, 6, 0, np.random.default_rng(0))[0], first[0])
    # the second episode is suite.load(random=5)'s second one
    reference = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, random=5))
    reference.reset()
    np.testing.assert_array_equal(_flat(reference.reset().observation, reference.observation_spec()), second[0])


def test_observation_keys_and_slices_name_the_flat_observation():
    env = _make("flex_ant", "walk", sensors="both").unwrapped
    spec = env.dm_env.observation_spec()
    assert env.observation_keys == tuple(sorted(spec))
    observation, _ = env.reset(seed=0)
    reference = suite.load("flex_ant", "walk", task_kwargs=dict(sensors="both", random=0)).reset().observation
    for key, where in env.observation_slices.items():
        np.testing.assert_array_equal(observation[where], np.ravel(reference[key]).astype(np.float32))
    assert env.observation_space.shape == (sum(int(np.prod(s.shape)) for s in spec.values()),)
    assert env.action_space.shape == (8,) and env.action_space.dtype == np.float32
    assert env.dm_env.action_spec().dtype == np.float64  # the dm_env keeps its own
    assert set(env.units) >= set(env.observation_keys)


def test_step_needs_a_reset_before_and_after_an_episode():
    env = FlexEnv("flex_reacher", "stay")
    with pytest.raises(ResetNeeded):
        env.step([0.0])
    env.reset(seed=0)
    for _ in range(EPISODE_STEPS - 1):
        assert env.step([0.0])[3] is False
    assert env.step([0.0])[3] is True  # truncated at the 200th step
    with pytest.raises(ResetNeeded):
        env.step([0.0])


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(flexx=4), r"unknown keyword\(s\) \['flexx'\] .*valid keywords are \['flex', 'sensors', .*'task_inputs', "
                    r".*'render_mode'"),
    (dict(terminate_when_unhealthy=False), r"unknown keyword.*'terminate_when_unhealthy'"),
    (dict(random=0), "seed with reset"),
    (dict(flex=9), "flex"),
    (dict(sensors="eyes"), r"unknown sensor set .eyes.; valid sensor sets are"),
    (dict(render_mode="depth_array"), r"render_mode must be one of \[None, 'rgb_array'\]"),
])
def test_bad_keywords_raise_clear_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        FlexEnv("flex_reacher", "reach", **kwargs)
    if "render_mode" not in kwargs:  # gymnasium.make warns of an undeclared render mode first
        with pytest.raises(ValueError, match=message):
            _make("flex_reacher", "reach", **kwargs)


def test_bad_seeds_and_options_raise_clear_errors():
    env = _make("flex_reacher", "reach")
    for seed in (-1, 2**32, 1.5, True):
        with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 4294967295\]"):
            env.reset(seed=seed)
    with pytest.raises(ValueError, match="no reset options"):
        env.reset(options={"goal": 1})


NO_RENDER_SCRIPT = textwrap.dedent("""
    import gymnasium
    import pytest
    from gymnasium.utils.env_checker import check_env
    import flexsuite.gym
    from flexsuite.gym import FlexEnv
    assert FlexEnv.metadata["render_modes"] == []  # honest: this process cannot render
    for name in flexsuite.gym.register_envs():
        check_env(gymnasium.make(name))  # Gymnasium's default call, render checks included
    # what Stable-Baselines3 and sbx do with an id string: ask for rgb_array frames, then only step
    env = gymnasium.make("flexsuite/FlexReacherReach-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    for _ in range(2):  # the second call too raises cleanly (no GLFW crash)
        with pytest.raises(RuntimeError, match="(?s)rendering is off.*MUJOCO_GL=egl.*MUJOCO_GL=osmesa"):
            env.render()
    print("explained")
""")


def test_without_a_display_make_works_and_render_explains():
    """In a process without a display and MUJOCO_GL unset (flexsuite switches rendering off)."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run([sys.executable, "-c", NO_RENDER_SCRIPT], env={**env, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "explained" in done.stdout, done.stderr


ID_STRING_SCRIPT = textwrap.dedent("""
    # Stable-Baselines3's make_vec_env / maybe_make_env with an id string, with Gymnasium alone
    import gymnasium
    import numpy as np
    import flexsuite.gym  # noqa: F401
    from gymnasium.wrappers import RecordEpisodeStatistics
    name = "flexsuite/FlexReacherReach-v0"
    try:
        env = gymnasium.make(name, render_mode="rgb_array")
    except TypeError:
        env = gymnasium.make(name)
    env = RecordEpisodeStatistics(env)
    assert env.spec.max_episode_steps == 200
    assert env.action_space.dtype == np.float32 and env.observation_space.dtype == np.float32
    observation, info = env.reset(seed=0)
    lengths = []
    while len(lengths) < 2:
        observation, reward, terminated, truncated, info = env.step(env.action_space.sample())
        if terminated or truncated:
            lengths.append(int(info["episode"]["l"]))
            observation, info = env.reset()
    assert all(0 < n <= 200 for n in lengths), lengths
    vector = gymnasium.make_vec(name, num_envs=2, vectorization_mode="sync",
                                vector_kwargs=dict(autoreset_mode=gymnasium.vector.AutoresetMode.NEXT_STEP))
    vector.reset(seed=0)
    vector.step(vector.action_space.sample())
    print("trained", lengths)
""")


def test_the_id_string_path_of_sb3_and_sbx_without_a_display():
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run([sys.executable, "-c", ID_STRING_SCRIPT], env={**env, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "trained" in done.stdout, done.stderr


def test_render_mode_is_accepted_where_rendering_is_off_and_render_explains():
    if rendering_status().available:
        pytest.skip("this process can render (test_rgb_array_rendering covers it)")
    with pytest.warns(UserWarning, match="render_mode='rgb_array': MuJoCo rendering is off"):
        env = FlexEnv("flex_reacher", "stay", render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="MUJOCO_GL=egl"):
        env.render()
    assert FlexEnv.metadata["render_modes"] == [] and env.metadata["render_modes"] == ["rgb_array"]
    assert FlexEnv("flex_reacher", "stay").render() is None


RENDER_SCRIPT = textwrap.dedent("""
    import sys
    import numpy as np
    from flexsuite import suite
    try:
        probe = suite.load("flex_reacher", "stay")
        probe.physics.render(8, 8)
    except Exception as error:  # no working OpenGL backend on this machine
        print(f"no EGL rendering: {error}")
        sys.exit(77)
    import gymnasium
    from gymnasium.utils.env_checker import check_env
    import flexsuite.gym
    from flexsuite.gym import FlexEnv
    assert FlexEnv.metadata["render_modes"] == ["rgb_array"]
    check_env(gymnasium.make("flexsuite/FlexReacherStay-v0"))  # the default call re-makes it with rgb_array
    env = gymnasium.make("flexsuite/FlexReacherStay-v0", render_mode="rgb_array", width=64, height=48)
    check_env(env.unwrapped)  # with its render checks
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8, (frame.shape, frame.dtype)
    assert frame.std() > 0, "a blank frame"
    env.reset(seed=1)  # another goal, another picture
    assert not np.array_equal(env.render(), frame)
    plain = gymnasium.make("flexsuite/FlexReacherStay-v0")
    plain.reset(seed=0)
    assert plain.render() is None
    from dm_control.suite.wrappers import pixels  # dm_control's pixel wrapper over the dm_env
    wrapped = pixels.Wrapper(suite.load("flex_reacher", "stay", task_kwargs=dict(random=0)),
                             render_kwargs=dict(height=32, width=40))
    assert wrapped.reset().observation["pixels"].shape == (32, 40, 3)
    print("rendered")
""")


def test_rgb_array_rendering():
    assert "rendered" in run_with_egl(RENDER_SCRIPT).stdout


@pytest.mark.parametrize(("domain", "task", "flex", "steps", "sensors"), [
    ("flex_reacher", "reach", [0, 0, 8, 4], EPISODE_STEPS + 40, "angles"),  # goals, time limits and auto-resets
    ("flex_thrower", "throw", [4, 8], 20, "angles"),
    ("flex_ant", "walk", [0, 8], 20, "angles"),
    ("flex_reacher", "stay", [0, 8], 20, "imu_orientation"),
    ("flex_ant", "walk", [0, 8], 20, "imu_orientation"),
], ids=["reach", "throw", "walk", "stay-imu_orientation", "walk-imu_orientation"])
def test_vector_env_equals_the_single_envs_row_by_row(domain, task, flex, steps, sensors):
    n = len(flex)
    vector = gymnasium.make_vec(env_id(domain, task), num_envs=n, vectorization_mode="vector_entry_point",
                                flex=flex, sensors=sensors)
    assert vector.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    singles = [_make(domain, task, flex=level, sensors=sensors) for level in flex]
    observations, infos = vector.reset(seed=10)
    assert vector.unwrapped.seeds == tuple(range(10, 10 + n))
    for i, single in enumerate(singles):
        observation, info = single.reset(seed=10 + i)
        np.testing.assert_array_equal(observations[i], observation)
        np.testing.assert_array_equal(infos["tip_position" if task != "walk" else "torso_position"][i],
                                      info["tip_position" if task != "walk" else "torso_position"])
    rng = np.random.default_rng(2)
    ended = np.zeros(n, dtype=bool)
    counts = {"terminated": 0, "truncated": 0, "reset": 0}
    for _ in range(steps):
        actions = rng.uniform(-1.0, 1.0, vector.action_space.shape)
        observations, rewards, terminated, truncated, infos = vector.step(actions)
        for i, single in enumerate(singles):
            if ended[i]:  # NEXT_STEP autoreset: this step starts the row's next episode, its action ignored
                observation, info = single.reset()
                reward, term, trunc = 0.0, False, False
                counts["reset"] += 1
            else:
                observation, reward, term, trunc, info = single.step(actions[i])
            np.testing.assert_array_equal(observations[i], observation)
            assert (rewards[i], terminated[i], truncated[i]) == (reward, term, trunc)
            for key, value in info.items():
                np.testing.assert_array_equal(infos[key][i], value)
                assert infos["_" + key][i]
            counts["terminated"] += term
            counts["truncated"] += trunc
        ended = terminated | truncated
    if task == "reach":
        assert counts["terminated"] and counts["truncated"] and counts["reset"], counts
    vector.close()


def test_vector_env_seeds_lists_and_bad_arguments():
    vector = FlexVectorEnv("flex_reacher", "stay", num_envs=2)
    first, _ = vector.reset(seed=[7, 3])
    single = FlexEnv("flex_reacher", "stay")
    np.testing.assert_array_equal(first[1], single.reset(seed=3)[0])
    np.testing.assert_array_equal(vector.reset()[0][1], single.reset()[0])  # reset() continues the streams
    with pytest.raises(ValueError, match="a list of 2 seeds"):
        vector.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="seed must be an integer"):
        vector.reset(seed=[1, -2])
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        FlexVectorEnv("flex_reacher", "stay", num_envs=0)
    with pytest.raises(ValueError, match="does not render"):
        FlexVectorEnv("flex_reacher", "stay", num_envs=2, render_mode="rgb_array")
    with pytest.raises(ValueError, match=r"valid keywords are \['flex', 'sensors', 'version', 'flex_range', "
                                         r"'period_range', 'damping_ratio_range', 'terminate_when_unhealthy', "
                                         r"'render_mode', 'threads', 'max_episode_steps'\]"):
        FlexVectorEnv("flex_ant", "walk", num_envs=2, task_inputs="goal")
    with pytest.raises(ResetNeeded):
        FlexVectorEnv("flex_reacher", "stay", num_envs=2).step(np.zeros((2, 1)))


def test_vector_entry_point_equals_gymnasium_s_own_sync_vector_env():
    kwargs = dict(num_envs=3, flex=8, sensors="imu")
    ours = gymnasium.make_vec("flexsuite/FlexThrowerThrow-v0", vectorization_mode="vector_entry_point", **kwargs)
    sync = gymnasium.make_vec("flexsuite/FlexThrowerThrow-v0", vectorization_mode="sync", **kwargs)
    np.testing.assert_array_equal(ours.reset(seed=4)[0], sync.reset(seed=4)[0])
    rng = np.random.default_rng(3)
    for _ in range(10):
        actions = rng.uniform(-1.0, 1.0, ours.action_space.shape)
        for a, b in zip(ours.step(actions), sync.step(actions), strict=True):
            if isinstance(a, dict):
                assert set(a) == set(b)
                for key in a:
                    np.testing.assert_array_equal(a[key], b[key])
            else:
                np.testing.assert_array_equal(a, b)


def _wrappers(env) -> list[type]:
    chain = []
    while env is not env.unwrapped:
        chain.append(type(env))
        env = env.env
    return chain


def _steps_to_truncation(env, seed: int) -> int:
    env.reset(seed=seed)
    for step in range(1, 10 * EPISODE_STEPS):
        _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        assert not terminated
        if truncated:
            return step
    raise AssertionError("no truncation")


def test_the_time_limit_is_registered_and_gymnasium_s_time_limit_truncates():
    env = gymnasium.make("flexsuite/FlexReacherStay-v0")
    assert env.spec.max_episode_steps == EPISODE_STEPS == 200
    assert gymnasium.wrappers.TimeLimit in _wrappers(env)
    assert _steps_to_truncation(env, 0) == EPISODE_STEPS
    short = gymnasium.make("flexsuite/FlexReacherStay-v0", max_episode_steps=50)  # a shorter limit works truly
    assert short.spec.max_episode_steps == 50
    assert _steps_to_truncation(short, 0) == 50
    assert _steps_to_truncation(short, 1) == 50  # and the next episode starts after it
    synced = gymnasium.make_vec("flexsuite/FlexReacherStay-v0", num_envs=2, vectorization_mode="sync",
                                max_episode_steps=30)
    synced.reset(seed=0)
    truncations = [synced.step(np.zeros((2, 1), np.float32))[3] for _ in range(30)]
    assert not np.any(truncations[:-1]) and np.all(truncations[-1])


def test_the_vector_entry_point_takes_the_registered_limit_and_refuses_another():
    vector = gymnasium.make_vec("flexsuite/FlexReacherStay-v0", num_envs=2)  # make_vec passes 200 on
    assert vector.spec.max_episode_steps == EPISODE_STEPS
    assert vector.single_action_space.dtype == np.float32
    vector.close()
    for steps in (EPISODE_STEPS + 100, 50):
        with pytest.raises(ValueError, match=rf"max_episode_steps={steps}: .*vectorization_mode='sync'"):
            gymnasium.make_vec("flexsuite/FlexReacherStay-v0", num_envs=2, max_episode_steps=steps)


def test_observations_follow_gymnasium_s_dict_order():
    """The flat observation is what gymnasium.spaces.flatten makes of the dm_env observation as a Dict space
    (sorted keys, each raveled): the view of shimmy's DmControlCompatibilityV0 + FlattenObservation."""
    for domain, task in TASKS:
        env = _make(domain, task, sensors="both").unwrapped
        reference = suite.load(domain, task, task_kwargs=dict(sensors="both", random=2))
        spec = reference.observation_spec()
        space = gymnasium.spaces.Dict({key: gymnasium.spaces.Box(-np.inf, np.inf, s.shape, np.float64)
                                       for key, s in spec.items()})
        assert list(space.spaces) == sorted(spec) != list(spec) or len(spec) == 1
        assert env.observation_keys == tuple(space.spaces)
        observation, _ = env.reset(seed=2)
        expected = gymnasium.spaces.flatten(space, reference.reset().observation)
        assert expected.dtype == np.float64 and observation.dtype == np.float32
        np.testing.assert_array_equal(observation, expected.astype(np.float32))
        assert gymnasium.spaces.flatdim(space) == env.observation_space.shape[0]


@pytest.mark.parametrize("make", [
    lambda: gymnasium.make("flexsuite/FlexReacherReach-v0", flex=2),
    lambda: FlexVectorEnv("flex_reacher", "reach", num_envs=2),
    lambda: gymnasium.make_vec("flexsuite/FlexReacherReach-v0", num_envs=2),
], ids=["FlexEnv", "FlexVectorEnv", "make_vec"])
def test_copies_and_pickles_are_refused_naming_what_to_pickle(make):
    env = make()
    for attempt, target in [(copy.deepcopy, env), (pickle.dumps, env), (copy.copy, env.unwrapped)]:
        with pytest.raises(TypeError, match=r"cannot be pickled or copied.*functools.partial\(gymnasium.make"):
            attempt(target)
    if isinstance(env, gymnasium.Wrapper):  # the exact call, from the spec
        with pytest.raises(TypeError, match=r"gymnasium.make, 'flexsuite/FlexReacherReach-v0', flex=2\)"):
            pickle.dumps(env.unwrapped)
    if isinstance(env, gymnasium.vector.VectorEnv):
        with pytest.raises(TypeError, match=r"functools.partial\(gymnasium.make_vec, "):
            pickle.dumps(env)
    env.close()
