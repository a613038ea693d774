"""A worked example: a fifth task added from this file alone, with one registry call.

`flex_spinner/spin` turns the flexible arm's base a quarter turn from where it starts. This module is the
whole domain (a composer task on `FlexArm` declaring the `FlexTask` interface, a `SUITE` registry and
`MI_TASK`); ``suite.registered(DOMAIN, this module)`` adds it. The tests load it through `suite.load`, roll
it out with `flexsuite.rollout`, record it with `flexsuite.recording` (reading the `.rrd` back) and sample it
for the information analysis with `analysis.rollouts.collect_random_policy`, editing no other module.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from dm_control.utils import containers

from analysis.experiments.definitions import Budget, TaskScale
from flexsuite import rollout, suite
from flexsuite.drawables import Camera
from flexsuite.entities import FlexArena, FlexArm, arm
from flexsuite.environment import make_environment
from flexsuite.measure import baselines
from flexsuite.recording import record_episodes
from flexsuite.tasks.base import EPISODE_STEPS, FlexTask
from flexsuite.tasks.declaration import TaskDeclaration
from tests.helpers.recording import SCALARS, read_recording

DOMAIN = "flex_spinner"
GOAL_TURN = math.pi / 2  # radians of base rotation that count as success
SUITE = containers.TaggedTasks()
MI_TASK = "spin"


# The task's computations, declared once as pure functions of (data, ids, episode): the composer task and
# `BatchedEnv` both read them. The episode value "start" is the base angle at the episode's start, radians.
def turned(data, ids, episode) -> np.ndarray:
    """Base rotation since the episode started, radians, (...)."""
    return arm.base_angle(data, ids) - episode["start"]


def declaration(goal_turn: float) -> TaskDeclaration:
    """Reward 1 per step and success while the base has turned at least `goal_turn` radians."""
    def spun(data, ids, episode) -> np.ndarray:
        return turned(data, ids, episode) >= goal_turn

    return TaskDeclaration(
        robot_readers=arm.READERS,
        observations={"turned": lambda data, ids, episode: turned(data, ids, episode)[..., None]},
        reward=lambda data, ids, episode, action, last_step: spun(data, ids, episode).astype(float),
        diagnostics=lambda data, ids, episode: {**arm.diagnostics(data, ids), "turned": turned(data, ids, episode)},
        end_effector=lambda data, ids, episode: arm.site_position(data, ids, "tip_site")[..., None, :],
        success=spun)


class Spin(FlexTask):
    """Reward 1 per step while the base has turned at least `goal_turn` counter-clockwise from its start."""

    UNITS = {"turned": "rad"}  # noqa: RUF012 - the task's own diagnostic and observation
    END_EFFECTOR = "tip"
    OUTCOMES = ("turned",)  # the episode's result, radians

    def __init__(self, level, sensors, goal_turn: float = GOAL_TURN) -> None:
        self._arena = FlexArena()
        self._robot = FlexArm(level)
        self._arena.attach(self._robot)
        super().__init__(sensors, declaration(goal_turn), episode=dict(start=0.0))

    def turned(self, physics) -> float:
        """Base rotation since the episode started, radians."""
        return float(turned(physics.data, self.ids, self.episode_values()))

    def initialize_episode(self, physics, random_state) -> None:
        super().initialize_episode(physics, random_state)
        self._robot.set_state(physics, random_state.uniform(-0.1, 0.1))
        physics.forward()
        self._set_episode(start=self._robot.base_angle(physics))

    def scene(self, physics):
        return self._robot.drawables()

    def camera(self, physics) -> Camera:
        base = self._robot.base_position(physics)
        return Camera(position=base + np.array([0.0, -0.3, 0.4]), look_target=base)


@SUITE.add("benchmarking")
def spin(level, sensors, random=None, environment_kwargs=None, goal_turn: float = GOAL_TURN):
    """Turn the base a quarter turn (`goal_turn` radians); 200 steps, reward 1 per step past it."""
    return make_environment(Spin(level, sensors, goal_turn), random, environment_kwargs)


# What else the task needs, given to the one `suite.register` call: its reference policies (scored by
# `flexsuite.measure.baselines.reference_scores`) and how it runs in the experiments at the `ci` scale.
REFERENCES = {"spin": baselines.TaskBaselines({"zero": baselines.zero_policy, "random": baselines.random_policy,
                                                "push": baselines.constant_policy(1.0)})}
BUDGETS = {"spin": {"ci": TaskScale(levels=(0, 8), budget=Budget(
    300, "paper", "the smallest run that writes every file", (("heatup_steps", 100), ("checkpoint_every_steps", 200),
                                                             ("actor_hidden", (16, 16)), ("critic_hidden", (16, 16)),
                                                             ("batch_size", 16))))}}


@pytest.fixture
def spinner():
    with suite.registered(DOMAIN, sys.modules[__name__], references=REFERENCES, budgets=BUDGETS):
        yield


def push(direction: float):
    return lambda timestep: np.array([direction])


def test_registration_adds_the_domain_and_removes_it_on_exit():
    assert DOMAIN not in suite.TASKS_BY_DOMAIN
    with suite.registered(DOMAIN, sys.modules[__name__]):
        assert (DOMAIN, "spin") in suite.ALL_TASKS and (DOMAIN, "spin") in suite.BENCHMARKING
        assert suite.TASKS_BY_DOMAIN[DOMAIN] == ("spin",)
        assert suite.mi_task(DOMAIN) == "spin"
        assert "quarter turn" in suite.describe(DOMAIN, "spin")
        with pytest.raises(ValueError, match="already registered"):
            suite.register(DOMAIN, sys.modules[__name__])
    assert DOMAIN not in suite.TASKS_BY_DOMAIN and (DOMAIN, "spin") not in suite.ALL_TASKS
    with pytest.raises(ValueError, match="unknown domain 'flex_spinner'"):
        suite.load(DOMAIN, "spin")
    with pytest.raises(ValueError, match="cannot unregister 'flex_reacher'"):
        suite.unregister("flex_reacher")
    with pytest.raises(ValueError, match="non-empty SUITE"):
        suite.register(DOMAIN, object())


def test_load_validates_and_builds_the_new_task(spinner):
    env = suite.load(DOMAIN, "spin", task_kwargs=dict(flex=6, sensors="both", random=0))
    timestep = env.reset()
    assert set(timestep.observation) == {"arm/base_angle", "arm/base_velocity", "arm/tip_accelerometer",
                                         "arm/tip_gyro", "turned"}
    assert env.task.robot.level.level == 6
    units = env.task.units()
    assert set(timestep.observation) | set(env.task.diagnostics(env.physics)) <= set(units)
    with pytest.raises(ValueError, match="task_inputs"):
        suite.load(DOMAIN, "spin", task_kwargs=dict(task_inputs="goal"))


def test_rollout_success_and_return(spinner):
    env = suite.load(DOMAIN, "spin", task_kwargs=dict(flex=4, random=0))
    rewards = []
    forward = rollout.run_episode(env, push(1.0), on_step=lambda ts, a: rewards.append(ts.reward))
    assert forward.length == EPISODE_STEPS and forward.last.last()
    assert forward.success is True and forward.episode_return == sum(rewards[1:]) > 100  # the reset has no reward
    assert env.task.turned(env.physics) > GOAL_TURN
    backward = rollout.run_episode(env, push(-1.0))
    assert backward.success is False and backward.episode_return == 0.0
    results = rollout.run_episodes(env, rollout.random_policy(env.action_spec(), seed=0), 2)
    assert [r.length for r in results] == [EPISODE_STEPS, EPISODE_STEPS]


def test_recording_draws_the_declared_scene(spinner, tmp_path):
    env = suite.load(DOMAIN, "spin", task_kwargs=dict(flex=8, random=0))
    turned = []
    summaries = record_episodes(env, lambda observation: (turned.append(observation["turned"][0]), [1.0])[1],
                                tmp_path / "spin.rrd", metadata={"task": f"{DOMAIN}/spin"})
    assert summaries[0].steps == EPISODE_STEPS and summaries[0].success is True
    temporal, static, _ = read_recording(tmp_path / "spin.rrd")
    expected = {"/scene/arm", "/scene/tip", "/scene/tip_path", "/diagnostics/turned", "/observations/turned"}
    assert expected <= set(temporal)
    assert "/diagnostics/tip_position" not in temporal  # drawn by the scene, not plotted
    logged = np.array(temporal["/observations/turned"][SCALARS])[:, 0]
    np.testing.assert_array_equal(logged[:-1], turned)  # the policy saw every timestep but the last
    assert static["/metadata"]["flex"] == ["8"] and static["/metadata"]["task"] == [f"{DOMAIN}/spin"]


def test_information_analysis_samples_the_new_task(spinner):
    from analysis import rollouts

    data = rollouts.collect_random_policy(DOMAIN, suite.mi_task(DOMAIN), flex=4, sensors="angles", episodes=2,
                                          seed=0)
    assert len(data) == 2 * EPISODE_STEPS
    assert set(data.observations) == {"arm/base_angle", "arm/base_velocity", "turned"}
    assert data.positions["tip_position"].shape == (2 * EPISODE_STEPS, 3)
    # the end-effector the task declares is what the analysis sampled as the tip, at the last step
    env = suite.load(DOMAIN, "spin", task_kwargs=dict(flex=4, random=0))
    rollout.run_episodes(env, rollout.random_policy(env.action_spec(), seed=0), 2)
    np.testing.assert_allclose(env.task.end_effector(env.physics)[0], data.positions["tip_position"][-1])


def test_task_kwargs_come_from_the_factory_signature(spinner):
    assert suite.valid_task_kwargs(DOMAIN, "spin") == ["flex", "sensors", "random", "version", "goal_turn"]
    assert "goal_turn" in suite.TASK_KWARGS
    env = suite.load(DOMAIN, "spin", task_kwargs=dict(flex=4, random=0, goal_turn=0.0))
    assert rollout.run_episode(env, push(-1.0)).success is False  # turned backwards: below even a zero turn
    assert rollout.run_episode(env, push(1.0)).episode_return == EPISODE_STEPS  # past it from the first step
    with pytest.raises(ValueError, match=r"'goal_turn' does not apply to flex_reacher/reach .* it applies to "
                                         r"\['flex_spinner/spin'\]"):
        suite.load("flex_reacher", "reach", task_kwargs=dict(goal_turn=1.0))
    with pytest.raises(ValueError, match=r"references for flex_spinner_2/twirl: the domain has no task 'twirl'; "
                                         r"its tasks are \['spin'\]"):
        suite.register("flex_spinner_2", sys.modules[__name__], references={"twirl": REFERENCES["spin"]})
    assert "flex_spinner_2" not in suite.TASKS_BY_DOMAIN  # the refused registration left nothing behind


def test_batched_env_steps_the_new_task_bit_for_bit(spinner):
    """`BatchedEnv` reads the task's declaration: each simulation is its own `suite.load` environment, across
    the automatic reset after 200 steps."""
    from flexsuite.batched import BatchedEnv

    levels, seeds = [0, 8, 8], [0, 1, 2]
    batched = BatchedEnv(DOMAIN, "spin", flex=levels, sensors="both", seeds=seeds, goal_turn=0.3)
    envs = [suite.load(DOMAIN, "spin", task_kwargs=dict(flex=level, sensors="both", random=seed, goal_turn=0.3))
            for level, seed in zip(levels, seeds, strict=True)]
    rng = np.random.default_rng(0)
    timestep, singles = batched.reset(), [env.reset() for env in envs]
    for step in range(EPISODE_STEPS + 20):
        for i, (env, single) in enumerate(zip(envs, singles, strict=True)):
            assert timestep.step_type[i] == single.step_type, (step, i)
            if not single.first():
                assert timestep.reward[i] == single.reward and timestep.discount[i] == single.discount
            for key, value in single.observation.items():
                np.testing.assert_array_equal(timestep.observation[key][i], value, err_msg=f"{key} {step} {i}")
            diagnostics = env.task.diagnostics(env.physics)
            for key, value in batched.diagnostics().items():
                np.testing.assert_array_equal(value[i], diagnostics[key], err_msg=f"{key} {step} {i}")
            np.testing.assert_array_equal(batched.end_effector()[i], env.task.end_effector(env.physics))
            assert batched.success()[i] == env.task.success(env.physics)
        actions = rng.uniform(-1.0, 1.0, size=(3, 1))
        timestep = batched.step(actions)
        singles = [env.reset() if single.last() else env.step(action)
                   for env, single, action in zip(envs, singles, actions, strict=True)]
    assert set(batched.outcomes()) == {"turned"} and batched.end_effector_name == "tip"


def _spin_policy(seed: int = 0):
    """(Policy, Config) of a freshly initialised actor whose actions vary with the observation."""
    import jax

    from agents import ddpg
    from agents.config import make_config
    from agents.policy import Policy

    cfg = make_config(domain=DOMAIN, task="spin", actor_hidden=(16, 16), critic_hidden=(16, 16), final_init=1.0)
    env = suite.load(DOMAIN, "spin", task_kwargs=dict(random=0))
    obs_dim = sum(int(np.prod(spec.shape)) for spec in env.observation_spec().values())
    actor = ddpg.init_actor(jax.random.PRNGKey(seed), obs_dim, 1, ddpg.DDPGHyperparams.from_config(cfg))
    return Policy(actor.params, actor.stats, env.action_spec(), env.observation_spec()), cfg


def test_batched_evaluation_of_the_new_task_is_each_episode_on_its_own(spinner):
    from agents.batched_eval import evaluate_batched

    policy, cfg = _spin_policy()
    rows = evaluate_batched([(policy, cfg)], [0, 8], episodes=2, seed=3)
    assert [row.level for row in rows] == [0, 8]
    for row in rows:
        for k in range(2):
            env = suite.load(DOMAIN, "spin", task_kwargs=dict(flex=row.level, random=3 + k))
            alone = rollout.run_episode(env, rollout.observation_policy(policy))
            assert row.returns[k] == alone.episode_return and row.lengths[k] == alone.length
            assert row.successes[k] == alone.success and row.outcomes["turned"][k] == alone.outcomes["turned"]


def test_multi_seed_training_of_the_new_task(spinner, tmp_path):
    """Two seeds of the task in one process (`agents.multiseed`, the rows of one BatchedEnv): each member
    writes the single run's files, and its final policy evaluates on the task."""
    import json

    from agents.config import make_config
    from agents.multiseed import MultiSeedTrainer, member_configs
    from agents.policy import evaluate, load_policy

    cfg = make_config("paper", domain=DOMAIN, task="spin", steps=300, heatup_steps=100, actor_hidden=(16, 16),
                      critic_hidden=(16, 16), batch_size=16, eval_every_episodes=1, eval_episodes=1,
                      final_eval_episodes=1, checkpoint_every_steps=200)
    MultiSeedTrainer(member_configs(cfg, [0, 1], [4]), tmp_path / "run", seed_parallel="loop", progress=False).train()
    members = sorted(p for p in (tmp_path / "run").iterdir() if p.is_dir())
    assert [p.name for p in members] == ["seed_0", "seed_1"]
    for member in members:
        summary = json.loads((member / "summary.json").read_text())
        assert summary["steps"] == 300 and np.isfinite(summary["final_eval_return"])
        env = suite.load(DOMAIN, "spin", task_kwargs=dict(flex=4, random=0))
        result = evaluate(env, load_policy(member, "latest"), episodes=1)
        assert 0.0 <= result["return"] <= EPISODE_STEPS and result["success"] in (0.0, 1.0)


def test_references_score_the_new_task(spinner):
    scores = baselines.reference_scores(DOMAIN, "spin", 4, episodes=2, seed=0)
    assert list(scores) == ["zero", "random", "push"]
    assert scores["zero"]["return"] == 0.0 and scores["zero"]["success"] == 0.0
    assert scores["push"]["success"] == 1.0 and scores["push"]["return"] > 100  # full torque turns it past
    assert scores["push"]["turned"] > GOAL_TURN


def test_references_leave_with_the_domain():
    with pytest.raises(ValueError, match="no reference scores for flex_spinner/spin"):
        baselines.reference_scores(DOMAIN, "spin", 4, episodes=1)


@pytest.mark.usefixtures("local_ray")  # the session's Ray (tests/conftest.py): workers that import flexsuite afresh
def test_a_sweeps_ray_workers_run_the_jobs_of_a_task_registered_in_the_sweeps_process(spinner, tmp_path):
    """The domain registered here goes with the jobs that need it to the Ray workers, which register it for the
    job: exp1 at ``ci``'s reference cells (the new task's and the arm's), scored in the workers."""
    import io
    import os

    from analysis.experiments import layout, results
    from analysis.experiments.runner import added_domains, run_sweep
    from analysis.experiments.sweep import build_sweep

    sweep = build_sweep("exp1", "ci")
    assert list(added_domains(sweep)) == [DOMAIN]
    result = run_sweep(sweep, tmp_path, kinds=("reference",), stream=io.StringIO())
    assert result["failures"] == {} and result["done"] == 4, result
    spin = [job for job in layout.jobs(sweep, tmp_path) if job.kind == "reference" and job.cell[0] == DOMAIN]
    assert [job.cell[2] for job in spin] == [0, 8]
    for job in spin:
        scores = results.read(job.result, "reference")["scores"]
        assert sorted(scores) == ["push", "random", "zero"] and scores["push"]["success"] == 1.0
    records = layout.read_records(sweep.folder(tmp_path))
    assert len(records) == 4 and all(r["ok"] and r["pid"] != os.getpid() for r in records)
    assert DOMAIN in suite.TASKS_BY_DOMAIN  # still registered here; the workers' registrations left with the jobs


@pytest.mark.slow
def test_a_ci_scale_sweep_of_the_new_task(spinner, tmp_path):
    """The experiments take the task at the scale its budgets name: exp2 at ``ci`` trains it at levels 0 and 8
    with ci's seeds, evaluates the runs at every level and scores its references; its jobs, run here in this
    process (`analysis.experiments.work`: what a sweep's Ray workers run), write every result."""
    from analysis.experiments import work
    from analysis.experiments.definitions import REFERENCE_SEED, ROBUSTNESS_SEED
    from analysis.experiments.sweep import build_sweep

    sweep = build_sweep("exp2", "ci")
    spin_runs = [run for run in sweep.runs if run.task == (DOMAIN, "spin")]
    assert sorted((run.cfg.flex, run.cfg.seed) for run in spin_runs) == [(0, 0), (0, 1), (8, 0), (8, 1)]
    assert all(run.cfg.steps == 300 and run.cfg.sensors == "angles" for run in spin_runs)
    assert set(spin_runs) <= set(sweep.evaluations) and sweep.eval_levels == tuple(range(9))
    cells = [cell for cell in sweep.references if cell[:2] == (DOMAIN, "spin")]
    assert cells == [(DOMAIN, "spin", level) for level in range(9)]
    assert build_sweep("exp2", "ci").version == sweep.version
    for run in spin_runs:
        run_dir = sweep.run_dir(tmp_path, run)
        assert work.train(run.cfg, run_dir)["steps"] == 300
        result = work.robustness(run_dir, sweep.eval_levels, sweep.scale.robustness_episodes, ROBUSTNESS_SEED,
                                 tmp_path / f"{run.name}.json")
        assert [row["flex"] for row in result["best"]] == list(range(9))
        assert all(np.isfinite(row["return"]) for row in result["best"] + result["final"])
    scored = work.references(*cells[8], sweep.scale.reference_episodes, REFERENCE_SEED, tmp_path / "ref.json")
    assert scored["scores"]["push"]["success"] == 1.0
