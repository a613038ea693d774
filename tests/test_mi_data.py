"""Random-policy collection (analysis.rollouts) and the flexsuite-mi command, on tiny sample counts."""

from __future__ import annotations

import csv

import numpy as np
import pytest

suite = pytest.importorskip("flexsuite.suite", reason="flexsuite.suite is needed to collect rollouts")

from analysis import mi_cli, rollouts  # noqa: E402
from analysis.mi.pipeline import thin  # noqa: E402


def test_collect_random_policy_records_every_step_with_episode_labels():
    r = rollouts.collect_random_policy("flex_reacher", "stay", 2, "both", episodes=2, seed=3)
    assert len(r) == 400 and r.meta["episodes"] == 2
    np.testing.assert_array_equal(r.episode, np.repeat([0, 1], 200))
    np.testing.assert_array_equal(r.step, np.tile(np.arange(200), 2))
    assert r.positions["tip_position"].shape == (400, 3)
    assert np.all(np.isfinite(r.reward)) and r.reward.shape == (400,)
    assert r.matrix(list(r.observations)).shape[0] == 400
    assert len(r.column_names(["tip_to_goal"])) == r.observations["tip_to_goal"].shape[1]
    again = rollouts.collect_random_policy("flex_reacher", "stay", 2, "both", episodes=1, seed=3)
    np.testing.assert_array_equal(again.reward, r.reward[:200])  # seeded
    assert len(r.select_episodes(np.array([1]))) == 200


def test_max_samples_stops_after_whole_episodes_and_arguments_are_checked():
    r = rollouts.collect_random_policy("flex_reacher", "stay", 0, "angles", max_samples=250, seed=0)
    assert len(r) == 400
    with pytest.raises(ValueError, match="episodes or max_samples"):
        rollouts.collect_random_policy("flex_reacher", "stay", 0, "angles")


def test_sensor_sets_are_subsets_of_both():
    both = set(rollouts.observation_keys("flex_thrower", "throw", 4, "both"))
    for s in ("angles", "imu"):
        assert set(rollouts.observation_keys("flex_thrower", "throw", 4, s)) <= both


def test_thinning_takes_every_mth_step_of_every_episode():
    step = np.tile(np.arange(100), 30)
    idx = thin(step, 600)
    assert len(idx) == 600 and set(step[idx]) == set(range(0, 100, 5))


def test_cli_writes_table_and_figure(tmp_path):
    rc = mi_cli.main(["--robot", "flex_reacher", "--flex", "3", "--samples", "600", "--sensors", "angles",
                      "both", "--nreps", "1", "--null", "2", "--boot", "2", "--ksg-samples", "300", "--ksg-null",
                      "1", "--ksg-boot", "2", "--bins", "10", "--decoder", "knn", "--decoder-folds", "2",
                      "--decoder-boot", "3", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    with open(tmp_path / "mi_reacher.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * 2 * 3  # sensor sets x targets x (ash nreps 1, ksg, decoder bound)
    assert {r["label"] for r in rows} == {"ash10x3", "ksg3", "bound_knn"}
    bounds = [r for r in rows if r["label"] == "bound_knn"]
    assert all(r["estimator"] == "decoder" and r["folds"] == "2" and r["estimate"] == r["corrected"]
               and float(r["ci_low"]) <= float(r["estimate"]) <= float(r["ci_high"]) for r in bounds)
    # every row carries the nesting check of its (level, target, label); angles and both only: both >= angles
    assert all(r["nesting"] in ("holds", "within intervals", "violated") for r in rows)
    for r in rows:
        twin = next(o for o in rows if (o["target"], o["label"]) == (r["target"], r["label"]) and o is not r)
        both, angles = (r, twin) if r["sensors"] == "both" else (twin, r)
        value = "estimate" if r["label"].startswith("ash") else "corrected"
        if float(both[value]) >= float(angles[value]):
            assert r["nesting"] == "holds" and r["nesting_note"] == ""
    assert {r["task"] for r in rows} == {"stay"}
    assert {r["target"] for r in rows} == {"end_effector", "reward"}
    assert all(r["dropped"] == "tip_position[2]" or "tip_position[2]" in r["dropped"]
               for r in rows if r["target"] == "end_effector")
    assert (tmp_path / "mi_reacher.png").stat().st_size > 10_000
    text = (tmp_path / "mi_reacher.md").read_text()
    assert "| 3 | angles |" in text and "bound_knn lower bound [CI]" in text
    assert "- level 3, ksg3: both >= angles, imu " in text


def test_position_may_name_the_tasks_end_effector_with_columns(monkeypatch):
    monkeypatch.setattr(mi_cli, "run", lambda *a, **k: (_ for _ in ()).throw(AssertionError("work started")))
    with pytest.raises(AssertionError, match="work started"):
        mi_cli.main(["--robot", "flex_ant", "--flex", "0", "--position", "feet_position[3:6]", "--quiet"])


def test_the_ants_end_effector_is_its_first_foot_and_positions_take_columns():
    assert rollouts.mi_position("flex_ant", "feet_position") == "feet_position[0:3]"
    assert rollouts.mi_position("flex_reacher", "tip_position") == "tip_position"
    assert rollouts.parse_position("feet_position[3:6]") == ("feet_position", slice(3, 6))
    assert rollouts.parse_position("puck_position") == ("puck_position", slice(None))
    for bad in ("feet_position[3]", "feet_position[6:3]", "[0:3]", "feet_position[a:b]"):
        with pytest.raises(ValueError, match="KEY or KEY"):
            rollouts.parse_position(bad)


@pytest.mark.parametrize("domain,task,name,diagnostic,width", [
    ("flex_reacher", "stay", "tip_position", "tip_position", 3),
    ("flex_thrower", "throw", "puck_position", "puck_position", 3),
    ("flex_ant", "walk", "feet_position", "feet_positions", 12)])
def test_end_effector_is_the_tip_the_puck_or_the_feet(domain, task, name, diagnostic, width):
    env = suite.load(domain, task, task_kwargs=dict(flex=4, random=0))
    try:
        env.reset()
        got, pos = rollouts.end_effector(env)
        assert (got, pos.shape) == (name, (width,))
        np.testing.assert_array_equal(pos, np.ravel(env.task.diagnostics(env.physics)[diagnostic]))
        assert diagnostic in rollouts.position_keys(env)
    finally:
        env.close()
    assert rollouts.default_task(domain) == task


def test_end_effector_is_what_the_task_declares_and_nothing_is_guessed():
    class Task:
        END_EFFECTOR = "hand"

        def end_effector(self, physics):
            return np.array([[1.0, 2.0], [3.0, 4.0]]) * physics

        def diagnostics(self, physics):
            return {"tip_position": np.zeros(3)}

    class Env:
        task, physics = Task(), 2.0

    name, pos = rollouts.end_effector(Env())
    assert name == "hand_position"
    np.testing.assert_array_equal(pos, [2.0, 4.0, 6.0, 8.0])
    Env.task = type("Bare", (), {"diagnostics": lambda self, physics: {"tip_position": np.zeros(3)}})()
    with pytest.raises(ValueError, match=r"Bare has no end_effector\(physics\)"):
        rollouts.end_effector(Env())


def test_collection_records_the_end_effector_name():
    r = rollouts.collect_random_policy("flex_thrower", "throw", 0, "angles", episodes=1, seed=0)
    assert r.meta["end_effector"] == "puck_position" and r.positions["puck_position"].shape == (200, 3)
