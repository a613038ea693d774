"""Batched evaluation (agents.batched_eval, Policy.act_batch, flexsuite-eval --flex 0-8) against the one-episode
dm_env path, bit for bit."""

import dataclasses
import json

import jax
import numpy as np
import pytest

from agents import ddpg, evaluate, networks
from agents.batched_eval import evaluate_batched
from agents.config import make_config
from agents.policy import Policy, load_policy
from agents.run_dir import read_config
from flexsuite import rollout, suite
from flexsuite.batched import BatchedEnv
from flexsuite.levels import parse_levels


def _random_policy(domain, task, seed=0, batch_norm=False):
    """(Policy, Config) of a freshly initialised actor (16 x 16) whose actions vary with the observation: its
    output layer is drawn in +-1 instead of +-3e-3, its batch-norm statistics (when on) are not the identity."""
    cfg = make_config(domain=domain, task=task, actor_hidden=(16, 16), critic_hidden=(16, 16), final_init=1.0,
                      batch_norm=batch_norm)
    env = suite.load(domain, task, task_kwargs=dict(flex=4, sensors=cfg.sensors, random=0))
    obs_spec, action_spec = env.observation_spec(), env.action_spec()
    obs_dim = sum(int(np.prod(s.shape)) for s in obs_spec.values())
    hp = ddpg.DDPGHyperparams.from_config(cfg)
    actor = ddpg.init_actor(jax.random.PRNGKey(seed), obs_dim, int(np.prod(action_spec.shape)), hp)
    stats = [{"mean": s["mean"] + 0.1, "var": s["var"] * 2.0} for s in actor.stats]
    return Policy(actor.params, stats, action_spec, obs_spec), cfg


def _episode_by_episode(policy, cfg, level, episodes, seed):
    """The reference: episode k on its own suite.load(random=seed + k) environment, Policy.__call__ per step."""
    results = []
    for k in range(episodes):
        env = suite.load(cfg.domain, cfg.task, task_kwargs=dict(flex=level, sensors=cfg.sensors, random=seed + k,
                                                                version=cfg.tasks_version))
        results.append(rollout.run_episode(env, rollout.observation_policy(policy)))
        env.close()
    return results


def _assert_same_as_episode_by_episode(policy, cfg, levels, episodes, seed):
    rows = evaluate_batched([(policy, cfg)], levels, episodes, seed=seed)
    assert [r.level for r in rows] == list(levels)
    for row in rows:
        reference = _episode_by_episode(policy, cfg, row.level, episodes, seed)
        np.testing.assert_array_equal(row.returns, [r.episode_return for r in reference])
        np.testing.assert_array_equal(row.lengths, [r.length for r in reference])
        if reference[0].success is None:
            assert row.successes is None
        else:
            np.testing.assert_array_equal(row.successes, [r.success for r in reference])
        assert row.outcomes.keys() == reference[0].outcomes.keys()
        for name in row.outcomes:
            np.testing.assert_array_equal(row.outcomes[name], [r.outcomes[name] for r in reference])
    return rows


def test_act_batch_rows_equal_the_one_observation_policy_bit_for_bit():
    for batch_norm in (False, True):
        policy, _ = _random_policy("flex_thrower", "throw", batch_norm=batch_norm)
        env = BatchedEnv("flex_thrower", "throw", flex=[0, 4, 8, 8, 2], seeds=[0, 1, 2, 3, 4])
        timestep = env.reset()
        for _ in range(5):
            actions = policy.act_batch(timestep.observation)
            one_by_one = np.stack([policy({k: v[i] for k, v in timestep.observation.items()}) for i in range(5)])
            assert actions.shape == (5, *env.action_spec().shape)
            np.testing.assert_array_equal(actions, one_by_one)
            assert np.ptp(actions, axis=0).max() > 1e-3  # the rows differ: the test compares real actions
            np.testing.assert_array_equal(policy.act_batch(policy.flatten.batch(timestep.observation)), actions)
            timestep = env.step(actions)
        env.close()
    # a 400 x 300 actor, where a plain (N, d) @ W product differs from the per-row one in the last bits
    params, _ = networks.init_actor(jax.random.PRNGKey(1), 9, 2, (400, 300), final_init=1.0)
    params = networks.to_numpy(params)
    obs = np.random.RandomState(0).randn(300, 9).astype(np.float32)
    one, batch = networks.numpy_actor(params), networks.numpy_actor_batch(params)
    np.testing.assert_array_equal(batch(obs), np.stack([one(x) for x in obs]))


def test_flattener_batch_checks_the_rows():
    policy, _ = _random_policy("flex_reacher", "reach")
    obs = {k: np.zeros((3, *s.shape)) for k, s in suite.load("flex_reacher", "reach").observation_spec().items()}
    assert policy.flatten.batch(obs).shape == (3, policy.flatten.dim)
    obs[next(iter(obs))] = np.zeros((2, *obs[next(iter(obs))].shape[1:]))
    with pytest.raises(ValueError, match="one row per observation"):
        policy.flatten.batch(obs)


@pytest.mark.parametrize("domain,task,levels,episodes,actor_seed", [
    ("flex_reacher", "reach", (0, 4, 8), 3, 2),   # episodes of 200 steps and others ending early at the goal
    ("flex_thrower", "throw", (0, 8), 3, 1),      # an actor that throws (success True)
    ("flex_ant", "walk", (0, 8), 2, 0),           # no success notion: None
])
def test_batched_evaluation_equals_episode_by_episode(domain, task, levels, episodes, actor_seed):
    """On tasks version 1, where these random actors end some reach episodes early and throw the puck past
    its 0.1 m success (version 2's batch is the suite's too: tests/test_batched.py)."""
    policy, cfg = _random_policy(domain, task, seed=actor_seed)
    cfg = dataclasses.replace(cfg, tasks_version=1)
    rows = _assert_same_as_episode_by_episode(policy, cfg, levels, episodes, seed=5)
    assert all(r.seed == 5 and len(r.returns) == episodes for r in rows)
    lengths = np.concatenate([r.lengths for r in rows])
    if domain == "flex_reacher":  # early ends beside full episodes: the auto-reset rows were ignored
        assert lengths.min() < 200 and lengths.max() == 200
    if domain == "flex_thrower":
        assert all(r.successes.all() for r in rows) and all(r.outcomes["puck_displacement"].min() > 0 for r in rows)
    if domain == "flex_ant":
        assert all(r.successes is None for r in rows)


def test_trained_run_at_three_levels_and_two_policies_of_one_task(reference):
    policy = load_policy(reference)
    cfg = read_config(reference)
    _assert_same_as_episode_by_episode(policy, cfg, (0, 4, 8), 2, seed=0)
    other, _ = _random_policy("flex_reacher", "stay", seed=3)
    rows = evaluate_batched([reference, (other, cfg)], [8, 0], 2, seed=0)
    assert [(r.source, r.level) for r in rows] == [(str(reference), 8), (str(reference), 0), ("policy 1", 8),
                                                   ("policy 1", 0)]
    alone = evaluate_batched([(other, cfg)], [8, 0], 2, seed=0)  # sharing a batch changes nothing
    for a, b in zip(rows[2:], alone, strict=True):
        np.testing.assert_array_equal(a.returns, b.returns)
    assert not np.array_equal(rows[0].returns, rows[2].returns)


@pytest.mark.parametrize("kwargs,message", [
    (dict(levels=[9]), "unknown flex level 9"), (dict(levels=[]), "no levels given"),
    (dict(levels=[1, 1]), "must not repeat"), (dict(episodes=0), "episodes must be a positive integer"),
    (dict(seed=-1), "seed must be an integer"), (dict(seed=2**32 - 2, episodes=3), "seed must be an integer"),
    (dict(which="worst"), "valid: best, latest"),
])
def test_bad_arguments(reference, kwargs, message):
    with pytest.raises(ValueError, match=message):
        evaluate_batched([reference], **{"levels": [0], "episodes": 1, **kwargs})


def test_eval_cli_levels_end_to_end(reference, tmp_path, capsys):
    out = tmp_path / "sub" / "levels.json"
    assert evaluate.main([str(reference), "--flex", "0,4,8", "--episodes", "2", "--seed", "3",
                          "--threads", "2", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert json.loads(out.read_text()) == printed
    assert printed["seed"] == 3 and printed["episodes"] == 2 and printed["checkpoint"] == "best"
    assert [row["flex"] for row in printed["levels"]] == [0, 4, 8]
    expected = evaluate_batched([reference], [0, 4, 8], 2, seed=3)
    for row, cell in zip(printed["levels"], expected, strict=True):
        assert row["returns"] == cell.returns.tolist()
        assert row["return"] == pytest.approx(float(np.mean(cell.returns)))
        assert 0.0 <= row["success_rate"] <= 1.0
    assert evaluate.main([str(reference), "--flex", "0-2", "--episodes", "1"]) == 0
    assert [row["flex"] for row in json.loads(capsys.readouterr().out)["levels"]] == [0, 1, 2]


@pytest.mark.parametrize("levels,message", [
    ("9", "unknown flex level 9"), ("-1", "unknown flex level -1"), ("a", "cannot read the level 'a'"),
    ("0,4,0", "level 0 is given twice"), ("0-3,2", "level 2 is given twice"), ("", "no levels given"),
    ("5-2", "is empty"),
])
def test_eval_cli_bad_levels_one_line_exit_2_nothing_written(reference, tmp_path, capsys, levels, message):
    out = tmp_path / "x.json"
    assert evaluate.main([str(reference), "--episodes", "1", "--out", str(out), f"--flex={levels}"]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.startswith("flexsuite-eval: error: ") and "\n" not in err and message in err
    assert "valid levels are the integers 0..8" in err
    assert captured.out == "" and not out.exists()


@pytest.mark.parametrize("args,message", [
    (["--levels", "0", "4"], "--levels is not an argument: give the levels to --flex"),
    (["--levels", "0", "--flex", "4"], "give the levels to --flex, as flexsuite-train takes them"),
    (["--threads", "2"], "--threads applies to the evaluation of several levels"),
    (["--flex", "4", "--threads", "2"], "--threads applies to the evaluation of several levels"),
    (["--flex", "0,8", "--threads", "-1"], "argument --threads"),
])
def test_eval_cli_levels_with_other_flags(reference, tmp_path, capsys, args, message):
    out = tmp_path / "x.json"
    assert evaluate.main([str(reference), "--episodes", "1", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err and not out.exists()


def test_parse_levels_lists_and_ranges():
    assert parse_levels(["0-8"]) == tuple(range(9))
    assert parse_levels(["8", "0-1", "4"]) == (8, 0, 1, 4)
    for bad in (["0-9"], ["1.5"], [""], ["1-"], ["3--4"]):
        with pytest.raises(ValueError, match=r"valid levels are the integers 0\.\.8"):
            parse_levels(bad)


def test_dm_control_policies_and_other_items_are_refused(reference):
    policy = load_policy(reference)
    cartpole = make_config(suite="dm_control", domain="cartpole", task="balance")
    with pytest.raises(ValueError, match="flexsuite tasks only; policy 0 is a dm_control run"):
        evaluate_batched([(policy, cartpole)], [0], 1)
    with pytest.raises(ValueError, match=r"must be a run directory \(str or Path\) or a \(Policy, Config\) pair"):
        evaluate_batched([policy], [0], 1)
    with pytest.raises(ValueError, match="no policies given"):
        evaluate_batched([], [0], 1)


@pytest.mark.parametrize("domain,task,level", [("flex_reacher", "reach", 0), ("flex_thrower", "throw", 8)])
def test_one_environment_is_a_vector_of_one_its_episodes_back_to_back(domain, task, level):
    """`agents.policy.evaluate` on one environment: the numbers of `run_episode` run back to back on it
    (reach at level 0 ends early, so episodes of several lengths follow one another), and the environment
    left where that loop leaves it (its next episode is the same)."""
    from agents.policy import evaluate as evaluate_policy

    policy, cfg = _random_policy(domain, task, seed=3)
    env, again = (suite.load(domain, task, task_kwargs=dict(flex=level, sensors=cfg.sensors, random=7))
                  for _ in range(2))
    result = evaluate_policy(env, policy, episodes=4)
    episodes = [rollout.run_episode(again, rollout.observation_policy(policy)) for _ in range(4)]
    returns = [e.episode_return for e in episodes]
    assert result["return"] == float(np.mean(returns)) and result["return_std"] == float(np.std(returns))
    assert result["success"] == float(np.mean([e.success for e in episodes])) and result["episodes"] == 4
    assert result["outcomes"] == {k: float(np.mean([e.outcomes[k] for e in episodes])) for k in episodes[0].outcomes}
    if task == "reach":
        assert len({e.length for e in episodes}) > 1, "no early end: the back-to-back path went untested"
    following = [rollout.run_episode(e, rollout.observation_policy(policy)).episode_return for e in (env, again)]
    assert following[0] == following[1]


def test_a_dm_control_environment_is_a_vector_of_one_too():
    """A dm_control task (no success, no outcomes) through the same loop, against `run_episode`."""
    from dm_control import suite as dm_suite

    from agents.policy import evaluate as evaluate_policy
    from flexsuite.vector import SyncVectorEnv

    env, again = (dm_suite.load("cartpole", "balance", task_kwargs=dict(random=1)) for _ in range(2))
    push = lambda observation: np.array([0.3 * np.tanh(observation["velocity"][0])])  # noqa: E731
    result = evaluate_policy(env, push, episodes=2)
    returns = [rollout.run_episode(again, rollout.observation_policy(push)).episode_return for _ in range(2)]
    assert result["return"] == float(np.mean(returns)) and result["success"] is None and result["outcomes"] == {}
    with pytest.raises(ValueError, match="other specs"):
        SyncVectorEnv([env, suite.load("flex_reacher", "stay")])
