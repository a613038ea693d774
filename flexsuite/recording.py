"""Rerun recordings of flexsuite episodes: the 3D scene, rewards, actions, tip deflection and observations.

The recorder works at the level of the environment and knows nothing about learning: it takes `dm_env`
timesteps, the actions that produced them and the environment, and writes a `.rrd` file (or streams to a
live viewer). One recorder writes one recording, which holds any number of episodes back to back.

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

What a recording holds (entity paths; see `docs/recording.md`):

* timelines: ``step`` (control steps since the start of the recording, episodes back to back: episode k's
  reset is one step after episode k-1's last step) and ``sim_time`` (simulated seconds on the same scale,
  also monotonic; the time within an episode is ``sim_time`` minus the episode's ``first_sim_time``).
* ``scene/...``: the arm as line strips per link segment (base to pseudo-joint, pseudo-joint to tip, in the
  segments' model colours), the tip, where a rigid arm's tip would be and the rigid arm as a faint line, the
  goal or the puck; the whole episode's tip (and puck) path, logged at the episode's first step. For robots
  without an arm (the ant) every capsule/cylinder geom of the robot is drawn as a line strip in its model
  colour, and every ``*_position(s)`` diagnostic as points.
* ``reward/step``, ``reward/return`` (return so far), ``action``: one row per step after the reset.
* ``diagnostics/<name>``: every non-position diagnostic of `FlexTask.diagnostics` (``tip_deflection``,
  ``pseudo_joint_angles``, ``tip_to_goal_distance`` / ``puck_displacement``, the ant's ``forward_progress``...),
  one row per timestep including the reset.
* ``observations/<key>``: every observation channel the environment returns (the active sensor set plus the
  task's always-on observations), one row per timestep.
* static: ``metadata`` (task, level, sensors, seed, checkpoint and anything the caller passes; also sent as
  the recording property ``flexsuite``) and ``episodes/<k>`` (first/last step and sim time, steps, return,
  success, the episode's own metadata). ``episodes/log`` has a text line at each episode's start and end.
* a blueprint: the 3D view beside time-series plots (reward and return, tip deflection, pseudo-joint angles,
  distance, actions, observations), the metadata below the 3D view.

Every step is buffered and an episode is written with one `send_columns` call per entity when it ends
(logging each step with `log` costs several times more: see `benchmarks/RESULTS.md`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import dm_env
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

APPLICATION_ID = "flexsuite"
STEP = "step"  # timeline: control steps since the start of the recording
SIM_TIME = "sim_time"  # timeline: simulated seconds since the start of the recording
VIEWER_PORT = 9876  # rerun's default: where --spawn starts (or finds) a live viewer

Policy = Callable[[Mapping[str, np.ndarray]], np.ndarray]

# Colours (RGBA, 0..1) of what the model does not colour itself.
TIP_COLOUR = (0.95, 0.2, 0.2, 1.0)
RIGID_COLOUR = (0.6, 0.6, 0.6, 0.5)
GOAL_COLOUR = (0.2, 0.8, 0.2, 0.35)
PATH_COLOUR = (0.95, 0.2, 0.2, 0.6)
PUCK_PATH_COLOUR = (0.9, 0.8, 0.1, 0.6)

_ARM_KEYS = ("base_position", "pseudo_joint_position", "tip_position")
_SCENE_ONLY_KEYS = {"rigid_tip_position", "puck_start_position", "goal_position", "base_position",
                    "pseudo_joint_position", "tip_position", "puck_position"}


class RecordingError(RuntimeError):
    """A recording cannot be made as asked (unwritable path, no viewer, misuse of the recorder)."""


class ViewerUnavailableError(RecordingError):
    """`spawn=True` was asked for but no viewer can be shown here, and there is no file to write instead."""


class ViewerFallbackWarning(UserWarning):
    """`spawn=True` was asked for but no viewer can be shown here: the recording goes to the file only."""


# --- sinks ------------------------------------------------------------------------------------------------

def viewer_unavailable_reason() -> str | None:
    """Why a live rerun viewer cannot be spawned here (None if it can): no `rerun` executable, or no display."""
    if _rerun_executable() is None:
        return "the `rerun` viewer executable is not on PATH nor next to this Python"
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "there is no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


def _rerun_executable() -> str | None:
    beside = Path(sys.executable).with_name("rerun")
    if beside.exists():
        return str(beside)
    return shutil.which("rerun")


def _port_open(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.settimeout(0.2)
        return sock.connect_ex(("127.0.0.1", port)) == 0


def _start_viewer(port: int, timeout: float = 15.0, grace: float = 1.5) -> str | None:
    """Starts a rerun viewer listening on `port` (or finds one already there); None once it is up and still
    alive `grace` seconds later, else why not (a viewer that cannot open a window exits soon after start)."""
    if _port_open(port):
        return None
    with tempfile.TemporaryFile() as stderr:
        proc = subprocess.Popen([_rerun_executable(), "--port", str(port), "--hide-welcome-screen"],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=stderr,
                                start_new_session=True)
        deadline = time.monotonic() + timeout
        up_since = None
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                stderr.seek(0)
                lines = [ln for ln in stderr.read().decode(errors="replace").splitlines() if ln.strip()]
                last = f": {lines[-1].strip()[-200:]}" if lines else ""
                return f"it exited with status {proc.returncode}{last}"
            if up_since is None and _port_open(port):
                up_since = time.monotonic()
            if up_since is not None and time.monotonic() - up_since >= grace:
                return None
            time.sleep(0.1)
        proc.terminate()
        return f"it did not listen on port {port} within {timeout:.0f} s"


def check_writable(path: str | os.PathLike) -> Path:
    """Creates `path`'s folder if needed and checks the file can be written; returns it as a Path.

    Raises:
      RecordingError: naming the path and the reason, if it cannot be written.
    """
    path = Path(path)
    if path.is_dir():
        raise RecordingError(f"cannot write a recording to {path}: it is a directory (give a file name, *.rrd)")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):
            pass
    except OSError as e:
        raise RecordingError(f"cannot write a recording to {path}: {e.strerror or e}") from e
    return path


# --- what is read from the physics each step ---------------------------------------------------------------

class _Probe:
    """Reads, each timestep, the task's `diagnostics(physics)` (positions, deflection, bend, distances) as
    float arrays: one source of truth for what a recording calls tip deflection and the like."""

    def __init__(self, env) -> None:
        self.task = env.task
        if not callable(getattr(self.task, "diagnostics", None)):
            raise RecordingError(f"{type(self.task).__name__} has no diagnostics(physics): not a flexsuite task")

    def read(self, physics) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, dtype=float) for k, v in self.task.diagnostics(physics).items()}


class _GeomScene:
    """The robot drawn from the physics, for any robot (the ant): every capsule/cylinder geom of a body other
    than the world as a segment between its end centres, every sphere geom as a point of its radius, in the
    geoms' model colours."""

    def __init__(self, physics, exclude_bodies: Sequence[int] = ()) -> None:
        model = physics.model
        types = np.asarray(model.geom_type)
        bodies = np.asarray(model.geom_bodyid)
        ours = (bodies != 0) & ~np.isin(bodies, np.asarray(exclude_bodies, dtype=int))
        capsule, cylinder, sphere = 3, 5, 2  # mjtGeom
        self.ids = np.flatnonzero(((types == capsule) | (types == cylinder)) & ours)
        self.sphere_ids = np.flatnonzero((types == sphere) & ours)
        size = np.asarray(model.geom_size)
        rgba = np.asarray(model.geom_rgba)
        self.half_lengths = size[self.ids, 1]
        self.radii = size[self.ids, 0]
        self.colours = rgba[self.ids]
        self.sphere_radii = size[self.sphere_ids, 0]
        self.sphere_colours = rgba[self.sphere_ids]

    def read(self, physics) -> tuple[np.ndarray, np.ndarray]:
        """(ncapsules, 2, 3) segment end points and (nspheres, 3) sphere centres, metres."""
        data = physics.data
        centres = np.asarray(data.geom_xpos)[self.ids]
        axes = np.asarray(data.geom_xmat)[self.ids].reshape(-1, 3, 3)[:, :, 2]
        offset = axes * self.half_lengths[:, None]
        return np.stack([centres - offset, centres + offset], axis=1), np.array(data.geom_xpos[self.sphere_ids])


# --- episodes ------------------------------------------------------------------------------------------------

@dataclasses.dataclass
class EpisodeSummary:
    """What `end_episode` reports of a written episode."""

    index: int
    first_step: int  # on the `step` timeline: the reset
    last_step: int
    steps: int  # control steps after the reset
    episode_return: float
    success: bool | None
    first_sim_time: float
    metadata: dict = dataclasses.field(default_factory=dict)


class _Layout:
    """Where each recorded quantity lives in a buffer row: name -> (slice, shape)."""

    def __init__(self, fields: Sequence[tuple[str, tuple[int, ...]]]) -> None:
        self.slices: dict[str, tuple[slice, tuple[int, ...]]] = {}
        start = 0
        for name, shape in fields:
            size = int(np.prod(shape, dtype=int))
            self.slices[name] = (slice(start, start + size), tuple(shape))
            start += size
        self.width = start
        self.diag_keys = [n.removeprefix("diagnostics/") for n in self.slices if n.startswith("diagnostics/")]
        self.obs_keys = [n.removeprefix("observations/") for n in self.slices if n.startswith("observations/")]


class _EpisodeBuffer:
    """An episode as one float64 row per timestep ([sim time, reward, action, diagnostics, observations,
    robot geoms] as `_Layout` says) in a preallocated array that doubles when full: one concatenate and one
    row copy per step, and columns are slices at the end (stacking thousands of small arrays cost more)."""

    def __init__(self, layout: _Layout, index: int, first_step: int, sim_offset: float, metadata: dict) -> None:
        self.layout = layout
        self.index = index
        self.first_step = first_step
        self.sim_offset = sim_offset
        self.metadata = metadata
        self.data = np.empty((256, layout.width))
        self.rows = 0
        self.success: bool | None = None
        self.started = False

    def append(self, parts: Sequence[np.ndarray]) -> None:
        row = np.concatenate(parts)
        if row.size != self.layout.width:
            raise RecordingError(f"record_step: this timestep has {row.size} values where the episode's first had "
                                 f"{self.layout.width} (an action or observation of another shape?)")
        if self.rows == len(self.data):
            self.data = np.concatenate([self.data, np.empty_like(self.data)])
        self.data[self.rows] = row
        self.rows += 1

    def column(self, name: str) -> np.ndarray:
        where, shape = self.layout.slices[name]
        return self.data[: self.rows, where].reshape(self.rows, *shape)


def _rgba(colour) -> np.ndarray:
    return np.round(np.asarray(colour, dtype=float) * 255).astype(np.uint8)


def _as_text(value: Any) -> str:
    """A metadata value as text. Metadata go to rerun as strings: rerun's AnyValues fixes a field's type at its
    first use in a process, so a field that is an int in one recording and "none" in the next would be dropped."""
    if isinstance(value, str):
        return value
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        value = value.item()
    if value is None or isinstance(value, (bool, int, float)):
        return "none" if value is None else str(value)
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    try:
        return json.dumps(value, default=str)
    except TypeError:
        return str(value)


def _env_metadata(env) -> dict:
    """What the environment says about itself: flexibility level, sensors, task class."""
    task = env.task
    out: dict[str, Any] = {"task_class": type(task).__name__}
    level = None
    for robot in (getattr(task, "arm", None), getattr(task, "ant", None), getattr(task, "_robot", None), task):
        level = getattr(robot, "level", None)
        if level is not None:
            break
    if level is not None:
        out["flex"] = getattr(level, "level", level)
    if getattr(task, "sensors", None) is not None:
        out["sensors"] = task.sensors
    try:
        out["control_timestep"] = float(env.control_timestep())
    except (AttributeError, TypeError):  # not a composer Environment: optional information
        pass
    return out


class EpisodeRecorder:
    """Records episodes to one rerun recording (a `.rrd` file, a live viewer, or both).

    A recorder holds episodes of one kind of environment (its layout, scene and blueprint come from the first
    episode); record another task to another file.

    Args:
      path: the `.rrd` file to write (its folder is created). None only with ``spawn=True``.
      metadata: recording-wide metadata (task, level, sensors, seed, checkpoint, run, training step ...),
        logged as static entries; what the environment says about itself (flex, sensors) fills the gaps.
      spawn: stream to a live viewer. Where none can be shown (no display, no `rerun` executable) it warns
        and writes `path` only, or raises `ViewerUnavailableError` when there is no path.
      application_id, recording_id: rerun's; a fresh recording id by default.
      recording_name: the name the viewer shows (default: the file name).

    Raises:
      RecordingError: for an unwritable path (message names the path and the reason).
    """

    def __init__(self, path: str | os.PathLike | None, *, metadata: Mapping[str, Any] | None = None,
                 spawn: bool = False, application_id: str = APPLICATION_ID, recording_id: str | None = None,
                 recording_name: str | None = None) -> None:
        if path is None and not spawn:
            raise RecordingError("EpisodeRecorder needs a path, or spawn=True")
        self.path = None if path is None else check_writable(path)
        self.metadata = dict(metadata or {})
        self.spawned = False
        self.viewer_message: str | None = None
        self.rec = rr.RecordingStream(application_id, recording_id=recording_id)
        self._connect(spawn)
        self.rec.send_recording_name(recording_name or (self.path.stem if self.path else application_id))
        self._next_step = 0
        self._sim_offset = 0.0
        self._episodes: list[EpisodeSummary] = []
        self._buffer: _EpisodeBuffer | None = None
        self._pending_metadata: dict | None = None
        self._env_id: int | None = None
        self._probe: _Probe | None = None
        self._geoms: _GeomScene | None = None
        self._static_done = False
        self._closed = False

    # -- sinks --
    def _connect(self, spawn: bool) -> None:
        if not spawn:
            self.rec.save(self.path)
            return
        reason = viewer_unavailable_reason()
        if reason is not None:
            if self.path is None:
                raise ViewerUnavailableError(f"--spawn: no live viewer can be shown: {reason}. Record to a file "
                                             "instead and open it later with `rerun FILE.rrd`.")
            self.viewer_message = (f"no live viewer can be shown ({reason}); writing {self.path} instead "
                                   f"(open it with `rerun {self.path}`)")
            warnings.warn(self.viewer_message, ViewerFallbackWarning, stacklevel=3)
            self.rec.save(self.path)
            return
        port = VIEWER_PORT
        failure = _start_viewer(port)
        if failure is not None:
            if self.path is None:
                raise ViewerUnavailableError(f"--spawn: the rerun viewer did not start: {failure}")
            self.viewer_message = (f"the rerun viewer did not start ({failure}); writing {self.path} instead "
                                   f"(open it with `rerun {self.path}`)")
            warnings.warn(self.viewer_message, ViewerFallbackWarning, stacklevel=3)
            self.rec.save(self.path)
            return
        sinks = [rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy")]
        if self.path is not None:
            sinks.append(rr.FileSink(self.path))
        self.rec.set_sinks(*sinks)
        self.spawned = True

    # -- public API --
    @property
    def episodes(self) -> list[EpisodeSummary]:
        """Summaries of the episodes written so far."""
        return list(self._episodes)

    def begin_episode(self, metadata: Mapping[str, Any] | None = None) -> None:
        """Starts a new episode (optional: a FIRST timestep starts one too); `metadata` is this episode's."""
        self._check_open()
        if self._buffer is not None and self._buffer.started:
            self.end_episode()
        self._pending_metadata = dict(metadata or {})

    def record_step(self, timestep: dm_env.TimeStep, action: np.ndarray | None, env) -> None:
        """Buffers one timestep: the reset (`timestep.first()`, action None) or a step and the action that led
        to it. A LAST timestep writes the episode (as `end_episode` does)."""
        self._check_open()
        physics = env.physics
        if timestep.first():
            if self._buffer is not None and self._buffer.started:
                self.end_episode()
            self._start_episode(env, timestep)
        elif self._buffer is None or not self._buffer.started:
            raise RecordingError("record_step: an episode must start with its FIRST timestep (env.reset())")
        buf = self._buffer
        layout = buf.layout
        if timestep.first():
            head = [np.array([physics.data.time, np.nan]), self._no_action]
        elif action is None:
            raise RecordingError("record_step: a step after the reset needs the action that produced it")
        else:
            head = [np.array([physics.data.time, timestep.reward], dtype=float), np.asarray(action).ravel()]
        diagnostics = self._probe.task.diagnostics(physics)
        observation = timestep.observation
        try:
            parts = [*head, *[np.asarray(diagnostics[k]).ravel() for k in layout.diag_keys],
                     *[np.asarray(observation[k]).ravel() for k in layout.obs_keys]]
        except KeyError as e:
            raise RecordingError(f"record_step: {e} is missing from this timestep (it was in the first)") from None
        if self._geoms is not None:
            segments, spheres = self._geoms.read(physics)
            parts += [segments.ravel(), spheres.ravel()]
        buf.append(parts)
        if timestep.last():
            success = getattr(env.task, "success", None)
            buf.success = None if success is None else success(physics)
            self.end_episode()

    def end_episode(self) -> EpisodeSummary | None:
        """Writes the buffered episode; returns its summary (the last one if there is nothing buffered)."""
        self._check_open()
        buf = self._buffer
        if buf is None or not buf.started:
            return self._episodes[-1] if self._episodes else None
        summary = self._write(buf)
        self._episodes.append(summary)
        self._next_step = summary.last_step + 1
        self._sim_offset = buf.sim_offset + buf.column("sim_time")[-1] + self._control_timestep
        self._buffer = None
        return summary

    def flush(self) -> None:
        self.rec.flush()

    def close(self) -> None:
        """Writes a pending episode and finishes the file (a recorder is closed once; later calls do nothing)."""
        if self._closed:
            return
        if self._buffer is not None and self._buffer.started:
            self.end_episode()
        self._closed = True
        try:
            self.rec.flush()
        except RuntimeError as e:  # a live viewer that went away: the file (if any) is complete regardless
            warnings.warn(f"the live viewer did not take the whole recording ({e})", ViewerFallbackWarning,
                          stacklevel=2)
        self.rec.disconnect()

    def __enter__(self) -> EpisodeRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- internals --
    def _check_open(self) -> None:
        if self._closed:
            raise RecordingError("this EpisodeRecorder is closed")

    def _start_episode(self, env, timestep) -> None:
        if self._env_id != id(env):
            self._env_id = id(env)
            self._probe = _Probe(env)
            self._control_timestep = float(env.control_timestep())
            first = self._probe.read(env.physics)
            exclude = []
            if hasattr(env.task, "puck"):
                exclude.append(env.physics.bind(env.task.puck.mjcf_model.find("body", "puck")).element_id)
            self._geoms = None if all(k in first for k in _ARM_KEYS) else _GeomScene(env.physics, exclude)
            action_size = int(np.prod(env.action_spec().shape, dtype=int))
            self._no_action = np.full(action_size, np.nan)
            fields = [("sim_time", ()), ("reward", ()), ("action", (action_size,))]
            fields += [(f"diagnostics/{k}", np.shape(v)) for k, v in first.items()]
            fields += [(f"observations/{k}", np.shape(v)) for k, v in timestep.observation.items()]
            if self._geoms is not None:
                fields += [("geom_segments", (len(self._geoms.ids), 2, 3)),
                           ("geom_spheres", (len(self._geoms.sphere_ids), 3))]
            self._layout = _Layout(fields)
            if not self._static_done:
                self._log_static(env, timestep, first)
        metadata = self._pending_metadata or {}
        self._pending_metadata = None
        self._buffer = _EpisodeBuffer(self._layout, len(self._episodes), self._next_step, self._sim_offset, metadata)
        self._buffer.started = True

    def _log_static(self, env, timestep, diagnostics: Mapping[str, np.ndarray]) -> None:
        self._static_done = True
        rec = self.rec
        meta = {**_env_metadata(env), **self.metadata}
        meta = {k: _as_text(v) for k, v in meta.items()}
        self.metadata = meta
        rec.log("metadata", rr.AnyValues(**meta), static=True)
        table = "\n".join(f"| {k} | {v} |" for k, v in meta.items())
        rec.log("metadata", rr.TextDocument(f"| field | value |\n|---|---|\n{table}\n", media_type="text/markdown"),
                static=True)
        rec.send_property("flexsuite", rr.AnyValues(**meta))
        rec.log("scene", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        # Series names and colours: static, so the columns sent per episode carry only the values.
        action_names = _action_names(env)
        rec.log("action", rr.SeriesLines(names=action_names), static=True)
        rec.log("reward/step", rr.SeriesLines(names="reward", colors=[_rgba((0.2, 0.4, 0.9, 1))]), static=True)
        rec.log("reward/return", rr.SeriesLines(names="return so far", colors=[_rgba((0.9, 0.4, 0.1, 1))]),
                static=True)
        for key, value in diagnostics.items():
            if not _is_scene_key(key):
                size = int(np.size(value))
                names = key if size == 1 else [f"{key}[{i}]" for i in range(size)]
                rec.log(f"diagnostics/{key}", rr.SeriesLines(names=names), static=True)
        for key, value in timestep.observation.items():
            size = int(np.size(value))
            names = key if size == 1 else [f"{key}[{i}]" for i in range(size)]
            rec.log(f"observations/{key}", rr.SeriesLines(names=names), static=True)
        self._log_scene_static(env, diagnostics)
        rec.send_blueprint(self._blueprint(diagnostics, timestep.observation), make_active=True, make_default=True)

    def _log_scene_static(self, env, diagnostics) -> None:
        rec = self.rec
        if all(k in diagnostics for k in _ARM_KEYS):
            from flexsuite.entities.arm import LINK_RADIUS, SEGMENT_COLOURS

            rec.log("scene/arm", rr.LineStrips3D.from_fields(
                colors=[_rgba(c) for c in SEGMENT_COLOURS], radii=[LINK_RADIUS, LINK_RADIUS]), static=True)
            rec.log("scene/rigid_arm", rr.LineStrips3D.from_fields(colors=[_rgba(RIGID_COLOUR)],
                                                                   radii=[LINK_RADIUS / 4]), static=True)
            rec.log("scene/tip", rr.Points3D.from_fields(colors=[_rgba(TIP_COLOUR)], radii=[LINK_RADIUS * 0.6]),
                    static=True)
            rec.log("scene/rigid_tip", rr.Points3D.from_fields(colors=[_rgba(RIGID_COLOUR)],
                                                               radii=[LINK_RADIUS * 0.5]), static=True)
            rec.log("scene/tip_path", rr.LineStrips3D.from_fields(colors=[_rgba(PATH_COLOUR)], radii=[0.0015]),
                    static=True)
            # The circle the straight arm's tip sweeps (goals lie on it in the reacher).
            from flexsuite.entities.arm import LINK_LENGTH

            base = diagnostics["base_position"]
            theta = np.linspace(0.0, 2 * np.pi, 97)
            circle = base + LINK_LENGTH * np.stack([np.cos(theta), np.sin(theta), 0 * theta], axis=1)
            circle[:, 2] = 0.0005
            rec.log("scene/reach_circle", rr.LineStrips3D([circle], colors=[_rgba((0.5, 0.5, 0.5, 0.4))],
                                                          radii=[0.0008]), static=True)
        if "goal_position" in diagnostics:
            from flexsuite.tasks.rewards import GOAL_THRESHOLD

            rec.log("scene/goal", rr.Points3D.from_fields(colors=[_rgba(GOAL_COLOUR)], radii=[GOAL_THRESHOLD]),
                    static=True)
        if "puck_position" in diagnostics:
            from flexsuite.entities.puck import PUCK_HALF_HEIGHT, PUCK_RADIUS

            rec.log("scene/puck", rr.Cylinders3D.from_fields(lengths=[2 * PUCK_HALF_HEIGHT], radii=[PUCK_RADIUS],
                                                             colors=[_rgba((0.9, 0.8, 0.1, 1.0))]), static=True)
            rec.log("scene/puck_start", rr.Points3D.from_fields(colors=[_rgba((0.9, 0.8, 0.1, 0.35))],
                                                                radii=[PUCK_RADIUS]), static=True)
            rec.log("scene/puck_path", rr.LineStrips3D.from_fields(colors=[_rgba(PUCK_PATH_COLOUR)],
                                                                   radii=[0.0015]), static=True)
        if self._geoms is not None and len(self._geoms.ids):
            rec.log("scene/robot/segments", rr.LineStrips3D.from_fields(
                colors=[_rgba(c) for c in self._geoms.colours], radii=self._geoms.radii), static=True)
        if self._geoms is not None and len(self._geoms.sphere_ids):
            rec.log("scene/robot/spheres", rr.Points3D.from_fields(
                colors=[_rgba(c) for c in self._geoms.sphere_colours], radii=self._geoms.sphere_radii), static=True)

    def _blueprint(self, diagnostics, observation) -> rrb.Blueprint:
        if all(k in diagnostics for k in _ARM_KEYS):
            base = np.asarray(diagnostics["base_position"], dtype=float)
            eye = rrb.EyeControls3D(position=base + np.array([0.0, -0.33, 0.38]), look_target=base,
                                    eye_up=(0.0, 0.0, 1.0))
        elif "torso_position" in diagnostics:  # a walker: follow its torso
            torso = np.asarray(diagnostics["torso_position"], dtype=float)
            eye = rrb.EyeControls3D(position=torso + np.array([-1.2, -2.0, 1.4]), look_target=torso,
                                    eye_up=(0.0, 0.0, 1.0), tracking_entity="/scene/torso")
        else:
            eye = rrb.EyeControls3D(eye_up=(0.0, 0.0, 1.0))
        scene = rrb.Spatial3DView(origin="/scene", name="scene", eye_controls=eye)
        plots = [rrb.TimeSeriesView(origin="/reward", name="reward and return so far")]
        units = {"tip_deflection": "tip deflection (m)", "pseudo_joint_angles": "pseudo-joint angles (rad)",
                 "tip_to_goal_distance": "tip to goal (m)", "puck_displacement": "puck displacement (m)",
                 "forward_progress": "forward progress"}
        for key in diagnostics:
            if not _is_scene_key(key):
                plots.append(rrb.TimeSeriesView(origin=f"/diagnostics/{key}", name=units.get(key, key)))
        plots.append(rrb.TimeSeriesView(origin="/action", name="action"))
        observations = rrb.Tabs(*[rrb.TimeSeriesView(origin=f"/observations/{key}", name=key)
                                  for key in observation], name="observations")
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Vertical(scene, rrb.TextDocumentView(origin="/metadata", name="metadata"),
                             rrb.TextLogView(origin="/episodes/log", name="episodes"), row_shares=[5, 2, 1]),
                rrb.Vertical(rrb.Grid(*plots, grid_columns=2, name="signals"), observations, row_shares=[3, 1]),
                column_shares=[2, 3],
            ),
            rrb.TimePanel(timeline=STEP, state="collapsed"),
            rrb.BlueprintPanel(state="collapsed"),
            rrb.SelectionPanel(state="collapsed"),
            collapse_panels=False,
        )

    def _write(self, buf: _EpisodeBuffer) -> EpisodeSummary:
        rec = self.rec
        n = buf.rows
        steps = buf.first_step + np.arange(n)
        sim = buf.sim_offset + buf.column("sim_time")
        index = [rr.TimeColumn(STEP, sequence=steps), rr.TimeColumn(SIM_TIME, duration=sim)]
        after = [rr.TimeColumn(STEP, sequence=steps[1:]), rr.TimeColumn(SIM_TIME, duration=sim[1:])]
        rewards = buf.column("reward")[1:]
        returns = np.cumsum(rewards)
        if n > 1:
            rec.send_columns("reward/step", indexes=after, columns=rr.Scalars.columns(scalars=rewards))
            rec.send_columns("reward/return", indexes=after, columns=rr.Scalars.columns(scalars=returns))
            rec.send_columns("action", indexes=after, columns=rr.Scalars.columns(scalars=buf.column("action")[1:]))
        diag = {k: buf.column(f"diagnostics/{k}") for k in buf.layout.diag_keys}
        for key, values in diag.items():
            if not _is_scene_key(key):
                rec.send_columns(f"diagnostics/{key}", indexes=index,
                                 columns=rr.Scalars.columns(scalars=values.reshape(n, -1)))
        for key in buf.layout.obs_keys:
            rec.send_columns(f"observations/{key}", indexes=index,
                             columns=rr.Scalars.columns(scalars=buf.column(f"observations/{key}").reshape(n, -1)))
        self._write_scene(buf, diag, index, n)
        ret = float(returns[-1]) if len(returns) else 0.0
        summary = EpisodeSummary(index=buf.index, first_step=int(steps[0]), last_step=int(steps[-1]),
                                 steps=n - 1, episode_return=ret, success=buf.success,
                                 first_sim_time=float(sim[0]), metadata=dict(buf.metadata))
        self._log_episode(summary, float(sim[-1]))
        return summary

    def _write_scene(self, buf, diag, index, n) -> None:
        rec = self.rec
        first = [rr.TimeColumn(STEP, sequence=[buf.first_step]),
                 rr.TimeColumn(SIM_TIME, duration=[buf.sim_offset + buf.column("sim_time")[0]])]
        if all(k in diag for k in _ARM_KEYS):
            base, pseudo, tip = (diag[k] for k in _ARM_KEYS)
            strips = np.stack([np.stack([base, pseudo], 1), np.stack([pseudo, tip], 1)], 1)  # (n, 2, 2, 3)
            rec.send_columns("scene/arm", indexes=index,
                             columns=rr.LineStrips3D.columns(strips=strips.reshape(2 * n, 2, 3)).partition([2] * n))
            rec.send_columns("scene/tip", indexes=index, columns=rr.Points3D.columns(positions=tip))
            rigid = diag["rigid_tip_position"]
            rec.send_columns("scene/rigid_tip", indexes=index, columns=rr.Points3D.columns(positions=rigid))
            rec.send_columns("scene/rigid_arm", indexes=index,
                             columns=rr.LineStrips3D.columns(strips=np.stack([base, rigid], 1)))
            rec.send_columns("scene/tip_path", indexes=first,
                             columns=rr.LineStrips3D.columns(strips=tip[None]))
        if "goal_position" in diag:
            rec.send_columns("scene/goal", indexes=index, columns=rr.Points3D.columns(positions=diag["goal_position"]))
        if "puck_position" in diag:
            puck = diag["puck_position"]
            rec.send_columns("scene/puck", indexes=index, columns=rr.Cylinders3D.columns(centers=puck))
            rec.send_columns("scene/puck_start", indexes=first,
                             columns=rr.Points3D.columns(positions=diag["puck_start_position"][:1]))
            rec.send_columns("scene/puck_path", indexes=first, columns=rr.LineStrips3D.columns(strips=puck[None]))
        for key, values in diag.items():
            if key in _SCENE_ONLY_KEYS or not _is_position_key(key):
                continue
            name = key.removesuffix("_positions").removesuffix("_position")
            points = values.reshape(n, -1, 3)
            rec.send_columns(f"scene/{name}", indexes=index,
                             columns=rr.Points3D.columns(positions=points.reshape(-1, 3)).partition(
                                 [points.shape[1]] * n))
        if self._geoms is not None and len(self._geoms.ids):
            segments = buf.column("geom_segments")  # (n, ncapsules, 2, 3)
            k = segments.shape[1]
            rec.send_columns("scene/robot/segments", indexes=index,
                             columns=rr.LineStrips3D.columns(strips=segments.reshape(n * k, 2, 3)).partition([k] * n))
        if self._geoms is not None and len(self._geoms.sphere_ids):
            spheres = buf.column("geom_spheres")  # (n, nspheres, 3)
            k = spheres.shape[1]
            rec.send_columns("scene/robot/spheres", indexes=index,
                             columns=rr.Points3D.columns(positions=spheres.reshape(n * k, 3)).partition([k] * n))

    def _log_episode(self, summary: EpisodeSummary, last_sim_time: float) -> None:
        rec = self.rec
        values = {
            "episode": summary.index, "first_step": summary.first_step, "last_step": summary.last_step,
            "steps": summary.steps, "return": summary.episode_return,
            "first_sim_time": summary.first_sim_time, "last_sim_time": last_sim_time,
            **{k: _as_text(v) for k, v in summary.metadata.items()},
        }
        if summary.success is not None:  # omitted where the task has no notion of success
            values["success"] = bool(summary.success)
        rec.log(f"episodes/{summary.index:03d}", rr.AnyValues(**values), static=True)
        log = "episodes/log"
        extra = "".join(f", {k}={v}" for k, v in summary.metadata.items())
        rec.send_columns(log, indexes=[rr.TimeColumn(STEP, sequence=[summary.first_step, summary.last_step]),
                                       rr.TimeColumn(SIM_TIME, duration=[summary.first_sim_time, last_sim_time])],
                         columns=rr.TextLog.columns(text=[
                             f"episode {summary.index} begins{extra}",
                             f"episode {summary.index} ends: {summary.steps} steps, return "
                             f"{summary.episode_return:.3f}, success {summary.success}"]))


def _is_position_key(key: str) -> bool:
    return key.endswith("_position") or key.endswith("_positions")


def _is_scene_key(key: str) -> bool:
    return _is_position_key(key)


def _action_names(env) -> list[str]:
    spec = env.action_spec()
    size = int(np.prod(spec.shape)) if spec.shape else 1
    names = (spec.name or "").split("\t")
    if len(names) == size and all(names):
        return names
    return [f"action[{i}]" for i in range(size)]


class RecordingEnvironment:
    """`env` with every `reset` and `step` also going to `recorder` (the reset as a FIRST timestep, each step
    with its action): hand it to an existing evaluation loop in place of `env` to record it unchanged. Every
    other attribute (`task`, `physics`, specs) is `env`'s."""

    def __init__(self, env, recorder: EpisodeRecorder) -> None:
        self._env = env
        self._recorder = recorder

    @property
    def unwrapped(self):
        return self._env

    def reset(self):
        timestep = self._env.reset()
        self._recorder.record_step(timestep, None, self._env)
        return timestep

    def step(self, action):
        timestep = self._env.step(action)
        self._recorder.record_step(timestep, action, self._env)
        return timestep

    def __getattr__(self, name):
        return getattr(self._env, name)


# --- policies and the one-call recorder -----------------------------------------------------------------------

def random_policy(action_spec, seed: int | None = 0) -> Policy:
    """A policy drawing actions uniformly within `action_spec`'s bounds from its own seeded generator."""
    rng = np.random.default_rng(seed)
    low = np.broadcast_to(np.asarray(action_spec.minimum, dtype=float), action_spec.shape)
    high = np.broadcast_to(np.asarray(action_spec.maximum, dtype=float), action_spec.shape)

    def policy(observation):
        return rng.uniform(low, high).astype(action_spec.dtype)

    return policy


def record_episodes(env, policy: Policy | None, path: str | os.PathLike | None, episodes: int = 1,
                    metadata: Mapping[str, Any] | None = None, spawn: bool = False,
                    seed: int | None = 0) -> list[EpisodeSummary]:
    """Runs `episodes` episodes of `policy` (obs dict -> action; None: uniform random actions from `seed`) on
    `env` and records them to `path` (and/or a live viewer with ``spawn=True``; see `EpisodeRecorder`).

    Returns the written episodes' summaries (return, steps, success, where they lie on the `step` timeline).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if policy is None:
        policy = random_policy(env.action_spec(), seed)
        metadata = {"policy": "random", **dict(metadata or {})}
    with EpisodeRecorder(path, metadata=metadata, spawn=spawn) as recorder:
        for _ in range(episodes):
            timestep = env.reset()
            recorder.record_step(timestep, None, env)
            while not timestep.last():
                action = policy(timestep.observation)
                timestep = env.step(action)
                recorder.record_step(timestep, action, env)
            recorder.end_episode()
        return recorder.episodes


# --- training-loop helpers ----------------------------------------------------------------------------------

def should_record_evaluation(evaluation_index: int, every: int) -> bool:
    """Whether the `evaluation_index`-th evaluation (0-based) is recorded when every `every`-th one is
    (the first one always; `every` <= 0 records none)."""
    return every > 0 and evaluation_index % every == 0


def evaluation_recording_path(run_dir: str | os.PathLike, evaluation_index: int, env_step: int) -> Path:
    """Where `flexsuite-train --record eval` writes an evaluation's recording: ``run_dir/recordings/``."""
    return Path(run_dir) / "recordings" / f"eval-{evaluation_index:04d}-step{env_step:08d}.rrd"


__all__ = [
    "APPLICATION_ID", "SIM_TIME", "STEP", "EpisodeRecorder", "EpisodeSummary", "RecordingEnvironment", "RecordingError",
    "ViewerFallbackWarning", "ViewerUnavailableError", "check_writable", "evaluation_recording_path",
    "random_policy", "record_episodes", "should_record_evaluation", "viewer_unavailable_reason",
]
