"""The geometry behind observations, diagnostics and episode ends, as pure functions of arrays.

Every function broadcasts over leading batch dimensions, so a composer task (one simulation: a base angle of
shape (), positions of shape (3,)) and `flexsuite.batched.BatchedEnv` (N simulations: (N,), (N, 3)) call the
same code and get the same numbers. Only elementwise IEEE operations (+, -, *, /, sqrt, cos, sin) are used,
so a value does not depend on the batch shape it was computed in.

The readers of `flexsuite.entities` and `flexsuite.tasks` take a ``data`` argument: anything with MjData's
field names (``qpos``, ``qvel``, ``xpos``, ``xmat``, ``site_xpos``, ``sensordata``, ``cfrc_ext``), either one
simulation's ``physics.data`` or the (N, ...) arrays a `mujoco.batch.Batch` binds; they index the trailing
(per-simulation) axes only.

Units: angles in radians, positions in metres.
"""

from __future__ import annotations

import numpy as np


def cos_sin(angle: np.ndarray) -> np.ndarray:
    """``(cos, sin)`` of an angle (radians) on a new last axis: shape (..., 2) for angles of shape (...)."""
    angle = np.asarray(angle, dtype=float)
    out = np.empty((*angle.shape, 2))  # filled in place: np.stack costs several times more per control step
    np.cos(angle, out=out[..., 0])
    np.sin(angle, out=out[..., 1])
    return out


def planar_offset(origin: np.ndarray, point: np.ndarray) -> np.ndarray:
    """``point - origin`` in the horizontal plane, metres: shape (..., 2) for positions of shape (..., 3)."""
    return (np.asarray(point) - np.asarray(origin))[..., :2]


def planar_norm(vector: np.ndarray) -> np.ndarray:
    """Length of horizontal vectors of shape (..., 2) (or the first two entries of a longer last axis),
    metres, shape (...): ``sqrt(x * x + y * y)``."""
    vector = np.asarray(vector, dtype=float)
    x, y = vector[..., 0], vector[..., 1]
    return np.sqrt(x * x + y * y)


def euclidean_norm(vector: np.ndarray) -> np.ndarray:
    """Length over the last axis, ``sqrt(sum(v * v))`` summed left to right, shape (...)."""
    vector = np.asarray(vector, dtype=float)
    total = vector[..., 0] * vector[..., 0]
    for k in range(1, vector.shape[-1]):
        total = total + vector[..., k] * vector[..., k]
    return np.sqrt(total)


def in_base_frame(angle: np.ndarray, base: np.ndarray, point: np.ndarray) -> np.ndarray:
    """A world point in the frame of a base at position `base` (metres, (..., 3)) turned by `angle` radians
    about the vertical: its horizontal part, metres, shape (..., 2)."""
    angle = np.asarray(angle, dtype=float)
    offset = planar_offset(base, point)
    dx, dy = offset[..., 0], offset[..., 1]
    cos, sin = np.cos(angle), np.sin(angle)
    out = np.empty((*np.broadcast_shapes(angle.shape, dx.shape), 2))
    out[..., 0] = cos * dx + sin * dy
    out[..., 1] = -sin * dx + cos * dy
    return out


def point_along(base: np.ndarray, angle: np.ndarray, length: float) -> np.ndarray:
    """The point `length` metres from `base` ((..., 3)) in the horizontal direction `angle` (radians):
    ``base + length * (cos, sin, 0)``, shape (..., 3)."""
    angle = np.asarray(angle, dtype=float)
    direction = np.zeros((*angle.shape, 3))
    np.cos(angle, out=direction[..., 0])
    np.sin(angle, out=direction[..., 1])
    return np.asarray(base) + length * direction


def rate(now: np.ndarray, before: np.ndarray, interval: float) -> np.ndarray:
    """``(now - before) / interval``: a finite-difference velocity (units of `now` per second)."""
    return (np.asarray(now) - np.asarray(before)) / interval
