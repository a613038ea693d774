"""Observation channels constant by construction: declared where the sensors are defined, dropped before MI."""

from __future__ import annotations

import numpy as np
import pytest

from analysis import rollouts
from analysis.mi import ash_mutual_information, mutual_information
from analysis.mi.ksg import ksg_mutual_information
from flexsuite import suite
from flexsuite.sensors import constant_channels


@pytest.mark.parametrize(("domain", "task"), [("flex_reacher", "stay"), ("flex_thrower", "throw")])
@pytest.mark.parametrize("flex", [0, 8])
def test_declared_constant_channels_are_exactly_the_measured_constant_ones(domain, task, flex):
    """On random-policy rollouts (plus a full-torque swing that strikes the puck) the columns without spread
    are the declared ones: the arm's accelerometer z and gyro x, y."""
    data = rollouts.collect_random_policy(domain, task, flex, "both", episodes=2, seed=flex)
    assert data.constant == {"arm/tip_accelerometer": (2,), "arm/tip_gyro": (0, 1)}
    keys = list(data.observations)
    measured = {name for name, const in zip(data.column_names(keys), rollouts.constant_columns(data.matrix(keys)),
                                            strict=True) if const}
    assert measured == set(data.declared_constant_names(keys))
    np.testing.assert_allclose(data.observations["arm/tip_accelerometer"][:, 2], 9.81, atol=1e-6)
    env = suite.load(domain, task, task_kwargs=dict(flex=flex, sensors="both", random=0))
    env.reset()
    for i in range(120):  # a swing the long way round: fast, bending, and (thrower) through the puck
        timestep = env.step([-1.0 if i < 90 else 1.0])
        np.testing.assert_allclose(timestep.observation["arm/tip_accelerometer"][2], 9.81, atol=1e-6)
        np.testing.assert_allclose(timestep.observation["arm/tip_gyro"][:2], 0.0, atol=1e-9)
    assert np.abs(timestep.observation["arm/tip_gyro"][2]) > 1.0  # the free channels do move


def test_only_enabled_observables_are_listed():
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(sensors="angles", random=0))
    assert constant_channels(env) == {}
    env = suite.load("flex_ant", "walk", task_kwargs=dict(sensors="both", random=0))
    assert constant_channels(env) == {}  # nothing is constant on a walking ant


def test_a_constant_column_does_not_change_binned_mi_or_ksg():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(2000, 2))
    y = x[:, :1] + 0.5 * rng.normal(size=(2000, 1))
    with_constant = np.column_stack([x[:, 0], np.full(2000, 9.81), x[:, 1], np.zeros(2000)])
    with pytest.raises(ValueError, match="constant"):
        mutual_information(with_constant, y, n_null=0, n_boot=0)  # unfiltered, it cannot be binned
    kept, names, dropped = rollouts.drop_constant_columns(with_constant, ["a", "g", "b", "z"], declared=["z"])
    assert names == ["a", "b"] and dropped == ["g", "z"]
    np.testing.assert_array_equal(kept, x)
    assert ash_mutual_information(kept, y, bins=10) == ash_mutual_information(x, y, bins=10)
    assert ksg_mutual_information(kept, y) == ksg_mutual_information(x, y)
    # declared channels go even when the data happen to vary (noise on a channel that carries nothing)
    noisy = with_constant.copy()
    noisy[:, 3] = 1e-3 * rng.normal(size=2000)
    assert rollouts.drop_constant_columns(noisy, ["a", "g", "b", "z"], declared=["z"])[1] == ["a", "b"]


def test_rollouts_informative_matrix_drops_the_declared_channels():
    data = rollouts.collect_random_policy("flex_reacher", "stay", 4, "imu", episodes=1, seed=0)
    matrix, names, dropped = data.informative_matrix(list(data.observations))
    assert dropped == ["arm/tip_accelerometer[2]", "arm/tip_gyro[0]", "arm/tip_gyro[1]"]
    assert matrix.shape == (200, 2 + 3 + 3 - 3) and "arm/tip_gyro[2]" in names
    assert len(data.select_episodes(np.array([0])).constant) == 2
