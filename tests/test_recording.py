"""Recordings: written with `flexsuite.recording`, read back with rerun's own reader (`rerun.chunk.RrdReader`,
and once `python -m rerun rrd verify`), compared with what the environment said at every step."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from flexsuite import suite
from flexsuite.recording import (
    EpisodeRecorder,
    RecordingEnvironment,
    RecordingError,
    ViewerFallbackWarning,
    ViewerUnavailableError,
    random_policy,
    record_episodes,
)

SCALARS = "Scalars:scalars"


def read_recording(path):
    """{entity: {"step": (n,), "sim_time": (n,) seconds, column: [rows]}} for temporal data, and
    {entity: {column: value}} for static data, from rerun's reader."""
    reader = RrdReader(path)
    assert len(reader.recordings()) == 1
    temporal: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    static: dict[str, dict] = defaultdict(dict)
    for chunk in reader.stream():
        batch = chunk.to_record_batch()
        columns = [n for n in batch.schema.names if n != "rerun.controls.RowId"]
        if chunk.is_static:
            for name in columns:
                static[chunk.entity_path][name] = batch.column(name).to_pylist()[0]
            continue
        for name in columns:
            if name == "sim_time":  # a duration in nanoseconds
                values = list(np.asarray(batch.column(name).cast(pa.int64())) * 1e-9)
            else:
                values = batch.column(name).to_pylist()
            temporal[chunk.entity_path][name].extend(values)
    out = {}
    for entity, cols in temporal.items():
        order = np.argsort(cols["step"], kind="stable")
        out[entity] = {k: [v[i] for i in order] for k, v in cols.items()}
        out[entity]["step"] = np.asarray(out[entity]["step"])
    return out, dict(static), reader


def run_and_record(env, recorder, episodes, policy, metadata=None):
    """Runs episodes through the recorder hook, collecting what the environment says at every timestep."""
    truth = []
    for e in range(episodes):
        recorder.begin_episode({"eval_episode": e} if metadata is None else metadata)
        ts = env.reset()
        recorder.record_step(ts, None, env)
        rows = [dict(reward=None, diag=env.task.diagnostics(env.physics), obs=dict(ts.observation), action=None)]
        while not ts.last():
            action = policy(ts.observation)
            ts = env.step(action)
            recorder.record_step(ts, action, env)
            rows.append(dict(reward=ts.reward, diag=env.task.diagnostics(env.physics), obs=dict(ts.observation),
                             action=np.asarray(action)))
        recorder.end_episode()
        truth.append(dict(rows=rows, success=env.task.success(env.physics)))
    return truth


@pytest.fixture(scope="module")
def stay_recording(tmp_path_factory):
    """Two `stay` episodes at the floppiest level with both sensor sets, random actions, via the hook API."""
    path = tmp_path_factory.mktemp("rec") / "stay.rrd"
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=8, sensors="both", random=3))
    meta = {"task": "flex_reacher/stay", "flex": 8, "sensors": "both", "seed": 3, "checkpoint": "none"}
    with EpisodeRecorder(path, metadata=meta) as recorder:
        truth = run_and_record(env, recorder, 2, random_policy(env.action_spec(), seed=1))
        summaries = recorder.episodes
    return path, truth, summaries


def test_entity_paths_steps_and_timelines(stay_recording):
    path, truth, summaries = stay_recording
    temporal, static, reader = read_recording(path)
    expected = {"/scene/arm", "/scene/tip", "/scene/rigid_tip", "/scene/rigid_arm", "/scene/goal",
                "/scene/tip_path", "/reward/step", "/reward/return", "/action", "/diagnostics/tip_deflection",
                "/diagnostics/pseudo_joint_angles", "/diagnostics/tip_to_goal_distance", "/episodes/log",
                "/observations/tip_to_goal", "/observations/arm/base_angle", "/observations/arm/base_velocity",
                "/observations/arm/tip_accelerometer", "/observations/arm/tip_gyro"}
    assert expected <= set(temporal), expected - set(temporal)
    lengths = [len(t["rows"]) for t in truth]  # timesteps per episode, the reset included
    assert lengths == [201, 201]
    # The reset and every step on the `step` timeline, episodes back to back; rewards/actions after resets.
    np.testing.assert_array_equal(temporal["/scene/arm"]["step"], np.arange(sum(lengths)))
    np.testing.assert_array_equal(temporal["/diagnostics/tip_deflection"]["step"], np.arange(sum(lengths)))
    reward_steps = np.concatenate([np.arange(1, 201), np.arange(202, 402)])
    np.testing.assert_array_equal(temporal["/reward/step"]["step"], reward_steps)
    np.testing.assert_array_equal(temporal["/action"]["step"], reward_steps)
    sim = np.asarray(temporal["/scene/arm"]["sim_time"])
    assert np.all(np.diff(sim) > 0)  # monotonic across episodes too
    np.testing.assert_allclose(np.diff(sim), 0.02, atol=1e-6)
    # Episode boundaries and metadata as static entries; a blueprint in the file.
    for summary, episode in zip(summaries, ("/episodes/000", "/episodes/001"), strict=True):
        values = {k.split(":")[-1]: v for k, v in static[episode].items()}
        assert values["first_step"] == [summary.first_step] and values["last_step"] == [summary.last_step]
        assert values["steps"] == [200]
        assert values["eval_episode"] == [str(summary.index)] and values["success"] == [summary.success]
    meta = {k.split(":")[-1]: v[0] for k, v in static["/metadata"].items() if not k.endswith("text")}
    # metadata are text (rerun's AnyValues fixes a field's type per process)
    assert meta["task"] == "flex_reacher/stay" and meta["flex"] == "8" and meta["sensors"] == "both"
    assert meta["seed"] == "3" and meta["checkpoint"] == "none"
    assert "| task | flex_reacher/stay |" in static["/metadata"]["TextDocument:text"][0]
    assert len(reader.blueprints()) == 1


def test_logged_values_equal_the_environments(stay_recording):
    path, truth, summaries = stay_recording
    temporal, _, _ = read_recording(path)
    rows = [r for t in truth for r in t["rows"]]
    rewards = [r["reward"] for r in rows if r["reward"] is not None]
    # Scalars are stored as float64: the logged values are the environment's, bit for bit.
    np.testing.assert_array_equal(np.concatenate(temporal["/reward/step"][SCALARS]), rewards)
    returns = np.concatenate([np.cumsum([r["reward"] for r in t["rows"][1:]]) for t in truth])
    np.testing.assert_array_equal(np.concatenate(temporal["/reward/return"][SCALARS]), returns)
    for key in ("tip_deflection", "pseudo_joint_angles", "tip_to_goal_distance"):
        logged = np.array(temporal[f"/diagnostics/{key}"][SCALARS])
        env_values = np.array([np.ravel(r["diag"][key]) for r in rows])
        np.testing.assert_array_equal(logged, env_values, err_msg=key)
    assert np.max(np.array(temporal["/diagnostics/tip_deflection"][SCALARS])) > 1e-3  # level 8 does bend
    for key in rows[0]["obs"]:
        logged = np.array(temporal[f"/observations/{key}"][SCALARS])
        np.testing.assert_array_equal(logged, np.array([np.ravel(r["obs"][key]) for r in rows]), err_msg=key)
    actions = np.array([r["action"] for r in rows if r["action"] is not None])
    np.testing.assert_array_equal(np.array(temporal["/action"][SCALARS]), actions.reshape(len(actions), -1))
    # The 3D scene: base -> pseudo-joint and pseudo-joint -> tip per row (positions stored as float32).
    strips = np.array(temporal["/scene/arm"]["LineStrips3D:strips"])  # (rows, 2 strips, 2 points, 3)
    base = np.array([r["diag"]["base_position"] for r in rows])
    pseudo = np.array([r["diag"]["pseudo_joint_position"] for r in rows])
    tip = np.array([r["diag"]["tip_position"] for r in rows])
    for got, want in ((strips[:, 0, 0], base), (strips[:, 0, 1], pseudo), (strips[:, 1, 0], pseudo),
                      (strips[:, 1, 1], tip)):
        np.testing.assert_allclose(got, want, atol=1e-6)
    goal = np.array(temporal["/scene/goal"]["Points3D:positions"])[:, 0]
    np.testing.assert_allclose(goal, [r["diag"]["goal_position"] for r in rows], atol=1e-6)
    # Summaries match the environment too.
    for summary, t in zip(summaries, truth, strict=True):
        assert summary.episode_return == pytest.approx(sum(r["reward"] for r in t["rows"][1:]), abs=1e-9)
        assert summary.success == t["success"]


def test_rerun_cli_verifies_the_file(stay_recording):
    path = stay_recording[0]
    proc = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(path)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.parametrize(("domain", "task", "flex"), [("flex_thrower", "throw", 0), ("flex_reacher", "reach", 5)])
def test_other_tasks_and_levels(tmp_path, domain, task, flex):
    path = tmp_path / f"{task}.rrd"
    env = suite.load(domain, task, task_kwargs=dict(flex=flex, sensors="angles", random=0))
    with EpisodeRecorder(path, metadata={"task": f"{domain}/{task}"}) as recorder:
        truth = run_and_record(env, recorder, 1, random_policy(env.action_spec(), seed=0))
    temporal, _, _ = read_recording(path)
    rows = truth[0]["rows"]
    np.testing.assert_array_equal(temporal["/scene/arm"]["step"], np.arange(len(rows)))
    np.testing.assert_array_equal(np.concatenate(temporal["/reward/step"][SCALARS]),
                                  [r["reward"] for r in rows[1:]])
    keys = ["tip_deflection", "pseudo_joint_angles"]
    keys += ["puck_displacement"] if domain == "flex_thrower" else ["tip_to_goal_distance"]
    for key in keys:
        np.testing.assert_array_equal(np.array(temporal[f"/diagnostics/{key}"][SCALARS]),
                                      np.array([np.ravel(r["diag"][key]) for r in rows]), err_msg=key)
    if domain == "flex_thrower":
        assert {"/scene/puck", "/scene/puck_path", "/scene/puck_start"} <= set(temporal)
        puck = np.array(temporal["/scene/puck"]["Cylinders3D:centers"])[:, 0]
        np.testing.assert_allclose(puck, [r["diag"]["puck_position"] for r in rows], atol=1e-6)
        if flex == 0:  # rigid: no bend at all
            assert not np.any(np.array(temporal["/diagnostics/pseudo_joint_angles"][SCALARS]))


def test_recording_does_not_change_the_trajectory(tmp_path):
    def rollout(recorder):
        env = suite.load("flex_reacher", "reach", task_kwargs=dict(flex=3, sensors="imu", random=11))
        policy = random_policy(env.action_spec(), seed=5)
        out = []
        for _ in range(2):
            ts = env.reset()
            if recorder:
                recorder.record_step(ts, None, env)
            while not ts.last():
                action = policy(ts.observation)
                ts = env.step(action)
                if recorder:
                    recorder.record_step(ts, action, env)
                out.append(np.concatenate([ts.reward * np.ones(1), *ts.observation.values()]))
        return np.array(out)

    with EpisodeRecorder(tmp_path / "a.rrd") as recorder:
        recorded = rollout(recorder)
    np.testing.assert_array_equal(recorded, rollout(None))


def test_recording_environment_in_an_unchanged_evaluation_loop(tmp_path):
    """The `--record eval` way: the training loop's own `evaluate` on a `RecordingEnvironment`."""
    from agents.policy import evaluate

    def make():
        return suite.load("flex_thrower", "throw", task_kwargs=dict(flex=6, sensors="both", random=21))

    plain = evaluate(make(), random_policy(make().action_spec(), seed=2), 2)
    env = make()
    with EpisodeRecorder(tmp_path / "eval.rrd") as recorder:
        recorded = evaluate(RecordingEnvironment(env, recorder), random_policy(env.action_spec(), seed=2), 2)
    assert recorded == plain
    temporal, static, _ = read_recording(tmp_path / "eval.rrd")
    assert {"/episodes/000", "/episodes/001"} <= set(static)
    returns = [s.episode_return for s in recorder.episodes]
    assert np.mean(returns) == pytest.approx(recorded["return"], abs=1e-9)
    assert len(temporal["/reward/step"]["step"]) == 400


def test_record_episodes_random_policy_and_generic_scene(tmp_path):
    """A task that is no FlexTask and declares its scene with the generic vocabulary of `flexsuite.drawables`
    (its robot's geoms, two diagnostics as points) is drawn as declared; the rest of its diagnostics plotted."""
    from flexsuite.drawables import Drawable, diagnostic_point, geom_drawables

    base = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=2, random=0))

    class AntLikeTask:  # the ant's diagnostics keys, computed from the arm's physics
        def __init__(self, task):
            self._task = task

        def scene(self, physics):
            return (*geom_drawables(physics),
                    Drawable("torso", "points", diagnostic_point("torso_position", self), sources=("torso_position",)),
                    Drawable("feet", "points", diagnostic_point("feet_positions", self), sources=("feet_positions",)))

        def diagnostics(self, physics):
            d = self._task.diagnostics(physics)
            feet = np.stack([d["tip_position"], d["pseudo_joint_position"], d["base_position"], d["tip_position"]])
            return {"torso_position": d["base_position"], "feet_positions": feet,
                    "pseudo_joint_angles": np.repeat(d["pseudo_joint_angles"], 8),
                    "forward_progress": np.asarray(d["tip_position"][0])}

        def success(self, physics):
            return None

    class AntLikeEnv:
        def __init__(self, env):
            self._env, self.task = env, AntLikeTask(env.task)

        @property
        def physics(self):
            return self._env.physics

        def __getattr__(self, name):
            return getattr(self._env, name)

    env = AntLikeEnv(base)
    summaries = record_episodes(env, None, tmp_path / "ant.rrd", episodes=1, metadata={"task": "fake_ant"})
    assert summaries[0].steps == 200 and summaries[0].success is None
    temporal, static, _ = read_recording(tmp_path / "ant.rrd")
    assert {"/scene/robot/segments", "/scene/torso", "/scene/feet", "/diagnostics/pseudo_joint_angles",
            "/diagnostics/forward_progress"} <= set(temporal)
    assert "/scene/arm" not in temporal
    assert "/diagnostics/torso_position" not in temporal and "/diagnostics/feet_positions" not in temporal
    strips = np.array(temporal["/scene/robot/segments"]["LineStrips3D:strips"])  # (rows, 2 capsules, 2 ends, 3)
    assert strips.shape == (201, 2, 2, 3)
    np.testing.assert_allclose(np.linalg.norm(strips[:, :, 1] - strips[:, :, 0], axis=-1), 0.1, atol=1e-5)
    assert np.array(temporal["/scene/feet"]["Points3D:positions"]).shape == (201, 4, 3)
    assert np.array(temporal["/diagnostics/pseudo_joint_angles"][SCALARS]).shape == (201, 8)
    assert static["/metadata"]["policy"] == ["random"]


@pytest.mark.skipif("flex_ant" not in suite.TASKS_BY_DOMAIN or not suite.TASKS_BY_DOMAIN["flex_ant"],
                    reason="flex_ant/walk is not in the suite yet")
def test_ant_walk(tmp_path):
    env = suite.load("flex_ant", "walk", task_kwargs=dict(flex=4, random=0))
    with EpisodeRecorder(tmp_path / "ant.rrd") as recorder:
        truth = run_and_record(env, recorder, 1, random_policy(env.action_spec(), seed=0))
    temporal, _, _ = read_recording(tmp_path / "ant.rrd")
    rows = truth[0]["rows"]
    assert {"/scene/robot/segments", "/scene/robot/spheres", "/scene/torso", "/scene/feet"} <= set(temporal)
    segments = np.array(temporal["/scene/robot/segments"]["LineStrips3D:strips"])
    model = env.physics.model
    capsules = np.sum(np.isin(model.geom_type, (3, 5)) & (np.asarray(model.geom_bodyid) != 0))
    assert capsules >= 8 and segments.shape[:2] == (len(rows), capsules)  # every leg capsule, every step
    torso = np.array(temporal["/scene/torso"]["Points3D:positions"])[:, 0]
    np.testing.assert_allclose(torso, [r["diag"]["torso_position"] for r in rows], atol=1e-6)
    np.testing.assert_array_equal(np.array(temporal["/diagnostics/pseudo_joint_angles"][SCALARS]),
                                  np.array([np.ravel(r["diag"]["pseudo_joint_angles"]) for r in rows]))
    np.testing.assert_array_equal(np.concatenate(temporal["/reward/step"][SCALARS]),
                                  [r["reward"] for r in rows[1:]])


# --- bad input ------------------------------------------------------------------------------------------------

def test_unwritable_path_is_a_clear_error(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    with pytest.raises(RecordingError, match=r"cannot write a recording to .*a_file/x\.rrd"):
        EpisodeRecorder(blocker / "x.rrd")
    with pytest.raises(RecordingError, match="is a directory"):
        EpisodeRecorder(tmp_path)
    with pytest.raises(RecordingError, match="needs a path"):
        EpisodeRecorder(None)


def test_spawn_without_a_viewer_falls_back_to_the_file(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = suite.load("flex_reacher", "reach", task_kwargs=dict(flex=1, random=0))
    with pytest.warns(ViewerFallbackWarning, match="no live viewer can be shown .*display"):
        record_episodes(env, None, tmp_path / "s.rrd", episodes=1, spawn=True)
    temporal, _, _ = read_recording(tmp_path / "s.rrd")
    assert "/scene/arm" in temporal
    with pytest.raises(ViewerUnavailableError, match="no live viewer"):
        EpisodeRecorder(None, spawn=True)


def test_misuse_of_the_hook(tmp_path):
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=1, random=0))
    recorder = EpisodeRecorder(tmp_path / "m.rrd")
    ts = env.reset()
    with pytest.raises(RecordingError, match="FIRST timestep"):
        recorder.record_step(env.step(np.zeros(1)), np.zeros(1), env)
    ts = env.reset()
    recorder.record_step(ts, None, env)
    with pytest.raises(RecordingError, match="needs the action"):
        recorder.record_step(env.step(np.zeros(1)), None, env)
    for _ in range(5):  # an episode cut short is written by close()
        recorder.record_step(env.step(np.zeros(1)), np.zeros(1), env)
    recorder.close()
    recorder.close()
    assert recorder.episodes[0].steps == 5  # the step with no action was not buffered
    with pytest.raises(RecordingError, match="closed"):
        recorder.record_step(ts, None, env)
    temporal, _, _ = read_recording(tmp_path / "m.rrd")
    assert len(temporal["/reward/step"]["step"]) == 5


def test_training_helpers(tmp_path):
    from agents.eval_recording import evaluation_recording_path, should_record_evaluation

    assert [should_record_evaluation(i, 3) for i in range(7)] == [True, False, False, True, False, False, True]
    assert not should_record_evaluation(0, 0)
    assert evaluation_recording_path(tmp_path, 12, 34000) == tmp_path / "recordings" / "eval-0012-step00034000.rrd"


# --- flexsuite-record -------------------------------------------------------------------------------------------

def fake_run_dir(tmp_path, **config):
    run = tmp_path / "run"
    run.mkdir()
    cfg = {"suite": "flexsuite", "domain": "flex_reacher", "task": "stay", "flex": 2, "sensors": "angles",
           "seed": 4, **config}
    (run / "config.json").write_text(json.dumps(cfg))
    return run


def test_flexsuite_record_random(tmp_path, capsys):
    from agents.record import main

    run = fake_run_dir(tmp_path)
    out = tmp_path / "out" / "r.rrd"
    assert main([str(run), "--flex", "7", "--episodes", "2", "--random", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    temporal, static, _ = read_recording(out)
    assert len(temporal["/reward/step"]["step"]) == 400
    meta = {k.split(":")[-1]: v[0] for k, v in static["/metadata"].items() if not k.endswith("text")}
    assert meta["flex"] == "7" and meta["trained_flex"] == "2" and meta["policy"] == "random" and meta["seed"] == "4"
    # the default output path, under the run dir
    assert main([str(run), "--episodes", "1", "--random"]) == 0
    assert (run / "recordings" / "record-stay-flex2-random-seed4.rrd").exists()


def test_flexsuite_record_bad_input(tmp_path, capsys, monkeypatch):
    from agents.record import main

    run = fake_run_dir(tmp_path)
    assert main([str(run), "--flex", "3"]) == 2
    assert "no 'best' checkpoint in" in capsys.readouterr().err
    assert main([str(tmp_path / "nowhere"), "--random"]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main([str(tmp_path / "empty"), "--random"]) == 2
    assert "no config.json" in capsys.readouterr().err
    assert main([str(run), "--random", "--flex", "9"]) == 2
    assert "level" in capsys.readouterr().err
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    assert main([str(run), "--random", "--out", str(blocker / "x.rrd")]) == 2
    assert "cannot write a recording to" in capsys.readouterr().err
    # --spawn with no display: says so and writes the file
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "spawned.rrd"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main([str(run), "--random", "--episodes", "1", "--spawn", "--out", str(out)]) == 0
    assert any("no live viewer can be shown" in str(w.message) for w in caught)
    assert out.exists() and out.stat().st_size > 0


def test_flexsuite_record_corrupt_checkpoint(tmp_path, capsys):
    from agents.record import main

    run = fake_run_dir(tmp_path)
    (run / "best").mkdir()  # a checkpoint folder with nothing in it
    assert main([str(run), "--episodes", "1"]) == 2
    assert "cannot load the 'best' policy" in capsys.readouterr().err


def test_console_script_is_registered():
    setup_cfg = Path(__file__).resolve().parents[1] / "setup.cfg"
    assert "flexsuite-record = agents.record:main" in setup_cfg.read_text()


@pytest.mark.slow
def test_flexsuite_record_a_trained_policy(tmp_path):
    """End to end: a tiny flexsuite-train run, then its best policy recorded at another level."""
    from agents.record import main
    from agents.train import main as train

    run = tmp_path / "run"
    train(["--run-dir", str(run), "--no-progress", "--domain", "flex_reacher", "--task", "stay", "--flex", "2",
           "--sensors", "angles", "--steps", "600", "--heatup-steps", "200", "--eval-every-episodes", "1",
           "--eval-episodes", "1", "--final-eval-episodes", "1", "--actor-hidden", "32,32", "--critic-hidden", "32,32"])
    out = tmp_path / "best.rrd"
    assert main([str(run), "--flex", "7", "--episodes", "1", "--out", str(out)]) == 0
    temporal, static, _ = read_recording(out)
    assert len(temporal["/reward/step"]["step"]) == 200
    assert static["/metadata"]["policy"] == ["best"] and static["/metadata"]["flex"] == ["7"]
    assert static["/metadata"]["checkpoint"][0].startswith(str(run.resolve()))


VULKAN_ICD_DIRS = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")


def vulkan_icd_files(environ=os.environ, icd_dirs=VULKAN_ICD_DIRS) -> list[Path]:
    """The Vulkan driver manifests (ICD JSON files) the Vulkan loader would find.

    ``VK_DRIVER_FILES`` (or the older ``VK_ICD_FILENAMES``), a ``os.pathsep``-separated list of JSON files or
    folders, replaces the search of the standard folders, as it does for the loader.
    """
    listed = environ.get("VK_DRIVER_FILES") or environ.get("VK_ICD_FILENAMES")
    entries = [Path(p) for p in listed.split(os.pathsep) if p] if listed else [Path(d) for d in icd_dirs]
    found = []
    for entry in entries:
        if entry.is_dir():
            found += sorted(entry.glob("*.json"))
        elif entry.is_file() and entry.suffix == ".json":
            found.append(entry)
    return found


def test_vulkan_guard_finds_only_real_driver_manifests(tmp_path):
    empty, full = tmp_path / "empty", tmp_path / "full"
    empty.mkdir()
    full.mkdir()
    (full / "lvp_icd.x86_64.json").write_text("{}")
    (full / "README").write_text("")
    assert vulkan_icd_files({}, (str(empty), str(tmp_path / "missing"))) == []
    assert vulkan_icd_files({}, (str(empty), str(full))) == [full / "lvp_icd.x86_64.json"]
    # the variables replace the standard folders, and may name files or folders
    assert vulkan_icd_files({"VK_ICD_FILENAMES": str(full / "lvp_icd.x86_64.json")}, (str(empty),)) == [
        full / "lvp_icd.x86_64.json"]
    assert vulkan_icd_files({"VK_DRIVER_FILES": str(empty)}, (str(full),)) == []
    assert vulkan_icd_files({"VK_DRIVER_FILES": f"{empty}{os.pathsep}{full}"}, ()) == [full / "lvp_icd.x86_64.json"]


@pytest.mark.skipif(not vulkan_icd_files(), reason="no Vulkan driver (an ICD JSON in "
                    f"{', '.join(VULKAN_ICD_DIRS)} or VK_DRIVER_FILES / VK_ICD_FILENAMES; on Debian: "
                    "apt-get install mesa-vulkan-drivers) for rerun's viewer")
def test_spawn_streams_to_a_live_viewer_and_the_file(tmp_path, monkeypatch):
    """--spawn where a viewer is up: rerun's own headless viewer stands in for one on a desktop."""
    import socket

    from rerun.experimental import ViewerClient

    import flexsuite.recording as recording

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(recording.viewer, "VIEWER_PORT", port)
    monkeypatch.setenv("DISPLAY", ":0")
    try:
        viewer = ViewerClient.spawn(headless=True, port=port,
                                    executable_path=str(Path(sys.executable).with_name("rerun")))
    except Exception as e:  # a viewer that cannot start here: nothing to test against
        pytest.skip(f"rerun's headless viewer does not start here: {e}")
    try:
        env = suite.load("flex_reacher", "reach", task_kwargs=dict(flex=1, random=0))
        with EpisodeRecorder(tmp_path / "live.rrd", spawn=True) as recorder:
            ts = env.reset()
            recorder.record_step(ts, None, env)
            for _ in range(10):
                ts = env.step(np.array([0.5]))
                recorder.record_step(ts, np.array([0.5]), env)
        assert recorder.spawned
        state = viewer.get_state()
        timelines = {t.name: t for r in state.recordings for t in r.timelines}
        assert timelines["step"].end == 10
        temporal, _, _ = read_recording(tmp_path / "live.rrd")
        assert len(temporal["/reward/step"]["step"]) == 10
    finally:
        viewer.quit()
