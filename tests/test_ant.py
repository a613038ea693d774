"""Tests of the flexible ant (`flexsuite.entities.ant`) and its `flex_ant/walk` task."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from dm_control import mjcf

from flexsuite import suite
from flexsuite.entities import FlexAnt
from flexsuite.entities import ant as ant_module
from flexsuite.levels import LEVELS, VALID_LEVELS
from flexsuite.measure import ant_dynamics, baselines
from flexsuite.sensors import SENSOR_SETS
from flexsuite.tasks import ant as walk_module
from flexsuite.tasks import ant_gait, rewards
from flexsuite.tasks.base import EPISODE_STEPS

GRAVITY = 9.81
TASK_OBSERVATIONS = {"torso_height": (1,), "torso_velocity": (3,), "torso_orientation": (9,)}
ANGLES = {"ant/joint_angles": (8,), "ant/joint_velocities": (8,)}
IMU = {"ant/torso_accelerometer": (3,), "ant/torso_gyro": (3,), "ant/feet_accelerometers": (12,),
       "ant/feet_gyros": (12,)}
EXPECTED = {"angles": {**TASK_OBSERVATIONS, **ANGLES}, "imu": {**TASK_OBSERVATIONS, **IMU},
            "both": {**TASK_OBSERVATIONS, **ANGLES, **IMU},
            "imu_orientation": {**TASK_OBSERVATIONS, **IMU, "ant/feet_orientations": (16,)}}


def make(level: int = 4, sensors: str = "angles", seed: int = 0, terminate: bool = True):
    return suite.load("flex_ant", "walk", task_kwargs=dict(flex=level, sensors=sensors, random=seed,
                                                           terminate_when_unhealthy=terminate))


def warnings(physics) -> int:
    return int(np.sum(physics.data.warning.number))


def bend(env) -> float:
    return float(env.task.diagnostics(env.physics)["pseudo_joint_angles"].max())


# --- registration, specs, sensor sets -------------------------------------------------------------------
def test_registered_as_benchmarking():
    assert ("flex_ant", "walk") in suite.BENCHMARKING
    assert suite.TASKS_BY_DOMAIN["flex_ant"] == ("walk",)


@pytest.mark.parametrize("sensors", SENSOR_SETS)
@pytest.mark.parametrize("level", VALID_LEVELS)
def test_builds_resets_steps_and_spec_matches(level, sensors):
    env = make(level, sensors)
    spec = env.observation_spec()
    assert {name: s.shape for name, s in spec.items()} == EXPECTED[sensors]
    action_spec = env.action_spec()
    assert action_spec.shape == (8,)
    np.testing.assert_array_equal(action_spec.minimum, -1.0)
    np.testing.assert_array_equal(action_spec.maximum, 1.0)
    timestep = env.reset()
    for _ in range(3):
        for name, value in timestep.observation.items():
            assert value.shape == spec[name].shape and value.dtype == spec[name].dtype, name
            assert np.all(np.isfinite(value)), name
        timestep = env.step(np.full(8, 0.5))
    assert np.isfinite(timestep.reward)


def test_spec_does_not_change_with_level():
    for sensors in SENSOR_SETS:
        specs = [make(level, sensors).observation_spec() for level in (0, 1, 8)]
        assert specs[0] == specs[1] == specs[2]


def test_pseudo_joints_are_never_observed():
    env = make(8, "both")
    ant = env.task.ant
    assert len(ant.pseudo_joints) == 8
    assert {j.type for j in ant.actuated_joints} == {"hinge"}
    assert not set(ant.actuated_joints) & set(ant.pseudo_joints)
    # Moving only the ball joints changes no observation except the IMUs' (which sense the flex indirectly).
    env.reset()
    physics = env.physics
    before = {k: v.copy() for k, v in env._observation_updater.get_observation().items()}
    for joint in ant.pseudo_joints:
        physics.bind(joint).qpos = (math.cos(0.1), math.sin(0.1), 0.0, 0.0)
    physics.forward()
    env._observation_updater.update()
    after = env._observation_updater.get_observation()
    for name in (*TASK_OBSERVATIONS, *ANGLES):
        np.testing.assert_array_equal(before[name], after[name], err_msg=name)


def test_control_timestep_and_episode_length():
    env = make(0)
    assert env.control_timestep() == pytest.approx(walk_module.CONTROL_TIMESTEP)
    assert env.physics.timestep() == pytest.approx(0.002)
    timestep = env.reset()
    steps = 0
    while not timestep.last():
        timestep = env.step(np.zeros(8))
        steps += 1
        assert timestep.discount == 1.0
    assert steps == EPISODE_STEPS


# --- the model: ball joints and their springs ------------------------------------------------------------
def test_level_zero_has_no_ball_joints_and_same_bodies():
    envs = make(0), make(8)  # keep the environments alive: physics is a weak proxy
    rigid, flexible = (env.physics for env in envs)
    assert mujoco_joint_types(rigid).count("ball") == 0
    assert mujoco_joint_types(flexible).count("ball") == 8
    assert rigid.model.nbody == flexible.model.nbody
    assert rigid.model.nu == flexible.model.nu == 8


def mujoco_joint_types(physics) -> list[str]:
    return [("free", "ball", "slide", "hinge")[t] for t in physics.model.jnt_type]


def test_the_ant_period_ladder_is_the_level_table_compressed():
    periods = [ant_module.ball_period(LEVELS[level]) for level in VALID_LEVELS[1:]]
    assert periods[0] == pytest.approx(LEVELS[1].period)  # level 1 keeps the table's stiffest period
    assert periods[-1] == pytest.approx(ant_module.ANT_FLOPPIEST_PERIOD)
    assert ant_module.ANT_FLOPPIEST_PERIOD < LEVELS[-1].period
    # Geometric, as the table: one ratio from level to level, each level floppier than the last.
    ratios = np.array(periods[1:]) / np.array(periods[:-1])
    np.testing.assert_allclose(ratios, ratios[0], rtol=1e-12)
    assert ratios[0] > 1.0
    with pytest.raises(ValueError, match="rigid"):
        ant_module.ball_period(LEVELS[0])


@pytest.mark.parametrize("level", VALID_LEVELS[1:])
def test_ball_springs_follow_the_ant_period_ladder(level):
    flex_level = LEVELS[level]
    period = ant_module.ball_period(flex_level)
    env = make(level)
    physics, ant = env.physics, env.task.ant
    joints = physics.bind(ant.pseudo_joints)
    inertia = np.array(ant_module.ball_bending_inertias())
    omega = 2 * math.pi / period
    np.testing.assert_allclose(joints.stiffness, inertia * omega**2, rtol=1e-9)
    np.testing.assert_allclose(physics.model.jnt_stiffness[joints.element_id], inertia * omega**2, rtol=1e-9)
    damping = physics.model.dof_damping.reshape(-1)
    armature = physics.model.dof_armature.reshape(-1)
    for joint, i in zip(ant.pseudo_joints, inertia, strict=True):
        dofs = slice(int(physics.bind(joint).dofadr), int(physics.bind(joint).dofadr) + 3)
        np.testing.assert_allclose(damping[dofs], 2 * flex_level.damping_ratio * i * omega, rtol=1e-9)
        np.testing.assert_array_equal(armature[dofs], 0.0)
        joint_id = physics.bind(joint).element_id
        assert physics.model.jnt_limited[joint_id] == 1  # the cone stop on the rotation angle
        np.testing.assert_allclose(physics.model.jnt_range[joint_id], (0.0, ant_module.BALL_STOP))
    # The period read back from the compiled model is the ant's for this level.
    periods = 2 * math.pi * np.sqrt(inertia / physics.model.jnt_stiffness[joints.element_id])
    np.testing.assert_allclose(periods, period, rtol=1e-9)
    # Explicit springs: the physics timestep is well under the stiffest period.
    assert physics.timestep() <= period / 20


def test_bending_inertia_is_the_distal_inertia():
    inertia = ant_module.ball_bending_inertias()
    assert len(inertia) == 8 and all(i > 0 for i in inertia)
    # The thigh's ball swings the shin and foot too; the four legs are alike.
    thigh, shin = inertia[0::2], inertia[1::2]
    assert min(thigh) > 2 * max(shin)
    np.testing.assert_allclose(thigh, thigh[0], rtol=1e-6)
    np.testing.assert_allclose(shin, shin[0], rtol=1e-6)
    with pytest.raises(ValueError):
        ant_module.ball_spring_constants(LEVELS[0])


# --- physics: stability, bends, gravity --------------------------------------------------------------------
def run_episode(env, policy) -> None:
    """One whole episode; checks every step for NaN and the end for MuJoCo warnings and the length."""
    timestep = env.reset()
    steps = 0
    while not timestep.last():
        timestep = env.step(policy(steps))
        steps += 1
        assert np.isfinite(timestep.reward)
        assert all(np.all(np.isfinite(v)) for v in timestep.observation.values())
    assert steps == EPISODE_STEPS
    assert warnings(env.physics) == 0
    assert np.all(np.isfinite(env.physics.data.qpos)) and np.all(np.isfinite(env.physics.data.qvel))


@pytest.mark.parametrize("level", VALID_LEVELS)
def test_no_nan_or_warning_under_random_then_bang_bang(level):
    """Fast: one episode per level, uniform random actions for 100 steps, then bang-bang for 100."""
    rng = np.random.RandomState(level)
    half = EPISODE_STEPS // 2
    run_episode(make(level, "both", seed=level, terminate=False),
                lambda step: rng.uniform(-1, 1, 8) if step < half else rng.choice([-1.0, 1.0], 8))


@pytest.mark.slow
@pytest.mark.parametrize("level", VALID_LEVELS)
def test_no_nan_or_warning_over_whole_random_and_bang_bang_episodes(level):
    env = make(level, "both", seed=level, terminate=False)
    rng = np.random.RandomState(level)
    for _ in range(3):
        run_episode(env, lambda step: rng.uniform(-1, 1, 8))
        run_episode(env, lambda step: rng.choice([-1.0, 1.0], 8))


def pulse_bend(level: int) -> float:
    """Peak ball-joint bend (radians) when all 8 motors push at full torque for 0.1 s after 0.5 s at rest."""
    env = make(level, seed=0)
    env.reset()
    for _ in range(10):
        env.step(np.zeros(8))
    peak = 0.0
    for i in range(10):
        env.step(np.ones(8) if i < 2 else np.zeros(8))
        peak = max(peak, bend(env))
    return peak


def test_bend_under_the_same_actuation_grows_with_the_level():
    bends = [pulse_bend(level) for level in VALID_LEVELS]
    assert bends[0] == 0.0
    assert all(b < a for b, a in itertools.pairwise(bends[1:])), bends
    assert bends[1] < 0.05  # the stiffest level barely bends
    assert bends[-1] > 4 * bends[1]  # the floppiest bends several times as much
    assert bends[-1] < 2 / 3 * ant_module.BALL_STOP  # and its spring, not its stop, holds it


@pytest.mark.parametrize("level", (0, 4))
def test_standing_at_rest_the_accelerometers_read_gravity(level):
    env = make(level, "imu", seed=0)
    env.reset()
    for _ in range(40):  # 2 s with no torque: the ant settles onto its knee stops
        timestep = env.step(np.zeros(8))
    obs = timestep.observation
    physics = env.physics
    torso_to_world = obs["torso_orientation"].reshape(3, 3)
    expected = torso_to_world.T @ np.array([0.0, 0.0, GRAVITY])
    np.testing.assert_allclose(obs["ant/torso_accelerometer"], expected, atol=0.05)
    np.testing.assert_allclose(obs["ant/torso_gyro"], 0.0, atol=0.05)  # a slow creep of the feet
    feet = obs["ant/feet_accelerometers"].reshape(4, 3)
    np.testing.assert_allclose(np.linalg.norm(feet, axis=1), GRAVITY, atol=0.05)
    assert 0.3 < env.task.torso_height(physics) < 0.5
    assert np.linalg.norm(obs["torso_velocity"]) < 0.05


def test_start_state():
    env = make(4, seed=3)
    timestep = env.reset()
    physics, ant = env.physics, env.task.ant
    angles = timestep.observation["ant/joint_angles"]
    np.testing.assert_array_less(np.abs(angles - ant.standing_joint_angles()), walk_module.START_NOISE + 1e-12)
    np.testing.assert_array_equal(timestep.observation["ant/joint_velocities"], 0.0)
    np.testing.assert_array_equal(physics.data.qvel, 0.0)
    np.testing.assert_allclose(ant.pseudo_joint_angles(physics), 0.0, atol=1e-12)
    assert ant.lowest_point(physics) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(timestep.observation["torso_orientation"], np.eye(3).ravel(), atol=1e-12)


# --- rewards, diagnostics, determinism --------------------------------------------------------------------
def test_ant_reward_terms_on_hand_built_values():
    healthy, low, high = 0.5, 0.1, 1.5
    nothing = np.zeros(8)
    no_contact = np.zeros(12)
    assert rewards.ant_reward(1.5, nothing, no_contact, healthy, 1.0) == pytest.approx(2.5)
    assert rewards.ant_reward(1.5, nothing, no_contact, low, 1.0) == pytest.approx(1.5)
    assert rewards.ant_reward(1.5, nothing, no_contact, high, 1.0) == pytest.approx(1.5)
    assert rewards.ant_reward(-1.0, nothing, no_contact, healthy, 1.0) == pytest.approx(0.0)
    # Energy: 0.02 * sum(a^2) (Gymnasium's 0.5 scaled by (30 / 150)^2).
    assert rewards.ant_reward(0.0, np.ones(8), no_contact, healthy, 1.0) == pytest.approx(1.0 - 0.16)
    # Contact: 5e-4 * sum(clip(f, -1, 1)^2); big forces saturate at 1 each.
    contact = np.array([0.5, -0.5, 10.0, -10.0] + [0.0] * 8)
    assert rewards.ant_reward(0.0, nothing, contact, healthy, 1.0) == pytest.approx(1.0 - 5e-4 * 2.5)
    # Healthy: height in [0.28, 1.0] m (inclusive) and the torso's up component at least cos(60 deg).
    np.testing.assert_array_equal(rewards.ant_healthy([0.25, 0.279, 0.28, 1.0, 1.01], 1.0),
                                  [False, False, True, True, False])
    np.testing.assert_array_equal(rewards.ant_healthy(0.4, [-1.0, 0.0, 0.49, 0.5, 1.0]),
                                  [False, False, False, True, True])
    # Batches broadcast.
    batch = rewards.ant_reward(np.array([0.0, 1.0]), np.zeros((2, 8)), np.zeros((2, 12)), np.array([0.5, 0.1]),
                               np.array([1.0, 1.0]))
    np.testing.assert_allclose(batch, [1.0, 1.0])


def test_task_reward_is_ant_reward_of_its_quantities():
    env = make(8, seed=1, terminate=False)
    env.reset()
    task, physics = env.task, env.physics
    rng = np.random.RandomState(0)
    x_start = task.torso_position(physics)[0]
    for _ in range(20):
        x_before = task.torso_position(physics)[0]
        action = rng.uniform(-1, 1, 8)
        timestep = env.step(action)
        velocity = (task.torso_position(physics)[0] - x_before) / walk_module.CONTROL_TIMESTEP
        up = task.torso_orientation(physics)[8]
        expected = rewards.ant_reward(velocity, action, task.contact_forces(physics), task.torso_height(physics),
                                      up)
        assert timestep.reward == pytest.approx(float(expected))
    diagnostics = task.diagnostics(physics)
    assert float(diagnostics["forward_progress"]) == pytest.approx(task.torso_position(physics)[0] - x_start)


def test_contact_forces_are_filled():
    env = make(0)
    env.reset()
    env.step(np.zeros(8))
    forces = env.task.contact_forces(env.physics)
    assert forces.shape == (6 * env.physics.model.nbody - 6 * 2,)  # all ant bodies (not world, not the frame)
    assert np.abs(forces).sum() > 1.0  # the feet stand on the floor


@pytest.mark.parametrize("level", (0, 8))
def test_diagnostics(level):
    env = make(level)
    env.reset()
    diagnostics = env.task.diagnostics(env.physics)
    assert diagnostics["torso_position"].shape == (3,)
    assert diagnostics["feet_positions"].shape == (4, 3)
    assert diagnostics["pseudo_joint_angles"].shape == (8,)
    assert diagnostics["pseudo_joint_quaternions"].shape == (8, 4)
    assert float(diagnostics["forward_progress"]) == 0.0
    np.testing.assert_allclose(diagnostics["pseudo_joint_angles"], 0.0, atol=1e-12)
    rng = np.random.RandomState(0)
    for _ in range(20):
        env.step(rng.choice([-1.0, 1.0], 8))
    diagnostics = env.task.diagnostics(env.physics)
    if level == 0:
        np.testing.assert_array_equal(diagnostics["pseudo_joint_angles"], 0.0)
    else:
        assert diagnostics["pseudo_joint_angles"].max() > 0.01
        quats = diagnostics["pseudo_joint_quaternions"]
        np.testing.assert_allclose(ant_module.quaternion_angle(quats), diagnostics["pseudo_joint_angles"])
    assert env.task.success(env.physics) is None


def test_quaternion_angle():
    half = 0.3
    quats = np.array([[1.0, 0, 0, 0], [math.cos(half), math.sin(half), 0, 0], [-math.cos(half), 0, 0, math.sin(half)]])
    np.testing.assert_allclose(ant_module.quaternion_angle(quats), [0.0, 2 * half, 2 * half])


def test_deterministic_under_a_seed():
    def rollout(seed):
        env = make(8, "both", seed=seed)
        out = [env.reset().observation]
        rewards_ = []
        rng = np.random.RandomState(7)
        for _ in range(10):
            timestep = env.step(rng.uniform(-1, 1, 8))
            out.append(timestep.observation)
            rewards_.append(timestep.reward)
        return out, rewards_

    a, ra = rollout(5)
    b, rb = rollout(5)
    c, _ = rollout(6)
    assert ra == rb
    for x, y in zip(a, b, strict=True):
        for name in x:
            np.testing.assert_array_equal(x[name], y[name])
    assert not np.array_equal(a[0]["ant/joint_angles"], c[0]["ant/joint_angles"])


def test_entity_builds_standalone():
    ant = FlexAnt(LEVELS[2])
    physics = mjcf.Physics.from_mjcf_model(ant.mjcf_model)
    assert physics.model.nu == 8
    assert len(ant.foot_sites) == 4


# --- a reward that pays for walking, the healthy rule and early termination --------------------------------
@pytest.mark.parametrize("level", [level if level in (0, 1, 4, 8) else pytest.param(level, marks=pytest.mark.slow)
                                   for level in VALID_LEVELS])
def test_the_trot_walks_forward_and_outscores_standing_still(level):
    """At every level; level 1 is where a full-amplitude trot hopped out of the healthy band."""
    scores = baselines.reference_scores("flex_ant", "walk", level, episodes=2, seed=0)
    zero, trot = scores["zero"], scores["trot"]
    assert abs(zero["forward_progress"]) < 0.1
    assert trot["forward_progress"] > 1.0  # metres per 10 s episode
    assert trot["length"] == EPISODE_STEPS  # the trot never falls
    assert trot["return"] > zero["return"] + 50.0
    assert scores["random"]["return"] < trot["return"]


def test_trot_policy_restarts_its_clock_every_episode():
    env = make(0)
    policy = ant_gait.trot_policy(0)
    first = [policy(timestep) for timestep in (env.reset(), env.step(np.zeros(8)))]
    again = policy(env.reset())
    np.testing.assert_array_equal(again, first[0])
    np.testing.assert_array_equal(first[0], ant_gait.trot_action(0))
    np.testing.assert_array_equal(first[1], ant_gait.trot_action(1))
    with pytest.raises(ValueError, match="valid levels"):
        ant_gait.trot_policy(9)
    with pytest.raises(ValueError, match="episodes"):
        baselines.reference_scores("flex_ant", "walk", 0, episodes=0)


def place_torso(env, height: float, quaternion) -> None:
    env.task.ant.set_pose(env.physics, position=np.array([0.0, 0.0, height]), quaternion=np.asarray(quaternion))
    env.physics.forward()


@pytest.mark.parametrize("level", (0, 8))
def test_lying_on_the_torso_or_flipped_is_unhealthy_and_terminates(level):
    env = make(level)
    env.reset()
    task, physics = env.task, env.physics
    assert task.healthy(physics) and not task.should_terminate_episode(physics)
    upright, upside_down = (1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0)
    on_its_side = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)
    for height, quaternion in ((ant_module.TORSO_RADIUS, upright), (ant_module.TORSO_RADIUS, upside_down),
                               (0.4, upside_down), (0.4, on_its_side)):
        place_torso(env, height, quaternion)
        assert not task.healthy(physics), (height, quaternion)
        assert task.should_terminate_episode(physics) and task.get_discount(physics) == 0.0
    place_torso(env, 0.4, upright)
    assert task.healthy(physics) and task.get_discount(physics) == 1.0
    # Flipped onto its back: the very next step is terminal, with discount 0 and no healthy bonus.
    place_torso(env, ant_module.TORSO_RADIUS + 0.01, upside_down)
    timestep = env.step(np.zeros(8))
    assert timestep.last() and timestep.discount == 0.0
    assert timestep.reward < 0.5
    assert not bool(task.diagnostics(physics)["healthy"])


@pytest.mark.parametrize("level", (0, 4, 8))
@pytest.mark.usefixtures("shared_measurements")  # computed once per session (tests/conftest.py)
def test_the_unpowered_ant_stands_through_a_whole_episode(level):
    """With no torque the knees settle onto their stops and the balls sag, but the springs hold the torso well
    inside the healthy band at every level (0.34-0.36 m, docs/tasks.md): standing is not a task."""
    env = make(level)
    timestep, steps = env.reset(), 0
    while not timestep.last():
        timestep = env.step(np.zeros(8))
        steps += 1
    assert steps == EPISODE_STEPS and timestep.discount == 1.0
    assert env.task.torso_height(env.physics) > rewards.ANT_HEALTHY_Z_RANGE[0] + 0.05
    assert ant_dynamics.standing_height(level) == pytest.approx(env.task.torso_height(env.physics), abs=0.01)


def test_without_termination_the_episode_lasts_200_steps_and_lying_forfeits_the_bonus():
    env = make(8, terminate=False)
    assert not env.task.terminate_when_unhealthy
    timestep, steps, last_rewards = env.reset(), 0, []
    while not timestep.last():
        if steps == EPISODE_STEPS // 2:  # flipped onto its back: it cannot right itself without torque
            place_torso(env, ant_module.TORSO_RADIUS + 0.01, (0.0, 1.0, 0.0, 0.0))
        timestep = env.step(np.zeros(8))
        steps += 1
        assert timestep.discount == 1.0
        last_rewards.append(timestep.reward)
    assert steps == EPISODE_STEPS
    assert not env.task.healthy(env.physics)
    assert max(last_rewards[-10:]) < 0.1 and min(last_rewards[:10]) > 0.9


@pytest.mark.parametrize("value", ["yes", 1, 0, None, 1.0, "True"])
def test_bad_terminate_when_unhealthy_is_a_value_error_naming_the_choices(value):
    with pytest.raises(ValueError, match=r"terminate_when_unhealthy must be one of \[True, False\]"):
        suite.load("flex_ant", "walk", task_kwargs=dict(terminate_when_unhealthy=value))


def test_terminate_when_unhealthy_is_only_for_the_ant():
    assert make(4, terminate=np.bool_(True)).task.terminate_when_unhealthy is True
    valid = (r"\['flex', 'sensors', 'random', 'version', 'flex_range', 'period_range', 'damping_ratio_range', "
             r"'task_inputs', 'payload', 'payload_range'\]")
    with pytest.raises(ValueError, match=rf"not apply to flex_reacher/reach.*{valid}.*applies to \[.flex_ant/walk.\]"):
        suite.load("flex_reacher", "reach", task_kwargs=dict(terminate_when_unhealthy=False))


# --- the ball joints' stops ----------------------------------------------------------------------------------
@pytest.mark.parametrize("level", VALID_LEVELS)
def test_no_ball_joint_passes_one_radian_under_any_gait(level):
    rng = np.random.RandomState(level)
    actions = {
        "random": lambda step: rng.uniform(-1, 1, 8),
        "bang-bang": lambda step: rng.choice([-1.0, 1.0], 8),
        "trot": ant_gait.trot_action,
        **{f"square wave, {h} steps": ant_dynamics.bang_bang_action(h) for h in (2, 5, 7)},
    }
    for name, action in actions.items():
        peak = ant_dynamics.bends_under(level, action, EPISODE_STEPS).max()
        assert peak < 1.0, (name, peak)
        if level == 0:
            assert peak == 0.0


@pytest.mark.parametrize("level", VALID_LEVELS)
@pytest.mark.usefixtures("shared_measurements")  # computed once per session (tests/conftest.py)
def test_the_springs_not_the_stops_bound_the_bend(level):
    """The paper's pseudo-joints bend below the material's proportionality limit; they do not fold. Under
    bang-bang at the bending resonance and under the reference trot, no level spends more than 5% of an
    episode within 10% of its stop, and no ball reaches the stop."""
    bends = ant_dynamics.bend_summary(level)
    assert bends["resonant_near_stop"] <= 0.05 and bends["trot_near_stop"] <= 0.05, bends
    assert bends["resonant"] < ant_module.BALL_STOP and bends["trot"] < ant_module.BALL_STOP, bends
    if level > 0:
        assert bends["resonant"] > 0.01 and bends["trot"] > 0.01  # the balls do bend


@pytest.mark.usefixtures("shared_measurements")  # computed once per session (tests/conftest.py)
def test_measured_free_bending_follows_the_ant_period_ladder():
    for level in (1, 4, 8):
        thigh, shin = ant_dynamics.free_bending(level)
        for mode in (thigh, shin):
            # One coupled thigh-shin mode, 1.41 times the ant's period at every level (docs/tasks.md).
            assert mode.period / ant_module.ball_period(LEVELS[level]) == pytest.approx(1.41, abs=0.03)
            assert mode.damping_ratio == pytest.approx(LEVELS[level].damping_ratio / 1.41, abs=0.005)


def test_oscillation_fit_recovers_a_damped_sinusoid():
    dt, period, zeta = 0.001, 0.3, 0.05
    omega = 2 * math.pi / period
    t = np.arange(0, 3.0, dt)
    signal = np.exp(-zeta * omega * t) * np.sin(omega * math.sqrt(1 - zeta**2) * t + 0.3)
    fit = ant_dynamics._oscillation(signal, dt)
    assert fit.period == pytest.approx(period / math.sqrt(1 - zeta**2), rel=1e-3)
    assert fit.damping_ratio == pytest.approx(zeta, rel=1e-2)
    with pytest.raises(RuntimeError):
        ant_dynamics._oscillation(np.exp(-t), dt)
