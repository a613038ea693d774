"""The sensor sets of the paper: the single source of truth for which sensor groups each set enables.

Every robot entity declares two groups of observables: ``"angles"`` (joint-angle encoders: angles and
angular velocities of the actuated joints) and ``"imu"`` (accelerometers and gyros at the tip/feet and
torso). A sensor set enables one or both groups. Task-specific observations (tip-to-goal vector and the like)
are always on and belong to no group. The hidden pseudo-joints are in no group, ever.
"""

from __future__ import annotations

from collections.abc import Mapping

ANGLES = "angles"
IMU = "imu"
BOTH = "both"
DEFAULT_SENSORS = ANGLES

SENSOR_GROUPS: Mapping[str, tuple[str, ...]] = {
    ANGLES: (ANGLES,),
    IMU: (IMU,),
    BOTH: (ANGLES, IMU),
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
