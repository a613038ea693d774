"""Where everything lives in a flexsuite recording: timelines, entity paths, series names, the blueprint.

Entity paths: ``scene/<path>`` (the task's drawables, `flexsuite.recording.scene`), ``reward/step``,
``reward/return``, ``action``, ``diagnostics/<name>``, ``observations/<key>``, ``metadata``,
``episodes/<k>``, ``episodes/log``; see `docs/recording.md`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from flexsuite.drawables import Camera
from flexsuite.recording.scene import rgba

APPLICATION_ID = "flexsuite"
STEP = "step"  # timeline: control steps since the start of the recording
SIM_TIME = "sim_time"  # timeline: simulated seconds since the start of the recording
EPISODE_LOG = "episodes/log"
REWARD_COLOUR = (0.2, 0.4, 0.9, 1)
RETURN_COLOUR = (0.9, 0.4, 0.1, 1)


def time_columns(steps: np.ndarray, sim_time: np.ndarray) -> list:
    """The `step` and `sim_time` (seconds) index columns of rows logged at `steps`."""
    return [rr.TimeColumn(STEP, sequence=steps), rr.TimeColumn(SIM_TIME, duration=sim_time)]


def as_text(value: Any) -> str:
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


def env_metadata(env) -> dict:
    """What the environment says about itself: task class, flexibility level (``task.robot.level``), sensors,
    control timestep."""
    task = env.task
    out: dict[str, Any] = {"task_class": type(task).__name__}
    level = getattr(getattr(task, "robot", None), "level", None)
    if level is not None:
        out["flex"] = getattr(level, "level", level)
    if getattr(task, "sensors", None) is not None:
        out["sensors"] = task.sensors
    try:
        out["control_timestep"] = float(env.control_timestep())
    except (AttributeError, TypeError):  # not a composer Environment: optional information
        pass
    return out


def action_names(env) -> list[str]:
    """One series name per action entry: the action spec's tab-separated names, else ``action[i]``."""
    spec = env.action_spec()
    size = int(np.prod(spec.shape)) if spec.shape else 1
    names = (spec.name or "").split("\t")
    if len(names) == size and all(names):
        return names
    return [f"action[{i}]" for i in range(size)]


def labelled(key: str, units: Mapping[str, str]) -> str:
    """A plot's name: the key and its unit, ``"tip_deflection (m)"``."""
    return f"{key} ({units[key]})" if key in units else key


def _series_names(key: str, value) -> str | list[str]:
    size = int(np.size(value))
    return key if size == 1 else [f"{key}[{i}]" for i in range(size)]


def log_static(rec: rr.RecordingStream, meta: Mapping[str, str], env, diagnostics: Mapping[str, np.ndarray],
               observation: Mapping[str, np.ndarray]) -> None:
    """The metadata (entity, text table and recording property) and the series names and colours: static, so
    the columns sent per episode carry only the values."""
    rec.log("metadata", rr.AnyValues(**meta), static=True)
    table = "\n".join(f"| {k} | {v} |" for k, v in meta.items())
    rec.log("metadata", rr.TextDocument(f"| field | value |\n|---|---|\n{table}\n", media_type="text/markdown"),
            static=True)
    rec.send_property("flexsuite", rr.AnyValues(**meta))
    rec.log("scene", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("action", rr.SeriesLines(names=action_names(env)), static=True)
    rec.log("reward/step", rr.SeriesLines(names="reward", colors=[rgba(REWARD_COLOUR)]), static=True)
    rec.log("reward/return", rr.SeriesLines(names="return so far", colors=[rgba(RETURN_COLOUR)]), static=True)
    for key, value in diagnostics.items():
        rec.log(f"diagnostics/{key}", rr.SeriesLines(names=_series_names(key, value)), static=True)
    for key, value in observation.items():
        rec.log(f"observations/{key}", rr.SeriesLines(names=_series_names(key, value)), static=True)


def blueprint(camera: Camera | None, diagnostics: Sequence[str], observations: Sequence[str],
              units: Mapping[str, str]) -> rrb.Blueprint:
    """The 3D view beside time-series plots (reward and return, each plotted diagnostic with its unit,
    actions, observations), the metadata and the episode log below the 3D view."""
    if camera is None:
        eye = rrb.EyeControls3D(eye_up=(0.0, 0.0, 1.0))
    else:
        tracking = None if camera.tracking is None else f"/scene/{camera.tracking}"
        eye = rrb.EyeControls3D(position=np.asarray(camera.position, dtype=float),
                                look_target=np.asarray(camera.look_target, dtype=float), eye_up=(0.0, 0.0, 1.0),
                                tracking_entity=tracking)
    scene = rrb.Spatial3DView(origin="/scene", name="scene", eye_controls=eye)
    plots = [rrb.TimeSeriesView(origin="/reward", name="reward and return so far")]
    plots += [rrb.TimeSeriesView(origin=f"/diagnostics/{key}", name=labelled(key, units)) for key in diagnostics]
    plots.append(rrb.TimeSeriesView(origin="/action", name="action"))
    tabs = rrb.Tabs(*[rrb.TimeSeriesView(origin=f"/observations/{key}", name=labelled(key, units))
                      for key in observations], name="observations")
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, rrb.TextDocumentView(origin="/metadata", name="metadata"),
                         rrb.TextLogView(origin=f"/{EPISODE_LOG}", name="episodes"), row_shares=[5, 2, 1]),
            rrb.Vertical(rrb.Grid(*plots, grid_columns=2, name="signals"), tabs, row_shares=[3, 1]),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=STEP, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )


def log_episode(rec: rr.RecordingStream, summary, last_sim_time: float) -> None:
    """``episodes/<k>`` (static: first/last step and sim time, steps, return, success, the episode's
    metadata) and the episode's begin and end lines in ``episodes/log``."""
    values = {
        "episode": summary.index, "first_step": summary.first_step, "last_step": summary.last_step,
        "steps": summary.steps, "return": summary.episode_return,
        "first_sim_time": summary.first_sim_time, "last_sim_time": last_sim_time,
        **{k: as_text(v) for k, v in summary.metadata.items()},
    }
    if summary.success is not None:  # omitted where the task has no notion of success
        values["success"] = bool(summary.success)
    rec.log(f"episodes/{summary.index:03d}", rr.AnyValues(**values), static=True)
    extra = "".join(f", {k}={v}" for k, v in summary.metadata.items())
    rec.send_columns(EPISODE_LOG, indexes=time_columns([summary.first_step, summary.last_step],
                                                       [summary.first_sim_time, last_sim_time]),
                     columns=rr.TextLog.columns(text=[
                         f"episode {summary.index} begins{extra}",
                         f"episode {summary.index} ends: {summary.steps} steps, return "
                         f"{summary.episode_return:.3f}, success {summary.success}"]))
