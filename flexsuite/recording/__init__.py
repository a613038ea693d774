"""Rerun recordings of flexsuite episodes: the 3D scene, rewards, actions, diagnostics and observations.

The recorder works at the level of the environment and knows nothing about learning: it takes `dm_env`
timesteps, the actions that produced them and the environment, and writes a `.rrd` file (or streams to a
live viewer). One recorder writes one recording, which holds any number of episodes back to back. It asks
the task about itself (`flexsuite.tasks.base.FlexTask`: ``diagnostics``, ``scene``, ``camera``, ``units``,
``success``) and guesses nothing.

    from flexsuite import suite
    from flexsuite.recording import EpisodeRecorder, record_episodes

    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=6, random=0))
    record_episodes(env, policy=None, path="stay.rrd", episodes=3, metadata={"task": "flex_reacher/stay"})

    # or, as a hook inside any loop (training evaluation, say):
    with EpisodeRecorder("eval.rrd", metadata={...}) as recorder:
        for _ in range(episodes):
            recorder.begin_episode({"episode_seed": 7})  # optional, per-episode metadata
            timestep = env.reset()
            recorder.record_step(timestep, None, env)
            while not timestep.last():
                action = policy(timestep.observation)
                timestep = env.step(action)
                recorder.record_step(timestep, action, env)
            recorder.end_episode()

Modules: `recorder` (buffering; `EpisodeRecorder`, `RecordingEnvironment`, `record_episodes`), `layout`
(timelines, entity paths, series, blueprint), `scene` (draws the task's declared drawables), `viewer` (the
file and the live viewer process), `errors`.

What a recording holds (entity paths; see `docs/recording.md`):

* timelines: ``step`` (control steps since the start of the recording, episodes back to back: episode k's
  reset is one step after episode k-1's last step) and ``sim_time`` (simulated seconds on the same scale,
  also monotonic; the time within an episode is ``sim_time`` minus the episode's ``first_sim_time``).
* ``scene/<path>``: the drawables of ``task.scene(physics)`` (`flexsuite.drawables`). The arm tasks: the arm
  as line strips per link segment (``arm``, in the segments' model colours), the ``tip``, where a rigid arm's
  tip would be (``rigid_tip``) and the rigid arm as a faint line (``rigid_arm``), the ``goal`` or the
  ``puck`` (and ``puck_start``), the whole episode's ``tip_path`` (and ``puck_path``), logged at the
  episode's first step, and the ``reach_circle``. The ant: every capsule/cylinder geom as a line strip in its
  model colour (``robot/segments``), every sphere geom (``robot/spheres``), the ``torso`` and the ``feet``.
* ``reward/step``, ``reward/return`` (return so far), ``action``: one row per step after the reset.
* ``diagnostics/<name>``: every diagnostic of `FlexTask.diagnostics` that the scene does not draw
  (``tip_deflection``, ``pseudo_joint_angles``, ``tip_to_goal_distance`` / ``puck_displacement``, the ant's
  ``forward_progress``...), one row per timestep including the reset.
* ``observations/<key>``: every observation channel the environment returns (the active sensor set plus the
  task's always-on observations), one row per timestep.
* static: ``metadata`` (task, level, sensors, seed, checkpoint and anything the caller passes; also sent as
  the recording property ``flexsuite``) and ``episodes/<k>`` (first/last step and sim time, steps, return,
  success, the episode's own metadata). ``episodes/log`` has a text line at each episode's start and end.
* a blueprint: the 3D view (from ``task.camera``) beside time-series plots (reward and return, each plotted
  diagnostic with its unit from ``task.units()``, actions, observations), the metadata below the 3D view.
"""

from flexsuite.recording.errors import RecordingError, ViewerFallbackWarning, ViewerUnavailableError
from flexsuite.recording.layout import APPLICATION_ID, SIM_TIME, STEP
from flexsuite.recording.recorder import EpisodeRecorder, EpisodeSummary, RecordingEnvironment, record_episodes
from flexsuite.recording.viewer import VIEWER_PORT, check_writable, viewer_unavailable_reason
from flexsuite.rollout import random_policy

__all__ = [
    "APPLICATION_ID", "SIM_TIME", "STEP", "VIEWER_PORT", "EpisodeRecorder", "EpisodeSummary",
    "RecordingEnvironment", "RecordingError", "ViewerFallbackWarning", "ViewerUnavailableError", "check_writable",
    "random_policy", "record_episodes", "viewer_unavailable_reason",
]
