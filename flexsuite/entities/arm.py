"""`FlexArm`: a planar single-link arm with a hidden passive spring pseudo-joint in the middle of its link.

Geometry (metres): the link is 0.2 m long, two capsules of radius 0.01 m meeting at 0.1 m (0.071 kg in all,
density 1000 kg/m^3), lying in the horizontal plane (gravity along -z does not load the spring). A torque
motor drives the base hinge (axis z) with ``ctrl`` in [-1, 1]. At flexibility levels 1..8 the distal half
hangs on a passive hinge (the pseudo-joint) with the spring of `flexsuite.levels`; at level 0 the distal half
is welded (no pseudo-joint in the model). The pseudo-joint is never observed.

The motor's gear, its rotor inertia (armature), the spring ladder and the pseudo-joint's soft stop are a
tasks version's `flexsuite.versions.ArmDesign` (docs/tasks.md says how each was chosen). The motor (ours) is
frictionless: base damping 0. Base damping would also damp the bending mode (the base swings in it): at
1e-3 N m s/rad it raised the measured damping ratio of a free release from 0.1 to 0.15 (level 1) and 0.32
(level 8) on version 1, so the floppy arm stopped vibrating by itself. With none, the measured ratio is the
table's (docs/tasks.md).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from dm_control import composer, mjcf
from dm_control.composer.observation import observable

from flexsuite import flexibility, geometry, versions
from flexsuite.drawables import Drawable
from flexsuite.levels import FlexLevel

LINK_LENGTH = 0.2  # metres, base to tip
HALF_LENGTH = LINK_LENGTH / 2
LINK_RADIUS = 0.01  # metres
BASE_DAMPING = 0.0  # N m s / rad on the base hinge: a frictionless motor (see the module docstring)
ARM_COLLISION_BITS = 2  # collides with free objects (bits 1|2), not with the floor (bit 1)
SEGMENT_COLOURS = ((0.85, 0.45, 0.1, 1.0), (0.1, 0.55, 0.85, 1.0))  # proximal, distal
# Colours (RGBA, 0..1) a recording draws what the model does not colour itself in.
TIP_COLOUR = (0.95, 0.2, 0.2, 1.0)
RIGID_COLOUR = (0.6, 0.6, 0.6, 0.5)  # where a rigid arm would be
PATH_COLOUR = (0.95, 0.2, 0.2, 0.6)  # the tip's path over an episode
CIRCLE_COLOUR = (0.5, 0.5, 0.5, 0.4)  # the circle the straight arm's tip sweeps
# Units of the arm's diagnostics (`FlexArm.diagnostics`) and observables (`FlexArmObservables`, by name).
DIAGNOSTIC_UNITS = {"base_position": "m", "pseudo_joint_position": "m", "tip_position": "m",
                    "rigid_tip_position": "m", "tip_deflection": "m", "pseudo_joint_angles": "rad"}
OBSERVABLE_UNITS = {"base_angle": "cos, sin", "base_velocity": "rad/s", "tip_accelerometer": "m/s^2",
                    "tip_gyro": "rad/s", "tip_orientation": "unit quaternion (w, x, y, z)"}


class FlexArmObservables(composer.Observables):
    """Observables of the arm, in the sensor groups of `flexsuite.sensors`.

    ``angles``: ``base_angle`` (cos, sin of the base hinge angle; shape (2,)) and ``base_velocity``
    (rad/s; shape (1,)). ``imu``: ``tip_accelerometer`` (m/s^2, tip-site frame; shape (3,)) and
    ``tip_gyro`` (rad/s, tip-site frame; shape (3,)). ``orientation``: ``tip_orientation`` (the tip site's
    rotation, site frame to world, a unit quaternion (w, x, y, z); shape (4,)): the link's heading at the tip,
    base angle plus bend, about the vertical.

    ``CONSTANT_CHANNELS``: the arm turns about the vertical only, so the tip site's z axis stays vertical:
    the accelerometer's z reads gravity (9.81 m/s^2), the gyro's x and y read 0 and so do the quaternion's x
    and y, always.
    """

    GROUPS: ClassVar[dict[str, tuple[str, ...]]] = {
        "angles": ("base_angle", "base_velocity"),
        "imu": ("tip_accelerometer", "tip_gyro"),
        "orientation": ("tip_orientation",),
    }
    CONSTANT_CHANNELS: ClassVar[dict[str, tuple[int, ...]]] = {
        "tip_accelerometer": (2,),
        "tip_gyro": (0, 1),
        "tip_orientation": (1, 2),
    }

    def _reader(self, name: str) -> observable.Generic:
        return observable.Generic(lambda physics: READERS[name](physics.data, self._entity.indices))

    @composer.observable
    def base_angle(self):
        return self._reader("base_angle")

    @composer.observable
    def base_velocity(self):
        return self._reader("base_velocity")

    @composer.observable
    def tip_accelerometer(self):
        return self._reader("tip_accelerometer")

    @composer.observable
    def tip_gyro(self):
        return self._reader("tip_gyro")

    @composer.observable
    def tip_orientation(self):
        return self._reader("tip_orientation")


# --- readers: the arm's quantities from MjData-like fields (`flexsuite.geometry`), shared by the
# composer entity (one simulation's ``physics.data``) and `flexsuite.batched` (a batch's (N, ...) fields).
def base_angle(data, ids: dict) -> np.ndarray:
    """Base hinge angle, radians, shape (...)."""
    return data.qpos[..., ids["base_qpos"]]


def site_position(data, ids: dict, site: str, copy: bool = True) -> np.ndarray:
    """World position of the arm's ``base_site``, ``pseudo_site`` or ``tip_site``, metres, (..., 3): a copy, or
    with ``copy=False`` a view of the live field (for a formula that consumes it at once)."""
    view = data.site_xpos[..., ids[site], :]
    return np.array(view) if copy else view


READERS = {  # observable name -> reader(data, ids), shape (..., k)
    "base_angle": lambda data, ids: geometry.cos_sin(base_angle(data, ids)),
    "base_velocity": lambda data, ids: data.qvel[..., ids["base_dof"]],
    "tip_accelerometer": lambda data, ids: data.sensordata[..., ids["tip_accelerometer"]],
    "tip_gyro": lambda data, ids: data.sensordata[..., ids["tip_gyro"]],
    # the tip site sits unrotated on the distal body, so its orientation is the body's (a copy: xquat is live)
    "tip_orientation": lambda data, ids: np.array(data.xquat[..., ids["tip_body"], :]),
}


def rigid_tip_position(data, ids: dict) -> np.ndarray:
    """Where a rigid arm's tip would be at the current base angle, metres, shape (..., 3)."""
    return geometry.point_along(site_position(data, ids, "base_site", copy=False), base_angle(data, ids),
                                    LINK_LENGTH)


def pseudo_joint_angles(data, ids: dict) -> np.ndarray:
    """Bend of the pseudo-joint, radians, shape (..., 1); zero at level 0."""
    if ids["pseudo_qpos"] is None:
        return np.zeros((*np.shape(data.qpos)[:-1], 1))
    return data.qpos[..., [ids["pseudo_qpos"]]]


def diagnostics(data, ids: dict) -> dict[str, np.ndarray]:
    """Positions (metres, (..., 3)), tip deflection (metres, (...)) and bend (radians, (..., 1))."""
    tip = site_position(data, ids, "tip_site")
    rigid_tip = rigid_tip_position(data, ids)
    return {
        "base_position": site_position(data, ids, "base_site"),
        "pseudo_joint_position": site_position(data, ids, "pseudo_site"),
        "tip_position": tip,
        "rigid_tip_position": rigid_tip,
        "tip_deflection": geometry.euclidean_norm(tip - rigid_tip),
        "pseudo_joint_angles": pseudo_joint_angles(data, ids),
    }


class FlexArm(composer.Entity):
    """The flexible arm. Build with a `FlexLevel`; attach to an arena at a site or frame.

    With ``payload=True`` the tip carries a point mass (`set_payload`): a body at the tip without geoms, of
    mass 0 when compiled (so ``springdamper`` sizes the spring for the bare arm) and written per episode.
    `design` (`flexsuite.versions.ArmDesign`, default the current tasks version's) gives the motor, the rotor
    and the stop; the spring is `level`'s.
    """

    # The model fields `set_spring` and `set_payload` write (per episode, without recompiling).
    EPISODE_MODEL_FIELDS: ClassVar[tuple[str, ...]] = ("jnt_stiffness", "dof_damping", "body_mass")
    FLEXIBILITY_KEYS: ClassVar[tuple[str, ...]] = ("period", "damping_ratio", "stiffness", "damping", "payload")

    def _build(self, level: FlexLevel, name: str = "arm", mount_height: float = LINK_RADIUS,
               payload: bool = False, design: versions.ArmDesign | None = None) -> None:
        design = versions.design().arm if design is None else design
        self._level = level
        self._design = design
        root = mjcf.RootElement(model=name)
        root.compiler.angle = "radian"
        self._mjcf_root = root
        link = root.worldbody.add("body", name="proximal", pos=(0, 0, mount_height))
        self._base_joint = link.add("joint", name="base", type="hinge", axis=(0, 0, 1), damping=BASE_DAMPING,
                                    armature=design.base_armature)
        collision = dict(contype=ARM_COLLISION_BITS, conaffinity=ARM_COLLISION_BITS)
        link.add("geom", name="proximal", type="capsule", fromto=(0, 0, 0, HALF_LENGTH, 0, 0),
                 size=(LINK_RADIUS,), rgba=SEGMENT_COLOURS[0], **collision)
        self._pseudo_site = link.add("site", name="pseudo_joint", pos=(HALF_LENGTH, 0, 0), size=(0.004,))
        distal = link.add("body", name="distal", pos=(HALF_LENGTH, 0, 0))
        self._pseudo_joint = None
        if not level.rigid:
            self._pseudo_joint = distal.add(
                "joint", name="pseudo", type="hinge", axis=(0, 0, 1), springdamper=level.springdamper(),
                limited=True, range=(-design.stop, design.stop), solreflimit=(design.stop_timeconst, 1.0),
                margin=design.stop_margin,
            )
        distal.add("geom", name="distal", type="capsule", fromto=(0, 0, 0, HALF_LENGTH, 0, 0),
                   size=(LINK_RADIUS,), rgba=SEGMENT_COLOURS[1], **collision)
        self._tip_site = distal.add("site", name="tip", pos=(HALF_LENGTH, 0, 0), size=(0.005,))
        self._payload = None
        if payload:  # a point at the tip: its inertial frame at the body's origin, mass 0 until `set_payload`
            self._payload = distal.add("body", name="payload", pos=(HALF_LENGTH, 0, 0))
            self._payload.add("inertial", pos=(0, 0, 0), mass=0.0, diaginertia=(0.0, 0.0, 0.0))
        self._base_site = link.add("site", name="base", pos=(0, 0, 0), size=(0.005,))
        root.sensor.add("accelerometer", name="tip_accelerometer", site=self._tip_site)
        root.sensor.add("gyro", name="tip_gyro", site=self._tip_site)
        self._actuator = root.actuator.add(
            "motor", name="base", joint=self._base_joint, gear=(design.motor_gear,), ctrllimited=True,
            ctrlrange=(-1.0, 1.0),
        )

    def _build_observables(self) -> FlexArmObservables:
        return FlexArmObservables(self)

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        return self._mjcf_root

    @property
    def level(self) -> FlexLevel:
        return self._level

    @property
    def design(self) -> versions.ArmDesign:
        """The motor, rotor, ladder and stop this arm was built with (`flexsuite.versions.ArmDesign`)."""
        return self._design

    @property
    def base_joint(self) -> mjcf.Element:
        return self._base_joint

    @property
    def pseudo_joint(self) -> mjcf.Element | None:
        """The hidden spring joint, or None at level 0 (rigid)."""
        return self._pseudo_joint

    @property
    def actuators(self) -> tuple[mjcf.Element, ...]:
        return (self._actuator,)

    @property
    def tip_site(self) -> mjcf.Element:
        return self._tip_site

    def after_compile(self, physics, random_state) -> None:
        """Caches MuJoCo indices: reading ``physics.data`` by index is ~10x cheaper than `physics.bind`."""
        def sensor_indices(sensor) -> np.ndarray:
            bound = physics.bind(sensor)
            return np.arange(int(bound.adr), int(bound.adr) + int(bound.dim))

        self._ids = {
            "base_site": int(physics.bind(self._base_site).element_id),
            "pseudo_site": int(physics.bind(self._pseudo_site).element_id),
            "tip_site": int(physics.bind(self._tip_site).element_id),
            "tip_body": int(physics.bind(self._tip_site.parent).element_id),
            "base_qpos": int(physics.bind(self._base_joint).qposadr),
            "base_dof": np.array([int(physics.bind(self._base_joint).dofadr)]),
            "pseudo_qpos": None if self._pseudo_joint is None else int(physics.bind(self._pseudo_joint).qposadr),
            "pseudo_joint": None if self._pseudo_joint is None else int(physics.bind(self._pseudo_joint).element_id),
            "pseudo_dof": None if self._pseudo_joint is None else int(physics.bind(self._pseudo_joint).dofadr),
            "payload_body": None if self._payload is None else int(physics.bind(self._payload).element_id),
            "tip_accelerometer": sensor_indices(self._mjcf_root.sensor.accelerometer[0]),
            "tip_gyro": sensor_indices(self._mjcf_root.sensor.gyro[0]),
        }

    @property
    def indices(self) -> dict:
        """MuJoCo indices of the compiled model (after ``after_compile``): the ``ids`` of this module's
        readers (`READERS`, `diagnostics`)."""
        return self._ids

    def base_angle(self, physics) -> float:
        """Base hinge angle, radians."""
        return float(base_angle(physics.data, self._ids))

    def in_base_frame(self, physics, point: np.ndarray) -> np.ndarray:
        """A world point in the base frame (x along the straight arm, z up), horizontal part, metres, (2,).

        Depends on the base angle and the point only, not on the bend."""
        return geometry.in_base_frame(base_angle(physics.data, self._ids), self.base_position(physics), point)

    # --- state -------------------------------------------------------------------------------------------
    def set_state(self, physics, base_angle: float) -> None:
        """Puts the arm at rest, straight (pseudo-joint at 0), at `base_angle` radians."""
        physics.bind(self._base_joint).qpos = base_angle
        physics.bind(self._base_joint).qvel = 0.0
        if self._pseudo_joint is not None:
            physics.bind(self._pseudo_joint).qpos = 0.0
            physics.bind(self._pseudo_joint).qvel = 0.0

    # --- flexibility: the spring and the payload, per episode ------------------------------------------
    def _spring_inertia(self, physics) -> float:
        """The pseudo-joint's effective inertia, kg m^2, as ``springdamper`` takes it: ``1 / dof_invweight0``
        (every other joint free) of the compiled bare arm."""
        return 1.0 / float(physics.model.dof_invweight0[self._ids["pseudo_dof"]])

    def set_spring(self, physics, level: FlexLevel) -> None:
        """Gives the pseudo-joint the spring of a flexible `level` (its period and damping ratio) by writing
        ``jnt_stiffness`` and ``dof_damping`` (`spring_constants`), as ``springdamper`` would have compiled it.

        Raises:
          ValueError: at level 0 (no pseudo-joint) or for a rigid `level`.
        """
        if self._pseudo_joint is None or level.rigid:
            raise ValueError("a rigid arm has no pseudo-joint spring to set; build a flexible level (1..8).")
        stiffness, damping = flexibility.spring_constants(self._spring_inertia(physics), level)
        physics.model.jnt_stiffness[self._ids["pseudo_joint"]] = stiffness
        physics.model.dof_damping[self._ids["pseudo_dof"]] = damping

    def set_payload(self, physics, mass: float) -> None:
        """Puts a point mass of `mass` kg at the tip (``body_mass`` of the payload body; a point has no
        inertia about its own centre, so ``body_inertia`` stays 0). The spring is unchanged: the bending
        period grows as the square root of the inertia the spring swings.

        Raises:
          ValueError: for an arm built without ``payload=True``.
        """
        if self._payload is None:
            raise ValueError("this arm was built without a payload body (FlexArm(level, payload=True)).")
        physics.model.body_mass[self._ids["payload_body"]] = mass

    def flexibility(self, physics) -> dict[str, float | None]:
        """The compiled model's current pseudo-joint spring and payload (`flexsuite.flexibility.UNITS`):
        ``stiffness`` (N m/rad), ``damping`` (N m s/rad), the ``period`` (s) and ``damping_ratio`` they give on
        the bare arm's effective inertia (the ``springdamper`` convention; a payload lengthens the actual
        period, `flexsuite.measure.dynamics` measures it) and the ``payload`` (kg, 0 without one). Spring entries are
        None at level 0."""
        payload = 0.0 if self._payload is None else float(physics.model.body_mass[self._ids["payload_body"]])
        if self._pseudo_joint is None:
            return {"period": None, "damping_ratio": None, "stiffness": None, "damping": None, "payload": payload}
        reading = flexibility.spring_reading(self._spring_inertia(physics),
                                 float(physics.model.jnt_stiffness[self._ids["pseudo_joint"]]),
                                 float(physics.model.dof_damping[self._ids["pseudo_dof"]]))
        return {**{key: float(value) for key, value in reading.items()}, "payload": payload}

    # --- diagnostics (for logging; never observations) --------------------------------------------------
    def base_position(self, physics) -> np.ndarray:
        """World position of the base hinge, metres, shape (3,)."""
        return site_position(physics.data, self._ids, "base_site")

    def pseudo_joint_position(self, physics) -> np.ndarray:
        """World position of the pseudo-joint (mid-link), metres, shape (3,)."""
        return site_position(physics.data, self._ids, "pseudo_site")

    def tip_position(self, physics) -> np.ndarray:
        """World position of the tip, metres, shape (3,)."""
        return site_position(physics.data, self._ids, "tip_site")

    def rigid_tip_position(self, physics) -> np.ndarray:
        """Where a rigid arm's tip would be at the current base angle, metres, shape (3,)."""
        return rigid_tip_position(physics.data, self._ids)

    def pseudo_joint_angles(self, physics) -> np.ndarray:
        """Bend of the pseudo-joint, radians, shape (1,); zero at level 0."""
        return pseudo_joint_angles(physics.data, self._ids)

    def units(self) -> dict[str, str]:
        """The unit of each diagnostic and of each observation key (``<name>/<observable>``)."""
        name = self._mjcf_root.model
        return {**DIAGNOSTIC_UNITS, **{f"{name}/{k}": unit for k, unit in OBSERVABLE_UNITS.items()}}

    def drawables(self) -> tuple[Drawable, ...]:
        """The arm as a recording draws it (`flexsuite.drawables`): its two segments in their model colours,
        the tip, where a rigid arm's tip would be and the rigid arm as a faint line, the tip's path over the
        episode, and the circle the straight arm's tip sweeps (the reacher's goals lie on it)."""
        def segments(physics):
            base, pseudo, tip = (self.base_position(physics), self.pseudo_joint_position(physics),
                                 self.tip_position(physics))
            return np.array([[base, pseudo], [pseudo, tip]])

        def circle(physics):
            theta = np.linspace(0.0, 2 * np.pi, 97)
            points = self.base_position(physics) + LINK_LENGTH * np.stack([np.cos(theta), np.sin(theta),
                                                                           0 * theta], axis=1)
            points[:, 2] = 0.0005
            return points[None]

        return (
            Drawable("arm", "strips", segments, colours=SEGMENT_COLOURS, radii=(LINK_RADIUS, LINK_RADIUS),
                     sources=("base_position", "pseudo_joint_position", "tip_position")),
            Drawable("rigid_arm", "strips",
                     lambda physics: np.array([[self.base_position(physics), self.rigid_tip_position(physics)]]),
                     colours=(RIGID_COLOUR,), radii=(LINK_RADIUS / 4,)),
            Drawable("tip", "points", lambda physics: self.tip_position(physics)[None], colours=(TIP_COLOUR,),
                     radii=(LINK_RADIUS * 0.6,)),
            Drawable("rigid_tip", "points", lambda physics: self.rigid_tip_position(physics)[None],
                     colours=(RIGID_COLOUR,), radii=(LINK_RADIUS * 0.5,), sources=("rigid_tip_position",)),
            Drawable("tip_path", "trail", self.tip_position, colours=(PATH_COLOUR,), radii=(0.0015,)),
            Drawable("reach_circle", "strips", circle, colours=(CIRCLE_COLOUR,), radii=(0.0008,), when="static"),
        )

    def diagnostics(self, physics) -> dict[str, np.ndarray]:
        """Positions (metres), tip deflection (metres, shape ()) and bend (radians) for logging
        (the module's `diagnostics`)."""
        return diagnostics(physics.data, self._ids)
