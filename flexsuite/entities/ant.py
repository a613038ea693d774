"""`FlexAnt`: Gymnasium's Ant with two hidden passive ball joints in every leg (8 in all).

Layout (Gymnasium ``ant.xml``, metres): a torso sphere of radius 0.25; four legs along the diagonals, each an
``aux`` capsule fixed to the torso (0.28 m), a thigh (0.28 m) on a hip hinge about z and a shin (0.57 m) on a
knee hinge about the horizontal axis perpendicular to the leg (Gymnasium calls it the "ankle"); every capsule
has radius 0.08. The thigh and the shin are each split into two halves; at flexibility levels 1..8 the distal
half of each hangs on a passive **ball** joint (the pseudo-joint) in its own body, so each leg bends between
hip and knee and between knee and foot. At level 0 the halves are welded (no ball joints in the model); the
bodies are the same at every level. The pseudo-joints are never observed.

Ball-joint springs: MuJoCo applies ``springdamper`` to ball joints, but it sizes the spring from the ball's
``dof_invweight0``, the mean over the three rotational dofs, which the tiny inertia of twist about the segment's
own axis dominates; and in this ant (hinges with Gymnasium's armature of 1 kg m^2, light links) the
floating-base effective inertia ``1 / M^-1`` is 11 (shin) to 32 (thigh) times below the inertia the spring
swings, so springs sized from it gave bending periods 4 to 9 times the level's (measured with the torso held).
This module therefore sizes each ball's spring from the ant's period T for the level (`ball_period`, derived
from the level table) and the level's damping ratio zeta as ``k = I (2 pi / T)^2`` and
``b = 2 zeta I (2 pi / T)``, with I the ball's **bending** inertia:
``mean(a^T M_bb a)`` over the two axes a perpendicular to the segment, ``M_bb`` the ball's block of the
joint-space inertia in the standing pose (the distal part swinging on the spring, the rest of the ant held).
Measured with the torso held in the air, the dominant bending period is then 1.4 times T at levels 1, 4 and 8
(the remainder is coupling through the hinges). MuJoCo's ball spring is isotropic, so twist gets the
same k (a shorter, better damped mode). Ball joints get explicit ``armature=0`` and a cone stop at `BALL_STOP`
radians of rotation (``limited=True``, ``range=(0, BALL_STOP)``); the actuated hinges keep Gymnasium's
armature and damping.

Masses: Gymnasium's geometry with a geom density of `DENSITY` kg/m^3 and a `FOOT_MASS` kg ball at the end of
every shin (see `FOOT_MASS` for why). Actuators: a motor on each of the 8 hinges, ``ctrl`` in [-1, 1],
gear `GEAR` N m, ordered hip, knee per leg in `LEG_NAMES` order (Gymnasium's legs 4, 1, 2, 3).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import mujoco
import numpy as np
from dm_control import composer, mjcf

from flexsuite import flexibility
from flexsuite.drawables import Drawable, geom_drawables
from flexsuite.entities.ant_observables import DIAGNOSTIC_UNITS, OBSERVABLE_UNITS, FlexAntObservables
from flexsuite.levels import FLOPPIEST_PERIOD, LEVELS, STIFFEST_PERIOD, FlexLevel

TORSO_RADIUS = 0.25  # metres
LIMB_RADIUS = 0.08  # metres, every leg capsule
AUX_REACH = 0.2  # metres along x and along y from the torso centre to the hip (a 0.28 m capsule)
THIGH_REACH = 0.2  # metres along x and y from hip to knee (0.28 m)
SHIN_REACH = 0.4  # metres along x and y from knee to foot (0.57 m)
DENSITY = 5.0  # kg/m^3, Gymnasium's ant.xml
# Ours: a dense ball at each foot. The ball springs are sized from the inertia they swing (`ball_period`),
# and a Gymnasium ant's half-shin is so light (0.035 kg, against 0.93 kg of ant) that with the level table's
# 0.5 s springs at the floppiest level the ant folded flat under its own weight. A foot mass comparable to the rest of
# a leg keeps the static sag under body weight to a bend, not a fold (see docs/tasks.md for the numbers).
FOOT_MASS = 0.1  # kg
FOOT_RADIUS = LIMB_RADIUS  # the foot ball fills the shin's end cap: contact geometry unchanged
HIP_RANGE = (-math.radians(30.0), math.radians(30.0))  # Gymnasium's
KNEE_RANGE = (math.radians(30.0), math.radians(70.0))  # Gymnasium's; positive bends the shin down
# Radians: the start pose's knees sit 0.1 rad above the lower stop, so that the start noise (Gymnasium's
# +-0.1 rad) stays inside the range; with no torque the body weight then settles the knees onto the stop.
STANDING_KNEE = KNEE_RANGE[0] + 0.1
HINGE_ARMATURE = 1.0  # kg m^2, Gymnasium's
HINGE_DAMPING = 1.0  # N m s / rad, Gymnasium's
# N m at ctrl = 1. Ours (Gymnasium's 150 is 15 times the torque the body weight puts on a knee): with a foot
# planted, the motor torque goes through the ball springs, and at 150 N m bang-bang actuation bends the
# stiffest level by 0.3 rad. At 30 N m (still 10 times the knee's weight torque; with Gymnasium's armature of
# 1 kg m^2 up to 30 rad/s^2 of joint acceleration, a full-range swing in about 0.25 s), the peak bends under
# resonant bang-bang and the trot run from 0.03-0.12 rad (level 1) to about 0.5 rad (level 8; docs/tasks.md).
# The ant's control cost is scaled to this gear (`flexsuite.tasks.rewards.ant_control_weight`).
GEAR = 30.0
GYMNASIUM_GEAR = 150.0  # N m at ctrl = 1 in Gymnasium's ant.xml
# Radians: every ball joint has a cone stop on its rotation angle (MuJoCo's ball ``range``, second value, with
# limited=True): a safety limit. The springs (`ball_period`) bound the bend under resonant bang-bang and the
# reference trot below two thirds of the stop at every level; only brief impacts (slow full-torque square
# waves at the floppiest levels, a few per cent of an episode) reach it. With the shared table's 0.5 s
# springs at level 8 and no stop, an open-loop trot bent the balls to 1.6 rad and resonant bang-bang to 2.2.
BALL_STOP = 0.75
# (time constant s, damping ratio) of the stop: 5 physics steps, stiffer than MuJoCo's default (0.02 s), so
# that a fast fold presses at most about 0.15 rad past the stop; 2 steps is MuJoCo's stability floor.
BALL_STOP_SOLREF = (0.01, 1.0)
# Seconds: the natural period of the ant's ball springs at level 8 (`ball_period`). Ours: with the shared
# table's 0.5 s the level-8 ant spent 81% of resonant bang-bang and 88% of the trot at its stops (the stops,
# not the springs, bounded the bend; levels 6-8 reached them) and, unpowered, sank onto its torso in 7 s. The
# paper's pseudo-joints model material bending below its proportionality limit: it bends, it does not fold.
# 0.18 s is the longest level-8 period, in 0.01 s steps, whose peak bends under resonant bang-bang and the
# trot stay below two thirds of `BALL_STOP` (0.46 and 0.47 rad; 0.19 s gave 0.60 rad under a full-amplitude
# trot, 0.2 s 0.66 rad under bang-bang, at the 0.675 rad "near the stop" mark); docs/tasks.md has every level.
ANT_FLOPPIEST_PERIOD = 0.18
FRICTION = (1.0, 0.5, 0.5)  # Gymnasium's
ANT_COLLISION = dict(contype=1, conaffinity=0)  # collides with the floor (bit 1), never with itself

# Legs along the diagonals, in Gymnasium's actuator order: (name, x sign, y sign).
LEGS = (("back_right", 1, -1), ("front_left", 1, 1), ("front_right", -1, 1), ("back_left", -1, -1))
LEG_NAMES = tuple(leg[0] for leg in LEGS)
SEGMENTS = ("thigh", "shin")  # each split in halves by one ball joint
NUM_PSEUDO_JOINTS = len(LEGS) * len(SEGMENTS)
TORSO_COLOUR = (0.95, 0.2, 0.2, 1.0)  # a recording's torso-centre point
FEET_COLOUR = (0.2, 0.8, 0.2, 1.0)  # a recording's foot points


def horizontal_unit(x: float, y: float) -> np.ndarray:
    """The horizontal unit vector along (x, y), shape (3,): a leg's direction from its x and y signs."""
    return np.array([x, y, 0.0]) / math.hypot(x, y)


class FlexAnt(composer.Entity):
    """The flexible ant. Build with a `FlexLevel`; add to an arena with ``arena.add_free_entity``."""

    # The model fields `set_spring` writes (per episode, without recompiling).
    EPISODE_MODEL_FIELDS = ("jnt_stiffness", "dof_damping")
    FLEXIBILITY_KEYS = ("period", "damping_ratio", "stiffness", "damping")  # what `flexibility` returns

    def _build(self, level: FlexLevel, name: str = "ant",
               ball_springs: tuple[tuple[float, float], ...] | None = None) -> None:
        """Builds the MJCF.

        Args:
          level: the flexibility level; level 0 has no ball joints.
          name: the model name.
          ball_springs: ``(stiffness, damping)`` per ball joint (8, in `pseudo_joints` order); by default
            `ball_springs(level)`. Internal: used to build the model that the springs are sized from.
        """
        self._level = level
        root = mjcf.RootElement(model=name)
        root.compiler.angle = "radian"
        self._mjcf_root = root
        if not level.rigid and ball_springs is None:
            ball_springs = ball_spring_constants(level)
        torso = root.worldbody.add("body", name="torso")
        self._torso = torso
        torso.add("geom", name="torso", type="sphere", size=(TORSO_RADIUS,), density=DENSITY,
                  friction=FRICTION, **ANT_COLLISION)
        self._torso_site = torso.add("site", name="torso_imu", size=(0.02,))
        torso.add("camera", name="track", mode="trackcom", pos=(0, -3, 0.3), xyaxes=(1, 0, 0, 0, 0, 1))
        self._hips, self._knees, self._pseudo_joints, self._foot_sites = [], [], [], []
        self._segment_bodies = []  # per pseudo-joint: (proximal body, distal body)
        for leg, sx, sy in LEGS:
            u = horizontal_unit(sx, sy)
            capsule = dict(type="capsule", size=(LIMB_RADIUS,), density=DENSITY, friction=FRICTION,
                           **ANT_COLLISION)
            aux = np.array([sx, sy, 0.0]) * AUX_REACH
            torso.add("geom", name=f"{leg}_aux", fromto=(0, 0, 0, *aux), **capsule)
            hip_body = torso.add("body", name=f"{leg}_thigh", pos=aux)
            self._hips.append(hip_body.add("joint", name=f"{leg}_hip", type="hinge", axis=(0, 0, 1),
                                           range=HIP_RANGE, limited=True, armature=HINGE_ARMATURE,
                                           damping=HINGE_DAMPING))
            half = np.array([sx, sy, 0.0]) * THIGH_REACH / 2
            hip_body.add("geom", name=f"{leg}_thigh_proximal", fromto=(0, 0, 0, *half), **capsule)
            thigh_distal = self._add_half(hip_body, f"{leg}_thigh", half, capsule, ball_springs)
            knee_body = thigh_distal.add("body", name=f"{leg}_shin", pos=half)
            axis = np.cross((0.0, 0.0, 1.0), u)  # positive knee angle bends the shin down
            self._knees.append(knee_body.add("joint", name=f"{leg}_knee", type="hinge", axis=axis,
                                             range=KNEE_RANGE, limited=True, armature=HINGE_ARMATURE,
                                             damping=HINGE_DAMPING))
            half = np.array([sx, sy, 0.0]) * SHIN_REACH / 2
            knee_body.add("geom", name=f"{leg}_shin_proximal", fromto=(0, 0, 0, *half), **capsule)
            shin_distal = self._add_half(knee_body, f"{leg}_shin", half, capsule, ball_springs)
            shin_distal.add("geom", name=f"{leg}_foot", type="sphere", pos=half, size=(FOOT_RADIUS,),
                            mass=FOOT_MASS, friction=FRICTION, **ANT_COLLISION)
            self._foot_sites.append(shin_distal.add("site", name=f"{leg}_foot_imu", pos=half, size=(0.02,)))
        sensor = root.sensor
        self._torso_sensors = (sensor.add("accelerometer", name="torso_accelerometer", site=self._torso_site),
                               sensor.add("gyro", name="torso_gyro", site=self._torso_site))
        self._feet_sensors = (
            [sensor.add("accelerometer", name=f"{s.name}_accelerometer", site=s) for s in self._foot_sites],
            [sensor.add("gyro", name=f"{s.name}_gyro", site=s) for s in self._foot_sites],
        )
        self._actuated_joints = [joint for pair in zip(self._hips, self._knees, strict=True) for joint in pair]
        self._actuators = tuple(
            root.actuator.add("motor", name=joint.name, joint=joint, gear=(GEAR,), ctrllimited=True,
                              ctrlrange=(-1.0, 1.0))
            for joint in self._actuated_joints
        )

    def _add_half(self, parent, name: str, offset: np.ndarray, capsule: dict,
                  ball_springs: tuple[tuple[float, float], ...] | None):
        """The distal half of a segment: its own body, on a ball joint unless rigid."""
        body = parent.add("body", name=f"{name}_distal", pos=offset)
        if ball_springs is not None:
            stiffness, damping = ball_springs[len(self._pseudo_joints)]
            joint = body.add("joint", name=f"{name}_pseudo", type="ball", limited=True,
                             range=(0.0, BALL_STOP), solreflimit=BALL_STOP_SOLREF, armature=0.0,
                             stiffness=stiffness, damping=damping)
            self._pseudo_joints.append(joint)
        self._segment_bodies.append((parent, body))
        body.add("geom", name=f"{name}_distal", fromto=(0, 0, 0, *offset), **capsule)
        return body

    def _build_observables(self) -> FlexAntObservables:
        return FlexAntObservables(self)

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        return self._mjcf_root

    @property
    def level(self) -> FlexLevel:
        return self._level

    @property
    def root_body(self) -> mjcf.Element:
        return self._torso

    @property
    def actuators(self) -> tuple[mjcf.Element, ...]:
        return self._actuators

    @property
    def actuated_joints(self) -> list[mjcf.Element]:
        """The 8 hinges in actuator order: hip, knee of each leg in `LEG_NAMES` order."""
        return self._actuated_joints

    @property
    def pseudo_joints(self) -> list[mjcf.Element]:
        """The hidden ball joints (thigh, shin of each leg); empty at level 0."""
        return self._pseudo_joints

    @property
    def torso_sensors(self) -> tuple[mjcf.Element, mjcf.Element]:
        return self._torso_sensors

    @property
    def feet_sensors(self) -> tuple[list[mjcf.Element], list[mjcf.Element]]:
        return self._feet_sensors

    @property
    def foot_sites(self) -> list[mjcf.Element]:
        return self._foot_sites

    @composer.cached_property
    def bodies(self) -> tuple[mjcf.Element, ...]:
        """Every body of the ant (torso first); the same bodies at every level."""
        return tuple(self._mjcf_root.find_all("body"))

    def after_compile(self, physics, random_state) -> None:
        """Caches MuJoCo indices: reading ``physics.data`` by index is much cheaper than `physics.bind`.

        composer calls this after compiling; call it yourself on a `mjcf.Physics` built by hand."""

        def sensor_indices(sensors) -> np.ndarray:
            bound = physics.bind(list(sensors))
            return np.concatenate([np.arange(a, a + d) for a, d in zip(bound.adr, bound.dim, strict=True)])

        self._ids = {
            "torso": int(physics.bind(self._torso).element_id),
            "feet": np.array(physics.bind(self._foot_sites).element_id),
            # the bodies the foot IMU sites sit on, unrotated: their orientation is the site's
            "feet_bodies": np.array([int(physics.bind(s.parent).element_id) for s in self._foot_sites]),
            "bodies": np.array(physics.bind(list(self.bodies)).element_id),
            "hinge_qpos": np.array(physics.bind(self._actuated_joints).qposadr),
            "hinge_dof": np.array(physics.bind(self._actuated_joints).dofadr),
            "ball_joints": np.array(physics.bind(self._pseudo_joints).element_id) if self._pseudo_joints else None,
            "ball_dofs": np.array(physics.bind(self._pseudo_joints).dofadr) if self._pseudo_joints else None,
            "ball_qpos": (np.concatenate([np.arange(a, a + 4) for a in physics.bind(self._pseudo_joints).qposadr])
                          if self._pseudo_joints else None),
            "torso_accelerometer": sensor_indices(self._torso_sensors[:1]),
            "torso_gyro": sensor_indices(self._torso_sensors[1:]),
            "feet_accelerometers": sensor_indices(self._feet_sensors[0]),
            "feet_gyros": sensor_indices(self._feet_sensors[1]),
        }

    @property
    def indices(self) -> dict:
        """MuJoCo indices of the compiled model (after ``after_compile``): the ``ids`` of this module's
        readers (`READERS`, `diagnostics`)."""
        return self._ids

    def observe(self, physics, name: str) -> np.ndarray:
        """The observable `name` of `READERS` from ``physics.data``."""
        return READERS[name](physics.data, self._ids)

    def joint_angles(self, physics) -> np.ndarray:
        """The 8 hinge angles, radians, actuator order, shape (8,)."""
        return joint_angles(physics.data, self._ids)

    def joint_velocities(self, physics) -> np.ndarray:
        """The 8 hinge velocities, rad/s, actuator order, shape (8,)."""
        return joint_velocities(physics.data, self._ids)

    def sensor_reading(self, physics, name: str) -> np.ndarray:
        """``torso_accelerometer``, ``torso_gyro`` (3,) or ``feet_accelerometers``, ``feet_gyros`` (12,)."""
        return sensor_reading(physics.data, self._ids, name)

    def contact_forces(self, physics) -> np.ndarray:
        """External contact wrenches ``cfrc_ext`` (torque then force) on every ant body, flattened, shape
        (6 * len(bodies),)."""
        return contact_forces(physics.data, self._ids)

    # --- state -------------------------------------------------------------------------------------------
    def standing_joint_angles(self) -> np.ndarray:
        """Hinge angles of the standing pose (radians, actuator order): hips 0, knees on their lower stop."""
        return np.tile([0.0, STANDING_KNEE], len(LEGS))

    def set_joint_state(self, physics, joint_angles: np.ndarray) -> None:
        """Sets the hinges to `joint_angles` (clipped to their ranges), at rest, ball joints straight."""
        low, high = physics.bind(self._actuated_joints).range.T
        physics.bind(self._actuated_joints).qpos = np.clip(joint_angles, low, high)
        physics.bind(self._actuated_joints).qvel = 0.0
        for joint in self._pseudo_joints:
            physics.bind(joint).qpos = (1.0, 0.0, 0.0, 0.0)
            physics.bind(joint).qvel = 0.0

    def lowest_point(self, physics) -> float:
        """Height of the ant's lowest surface point, metres (feet and torso; after `physics.forward()`)."""
        feet = physics.data.site_xpos[self._ids["feet"], 2] - FOOT_RADIUS
        torso = physics.data.xpos[self._ids["torso"], 2] - TORSO_RADIUS
        return float(min(feet.min(), torso))

    # --- quantities for the task and for logging (never observations unless a task says so) -------------
    def torso_orientation(self, physics) -> np.ndarray:
        """The torso's rotation matrix (torso frame to world), row-major, shape (9,)."""
        return torso_orientation(physics.data, self._ids)

    def torso_position(self, physics) -> np.ndarray:
        """World position of the torso centre, metres, shape (3,)."""
        return torso_position(physics.data, self._ids)

    def feet_positions(self, physics) -> np.ndarray:
        """World positions of the feet (shin ends), metres, shape (4, 3), legs in `LEG_NAMES` order."""
        return feet_positions(physics.data, self._ids)

    def pseudo_joint_quaternions(self, physics) -> np.ndarray:
        """Ball-joint rotations as unit quaternions (w, x, y, z), shape (8, 4); identity at level 0."""
        return pseudo_joint_quaternions(physics.data, self._ids)

    def pseudo_joint_angles(self, physics) -> np.ndarray:
        """Ball-joint bends as rotation angles, radians in [0, pi], shape (8,); zeros at level 0."""
        return quaternion_angle(self.pseudo_joint_quaternions(physics))

    # --- flexibility: the ball springs, per episode ---------------------------------------------------
    def set_spring(self, physics, level: FlexLevel) -> None:
        """Gives every ball joint the spring of a flexible `level` (`ball_spring_constants`) by writing
        ``jnt_stiffness`` and ``dof_damping`` (MuJoCo's ball damping is per dof: the same on all three).

        Raises:
          ValueError: at level 0 (no ball joints) or for a rigid `level`.
        """
        if not self._pseudo_joints or level.rigid:
            raise ValueError("a rigid ant has no ball-joint springs to set; build a flexible level (1..8).")
        stiffness, damping = np.array(ball_spring_constants(level)).T
        physics.model.jnt_stiffness[self._ids["ball_joints"]] = stiffness
        for offset in range(3):
            physics.model.dof_damping[self._ids["ball_dofs"] + offset] = damping

    def flexibility(self, physics) -> dict[str, float | np.ndarray | None]:
        """The compiled model's current ball springs (`flexsuite.flexibility.UNITS`): ``stiffness`` and
        ``damping`` per ball joint (8,) and the ``period`` (s) and ``damping_ratio`` they give on the balls'
        bending inertias (`ball_bending_inertias`; the same for every ball, their mean). None at level 0."""
        if not self._pseudo_joints:
            return {"period": None, "damping_ratio": None, "stiffness": None, "damping": None}
        reading = flexibility.spring_reading(np.array(ball_bending_inertias()),
                                             physics.model.jnt_stiffness[self._ids["ball_joints"]],
                                             physics.model.dof_damping[self._ids["ball_dofs"]])
        return {"period": float(np.mean(reading["period"])), "damping_ratio": float(np.mean(reading["damping_ratio"])),
                "stiffness": reading["stiffness"].copy(), "damping": reading["damping"].copy()}

    def units(self) -> dict[str, str]:
        """The unit of each diagnostic and of each observation key (``<name>/<observable>``)."""
        name = self._mjcf_root.model
        return {**DIAGNOSTIC_UNITS, **{f"{name}/{k}": unit for k, unit in OBSERVABLE_UNITS.items()}}

    def drawables(self, physics) -> tuple[Drawable, ...]:
        """The ant as a recording draws it: every capsule and sphere geom (`flexsuite.drawables.geom_drawables`),
        the torso centre and the feet as points."""
        return (*geom_drawables(physics),
                Drawable("torso", "points", lambda physics: self.torso_position(physics)[None],
                         colours=(TORSO_COLOUR,), radii=(0.03,), sources=("torso_position",)),
                Drawable("feet", "points", self.feet_positions, colours=(FEET_COLOUR,), radii=(0.03,),
                         sources=("feet_positions",)))

    def diagnostics(self, physics) -> dict[str, np.ndarray]:
        """Positions (metres) and ball-joint bends for logging (the module's `diagnostics`)."""
        return diagnostics(physics.data, self._ids)


# --- readers: the ant's quantities from MjData-like fields (`flexsuite.geometry`), shared by the
# composer entity (one simulation's ``physics.data``) and `flexsuite.batched` (a batch's (N, ...) fields),
# with the entity's `FlexAnt.indices`.
def joint_angles(data, ids: dict) -> np.ndarray:
    """The 8 hinge angles, radians, actuator order, shape (..., 8)."""
    return data.qpos[..., ids["hinge_qpos"]]


def joint_velocities(data, ids: dict) -> np.ndarray:
    """The 8 hinge velocities, rad/s, actuator order, shape (..., 8)."""
    return data.qvel[..., ids["hinge_dof"]]


def sensor_reading(data, ids: dict, name: str) -> np.ndarray:
    """``torso_accelerometer``, ``torso_gyro`` (..., 3) or ``feet_accelerometers``, ``feet_gyros`` (..., 12)."""
    return data.sensordata[..., ids[name]]


def contact_forces(data, ids: dict) -> np.ndarray:
    """External contact wrenches ``cfrc_ext`` (torque then force, N m and N) on every ant body, flattened per
    simulation, shape (..., 6 * len(bodies))."""
    forces = data.cfrc_ext[..., ids["bodies"], :]
    return forces.reshape(*forces.shape[:-2], -1)


def torso_orientation(data, ids: dict) -> np.ndarray:
    """The torso's rotation matrix (torso frame to world), row-major, shape (..., 9)."""
    return np.array(data.xmat[..., ids["torso"], :])


def torso_position(data, ids: dict) -> np.ndarray:
    """World position of the torso centre, metres, shape (..., 3)."""
    return np.array(data.xpos[..., ids["torso"], :])


def feet_positions(data, ids: dict) -> np.ndarray:
    """World positions of the feet (shin ends), metres, shape (..., 4, 3), legs in `LEG_NAMES` order."""
    return data.site_xpos[..., ids["feet"], :]


def pseudo_joint_quaternions(data, ids: dict) -> np.ndarray:
    """Ball-joint rotations as unit quaternions (w, x, y, z), shape (..., 8, 4); identity at level 0."""
    lead = np.shape(data.qpos)[:-1]
    if ids["ball_qpos"] is None:
        return np.broadcast_to([1.0, 0.0, 0.0, 0.0], (*lead, NUM_PSEUDO_JOINTS, 4)).copy()
    return data.qpos[..., ids["ball_qpos"]].reshape(*lead, NUM_PSEUDO_JOINTS, 4)


def feet_orientations(data, ids: dict) -> np.ndarray:
    """The foot IMU sites' rotations (site frame to world) as unit quaternions (w, x, y, z), legs in
    `LEG_NAMES` order, flattened per simulation, shape (..., 16)."""
    quaternions = data.xquat[..., ids["feet_bodies"], :]
    return quaternions.reshape(*quaternions.shape[:-2], -1)


READERS = {  # observable name -> reader(data, ids), shape (..., k)
    "joint_angles": joint_angles,
    "feet_orientations": feet_orientations,
    "joint_velocities": joint_velocities,
    **{name: functools.partial(sensor_reading, name=name)
       for name in ("torso_accelerometer", "torso_gyro", "feet_accelerometers", "feet_gyros")},
}


def diagnostics(data, ids: dict) -> dict[str, np.ndarray]:
    """Torso and feet positions (metres) and the ball joints' quaternions and bends (radians)."""
    quaternions = pseudo_joint_quaternions(data, ids)
    return {
        "torso_position": torso_position(data, ids),
        "feet_positions": feet_positions(data, ids),
        "pseudo_joint_angles": quaternion_angle(quaternions),
        "pseudo_joint_quaternions": quaternions,
    }


def quaternion_angle(quaternions: np.ndarray) -> np.ndarray:
    """Rotation angle (radians, in [0, pi]) of unit quaternions (w, x, y, z) over the last axis."""
    q = np.asarray(quaternions, dtype=float)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1), np.abs(q[..., 0]))


@functools.lru_cache(maxsize=1)
def ball_bending_inertias() -> tuple[float, ...]:
    """Bending inertia (kg m^2) of each of the 8 ball joints in the standing pose, `pseudo_joints` order.

    ``mean(a^T M_bb a)`` over the two unit axes a perpendicular to the segment (in the ball's frame), where
    ``M_bb`` is the ball's 3x3 block of the joint-space inertia: the inertia of everything distal of the ball
    about it, the rest of the ant held still. It depends on the geometry only, not on the level, so it is
    computed once.
    """
    unit = ((1.0, 0.0),) * NUM_PSEUDO_JOINTS  # any springs: M does not depend on them
    ant = FlexAnt(LEVELS[1], ball_springs=unit)
    physics = mjcf.Physics.from_mjcf_model(ant.mjcf_model)
    ant.set_joint_state(physics, ant.standing_joint_angles())
    physics.forward()
    model, data = physics.model.ptr, physics.data.ptr
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    inertias = []
    for joint, (_, sx, sy) in zip(ant.pseudo_joints, [leg for leg in LEGS for _ in SEGMENTS], strict=True):
        dof = int(physics.bind(joint).dofadr)
        block = full[dof:dof + 3, dof:dof + 3]
        u = horizontal_unit(sx, sy)  # the segment's axis in the ball's frame
        a1 = np.cross((0.0, 0.0, 1.0), u)
        a2 = np.cross(u, a1)
        inertias.append(np.mean([a @ block @ a for a in (a1, a2)]))
    return tuple(float(i) for i in inertias)


def ball_period(level: FlexLevel) -> float:
    """The natural period (seconds) of the ant's ball springs at a flexible level: the shared table's
    geometric ladder from `STIFFEST_PERIOD` with its ratio compressed so that level 8 lands on
    `ANT_FLOPPIEST_PERIOD`, ``T_ant = T_1 (T / T_1) ** e`` with ``e = log(T_ant,8 / T_1) / log(T_8 / T_1)``.
    Level 1 keeps the table's period and every level is floppier than the one before. A point between two
    levels (`flexsuite.flexibility.interpolate`, log-period linear) maps to the same point between theirs
    (the map is linear in log T). An explicit spring (``level.level`` None: ``flex=dict(period=...)``) keeps
    its own period."""
    if level.rigid:
        raise ValueError("level 0 is rigid: it has no ball joints.")
    if level.level is None:
        return level.period
    exponent = math.log(ANT_FLOPPIEST_PERIOD / STIFFEST_PERIOD) / math.log(FLOPPIEST_PERIOD / STIFFEST_PERIOD)
    return STIFFEST_PERIOD * (level.period / STIFFEST_PERIOD) ** exponent


def ball_spring_constants(level: FlexLevel) -> tuple[tuple[float, float], ...]:
    """``(stiffness N m/rad, damping N m s/rad)`` per ball joint at a flexible level, from the ant's natural
    period T (`ball_period`) and the level's damping ratio zeta: ``k = I w^2``, ``b = 2 zeta I w`` with
    ``w = 2 pi / T``."""
    ant_level = dataclasses.replace(level, period=ball_period(level))
    return tuple(flexibility.spring_constants(inertia, ant_level) for inertia in ball_bending_inertias())
