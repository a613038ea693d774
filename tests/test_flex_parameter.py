"""Flexibility as a parameter (`flexsuite.flexibility`): integer levels unchanged, fractional levels between
their neighbours, explicit springs as given, springs and payloads drawn per episode, bad input refused."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from flexsuite import flexibility, suite
from flexsuite.entities.arm import HALF_LENGTH
from flexsuite.levels import LEVELS, ladder
from flexsuite.measure import ant_dynamics, dynamics
from tests.helpers import fingerprints
from tests.helpers.fingerprints import assert_matches_the_recording

ARM = ladder()  # the arm's levels in the current tasks version (`LEVELS`: version 1's, the ant's in every one)


@pytest.mark.parametrize(("domain", "task", "level"), fingerprints.CASES)
def test_integer_levels_build_the_same_models_and_trajectories_as_before(domain, task, level):
    """Against the recording of the code before flexibility became a parameter (tests/helpers/fingerprints.py: the
    model field by field, the rollout where a 1-ulp change cannot move it); and the integer and the float
    level build the same model and the same whole rollout bit for bit (two computations on this machine)."""
    kwargs = fingerprints.RECORDED_TASK_KWARGS
    as_int = fingerprints.record(domain, task, level, **kwargs)
    as_float = fingerprints.record(domain, task, float(level), **kwargs)
    assert_matches_the_recording(fingerprints.load(domain, task, level), as_int)
    int_fields, float_fields = fingerprints.model_fields(as_int.model), fingerprints.model_fields(as_float.model)
    assert int_fields.keys() == float_fields.keys()
    for name, field in int_fields.items():
        np.testing.assert_array_equal(float_fields[name], field, err_msg=name)
    for name, array in as_int.rollout().items():
        np.testing.assert_array_equal(as_float.rollout()[name], array, err_msg=name)


@pytest.mark.parametrize("level", [0, 8])
def test_the_ant_is_the_same_in_every_tasks_version(level):
    """The same model and the same whole rollout, bit for bit (two computations on this machine)."""
    one, two = (fingerprints.record("flex_ant", "walk", level, version=v) for v in (1, 2))
    assert fingerprints.model_differences(one.model, two.model) == []
    for name, array in one.rollout().items():
        np.testing.assert_array_equal(two.rollout()[name], array, err_msg=name)


@pytest.mark.parametrize("task", ["stay", "throw"])
def test_version_2_is_another_arm(task):
    domain = "flex_reacher" if task == "stay" else "flex_thrower"
    one, two = (fingerprints.record(domain, task, 8, version=v) for v in (1, 2))
    assert fingerprints.model_differences(one.model, two.model) != []


def test_integer_levels_resolve_to_the_table_itself():
    for level in LEVELS:
        assert flexibility.resolve(level.level) is level
        assert flexibility.resolve(np.int64(level.level)) is level


def test_a_fractional_level_interpolates_log_period_and_damping_ratio():
    half = flexibility.resolve(3.5)
    assert half.period == pytest.approx(math.sqrt(LEVELS[3].period * LEVELS[4].period), rel=1e-12)
    assert half.damping_ratio == pytest.approx(0.1)
    # On the table's geometric ladder: T(x) = 0.05 s * 10 ** ((x - 1) / 7).
    for x in (1.25, 4.6, 7.9):
        assert flexibility.resolve(x).period == pytest.approx(0.05 * 10 ** ((x - 1) / 7), rel=1e-12)


def test_a_fractional_level_measures_between_its_neighbours():
    low, mid, high = (dynamics.free_release(level) for level in (3, 3.5, 4))
    assert low.period < mid.period < high.period
    assert mid.period == pytest.approx(flexibility.resolve(3.5, ARM).period, rel=0.03)
    assert mid.damping_ratio == pytest.approx(ARM[3].damping_ratio, rel=0.05)  # the neighbours' own ratio


def test_a_fractional_ant_level_measures_between_its_neighbours():
    low, mid, high = (ant_dynamics.free_bending(level)[0].period for level in (3, 3.5, 4))
    assert low < mid < high


@pytest.mark.parametrize(("flex", "period", "damping_ratio"), [
    (dict(period=0.2, damping_ratio=0.05), 0.2, 0.05),
    (dict(timeconst=0.1, dampratio=0.3), 2 * math.pi * 0.1 * 0.3, 0.3),
])
def test_an_explicit_spring_is_compiled_and_measured_as_given(flex, period, damping_ratio):
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=flex, random=0))
    env.reset()
    reading = env.task.flexibility(env.physics)
    assert reading["period"] == pytest.approx(period, rel=1e-9)
    assert reading["damping_ratio"] == pytest.approx(damping_ratio, rel=1e-9)
    assert reading["stiffness"] > 0 and reading["damping"] > 0 and reading["payload"] == 0.0
    measured = dynamics.free_release(flex)
    damped = period / math.sqrt(1 - damping_ratio**2)  # a release oscillates at the damped period
    assert measured.period == pytest.approx(damped, rel=0.02)
    assert measured.damping_ratio == pytest.approx(damping_ratio, rel=0.03)


def test_an_explicit_ant_spring_reads_back_as_given():
    env = suite.load("flex_ant", "walk", task_kwargs=dict(flex=dict(period=0.1, damping_ratio=0.2), random=0))
    env.reset()
    reading = env.task.flexibility(env.physics)
    assert reading["period"] == pytest.approx(0.1, rel=1e-9)
    assert reading["damping_ratio"] == pytest.approx(0.2, rel=1e-9)
    assert reading["stiffness"].shape == (8,) and reading["damping"].shape == (8,)


def test_a_zero_time_constant_is_the_rigid_arm():
    rigid = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=dict(timeconst=0.0, dampratio=1.0), random=7))
    rigid.reset()
    assert rigid.task.arm.pseudo_joint is None
    assert rigid.task.flexibility(rigid.physics)["stiffness"] is None


def _episodes(task_kwargs: dict, episodes: int, domain: str = "flex_reacher", task: str = "stay"):
    env = suite.load(domain, task, task_kwargs=task_kwargs)
    rows = []
    for _ in range(episodes):
        timestep = env.reset()
        diagnostics = env.task.diagnostics(env.physics)
        rows.append({key: diagnostics[key] for key in diagnostics if key.startswith("flex_")})
        # The draws are written into the compiled model, where the physics reads them, and never observed.
        arm_ids = env.task.robot.indices
        if "pseudo_joint" in arm_ids:
            assert env.physics.model.jnt_stiffness[arm_ids["pseudo_joint"]] == diagnostics["flex_stiffness"]
            assert env.physics.model.dof_damping[arm_ids["pseudo_dof"]] == diagnostics["flex_damping"]
        assert not any("flex" in key or "payload" in key for key in timestep.observation)
    return env, rows


def test_randomised_episodes_are_reproducible_from_the_seed_and_cover_the_range():
    kwargs = dict(flex_range=(1, 8), payload_range=(0.0, 0.02), random=3)
    env, first = _episodes(kwargs, 40)
    _, again = _episodes(kwargs, 40)
    _, other = _episodes({**kwargs, "random": 4}, 40)
    for a, b in zip(first, again, strict=True):
        assert a.keys() == b.keys() == {"flex_period", "flex_damping_ratio", "flex_stiffness", "flex_damping",
                                        "flex_payload"}
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    periods = np.array([row["flex_period"] for row in first])
    payloads = np.array([row["flex_payload"] for row in first])
    assert not np.array_equal(periods, [row["flex_period"] for row in other])
    assert ARM[1].period * (1 - 1e-9) <= periods.min() < ARM[2].period
    assert ARM[7].period < periods.max() <= ARM[8].period * (1 + 1e-9)
    assert 0.0 <= payloads.min() < 0.004 and 0.016 < payloads.max() <= 0.02
    np.testing.assert_allclose([row["flex_damping_ratio"] for row in first], ARM[1].damping_ratio, rtol=1e-9)
    assert env.task.units()["flex_period"] == "s" and env.task.units()["flex_payload"] == "kg"


def test_explicit_ranges_draw_log_uniform_periods_and_uniform_damping_ratios():
    _, rows = _episodes(dict(period_range=(0.1, 0.4), damping_ratio_range=(0.05, 0.2), random=0), 30,
                        domain="flex_ant", task="walk")
    periods = np.array([row["flex_period"] for row in rows])
    ratios = np.array([row["flex_damping_ratio"] for row in rows])
    assert 0.1 * (1 - 1e-9) <= periods.min() and periods.max() <= 0.4 * (1 + 1e-9)
    assert 0.05 * (1 - 1e-9) <= ratios.min() and ratios.max() <= 0.2 * (1 + 1e-9)
    assert periods.max() / periods.min() > 2.5 and ratios.max() - ratios.min() > 0.1
    assert rows[0]["flex_stiffness"].shape == (8,)


def test_a_fixed_period_range_changes_only_the_spring_and_keeps_the_damping_ratio_of_flex():
    _, rows = _episodes(dict(flex=2, period_range=(0.3, 0.3), random=0), 2)
    for row in rows:
        assert row["flex_period"] == pytest.approx(0.3, rel=1e-9)
        assert row["flex_damping_ratio"] == pytest.approx(ARM[2].damping_ratio, rel=1e-9)


def test_a_drawn_damping_ratio_keeps_the_ants_own_period_of_flex():
    from flexsuite.entities.ant import ball_period

    env, rows = _episodes(dict(flex=4, damping_ratio_range=(0.05, 0.2), random=0), 3, domain="flex_ant",
                          task="walk")
    for row in rows:
        assert row["flex_period"] == pytest.approx(ball_period(LEVELS[4]), rel=1e-9)
    assert len({float(row["flex_damping_ratio"]) for row in rows}) == 3
    assert set(env.task.units()) >= {"flex_period", "flex_damping_ratio", "flex_stiffness", "flex_damping"}


def _pseudo_joint_inertia(payload: float) -> float:
    """The inertia (kg m^2) the pseudo-joint swings with the base held: its diagonal entry of MuJoCo's
    joint-space inertia matrix, straight arm."""
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, random=0, payload=payload))
    env.reset()
    model, data = env.physics.model.ptr, env.physics.data.ptr
    mujoco.mj_resetData(model, data)
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    dof = env.task.arm.indices["pseudo_dof"]
    return float(full[dof, dof])


def test_a_tip_payload_lengthens_the_bending_period_as_a_mass_spring():
    bare = _pseudo_joint_inertia(0.0)
    bare_period = dynamics.held_release(4).period
    for payload in (0.01, 0.02):
        inertia = _pseudo_joint_inertia(payload)
        # A point mass at the tip, HALF_LENGTH from the pseudo-joint.
        assert inertia - bare == pytest.approx(payload * HALF_LENGTH**2, rel=1e-9)
        measured = dynamics.held_release(4, payload=payload).period
        # The spring is unchanged, so the period grows as sqrt(inertia): within 2% (measured 0.4-0.5% short).
        assert measured / bare_period == pytest.approx(math.sqrt(inertia / bare), rel=0.02)


@pytest.mark.parametrize(("kwargs", "fragments"), [
    (dict(flex=8.5), ["outside [0, 8]", "float level in [1, 8]", "dict(period"]),
    (dict(flex=-0.5), ["outside [0, 8]"]),
    (dict(flex=9), ["unknown flex level 9", "integers 0..8"]),
    (dict(flex=-1), ["unknown flex level -1", "integers 0..8"]),
    (dict(flex=0.5), ["no pseudo-joint", "dict(period"]),
    (dict(flex=math.nan), ["finite", "valid flex values"]),
    (dict(flex=math.inf), ["finite"]),
    (dict(flex="soft"), ["a level or a dict", "integer level 0..8"]),
    (dict(flex=dict(period=0.2)), ["keys", "damping_ratio", "timeconst", "dampratio"]),
    (dict(flex=dict(period=0.2, damping_ratio=0.1, mass=1)), ["keys", "'period'", "'timeconst'"]),
    (dict(flex=dict(period=-0.2, damping_ratio=0.1)), [">= 0 s", "damping ratios > 0"]),
    (dict(flex=dict(period=0.2, damping_ratio=0.0)), ["damping ratios > 0"]),
    (dict(flex=dict(period=math.inf, damping_ratio=0.1)), ["finite"]),
    (dict(flex=dict(timeconst=-0.1, dampratio=1.0)), ["timeconst", ">= 0"]),
    (dict(flex_range=(8, 1)), ["reversed", "1 <= lo <= hi <= 8"]),
    (dict(flex_range=()), ["pair", "1 <= lo <= hi <= 8"]),
    (dict(flex_range=(0, 8)), ["out of bounds", "1 <= lo"]),
    (dict(flex_range=(1, math.nan)), ["finite"]),
    (dict(flex_range=(1, 8), flex=3), ["without flex"]),
    (dict(period_range=(0.0, 0.2)), ["0 < lo"]),
    (dict(period_range=(0.3, 0.2)), ["reversed"]),
    (dict(damping_ratio_range=(-0.1, 0.2)), ["0 < lo"]),
    (dict(period_range=(0.1, 0.2), flex=0), ["rigid"]),
    (dict(payload=-0.01), [">= 0 kg"]),
    (dict(payload=math.nan), ["finite"]),
    (dict(payload_range=(0.02, 0.0)), ["reversed", "kg"]),
    (dict(payload_range=(-0.01, 0.0)), ["out of bounds", "0 <= lo"]),
    (dict(payload=0.01, payload_range=(0, 0.02)), ["not both"]),
])
def test_bad_flexibility_input_raises_one_value_error_naming_the_valid_choices(kwargs, fragments):
    with pytest.raises(ValueError) as error:
        suite.load("flex_reacher", "stay", task_kwargs=kwargs)
    for fragment in fragments:
        assert fragment in str(error.value), (fragment, str(error.value))


def test_a_payload_is_refused_for_the_ant_naming_the_arm_tasks():
    with pytest.raises(ValueError, match=r"payload.*does not apply to flex_ant/walk.*flex_reacher/reach"):
        suite.load("flex_ant", "walk", task_kwargs=dict(payload=0.01))


def test_the_drawn_values_are_recorded_with_the_diagnostics(tmp_path):
    from flexsuite.recording import EpisodeRecorder, random_policy
    from tests.helpers.recording import SCALARS, read_recording, run_and_record

    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex_range=(1, 8), payload=0.01, random=5))
    with EpisodeRecorder(tmp_path / "drawn.rrd") as recorder:
        truth = run_and_record(env, recorder, 2, random_policy(env.action_spec(), seed=0))
    temporal, _, _ = read_recording(tmp_path / "drawn.rrd")
    for name in ("flex_period", "flex_stiffness", "flex_payload"):
        logged = np.concatenate(temporal[f"/diagnostics/{name}"][SCALARS])
        expected = [float(row["diag"][name]) for episode in truth for row in episode["rows"]]
        np.testing.assert_array_equal(logged, expected, err_msg=name)
    periods = [episode["rows"][0]["diag"]["flex_period"] for episode in truth]
    assert periods[0] != periods[1]  # a new spring each episode


# ---- springs the timestep cannot integrate, absurd payloads: refused at load (`flexsuite.stability`) --------------

def _release_grows(domain: str, task: str, period: float, damping_ratio: float, substeps: int = 2000) -> bool:
    """A free release of the robot's springs set to `period` (bypassing the load check, as an episode's
    `set_spring` writes them): True if MuJoCo's velocities end 10 times above the kick, or blow up (MuJoCo
    then warns and resets the state)."""
    env = suite.load(domain, task, task_kwargs=dict(flex=dict(period=0.05, damping_ratio=damping_ratio), random=0))
    env.reset()
    robot, physics = env.task.robot, env.physics
    robot.set_spring(physics, flexibility.FlexLevel(None, period, damping_ratio))
    model, data = physics.model.ptr, physics.data.ptr
    springs = [model.jnt_dofadr[j] for j in np.flatnonzero(model.jnt_stiffness > 0)]
    data.qvel[springs] += 1e-3
    kick = np.abs(data.qvel).max()
    for _ in range(substeps):
        mujoco.mj_step(model, data)
        if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            return True
    return bool(np.abs(data.qvel).max() > 10 * kick)


@pytest.mark.parametrize("damping_ratio", [0.01, 0.1, 1.0])
def test_the_derived_spring_bound_is_where_mujoco_diverges(damping_ratio):
    from flexsuite import stability

    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4))
    bound = stability.shortest_stable_period(env.task.robot, env.physics, damping_ratio)
    # One pseudo-joint: the coupled bound is the single mode's closed form at the model's own timestep.
    timestep = env.physics.model.opt.timestep
    assert bound == pytest.approx(stability.single_mode_period_bound(timestep, damping_ratio), rel=1e-4)
    assert _release_grows("flex_reacher", "stay", 0.98 * bound, damping_ratio)
    assert not _release_grows("flex_reacher", "stay", 1.02 * bound, damping_ratio)


def test_the_ants_bound_comes_from_its_fastest_coupled_mode_and_holds_in_mujoco():
    from flexsuite import stability

    env = suite.load("flex_ant", "walk", task_kwargs=dict(flex=4))
    bound = stability.shortest_stable_period(env.task.robot, env.physics, 0.1)
    # The ball springs also twist each light segment about its axis: a mode far faster than the bending one.
    assert bound > 3 * stability.single_mode_period_bound(env.physics.model.opt.timestep, 0.1)
    assert _release_grows("flex_ant", "walk", 0.9 * bound, 0.1, substeps=4000)
    assert not _release_grows("flex_ant", "walk", 1.1 * bound, 0.1, substeps=4000)


@pytest.mark.parametrize("domain, task", [("flex_reacher", "stay"), ("flex_thrower", "throw"), ("flex_ant", "walk")])
def test_every_table_level_is_well_inside_the_integrable_springs(domain, task):
    from flexsuite import stability

    for level in LEVELS[1:]:
        env = suite.load(domain, task, task_kwargs=dict(flex=level.level))
        reading = env.task.robot.flexibility(env.physics)
        bound = stability.shortest_stable_period(env.task.robot, env.physics, float(np.min(reading["damping_ratio"])))
        assert float(np.min(reading["period"])) > 1.5 * bound, (level, reading["period"], bound)


@pytest.mark.parametrize(("domain", "task", "kwargs", "fragments"), [
    ("flex_reacher", "stay", dict(flex=dict(period=0.005, damping_ratio=0.1)),
     ["period 0.005 s", "0.002 s timestep", "valid periods at this damping ratio are >= 0.00568"]),
    ("flex_reacher", "reach", dict(flex=dict(timeconst=0.004, dampratio=0.1)), [">= 0.00568"]),
    ("flex_reacher", "stay", dict(flex=4, period_range=(0.003, 0.2), version=1),  # version 1's damping ratio 0.1
     ["period_range=(0.003, 0.2)", ">= 0.00568"]),
    ("flex_reacher", "stay", dict(flex=4, period_range=(0.003, 0.2)), ["period_range=(0.003, 0.2)", ">= 0.00615"]),
    ("flex_reacher", "stay", dict(flex=dict(period=0.0058, damping_ratio=0.2), damping_ratio_range=(0.01, 0.2)),
     ["damping ratio 0.01", ">= 0.00622"]),
    ("flex_ant", "walk", dict(flex=dict(period=0.02, damping_ratio=0.1)), ["period 0.02 s", ">= 0.029"]),
    ("flex_reacher", "stay", dict(flex=8, payload=1e9), ["payload=1000000000.0", "valid payloads are 0 to ",
                                                       "100 times the arm's own mass"]),
    ("flex_thrower", "throw", dict(flex=0, payload_range=(0.0, 1e4)), ["payload_range=(0.0, 10000.0)", "0 to "]),
])
def test_springs_the_timestep_cannot_integrate_and_absurd_payloads_are_refused_at_load(domain, task, kwargs,
                                                                                       fragments):
    with pytest.raises(ValueError) as error:
        suite.load(domain, task, task_kwargs=kwargs)
    for fragment in fragments:
        assert fragment in str(error.value), (fragment, str(error.value))


def test_the_integrable_limits_themselves_load_and_run():
    from flexsuite import stability

    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, payload=0.0))
    bound = stability.shortest_stable_period(env.task.robot, env.physics, 0.1)
    heaviest = stability.max_payload(env.task.robot, env.physics)
    assert heaviest == pytest.approx(stability.MAX_PAYLOAD_RATIO * float(np.sum(env.physics.model.body_mass)))
    with pytest.raises(ValueError, match=f"valid payloads are 0 to {heaviest:.6g} kg"):
        suite.load("flex_reacher", "stay", task_kwargs=dict(flex=4, payload=1.01 * heaviest))
    for kwargs in (dict(flex=dict(period=1.01 * bound, damping_ratio=0.1)), dict(flex=8, payload=heaviest)):
        env = suite.load("flex_reacher", "stay", task_kwargs=dict(random=0, **kwargs))
        timestep = env.reset()
        while not timestep.last():
            timestep = env.step(np.ones(env.action_spec().shape))
        assert np.isfinite(env.physics.data.qpos).all()
