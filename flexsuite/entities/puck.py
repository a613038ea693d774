"""`Puck`: a cylinder on the floor, struck by the arm in the thrower task: free (it can tip onto its rim and
roll, tasks versions 1 and 2) or upright (it slides and spins in the plane and cannot tip: `attach_upright`)."""

from __future__ import annotations

import numpy as np
from dm_control import composer, mjcf

from flexsuite.drawables import Drawable

PUCK_RADIUS = 0.02  # metres
PUCK_HALF_HEIGHT = 0.01  # metres
PUCK_MASS = 0.02  # kg
PUCK_SLIDING_FRICTION = 0.1  # version 1's smooth puck; priority=1 makes its friction win over the floor's
PUCK_COLOUR = (0.9, 0.8, 0.1, 1.0)
START_COLOUR = (0.9, 0.8, 0.1, 0.35)  # where the puck started
PATH_COLOUR = (0.9, 0.8, 0.1, 0.6)  # the puck's path over an episode
# The upright puck's joints, in qpos order: its centre's world x, y, z (metres) and its heading (radians).
UPRIGHT_JOINTS = (("x", "slide", (1, 0, 0)), ("y", "slide", (0, 1, 0)), ("z", "slide", (0, 0, 1)),
                  ("heading", "hinge", (0, 0, 1)))


class Puck(composer.Entity):
    """A puck that collides with the floor and the arm (collision bits 1|2)."""

    def _build(self, name: str = "puck", sliding_friction: float = PUCK_SLIDING_FRICTION) -> None:
        self._mjcf_root = mjcf.RootElement(model=name)
        self._mjcf_root.compiler.angle = "radian"
        body = self._mjcf_root.worldbody.add("body", name="puck")
        self._geom = body.add(
            "geom", name="puck", type="cylinder", size=(PUCK_RADIUS, PUCK_HALF_HEIGHT), mass=PUCK_MASS,
            friction=(sliding_friction, 0.005, 0.0001), contype=3, conaffinity=3, priority=1,
            rgba=PUCK_COLOUR,
        )
        self._body = body
        self._upright_joints: tuple[mjcf.Element, ...] = ()

    def attach_upright(self, arena: composer.Entity) -> None:
        """Attaches the puck to `arena` (at the world origin) by slides along x, y and z and a hinge about the
        vertical instead of a free joint: it slides, spins and rests on the floor under gravity (so the floor's
        friction acts as on a free puck) but cannot tip. A free puck struck hard at the flexible levels tips
        onto its rim and rolls on for metres (docs/tasks.md, "The free puck tips and rolls")."""
        frame = arena.attach(self)
        self._upright_joints = tuple(frame.add("joint", name=f"puck_{name}", type=kind, axis=axis)
                                     for name, kind, axis in UPRIGHT_JOINTS)

    @property
    def upright(self) -> bool:
        """Whether the puck is attached upright (`attach_upright`)."""
        return bool(self._upright_joints)

    def set_pose(self, physics, position=None, quaternion=None) -> None:
        """As `composer.Entity.set_pose`; upright, `position` (metres, world, (3,)) sets the slides and
        `quaternion` the heading (its rotation about the vertical: an upright puck has no tilt to set)."""
        if not self.upright:
            super().set_pose(physics, position, quaternion)
            return
        qpos = physics.bind(self._upright_joints).qpos
        if position is not None:
            qpos[:3] = position
        if quaternion is not None:
            w, x, y, z = np.asarray(quaternion, dtype=float) / np.linalg.norm(quaternion)
            qpos[3] = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    def set_velocity(self, physics, velocity=None, angular_velocity=None) -> None:
        """As `composer.Entity.set_velocity`; upright, `velocity` (m/s, (3,)) sets the slides and
        `angular_velocity` (rad/s, (3,)) its vertical component the heading's rate."""
        if not self.upright:
            super().set_velocity(physics, velocity, angular_velocity)
            return
        qvel = physics.bind(self._upright_joints).qvel
        if velocity is not None:
            qvel[:3] = velocity
        if angular_velocity is not None:
            qvel[3] = angular_velocity[2]

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        return self._mjcf_root

    def after_compile(self, physics, random_state) -> None:
        self._body_id = int(physics.bind(self._body).element_id)

    @property
    def body_id(self) -> int:
        """The puck body's MuJoCo id (after ``after_compile``), for `position_of`."""
        return self._body_id

    def position(self, physics) -> np.ndarray:
        """World position of the puck's centre, metres, shape (3,)."""
        return position_of(physics.data, self._body_id)

    def drawables(self, start_position) -> tuple[Drawable, ...]:
        """The puck as a recording draws it: the cylinder, where it started this episode (`start_position`:
        physics -> (3,) metres, drawn at the episode's first step) and its path over the episode."""
        return (
            Drawable("puck", "cylinders", lambda physics: self.position(physics)[None], colours=(PUCK_COLOUR,),
                     radii=(PUCK_RADIUS,), lengths=(2 * PUCK_HALF_HEIGHT,), sources=("puck_position",)),
            Drawable("puck_start", "points", lambda physics: np.asarray(start_position(physics))[None],
                     colours=(START_COLOUR,), radii=(PUCK_RADIUS,), when="first", sources=("puck_start_position",)),
            Drawable("puck_path", "trail", self.position, colours=(PATH_COLOUR,), radii=(0.0015,)),
        )


def position_of(data, body_id: int) -> np.ndarray:
    """World position of the puck's centre from MjData-like fields (`flexsuite.geometry`), metres,
    shape (..., 3)."""
    return np.array(data.xpos[..., body_id, :])
