"""Buffering episodes and writing them: `EpisodeRecorder`, `RecordingEnvironment`, `record_episodes`.

Every step is buffered and an episode is written with one `send_columns` call per entity when it ends
(logging each step with `log` costs several times more: see `benchmarks/RESULTS.md`).
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import dm_env
import numpy as np
import rerun as rr

from flexsuite import rollout
from flexsuite.recording import layout, scene, viewer
from flexsuite.recording.errors import RecordingError, ViewerFallbackWarning
from flexsuite.recording.layout import APPLICATION_ID

Policy = Callable[[Mapping[str, np.ndarray]], np.ndarray]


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
    scene geometry] as `_Layout` says) in a preallocated array that doubles when full: one concatenate and one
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


class _TaskView:
    """What the recorder asks of an environment's task, once per environment: its diagnostics (those its
    scene does not draw are plotted), its scene (`FlexTask.scene`), camera and units."""

    def __init__(self, env) -> None:
        task = env.task
        if not callable(getattr(task, "diagnostics", None)):
            raise RecordingError(f"{type(task).__name__} has no diagnostics(physics): not a flexsuite task")
        self.task = task
        physics = env.physics
        self.drawables = scene.declared_scene(task, physics)
        self.buffered = scene.buffered(self.drawables)
        drawn = scene.shown_sources(self.drawables)
        self.first = {k: np.asarray(v, dtype=float) for k, v in task.diagnostics(physics).items()}
        self.plotted = [k for k in self.first if k not in drawn]
        camera = getattr(task, "camera", None)
        self.camera = None if camera is None else camera(physics)
        units = getattr(task, "units", None)
        self.units = {} if units is None else dict(units())

    def read(self, physics) -> list[np.ndarray]:
        diagnostics = self.task.diagnostics(physics)
        return ([np.asarray(diagnostics[k], dtype=float).ravel() for k in self.plotted]
                + [scene.read(d, physics).ravel() for d in self.buffered])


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
        self.path = None if path is None else viewer.check_writable(path)
        self.metadata = dict(metadata or {})
        self.rec = rr.RecordingStream(application_id, recording_id=recording_id)
        self.viewer_message: str | None = viewer.connect(self.rec, self.path, spawn)
        self.spawned = spawn and self.viewer_message is None
        self.rec.send_recording_name(recording_name or (self.path.stem if self.path else application_id))
        self._next_step = 0
        self._sim_offset = 0.0
        self._episodes: list[EpisodeSummary] = []
        self._buffer: _EpisodeBuffer | None = None
        self._pending_metadata: dict | None = None
        self._env_id: int | None = None
        self._view: _TaskView | None = None
        self._static_done = False
        self._closed = False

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
        if timestep.first():
            head = [np.array([physics.data.time, np.nan]), self._no_action]
        elif action is None:
            raise RecordingError("record_step: a step after the reset needs the action that produced it")
        else:
            head = [np.array([physics.data.time, timestep.reward], dtype=float), np.asarray(action).ravel()]
        observation = timestep.observation
        try:
            task_parts = self._view.read(physics)
            parts = [*head, *task_parts[: len(self._view.plotted)],
                     *[np.asarray(observation[k]).ravel() for k in buf.layout.obs_keys],
                     *task_parts[len(self._view.plotted):]]
        except KeyError as e:
            raise RecordingError(f"record_step: {e} is missing from this timestep (it was in the first)") from None
        buf.append(parts)
        if timestep.last():
            buf.success = rollout.success(env)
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
            view = self._view = _TaskView(env)
            self._control_timestep = float(env.control_timestep())
            action_size = int(np.prod(env.action_spec().shape, dtype=int))
            self._no_action = np.full(action_size, np.nan)
            fields = [("sim_time", ()), ("reward", ()), ("action", (action_size,))]
            fields += [(f"diagnostics/{k}", view.first[k].shape) for k in view.plotted]
            fields += [(f"observations/{k}", np.shape(v)) for k, v in timestep.observation.items()]
            fields += [(f"scene/{d.path}", scene.read(d, env.physics).shape) for d in view.buffered]
            self._layout = _Layout(fields)
            if not self._static_done:
                self._log_static(env, timestep)
        metadata = self._pending_metadata or {}
        self._pending_metadata = None
        self._buffer = _EpisodeBuffer(self._layout, len(self._episodes), self._next_step, self._sim_offset, metadata)
        self._buffer.started = True

    def _log_static(self, env, timestep) -> None:
        self._static_done = True
        view = self._view
        meta = {k: layout.as_text(v) for k, v in {**layout.env_metadata(env), **self.metadata}.items()}
        self.metadata = meta
        layout.log_static(self.rec, meta, env, {k: view.first[k] for k in view.plotted}, timestep.observation)
        scene.log_static(self.rec, view.drawables, env.physics)
        self.rec.send_blueprint(layout.blueprint(view.camera, view.plotted, list(timestep.observation), view.units),
                                make_active=True, make_default=True)

    def _write(self, buf: _EpisodeBuffer) -> EpisodeSummary:
        rec = self.rec
        n = buf.rows
        steps = buf.first_step + np.arange(n)
        sim = buf.sim_offset + buf.column("sim_time")
        index = layout.time_columns(steps, sim)
        after = layout.time_columns(steps[1:], sim[1:])
        rewards = buf.column("reward")[1:]
        returns = np.cumsum(rewards)
        if n > 1:
            rec.send_columns("reward/step", indexes=after, columns=rr.Scalars.columns(scalars=rewards))
            rec.send_columns("reward/return", indexes=after, columns=rr.Scalars.columns(scalars=returns))
            rec.send_columns("action", indexes=after, columns=rr.Scalars.columns(scalars=buf.column("action")[1:]))
        for kind, keys in (("diagnostics", buf.layout.diag_keys), ("observations", buf.layout.obs_keys)):
            for key in keys:
                rec.send_columns(f"{kind}/{key}", indexes=index,
                                 columns=rr.Scalars.columns(scalars=buf.column(f"{kind}/{key}").reshape(n, -1)))
        scene.write(rec, self._view.drawables, buf.column, index, layout.time_columns(steps[:1], sim[:1]))
        ret = float(returns[-1]) if len(returns) else 0.0
        summary = EpisodeSummary(index=buf.index, first_step=int(steps[0]), last_step=int(steps[-1]),
                                 steps=n - 1, episode_return=ret, success=buf.success,
                                 first_sim_time=float(sim[0]), metadata=dict(buf.metadata))
        layout.log_episode(rec, summary, float(sim[-1]))
        return summary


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


def record_episodes(env, policy: Policy | None, path: str | os.PathLike | None, episodes: int = 1,
                    metadata: Mapping[str, Any] | None = None, spawn: bool = False,
                    seed: int | None = 0) -> list[EpisodeSummary]:
    """Runs `episodes` episodes of `policy` (obs dict -> action; None: uniform random actions from `seed`,
    `flexsuite.rollout.random_policy`) on `env` and records them to `path` (and/or a live viewer with
    ``spawn=True``; see `EpisodeRecorder`).

    Returns the written episodes' summaries (return, steps, success, where they lie on the `step` timeline).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if policy is None:
        policy = rollout.random_policy(env.action_spec(), seed)
        metadata = {"policy": "random", **dict(metadata or {})}
    with EpisodeRecorder(path, metadata=metadata, spawn=spawn) as recorder:
        rollout.run_episodes(env, rollout.observation_policy(policy), episodes,
                             on_step=lambda timestep, action: recorder.record_step(timestep, action, env))
        return recorder.episodes
