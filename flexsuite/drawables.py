"""What a task's scene is made of: drawable primitives a task declares and a recording draws.

A task says what to draw with `FlexTask.scene(physics)`: a tuple of `Drawable`s, each reading its geometry
from the physics (world coordinates, metres) and carrying its colours (RGBA, 0..1) and radii (metres). The
recording (`flexsuite.recording.scene`) draws them under ``scene/<path>`` and knows nothing else about the
task. Nothing here imports rerun.

Kinds (`Drawable.kind`) and what `Drawable.read(physics)` returns:

* ``"points"``: (k, 3) point centres, one radius and colour per point (or one for all).
* ``"strips"``: (k, m, 3) line strips of m points each, one radius and colour per strip (or one for all).
* ``"cylinders"``: (k, 3) centres of upright cylinders of `Drawable.lengths` (metres).
* ``"trail"``: (3,) one point per timestep; the episode's whole path is drawn as one line strip at its
  first step.

`Drawable.when`: ``"step"`` (every timestep), ``"first"`` (the episode's first timestep only), ``"static"``
(once per recording, from the first episode's first timestep: fixed geometry such as a circle of goals).
`Drawable.sources` names the diagnostics a drawable shows (a recording draws those and does not plot them).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

KINDS = ("points", "strips", "cylinders", "trail")
WHEN = ("step", "first", "static")
Colour = tuple[float, float, float, float]


@dataclasses.dataclass(frozen=True)
class Drawable:
    """One primitive of a task's scene (see the module docstring for the kinds and their shapes)."""

    path: str  # entity path under ``scene/`` ("arm", "robot/segments")
    kind: str
    read: Callable[[object], np.ndarray]  # physics -> geometry, metres
    colours: Sequence[Colour] = ()  # RGBA in 0..1, one per element or one for all
    radii: Sequence[float] = ()  # metres, one per element or one for all
    lengths: Sequence[float] = ()  # metres: cylinders only
    when: str = "step"
    sources: tuple[str, ...] = ()  # the diagnostics this primitive draws

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"Drawable {self.path!r}: kind must be one of {list(KINDS)}, got {self.kind!r}.")
        if self.when not in WHEN:
            raise ValueError(f"Drawable {self.path!r}: when must be one of {list(WHEN)}, got {self.when!r}.")


@dataclasses.dataclass(frozen=True)
class Camera:
    """Where the 3D view looks from: `position` and `look_target` in world metres; `tracking` follows one
    drawable's path (None: a fixed view)."""

    position: np.ndarray
    look_target: np.ndarray
    tracking: str | None = None


def diagnostic_point(key: str, task) -> Callable[[object], np.ndarray]:
    """A `Drawable.read` giving the task's diagnostic `key` (positions, metres) as (k, 3) points."""
    return lambda physics: np.asarray(task.diagnostics(physics)[key], dtype=float).reshape(-1, 3)


def geom_drawables(physics, exclude_bodies: Sequence[int] = ()) -> tuple[Drawable, ...]:
    """Any robot drawn from its compiled model: every capsule/cylinder geom of a body other than the world
    (and `exclude_bodies`) as a segment between its end centres (``robot/segments``), every sphere geom as a
    point of its radius (``robot/spheres``), in the geoms' model colours."""
    model = physics.model
    types = np.asarray(model.geom_type)
    bodies = np.asarray(model.geom_bodyid)
    ours = (bodies != 0) & ~np.isin(bodies, np.asarray(exclude_bodies, dtype=int))
    capsule, cylinder, sphere = 3, 5, 2  # mjtGeom
    ids = np.flatnonzero(((types == capsule) | (types == cylinder)) & ours)
    sphere_ids = np.flatnonzero((types == sphere) & ours)
    size = np.asarray(model.geom_size)
    rgba = np.asarray(model.geom_rgba)
    half_lengths = size[ids, 1]

    def segments(physics) -> np.ndarray:
        centres = np.asarray(physics.data.geom_xpos)[ids]
        axes = np.asarray(physics.data.geom_xmat)[ids].reshape(-1, 3, 3)[:, :, 2]
        offset = axes * half_lengths[:, None]
        return np.stack([centres - offset, centres + offset], axis=1)

    out = []
    if len(ids):
        out.append(Drawable("robot/segments", "strips", segments, colours=tuple(map(tuple, rgba[ids])),
                            radii=tuple(size[ids, 0])))
    if len(sphere_ids):
        out.append(Drawable("robot/spheres", "points", lambda physics: np.array(physics.data.geom_xpos[sphere_ids]),
                            colours=tuple(map(tuple, rgba[sphere_ids])), radii=tuple(size[sphere_ids, 0])))
    return tuple(out)
