"""`Puck`: a free cylinder on the floor, struck by the arm in the thrower task."""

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
