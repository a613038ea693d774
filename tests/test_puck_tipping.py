"""The thrower's puck: the free puck of tasks versions 1-2 tips and rolls at the flexible levels, the upright
puck (`ThrowerDesign.puck_upright`) slides, spins and stops as friction says (`flexsuite.measure.puck_tipping`)."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from flexsuite import suite
from flexsuite.entities.puck import PUCK_HALF_HEIGHT
from flexsuite.measure import puck_tipping
from flexsuite.measure.baselines import constant_policy
from flexsuite.measure.doc_tables import block, table_cells
from flexsuite.versions import registered

TASKS_DOC = Path(__file__).resolve().parents[1] / "docs" / "tasks.md"

# Episodes (seeds) in which held +1 at level 8 tipped the free puck on the machine that wrote docs/tasks.md's
# table, each moving it 2.0-2.6 m. A rollout this long is chaotic, so another CPU may tip a different subset.
TIPPED_HERE = (98, 28, 85, 17, 16, 22)
SLIDE_FRICTION = 0.45  # version 2's puck (`versions.DESIGNS[2].thrower.puck_friction`)


def test_tilt_is_the_angle_between_the_pucks_axis_and_the_vertical():
    def about_x(angle):
        c, s = math.cos(angle), math.sin(angle)
        return np.array([1, 0, 0, 0, c, -s, 0, s, c], dtype=float)

    xmat = np.stack([about_x(0.0), about_x(0.3), about_x(math.pi / 2), about_x(math.pi)])
    np.testing.assert_allclose(puck_tipping.puck_tilt(xmat), [0.0, 0.3, math.pi / 2, math.pi], atol=1e-12)
    assert puck_tipping.puck_tilt(xmat.reshape(2, 2, 9)).shape == (2, 2)


def test_the_summary_counts_tipped_episodes_and_leaves_them_out_of_the_other_mean():
    episodes = [puck_tipping.Episode(10.0, 0.2, 0.01), puck_tipping.Episode(30.0, 0.4, 0.1),
                puck_tipping.Episode(230.0, 2.4, 1.2)]
    s = puck_tipping.summary(episodes)
    assert s["tipped"] == 1
    assert s["return"] == pytest.approx(90.0)
    assert s["return_se"] == pytest.approx(np.std([10, 30, 230], ddof=1) / math.sqrt(3))
    assert s["return_untipped"] == pytest.approx(20.0)
    assert (s["longest_untipped"], s["shortest_tipped"]) == (0.4, 2.4)
    assert math.isnan(puck_tipping.summary(episodes[:2])["shortest_tipped"])


def test_unknown_policies_and_pucks_name_the_valid_ones():
    with pytest.raises(ValueError, match="push_plus"):
        puck_tipping.survey(0, ["push_sideways"], episodes=1)
    with pytest.raises(ValueError, match="upright"):
        puck_tipping.markdown(levels=[0], policies=["zero"], episodes=2, pucks=["glued"])


def _upright_env(level: int, seed: int = 0):
    with registered(puck_tipping.upright_candidate()) as version:
        env = suite.load("flex_thrower", "throw", task_kwargs=dict(flex=level, random=seed, version=version))
        env.reset()
    return env


def _table_rows(text: str) -> list[tuple[str, ...]]:
    """The data rows of a puck table (`puck_tipping.markdown`)."""
    rows = [table_cells(line) for line in text.splitlines()]
    return [r for r in rows if r and r[0] in puck_tipping.PUCKS]


def test_the_upright_puck_has_four_joints_and_sets_its_pose_and_heading():
    env = _upright_env(0)
    puck = env.task.puck
    assert puck.upright
    joints = puck._upright_joints
    kinds = [int(env.physics.model.jnt_type[env.physics.bind(j).element_id]) for j in joints]
    assert kinds == [mujoco.mjtJoint.mjJNT_SLIDE] * 3 + [mujoco.mjtJoint.mjJNT_HINGE]
    assert mujoco.mjtJoint.mjJNT_FREE not in env.physics.model.jnt_type
    heading = 0.7
    puck.set_pose(env.physics, position=np.array([0.1, -0.2, PUCK_HALF_HEIGHT]),
                  quaternion=np.array([math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2)]))
    puck.set_velocity(env.physics, velocity=np.array([0.5, 0.0, 0.0]), angular_velocity=np.array([0.0, 0.0, 3.0]))
    np.testing.assert_allclose(env.physics.bind(joints).qpos, [0.1, -0.2, PUCK_HALF_HEIGHT, heading])
    np.testing.assert_allclose(env.physics.bind(joints).qvel, [0.5, 0.0, 0.0, 3.0])


def test_a_struck_upright_puck_slides_to_rest_where_coulomb_friction_says_and_stays_flat():
    """Launched at 1 m/s on the floor, it stops within v^2 / (2 mu g) = 0.113 m (mu 0.45), as a sliding block."""
    env = _upright_env(0)
    physics, puck = env.physics, env.task.puck
    start = puck.position(physics).copy()
    puck.set_velocity(physics, velocity=np.array([1.0, 0.0, 0.0]), angular_velocity=np.zeros(3))
    body = env.task.ids["puck_body"]
    for _ in range(500):  # 1 s
        physics.step()
        assert puck_tipping.puck_tilt(physics.data.xmat[body]) < 1e-6  # arccos of 1 - 1e-16 is 1.5e-8
    travelled = np.linalg.norm((puck.position(physics) - start)[:2])
    assert travelled == pytest.approx(1.0 / (2 * SLIDE_FRICTION * 9.81), rel=0.15)
    assert np.linalg.norm(physics.bind(puck._upright_joints).qvel[:3]) < 1e-3
    assert abs(puck.position(physics)[2] - PUCK_HALF_HEIGHT) < 1e-3


def test_held_push_at_level_8_tips_the_free_puck_and_never_the_upright_one():
    """On the episodes where the free puck tipped here, at least half tip on any CPU; the upright puck on the
    same episodes never tilts and slides no further than any untipped free puck did (0.57 m at most, docs/tasks.md)."""
    free = suite.load("flex_thrower", "throw", task_kwargs=dict(flex=8, random=0))
    free_episodes = [puck_tipping.play(free, constant_policy(1.0)(free, 8, 0), k) for k in TIPPED_HERE]
    assert sum(e.tipped for e in free_episodes) >= len(TIPPED_HERE) // 2
    assert max(e.displacement for e in free_episodes if e.tipped) > 1.0
    upright = _upright_env(8)
    upright_episodes = [puck_tipping.play(upright, constant_policy(1.0)(upright, 8, 0), k) for k in TIPPED_HERE]
    assert all(e.max_tilt < 1e-6 for e in upright_episodes)
    assert max(e.displacement for e in upright_episodes) < 0.6


def test_the_committed_table_shows_the_upright_puck_never_tipped_and_the_free_one_tipped_only_when_flexible():
    rows = _table_rows(block(TASKS_DOC.read_text(), puck_tipping.GENERATED_START, puck_tipping.GENERATED_END))
    assert len(rows) == len(puck_tipping.PUCKS) * len(puck_tipping.LEVELS) * len(puck_tipping.POLICIES)
    assert all(r[4] == "0" for r in rows if r[0] == "upright")
    free_tipped = {int(r[1]): 0 for r in rows}
    for r in rows:
        if r[0] == "free":
            free_tipped[int(r[1])] += int(r[4])
    assert free_tipped[0] == 0 and free_tipped[8] > 0
    assert all(r[4] == "0" for r in rows if r[2] == "aimed_throw")  # the aimed throw never tips it


@pytest.mark.slow
def test_the_committed_table_regenerates_with_the_upright_rows_exact_in_form():
    """The whole table again (2 min 48 s of CPU here): the same rows; the tipped counts of the upright
    puck are 0 again and the free puck's at level 8 again above 0 (the counts themselves are chaotic)."""
    fresh_rows = _table_rows(puck_tipping.markdown())
    assert all(r[4] == "0" for r in fresh_rows if r[0] == "upright")
    assert sum(int(r[4]) for r in fresh_rows if r[0] == "free" and r[1] == "8") > 0


def test_write_replaces_only_the_generated_block_of_the_document(tmp_path):
    doc = tmp_path / "tasks.md"
    doc.write_text(f"before\n\n{puck_tipping.generated_block('old table')}\n\nafter\n")
    assert puck_tipping.main(["--flex", "0", "--policies", "push_plus", "--episodes", "2", "--pucks", "free",
                              "--write", str(doc)]) == 0
    text = doc.read_text()
    assert text.startswith("before\n\n") and text.endswith("\n\nafter\n") and "old table" not in text
    rows = _table_rows(block(text, puck_tipping.GENERATED_START, puck_tipping.GENERATED_END))
    assert [r[:3] for r in rows] == [("free", "0", "push_plus")]
