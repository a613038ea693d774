"""The sensor sets of the paper: the single source of truth for which sensor groups each set enables.

Every robot entity declares three groups of observables: ``"angles"`` (joint-angle encoders: angles and
angular velocities of the actuated joints), ``"imu"`` (accelerometers and gyros at the tip/feet and
torso) and ``"orientation"`` (the IMU site's orientation as a unit quaternion, what a 9-axis IMU's attitude
filter (an AHRS) reports: the arm's tip, the ant's torso). A sensor set enables one or more groups:
``"angles"``, ``"imu"`` and ``"both"`` (angles + imu) are the paper's; ``"imu_orientation"`` (imu +
orientation) is ours (docs/tasks.md says why). Task-specific observations (tip-to-goal vector and the like)
are always on and belong to no group. The hidden pseudo-joints are in no group, ever.

The arm's task inputs come in two variants (`TASK_INPUTS`, the ``task_inputs`` task keyword):
``"tip"`` (the paper's, copied from Gym's Reacher: the vector from the tip to the goal or puck) and
``"goal"`` (the goal or puck position in the base frame). The tip moves with the bend, so ``"tip"`` lets a
policy read the hidden bend off its inputs (docs/tasks.md measures how well); ``"goal"`` depends on the base
angle and the goal only.

Some channels are constant by construction (the planar arm's vertical acceleration, its gyro about the
horizontal axes): each entity's observables class declares them in ``CONSTANT_CHANNELS`` and
`constant_channels` lists them per observation key, so analyses can drop them.
"""

from __future__ import annotations

from collections.abc import Mapping

ANGLES = "angles"
IMU = "imu"
BOTH = "both"
ORIENTATION = "orientation"  # a group only: no sensor set is orientation alone
IMU_ORIENTATION = "imu_orientation"
DEFAULT_SENSORS = ANGLES

SENSOR_GROUPS: Mapping[str, tuple[str, ...]] = {
    ANGLES: (ANGLES,),
    IMU: (IMU,),
    BOTH: (ANGLES, IMU),
    IMU_ORIENTATION: (IMU, ORIENTATION),
}
SENSOR_SETS: tuple[str, ...] = tuple(SENSOR_GROUPS)


def groups_for(sensors: object) -> tuple[str, ...]:
    """Returns the sensor groups a sensor set enables.

    Raises:
      ValueError: for an unknown sensor set, naming the valid ones.
    """
    if not isinstance(sensors, str) or sensors not in SENSOR_GROUPS:
        raise ValueError(f"unknown sensor set {sensors!r}; valid sensor sets are {list(SENSOR_SETS)}.")
    return SENSOR_GROUPS[sensors]


TIP = "tip"
GOAL = "goal"
TASK_INPUTS: tuple[str, ...] = (TIP, GOAL)
DEFAULT_TASK_INPUTS = TIP


def check_task_inputs(task_inputs: object) -> str:
    """Returns `task_inputs` if it is one of `TASK_INPUTS`.

    Raises:
      ValueError: otherwise, naming the valid choices.
    """
    if not isinstance(task_inputs, str) or task_inputs not in TASK_INPUTS:
        raise ValueError(f"unknown task_inputs {task_inputs!r}; valid task_inputs are {list(TASK_INPUTS)}.")
    return task_inputs


def constant_channels(env) -> dict[str, tuple[int, ...]]:
    """The observation channels of `env` that are constant by construction: observation key -> indices into
    its flattened value, for every enabled observable whose entity declares ``CONSTANT_CHANNELS``."""
    spec = env.observation_spec()
    found: dict[str, tuple[int, ...]] = {}
    for entity in env.task.root_entity.iter_entities():
        declared = getattr(type(entity.observables), "CONSTANT_CHANNELS", {})
        for name, indices in declared.items():
            key = f"{entity.mjcf_model.model}/{name}"
            if key in spec:
                found[key] = tuple(indices)
    return found
