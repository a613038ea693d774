"""`flexsuite.batched.BatchedEnv` against the suite's own environments: the same episodes, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from dm_control.rl.control import PhysicsError

from flexsuite import suite
from flexsuite.batched import FIRST, LAST, MID, BatchedEnv
from flexsuite.sensors import constant_channels
from flexsuite.tasks.base import EPISODE_STEPS

# Levels and seeds mixed in one BatchedEnv: levels 0, 1 and 8, a level repeated, and a seed repeated at another
# level. `reach` has more rigid arms: random actions reach the goal in about a quarter of level-0 episodes.
MIXES = {
    "reach": ([0, 8, 0, 1, 0, 0], [3, 4, 5, 6, 7, 8]),
    "stay": ([0, 8, 1, 8], [3, 4, 5, 3]),
    "throw": ([0, 8, 1, 8], [3, 4, 5, 3]),
    "walk": ([8, 0, 1], [3, 4, 5]),
}
DOMAINS = {"reach": "flex_reacher", "stay": "flex_reacher", "throw": "flex_thrower", "walk": "flex_ant"}
STEPS = 450  # two resets in every simulation


def run_side_by_side(task: str, sensors: str, steps: int = STEPS, mix: tuple[list, list] | None = None,
                     **task_kwargs):
    """Steps a BatchedEnv and one suite environment per simulation under the same random actions, asserting
    identical timesteps; returns the (step, simulation) pairs of early (terminal) ends."""
    levels, seeds = mix or MIXES[task]
    domain = DOMAINS[task]
    batched = BatchedEnv(domain, task, flex=levels, sensors=sensors, seeds=seeds, **task_kwargs)
    references = [suite.load(domain, task, task_kwargs=dict(flex=level, sensors=sensors, random=seed, **task_kwargs))
                  for level, seed in zip(levels, seeds, strict=True)]
    spec = references[0].observation_spec()
    assert {k: (v.shape, v.dtype) for k, v in batched.observation_spec().items()} == {
        k: (v.shape, v.dtype) for k, v in spec.items()}
    rng = np.random.default_rng(0)  # reaches the goal early in 9 reach episodes
    shape = (len(seeds), *batched.action_spec().shape)
    batch_step, ref_steps = batched.reset(), [env.reset() for env in references]
    early, lengths = [], np.zeros(len(seeds), dtype=int)
    for t in range(steps):
        assert set(batch_step.observation) == set(spec)
        for key, value in batch_step.observation.items():
            assert value.dtype == spec[key].dtype and value.shape == (len(seeds), *spec[key].shape)
            np.testing.assert_array_equal(value, np.stack([ts.observation[key] for ts in ref_steps]), err_msg=key)
        np.testing.assert_array_equal(batch_step.step_type, [int(ts.step_type) for ts in ref_steps])
        first = batch_step.first()
        assert np.isnan(batch_step.reward[first]).all() and np.isnan(batch_step.discount[first]).all()
        np.testing.assert_array_equal(batch_step.reward[~first], [ts.reward for ts in ref_steps if not ts.first()])
        np.testing.assert_array_equal(batch_step.discount[~first],
                                      [ts.discount for ts in ref_steps if not ts.first()])
        lengths = np.where(first, 0, lengths + 1)
        last = batch_step.last()
        if last.any() or t % 100 == 0:
            check_task_interface(batched, references)
        early += [(t, i) for i in np.flatnonzero(last & (lengths < EPISODE_STEPS))]
        actions = rng.uniform(-1.5, 1.5, shape)  # beyond the spec: clipped for the costs
        batch_step = batched.step(actions)
        ref_steps = [env.step(action) for env, action in zip(references, actions, strict=True)]
    batched.close()
    return early, batch_step


def check_task_interface(batched: BatchedEnv, references) -> None:
    diagnostics = batched.diagnostics()
    for i, env in enumerate(references):
        expected = env.task.diagnostics(env.physics)
        assert set(diagnostics) == set(expected)
        for key, value in expected.items():
            np.testing.assert_array_equal(diagnostics[key][i], value, err_msg=key)
        for key, value in env.task.outcomes(env.physics).items():
            assert batched.outcomes()[key][i] == value
    np.testing.assert_array_equal(batched.end_effector(), np.stack([env.task.end_effector(env.physics)
                                                                    for env in references]))
    assert batched.end_effector_name == type(references[0].task).END_EFFECTOR
    assert batched.units() == references[0].task.units()
    assert batched.constant_channels() == constant_channels(references[0])
    success = batched.success()
    verdicts = [env.task.success(env.physics) for env in references]
    if verdicts[0] is None:
        assert success is None
    else:
        np.testing.assert_array_equal(success, verdicts)


@pytest.mark.parametrize("sensors", ["angles", "imu", "both", "imu_orientation"])
@pytest.mark.parametrize("task", ["reach", "stay", "throw", "walk"])
def test_batched_episodes_are_the_suites_bit_for_bit(task, sensors):
    early, _ = run_side_by_side(task, sensors)
    if task == "reach":  # the goal ends some episodes early (discount 0) and only that simulation resets
        assert early, "no reach episode ended at the goal; the early-termination path went untested"


@pytest.mark.parametrize("task", ["reach", "throw"])
def test_goal_task_inputs_are_the_suites_bit_for_bit(task):
    run_side_by_side(task, "angles", steps=230, mix=([0, 8, 4], [1, 2, 3]), task_inputs="goal")


@pytest.mark.parametrize("version", [1, 2])
@pytest.mark.parametrize("task", ["stay", "throw"])
def test_each_tasks_version_is_the_suites_bit_for_bit(task, version):
    """A level means the tasks version's spring in a batch as in the suite (its ladder, not version 1's)."""
    run_side_by_side(task, "angles", steps=230, mix=([0, 8, 4], [1, 2, 3]), version=version)


@pytest.mark.slow
@pytest.mark.parametrize("task", ["reach", "stay", "throw", "walk"])
def test_every_level_is_the_suites_bit_for_bit(task):
    levels = list(range(9))
    kwargs = dict(terminate_when_unhealthy=False) if task == "walk" else {}
    run_side_by_side(task, "both", steps=650, mix=(levels, [10 + level for level in levels]), **kwargs)


def test_an_early_end_resets_only_its_simulation():
    levels, seeds = MIXES["reach"]
    env = BatchedEnv("flex_reacher", "reach", flex=levels, seeds=seeds)
    rng = np.random.default_rng(0)  # reaches the goal early in 9 reach episodes
    env.reset()
    for _ in range(EPISODE_STEPS - 1):
        timestep = env.step(rng.uniform(-1.5, 1.5, (len(seeds), 1)))
        ended = timestep.last()
        if ended.any():
            assert (timestep.discount[ended] == 0.0).all()  # at the goal: terminal
            assert env.success()[ended].all()
            actions = np.where(ended[:, None], np.nan, 0.0)  # the resetting rows' actions are ignored
            following = env.step(actions)
            assert (following.step_type[ended] == FIRST).all() and (following.step_type[~ended] == MID).all()
            assert np.isnan(following.reward[ended]).all() and np.isfinite(following.reward[~ended]).all()
            return
    pytest.fail("no simulation reached its goal before the time limit")


def test_threads_give_identical_results():
    results = []
    for threads in (1, 2):
        env = BatchedEnv("flex_thrower", "throw", flex=[0, 8, 4, 8, 1], seeds=[9, 8, 7, 6, 5], sensors="both",
                         threads=threads)
        rng = np.random.default_rng(2)
        steps = [env.reset()]
        steps += [env.step(rng.uniform(-1, 1, (5, 1))) for _ in range(220)]
        results.append((steps, env.diagnostics()))
    (one, diag_one), (two, diag_two) = results
    for a, b in zip(one, two, strict=True):
        np.testing.assert_array_equal(a.step_type, b.step_type)
        np.testing.assert_array_equal(a.reward, b.reward)
        np.testing.assert_array_equal(a.discount, b.discount)
        for key in a.observation:
            np.testing.assert_array_equal(a.observation[key], b.observation[key])
    for key in diag_one:
        np.testing.assert_array_equal(diag_one[key], diag_two[key])
    assert (one[-1].step_type == MID).all() and (one[201].step_type == FIRST).all()


def test_step_before_reset_starts_every_episode():
    env = BatchedEnv("flex_reacher", "stay", flex=4, seeds=0, n=3)
    assert env.seeds == (0, 1, 2)
    timestep = env.step(np.full((3, 1), np.nan))  # every row resets: actions ignored
    assert (timestep.step_type == FIRST).all()
    reference = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, random=2)).reset()
    np.testing.assert_array_equal(timestep.observation["tip_to_goal"][2], reference.observation["tip_to_goal"])
    assert (env.step(np.zeros((3, 1))).step_type == MID).all()
    env.close()
    with pytest.raises(ValueError, match="closed"):
        env.reset()


def test_an_unhealthy_ant_ends_its_episode_with_discount_zero():
    # The ant rarely falls by itself, so both sides start simulation 0 upside down, 0.5 m up (unhealthy).
    env = BatchedEnv("flex_ant", "walk", flex=[8, 8], seeds=[0, 1])
    reference = suite.load("flex_ant", "walk", task_kwargs=dict(flex=8, random=0))
    env.reset(), reference.reset()
    flipped = np.array([0.5, 0.0, 1.0, 0.0, 0.0])  # torso z, then the quaternion (w, x, y, z): half a turn about x
    group = env._groups[0]  # the one level's batch; row 0 is simulation 0
    group.batch.bind("qpos")[0, 2:7] = flipped
    group.batch.forward([0])
    reference.physics.data.qpos[2:7] = flipped
    reference.physics.forward()
    timestep, ref = env.step(np.zeros((2, 8))), reference.step(np.zeros(8))
    assert ref.last() and ref.discount == 0.0
    assert timestep.step_type[0] == LAST and timestep.discount[0] == 0.0 and timestep.reward[0] == ref.reward
    assert timestep.step_type[1] == MID and timestep.discount[1] == 1.0
    assert env.step(np.zeros((2, 8))).step_type.tolist() == [FIRST, MID]


@pytest.mark.parametrize("kwargs, message", [
    (dict(flex=4, seeds=[]), "at least one simulation"),
    (dict(flex=4, seeds=0, n=0), "at least one simulation"),
    (dict(flex=[0, 4], seeds=[1, 2, 3]), "inconsistently"),
    (dict(flex=[0, 4, 8], seeds=0, n=2), "inconsistently"),
    (dict(flex=9, seeds=[0]), "valid levels are the integers 0..8"),
    (dict(flex=[0, 0.5], seeds=[0, 1]), "no pseudo-joint.*integer level 0..8"),
    (dict(flex="4", seeds=[0]), "valid flex values are an integer level 0..8"),
    (dict(flex=[4, {"period": -1, "damping_ratio": 0.1}], seeds=[0, 1]), "periods and time constants are >= 0"),
    (dict(flex=np.array([0, 4]), seeds=np.array([0, 1, 2])), "inconsistently"),
    (dict(flex=4, seeds=[0], sensors="sonar"), "valid sensor sets are"),
    (dict(flex=4, seeds=[-1]), "out of range"),
    (dict(flex=4, seeds=[0], threads=-1), "threads must be"),
    (dict(flex=4, seeds=[0], random=0), "give seeds"),
    (dict(flex=4, seeds=[0], terminate_when_unhealthy=True), "does not apply to flex_reacher/reach"),
])
def test_bad_arguments_raise_naming_the_valid_choices(kwargs, message):
    with pytest.raises(ValueError, match=message):
        BatchedEnv("flex_reacher", "reach", **kwargs)


def test_unknown_domain_and_task_raise_the_suites_messages():
    with pytest.raises(ValueError, match="valid domains are"):
        BatchedEnv("flex_spinner", "spin", flex=4, seeds=[0])
    with pytest.raises(ValueError, match="valid tasks are"):
        BatchedEnv("flex_reacher", "throw", flex=4, seeds=[0])


def test_bad_actions_raise_naming_the_shape_or_the_simulations():
    env = BatchedEnv("flex_reacher", "stay", flex=[0, 4, 8], seeds=[0, 1, 2])
    env.reset()
    with pytest.raises(ValueError, match=r"\(3, 1\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match=r"\(3, 1\)"):
        env.step(np.zeros((2, 1)))
    bad = np.zeros((3, 1))
    bad[1, 0], bad[2, 0] = np.nan, np.inf
    with pytest.raises(ValueError, match=r"simulations \[1, 2\]"):
        env.step(bad)
    assert (env.step(np.zeros((3, 1))).step_type == MID).all()  # a refused step changed nothing


def test_an_invalid_physics_state_raises_physics_error_naming_the_simulation():
    env = BatchedEnv("flex_reacher", "stay", flex=[4, 4, 0], seeds=[0, 1, 2])
    env.reset()
    env._groups[1].batch.bind("qvel")[1, 0] = np.nan  # level 4's second row: simulation 1
    with pytest.raises(PhysicsError, match=r"simulations \[1\].*BADQVEL"):
        env.step(np.zeros((3, 1)))
    reference = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, random=1))  # as the suite's does
    reference.reset()
    reference.physics.data.qvel[0] = np.nan
    with pytest.raises(PhysicsError, match="BADQVEL"):
        reference.step(np.zeros(1))


def test_resetting_only_the_ended_simulations_matches_the_suite():
    """The trainer's pattern: step every simulation, then `reset(ended)` in the same call: the reset rows are
    the suite environments' next episodes, and the next step steps every simulation."""
    levels, seeds = MIXES["reach"]
    env = BatchedEnv("flex_reacher", "reach", flex=levels, seeds=seeds)
    references = [suite.load("flex_reacher", "reach", task_kwargs=dict(flex=level, random=seed))
                  for level, seed in zip(levels, seeds, strict=True)]
    observations = env.reset().observation["tip_to_goal"]
    for ref in references:
        ref.reset()
    rng = np.random.default_rng(0)
    resets = early = 0
    for _ in range(2 * EPISODE_STEPS):
        actions = rng.uniform(-1, 1, (len(seeds), 1))
        timestep = env.step(actions)
        ref_steps = [ref.step(a) for ref, a in zip(references, actions, strict=True)]
        assert (timestep.step_type != FIRST).all()  # every simulation stepped
        np.testing.assert_array_equal(timestep.observation["tip_to_goal"],
                                      [ts.observation["tip_to_goal"] for ts in ref_steps])
        ended = np.flatnonzero(timestep.last())
        if not ended.size:
            continue
        first = env.reset(ended)
        assert first.first().all() and first.reward.shape == (ended.size,) and np.isnan(first.reward).all()
        np.testing.assert_array_equal(first.observation["tip_to_goal"],
                                      [references[i].reset().observation["tip_to_goal"] for i in ended])
        early += int((~timestep.discount[ended].astype(bool)).sum())
        resets += ended.size
    assert early and resets > early  # goals reached as well as time limits
    assert observations.shape == (len(seeds), 2)
    assert env.reset([]).observation["tip_to_goal"].shape == (0, 2)


@pytest.mark.parametrize("task", ["reach", "throw", "walk"])
def test_a_saved_simulation_state_continues_bit_for_bit(task):
    levels, seeds = MIXES[task]
    domain = DOMAINS[task]
    env, copy = (BatchedEnv(domain, task, flex=levels, seeds=seeds) for _ in range(2))
    shape = (len(seeds), *env.action_spec().shape)
    rng = np.random.default_rng(1)
    env.reset()
    for _ in range(30):
        env.step(rng.uniform(-1, 1, shape))
    for i in range(len(seeds)):
        copy.set_simulation_state(i, env.simulation_state(i))
    for _ in range(EPISODE_STEPS + 20):  # past the time limit: the resets draw from the restored streams
        actions = rng.uniform(-1, 1, shape)
        a, b = env.step(actions), copy.step(actions)
        np.testing.assert_array_equal(a.step_type, b.step_type)
        np.testing.assert_array_equal(a.reward, b.reward)
        for key in a.observation:
            np.testing.assert_array_equal(a.observation[key], b.observation[key], err_msg=key)
    for key, value in env.diagnostics().items():
        np.testing.assert_array_equal(value, copy.diagnostics()[key], err_msg=key)


def test_a_simulation_state_of_another_level_or_task_is_refused():
    env = BatchedEnv("flex_reacher", "stay", flex=[0, 8], seeds=[0, 1])
    env.reset()
    with pytest.raises(ValueError, match="another task or flexibility level"):
        env.set_simulation_state(0, env.simulation_state(1))  # level 8 has the pseudo-joint, level 0 has none
    thrower = BatchedEnv("flex_thrower", "throw", flex=0, seeds=0)
    thrower.reset()
    with pytest.raises(ValueError, match="has the entries"):
        env.set_simulation_state(0, thrower.simulation_state(0))


@pytest.mark.parametrize("ids, message", [([0, 0], "distinct integers"), ([3], r"\[0, 3\)"), ([[0]], "a list of"),
                                          ([0.5], "a list of")])
def test_bad_reset_ids_raise_naming_the_valid_ones(ids, message):
    env = BatchedEnv("flex_reacher", "stay", flex=4, seeds=0, n=3)
    with pytest.raises(ValueError, match=message):
        env.reset(ids)


# Randomised tasks (`flexsuite.flexibility`): the spring and the arm's tip payload drawn per episode, the levels
# in every form (None: the default, as flex_range needs), mixed in one BatchedEnv.
RANDOMISED = {
    "stay": (([None, None, None], [3, 4, 3]), dict(flex_range=(1, 8), payload_range=(0.0, 0.02))),
    "throw": (([3.5, {"period": 0.2, "damping_ratio": 0.05}, 0, 3.5], [3, 4, 5, 6]), dict(payload=0.01)),
    "walk": (([2, 7.5], [3, 4]), dict(period_range=(0.05, 0.18), terminate_when_unhealthy=False)),
}


@pytest.mark.parametrize("task", list(RANDOMISED))
def test_randomised_episodes_are_the_suites_bit_for_bit(task):
    mix, kwargs = RANDOMISED[task]
    run_side_by_side(task, "both", steps=EPISODE_STEPS + 30, mix=mix, **kwargs)


def test_each_simulation_draws_its_own_spring_and_its_saved_state_carries_it():
    kwargs = dict(flex_range=(1, 8), payload_range=(0.0, 0.02))
    env = BatchedEnv("flex_reacher", "stay", seeds=[0, 1, 0], **kwargs)
    copy = BatchedEnv("flex_reacher", "stay", seeds=[10, 11], **kwargs)
    env.reset(), copy.reset()
    drawn = env.diagnostics()
    assert drawn["flex_period"][0] == drawn["flex_period"][2] != drawn["flex_period"][1]
    assert np.isnan(env.levels).all()
    rng = np.random.default_rng(2)
    for _ in range(30):
        env.step(rng.uniform(-1, 1, (3, 1)))
    state = env.simulation_state(1)
    assert {"model_jnt_stiffness", "model_dof_damping", "model_body_mass", "parameter_flex_period",
            "parameter_flex_payload"} <= set(state)
    copy.set_simulation_state(0, state)
    assert copy.diagnostics()["flex_stiffness"][0] == env.diagnostics()["flex_stiffness"][1]
    for _ in range(EPISODE_STEPS):  # past the episode's end: the next draw comes from the restored stream
        actions = rng.uniform(-1, 1, (3, 1))
        a, b = env.step(actions), copy.step(actions[[1, 0]])
        np.testing.assert_array_equal(a.observation["arm/base_angle"][1], b.observation["arm/base_angle"][0])
        np.testing.assert_array_equal(a.reward[1], b.reward[0])
    for key, value in env.diagnostics().items():
        np.testing.assert_array_equal(value[1], copy.diagnostics()[key][0], err_msg=key)


def test_complex_string_and_object_actions_are_refused_not_cast():
    env = BatchedEnv("flex_reacher", "stay", flex=4, seeds=[0, 1])
    env.reset()
    for actions in (np.full((2, 1), 0.5 + 0.5j), np.full((2, 1), "0.5"), np.array([[None], [0.5]], dtype=object)):
        with pytest.raises(ValueError, match=r"actions must be real numbers.*got an array of dtype"):
            env.step(actions)
    env.step(np.zeros((2, 1), dtype=np.float32))  # real dtypes of any width, integers and booleans step
    env.step(np.zeros((2, 1), dtype=int))


def test_a_state_of_another_task_on_the_same_model_is_refused():
    stay = BatchedEnv("flex_reacher", "stay", flex=4, seeds=0)
    reach = BatchedEnv("flex_reacher", "reach", flex=4, seeds=0)
    stay.reset(), reach.reset()
    state = stay.simulation_state(0)
    assert state["integration"].shape == reach.simulation_state(0)["integration"].shape  # the same model
    before = reach.simulation_state(0)
    with pytest.raises(ValueError, match="a simulation state of flex_reacher/stay cannot continue in a "
                                         "flex_reacher/reach simulation"):
        reach.set_simulation_state(0, state)
    after = reach.simulation_state(0)
    assert all(np.array_equal(before[k], after[k]) for k in before)  # nothing was written
    legacy = {k: v for k, v in reach.simulation_state(0).items() if k != "task"}  # saved before states named it
    reach.set_simulation_state(0, legacy)


@pytest.mark.parametrize("steps", [-5, 1e12, EPISODE_STEPS + 1, 2.5, np.array([3, 4])])
def test_a_state_with_steps_outside_the_episode_is_refused(steps):
    env = BatchedEnv("flex_reacher", "reach", flex=4, seeds=0)
    env.reset()
    state = {**env.simulation_state(0), "steps": np.array(steps)}
    with pytest.raises(ValueError, match=rf"steps .* an integer in \[0, {EPISODE_STEPS}\]"):
        env.set_simulation_state(0, state)
    for ok in (0, EPISODE_STEPS):
        env.set_simulation_state(0, {**env.simulation_state(0), "steps": np.array(ok)})
