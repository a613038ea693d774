"""Draws a task's scene declaration (`flexsuite.drawables.Drawable`s, from ``task.scene(physics)``) into a
rerun recording under ``scene/<path>``: the colours and radii once (static), the geometry per episode as
columns. It knows no task: everything it draws is declared by the task."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from flexsuite.drawables import Drawable

_ARCHETYPES = {"points": rr.Points3D, "strips": rr.LineStrips3D, "cylinders": rr.Cylinders3D,
               "trail": rr.LineStrips3D}


def rgba(colour) -> np.ndarray:
    """RGBA in 0..1 as rerun's 0..255 bytes."""
    return np.round(np.asarray(colour, dtype=float) * 255).astype(np.uint8)


def declared_scene(task, physics) -> tuple[Drawable, ...]:
    """The task's scene (``task.scene(physics)``); none for a task that declares no scene."""
    scene = getattr(task, "scene", None)
    return () if scene is None else tuple(scene(physics))


def buffered(drawables: Sequence[Drawable]) -> list[Drawable]:
    """The drawables read every timestep (all but the static ones)."""
    return [d for d in drawables if d.when != "static"]


def shown_sources(drawables: Sequence[Drawable]) -> set[str]:
    """The diagnostics the scene draws (a recording does not plot them again)."""
    return {key for d in drawables for key in d.sources}


def read(drawable: Drawable, physics) -> np.ndarray:
    """The drawable's geometry now, metres, as a float array."""
    return np.asarray(drawable.read(physics), dtype=float)


def log_static(rec: rr.RecordingStream, drawables: Sequence[Drawable], physics) -> None:
    """Each drawable's colours and radii (and a static drawable's geometry), logged once."""
    for d in drawables:
        fields = {}
        if d.colours:
            fields["colors"] = [rgba(c) for c in d.colours]
        if d.radii:
            fields["radii"] = list(d.radii)
        if d.lengths:
            fields["lengths"] = list(d.lengths)
        archetype = _ARCHETYPES[d.kind]
        if d.when == "static":
            data = read(d, physics)
            geometry = list(data) if d.kind in ("strips", "trail") else data.reshape(-1, 3)
            rec.log(f"scene/{d.path}", archetype(geometry, **fields), static=True)
        else:
            rec.log(f"scene/{d.path}", archetype.from_fields(**fields), static=True)


def write(rec: rr.RecordingStream, drawables: Sequence[Drawable], columns, index, first) -> None:
    """One episode's geometry: `columns(path)` gives a drawable's (n, ...) buffered values; `index` are the
    episode's time columns, `first` those of its first timestep."""
    for d in buffered(drawables):
        values = columns(f"scene/{d.path}")
        n = len(values)
        entity = f"scene/{d.path}"
        if d.kind == "trail":
            rec.send_columns(entity, indexes=first, columns=rr.LineStrips3D.columns(strips=values.reshape(1, n, 3)))
            continue
        if d.when == "first":
            values, times = values[:1], first
        else:
            times = index
        rows = len(values)
        if d.kind == "strips":
            k, m = values.shape[1], values.shape[2]
            data = rr.LineStrips3D.columns(strips=values.reshape(rows * k, m, 3))
        else:
            values = values.reshape(rows, -1, 3)
            k = values.shape[1]
            if d.kind == "points":
                data = rr.Points3D.columns(positions=values.reshape(-1, 3))
            else:
                data = rr.Cylinders3D.columns(centers=values.reshape(-1, 3))
        rec.send_columns(entity, indexes=times, columns=data.partition([k] * rows))
