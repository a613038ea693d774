"""`FlexAntObservables`: what the ant's sensors observe, in the sensor groups of `flexsuite.sensors`, and the
units of the ant's diagnostics and observables."""

from __future__ import annotations

from typing import ClassVar

from dm_control import composer
from dm_control.composer.observation import observable

# Units of the ant's diagnostics (`FlexAnt.diagnostics`) and observables (`FlexAntObservables`, by name).
DIAGNOSTIC_UNITS = {"torso_position": "m", "feet_positions": "m", "pseudo_joint_angles": "rad",
                    "pseudo_joint_quaternions": "unit quaternion (w, x, y, z)"}
OBSERVABLE_UNITS = {"joint_angles": "rad", "joint_velocities": "rad/s", "torso_accelerometer": "m/s^2",
                    "torso_gyro": "rad/s", "feet_accelerometers": "m/s^2", "feet_gyros": "rad/s",
                    "feet_orientations": "unit quaternion (w, x, y, z) per foot"}


class FlexAntObservables(composer.Observables):
    """Observables of the ant, in the sensor groups of `flexsuite.sensors`.

    ``angles``: ``joint_angles`` (the 8 actuated hinges, radians, in actuator order; shape (8,)) and
    ``joint_velocities`` (rad/s; shape (8,)). ``imu``: ``torso_accelerometer`` and ``torso_gyro`` (torso-site
    frame; m/s^2 and rad/s; shape (3,) each) and ``feet_accelerometers`` and ``feet_gyros`` (one site per foot
    at the end of each shin, in the foot-site frame, legs in `LEG_NAMES` order; shape (12,) each).
    ``orientation``: ``feet_orientations`` (each foot IMU site's rotation, site frame to world, a unit
    quaternion (w, x, y, z), legs in `LEG_NAMES` order; shape (16,)). The torso IMU's orientation needs no
    entry here: the walk task observes the torso's rotation matrix in every sensor set
    (`flexsuite.tasks.ant`).
    """

    GROUPS: ClassVar[dict[str, tuple[str, ...]]] = {
        "angles": ("joint_angles", "joint_velocities"),
        "imu": ("torso_accelerometer", "torso_gyro", "feet_accelerometers", "feet_gyros"),
        "orientation": ("feet_orientations",),
    }

    def _reader(self, name: str) -> observable.Generic:
        """The entity's reader of `name` (`flexsuite.entities.ant.READERS`), shared with `flexsuite.batched`."""
        return observable.Generic(lambda physics: self._entity.observe(physics, name))

    @composer.observable
    def joint_angles(self):
        return self._reader("joint_angles")

    @composer.observable
    def joint_velocities(self):
        return self._reader("joint_velocities")

    @composer.observable
    def torso_accelerometer(self):
        return self._reader("torso_accelerometer")

    @composer.observable
    def torso_gyro(self):
        return self._reader("torso_gyro")

    @composer.observable
    def feet_accelerometers(self):
        return self._reader("feet_accelerometers")

    @composer.observable
    def feet_gyros(self):
        return self._reader("feet_gyros")

    @composer.observable
    def feet_orientations(self):
        return self._reader("feet_orientations")
