"""The `flex_ant` domain: the flexible ant walks along +x (`walk`).

Reward per step (`rewards.ant_reward`): the torso's forward velocity along +x (its x displacement over the
control step divided by the control timestep, as Gymnasium computes it), minus ``0.02 * sum(action^2)``
(Gymnasium's ``0.5`` per squared ctrl at its gear of 150 N m, scaled by ``(30 / 150)^2`` to charge the same per
squared N m of torque at our gear, `rewards.ant_control_weight`), minus ``5e-4 * sum(clip(cfrc_ext, -1, 1)^2)``
over the ant's bodies, plus 1 while healthy: torso height within (0.28, 1.0) m and the torso's z axis within
60 degrees of world up (`rewards.ant_healthy`). Lying on the torso (0.25 m) or flipped is unhealthy.

Termination (task kwarg ``terminate_when_unhealthy``, default True as Gymnasium's Ant): the episode ends at
the first unhealthy step with discount 0 (dm_env's terminal convention); otherwise (and with False) it lasts
exactly 200 control steps and ends with discount 1 (a time limit).

Control timestep: 0.05 s (25 physics substeps of 0.002 s), Gymnasium's Ant ``dt`` (frame_skip 5 x 0.01 s),
so an action persists as long as in the environment the paper modified and the per-step reward has the same
scale; 200 steps are 10 s of walking. Faster control (0.02 s) would cost the same physics per second of
simulated time but 2.5 times the agent calls, and the ant's motors (armature 1 kg m^2) barely change a joint's
velocity within 0.02 s.

Start: the torso upright at rest, hips at 0 and knees 0.1 rad above their lower stop plus independent uniform
noise of +-0.1 rad on each of the 8 hinge angles (Gymnasium's reset noise scale), ball joints straight, every
velocity zero, the torso lowered until the lowest foot touches the floor.

Task observations (always on, in every sensor set): ``torso_height`` (m, shape (1,)), ``torso_velocity``
(world-frame linear velocity of the torso, m/s, shape (3,): odometry) and ``torso_orientation`` (the torso's
rotation matrix, row-major, shape (9,)): the reward is about world +x, so the policy must know its heading,
and the rotation matrix is continuous where a quaternion's sign is not. The ball joints are in no sensor set.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from dm_control import composer, mjcf
from dm_control.utils import containers

from flexsuite import geometry
from flexsuite.drawables import Camera, Drawable
from flexsuite.entities import FlexAnt, FlexArena, ant
from flexsuite.environment import make_environment
from flexsuite.flexibility import EpisodeDraws
from flexsuite.levels import FlexLevel
from flexsuite.tasks import rewards
from flexsuite.tasks.base import FlexTask
from flexsuite.tasks.declaration import TaskDeclaration
from flexsuite.versions import TASKS_VERSION

SUITE = containers.TaggedTasks()
MI_TASK = "walk"  # the task the information analysis samples
CAMERA_OFFSET = np.array([-1.2, -2.0, 1.4])  # metres from the torso: a recording's view follows the torso

CONTROL_TIMESTEP = 0.05  # seconds: 25 substeps of 0.002 s (Gymnasium's Ant dt)
START_NOISE = 0.1  # radians: uniform noise on each hinge angle at the start (Gymnasium's reset noise scale)
FLOOR_SIZE = 10.0  # metres, half-width of the drawn floor (the plane collides everywhere)
TERMINATE_CHOICES = (True, False)  # valid values of `terminate_when_unhealthy`


# --- readers (`flexsuite.geometry`): one simulation's ``physics.data`` or a batch's (N, ...) fields,
# with the ant's `FlexAnt.indices` and the task's ``root_dofs`` (the free joint's linear velocity dofs).
def torso_velocity(data, root_dofs: np.ndarray) -> np.ndarray:
    """World-frame linear velocity of the torso centre, m/s, shape (..., 3)."""
    return data.qvel[..., root_dofs]


def torso_up(orientation: np.ndarray) -> np.ndarray:
    """World-z component of the torso's z axis from its row-major rotation matrix (..., 9): 1 upright."""
    return np.asarray(orientation)[..., 8]


def healthy(data, ids: dict) -> np.ndarray:
    """`rewards.ant_healthy` of the torso's height and up component, shape (...)."""
    return rewards.ant_healthy(ant.torso_position(data, ids)[..., 2], torso_up(ant.torso_orientation(data, ids)))


def fell(is_healthy: np.ndarray, terminate_when_unhealthy: bool) -> np.ndarray:
    """Whether an unhealthy state ends the episode (a terminal state: discount 0)."""
    return np.logical_and(terminate_when_unhealthy, np.logical_not(is_healthy))


def walk_reward(data, ids: dict, root_dofs: np.ndarray, x_before_step: np.ndarray, control_timestep: float,
                action: np.ndarray) -> np.ndarray:
    """`rewards.ant_reward` of the state after a control step of `control_timestep` seconds that started
    with the torso at x = `x_before_step` metres, under `action` (clipped to the spec), shape (...)."""
    position = ant.torso_position(data, ids)
    forward_velocity = geometry.rate(position[..., 0], x_before_step, control_timestep)
    return rewards.ant_reward(forward_velocity, action, ant.contact_forces(data, ids), position[..., 2],
                              torso_up(ant.torso_orientation(data, ids)))


def walk_diagnostics(data, ids: dict, x_before_step: np.ndarray, start_x: np.ndarray,
                     control_timestep: float) -> dict[str, np.ndarray]:
    """`FlexAnt`'s diagnostics and the walk's: forward progress since the start (m), forward velocity over
    the last control step (m/s), healthy (bool); shapes (...)."""
    x = ant.torso_position(data, ids)[..., 0]
    return {
        **ant.diagnostics(data, ids),
        "forward_progress": geometry.rate(x, start_x, 1.0),
        "forward_velocity": geometry.rate(x, x_before_step, control_timestep),
        "healthy": np.asarray(healthy(data, ids)),
    }


# --- the task's declaration (`flexsuite.tasks.declaration`): ids ``root_dofs``; episode values ``start_x``
# (the torso's x at the start, metres, (...)) and ``x_before_step`` (its x before the control step, metres, (...))
OBSERVATIONS = {  # the task's own observation keys -> reader(data, ids, episode), shape (..., k)
    "torso_height": lambda data, ids, episode: ant.torso_position(data, ids)[..., 2:],
    "torso_velocity": lambda data, ids, episode: torso_velocity(data, ids["root_dofs"]),
    "torso_orientation": lambda data, ids, episode: ant.torso_orientation(data, ids),
}


def declaration(control_timestep: float, terminate_when_unhealthy: bool) -> TaskDeclaration:
    """`walk` with control steps of `control_timestep` seconds; an unhealthy state is terminal if
    `terminate_when_unhealthy`; no notion of success."""
    return TaskDeclaration(
        robot_readers=ant.READERS,
        observations=OBSERVATIONS,
        reward=lambda data, ids, episode, action, last_step: walk_reward(
            data, ids, ids["root_dofs"], episode["x_before_step"], control_timestep, action),
        diagnostics=lambda data, ids, episode: walk_diagnostics(data, ids, episode["x_before_step"],
                                                                episode["start_x"], control_timestep),
        end_effector=lambda data, ids, episode: ant.feet_positions(data, ids),
        terminal=(lambda data, ids, episode: fell(healthy(data, ids), True)) if terminate_when_unhealthy else None,
        before_step=lambda data, ids, episode: {"x_before_step": ant.torso_position(data, ids)[..., 0]})


def check_terminate_when_unhealthy(value: object) -> bool:
    """Returns `value` if it is True or False (Python or NumPy booleans); else raises ValueError."""
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"terminate_when_unhealthy must be one of {list(TERMINATE_CHOICES)}, got {value!r}.")
    return bool(value)


class Walk(FlexTask):
    """Walk along +x for 200 steps (0.05 s each), ending early when unhealthy if `terminate_when_unhealthy`."""

    UNITS: ClassVar[dict[str, str]] = {  # the task's own diagnostics and observations
        "forward_progress": "m", "forward_velocity": "m/s", "healthy": "bool", "torso_height": "m",
             "torso_velocity": "m/s", "torso_orientation": "rotation matrix, row-major"}
    END_EFFECTOR = "feet"
    OUTCOMES = ("forward_progress",)  # the episode's result, metres

    def __init__(self, level: FlexLevel, sensors: str, terminate_when_unhealthy: bool = True,
                 draws: EpisodeDraws | None = None, version: int = TASKS_VERSION) -> None:
        self._terminate_when_unhealthy = check_terminate_when_unhealthy(terminate_when_unhealthy)
        self._arena = FlexArena(floor_size=FLOOR_SIZE)
        self._robot = FlexAnt(level)
        self._arena.add_free_entity(self._robot)
        self._root_joint = mjcf.get_frame_freejoint(self._robot.mjcf_model)
        super().__init__(sensors, declaration(CONTROL_TIMESTEP, self._terminate_when_unhealthy),
                         episode=dict(start_x=0.0, x_before_step=0.0), control_timestep=CONTROL_TIMESTEP,
                         draws=draws, version=version)

    def task_indices(self) -> dict:
        """The free joint's linear-velocity dofs (``root_dofs``)."""
        return {"root_dofs": self._root_dofs}

    @property
    def ant(self) -> FlexAnt:
        return self._robot

    # --- quantities the task talks about --------------------------------------------------------------
    def torso_position(self, physics) -> np.ndarray:
        """World position of the torso centre, metres, shape (3,)."""
        return self._robot.torso_position(physics)

    def torso_height(self, physics) -> float:
        return float(self.torso_position(physics)[2])

    def torso_up(self, physics) -> float:
        """World-z component of the torso's z axis: 1 upright, -1 upside down."""
        return float(torso_up(self.torso_orientation(physics)))

    def healthy(self, physics) -> bool:
        """`rewards.ant_healthy` of the torso's height and up component."""
        return bool(healthy(physics.data, self._robot.indices))

    @property
    def terminate_when_unhealthy(self) -> bool:
        return self._terminate_when_unhealthy

    def torso_velocity(self, physics) -> np.ndarray:
        """World-frame linear velocity of the torso centre, m/s, shape (3,)."""
        return torso_velocity(physics.data, self._root_dofs)

    @property
    def root_dofs(self) -> np.ndarray:
        """The free joint's linear-velocity dofs (after ``after_compile``), for `torso_velocity`."""
        return self._root_dofs

    @property
    def start_x(self) -> float:
        """The torso's x at the episode's start, metres."""
        return float(self._episode["start_x"])

    def torso_orientation(self, physics) -> np.ndarray:
        """The torso's rotation matrix (torso frame to world), row-major, shape (9,)."""
        return self._robot.torso_orientation(physics)

    def contact_forces(self, physics) -> np.ndarray:
        """External contact wrenches (``cfrc_ext``: torque then force, N m and N) on the ant's bodies,
        flattened, shape (6 * number of bodies,). MuJoCo fills ``cfrc_ext`` in the sensor stage of
        ``mj_forward`` because the ant carries accelerometers."""
        return self._robot.contact_forces(physics)

    def forward_velocity(self, physics) -> float:
        """The torso's x displacement over the last control step divided by the control timestep, m/s."""
        return float(self.diagnostics(physics)["forward_velocity"])

    def forward_progress(self, physics) -> float:
        """Metres along +x the torso has moved since the episode started."""
        return float(self.diagnostics(physics)["forward_progress"])

    # --- episode -------------------------------------------------------------------------------------
    def after_compile(self, physics, random_state) -> None:
        super().after_compile(physics, random_state)
        start = int(physics.bind(self._root_joint).dofadr)
        self._root_dofs = np.arange(start, start + 3)  # the free joint's linear (world-frame) velocity

    def initialize_episode(self, physics, random_state) -> None:
        super().initialize_episode(physics, random_state)
        ant = self._robot
        noise = random_state.uniform(-START_NOISE, START_NOISE, size=len(ant.actuated_joints))
        ant.set_joint_state(physics, ant.standing_joint_angles() + noise)
        identity = np.array([1.0, 0.0, 0.0, 0.0])
        ant.set_pose(physics, position=np.zeros(3), quaternion=identity)
        ant.set_velocity(physics, velocity=np.zeros(3), angular_velocity=np.zeros(3))
        physics.forward()
        ant.set_pose(physics, position=np.array([0.0, 0.0, -ant.lowest_point(physics)]), quaternion=identity)
        physics.forward()
        start_x = self.torso_position(physics)[0]
        self._set_episode(start_x=start_x, x_before_step=start_x)

    def scene(self, physics) -> tuple[Drawable, ...]:
        """The ant's geoms, torso centre and feet (`FlexAnt.drawables`)."""
        return self._robot.drawables(physics)

    def camera(self, physics) -> Camera:
        torso = self.torso_position(physics)
        return Camera(position=torso + CAMERA_OFFSET, look_target=torso, tracking="torso")


@SUITE.add("benchmarking")
def walk(level: FlexLevel, sensors: str, random=None, environment_kwargs=None,
         terminate_when_unhealthy: bool = True, draws: EpisodeDraws | None = None,
         version: int = TASKS_VERSION) -> composer.Environment:
    """Walk along +x: forward velocity minus energy and contact costs plus a healthy bonus; 200 steps, or
    until the ant is unhealthy (lying on its torso, flipped) if `terminate_when_unhealthy` (default). The ant
    is the same in every tasks version (its own ladder)."""
    return make_environment(Walk(level, sensors, terminate_when_unhealthy, draws, version=version), random,
                            environment_kwargs)
