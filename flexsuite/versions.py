"""Versions of the task definitions: the physical parameters of the arm and the thrower, as data.

``TASKS_VERSION`` is the version `flexsuite.suite.load` builds by default; ``task_kwargs=dict(version=1)``
builds an earlier one. A version changes what a policy's actions do (the motor, the rotor, the spring
ladder, the stop, where the puck lies), so results measured on two versions never compare: every training
run records its version (`agents.config.Config.tasks_version`), and an experiment's definition hash changes
with it.

* **Version 1**: the first design. Its rotor (5e-3 kg m^2, 5 times the link's inertia) made the base barely
  move in the bending mode, so base torques hardly excited it and a controller tuned once on the rigid arm
  scored the same at every level (docs/tasks.md, "Version 1").
* **Version 2** (default): parameters chosen by measuring what they are for (`flexsuite.design_measures`,
  docs/tasks.md): a light rotor (half the link's inertia, as the rotary flexible link used in control
  teaching), a lightly damped spring (damping ratio 0.02) and a period ladder whose levels each cost the
  rigid-tuned controller a comparable share of its return on ``stay``; a wider soft stop; the thrower's puck
  at an angle drawn per episode anywhere on the far side (the half turn +- 2 rad), on a rougher table
  (friction 0.45), so a strike must be aimed, and success relative to each level's best scripted throw.

The ant (`flex_ant`) is the same in every version (its own ladder, `flexsuite.entities.ant.ball_period`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import numbers
from collections.abc import Iterator

import numpy as np

TASKS_VERSION = 2
VERSIONS = (1, 2)
# A run directory, config or summary written before versions existed holds version 1 tasks.
UNVERSIONED = 1


@dataclasses.dataclass(frozen=True)
class ArmDesign:
    """The flexible arm's parameters (`flexsuite.entities.arm.FlexArm`).

    Attributes:
      motor_gear: N m of base torque at ctrl = 1.
      base_armature: kg m^2 of motor rotor inertia on the base hinge (reflected through the gearbox).
      periods: natural periods (s) of the pseudo-joint's spring at levels 1..8, in MuJoCo's ``springdamper``
        convention (the free-base mode: every other joint free).
      damping_ratio: the spring's damping ratio at every level.
      stop: radians; the pseudo-joint's soft joint limit (the link cannot bend further).
      stop_timeconst: seconds; the stop's ``solreflimit`` time constant (critically damped).
      stop_margin: radians; the stop's constraint engages this far inside `stop` (MuJoCo's joint ``margin``),
        so that the soft constraint's give ends at `stop`: with no margin, resonant bang-bang (the worst
        open-loop input) pushed the link 0.05-0.06 rad past a 1.7 rad stop; with 0.1 rad its worst peak is
        1.651-1.659 rad at levels 1-8 (`flexsuite.measure.dynamics.worst_bang_bang`, docs/tasks.md).
    """

    motor_gear: float
    base_armature: float
    periods: tuple[float, ...]
    damping_ratio: float
    stop: float
    stop_timeconst: float
    stop_margin: float = 0.0


@dataclasses.dataclass(frozen=True)
class ThrowerDesign:
    """Where the thrower's puck lies and what counts as a success (`flexsuite.tasks.thrower`).

    Attributes:
      puck_distance: metres from the base to the puck's centre.
      puck_angle: radians about the base (counter-clockwise from the arm's reference, +x) of the puck's
        centre: the middle of its range.
      puck_angle_spread: radians; every episode draws the puck's angle uniformly within +- this of
        `puck_angle` (0: a fixed puck).
      puck_friction: the puck's sliding friction coefficient (it takes priority over the floor's).
      success_displacements: metres the puck must travel for a success, at levels 0..8 (a level between two
        interpolates linearly; an explicit spring takes the ladder's value at its period).
      puck_upright: whether the puck is held upright (`flexsuite.entities.puck.Puck.attach_upright`: it slides
        and spins but cannot tip) rather than free. False in versions 1 and 2, whose free puck, struck hard at
        levels 5-8, can tip onto its rim and roll on for metres (docs/tasks.md).
    """

    puck_distance: float
    puck_angle: float
    puck_angle_spread: float
    puck_friction: float
    success_displacements: tuple[float, ...]
    puck_upright: bool = False


@dataclasses.dataclass(frozen=True)
class TaskDesign:
    version: int
    arm: ArmDesign
    thrower: ThrowerDesign


def _geometric(first: float, last: float, count: int = 8) -> tuple[float, ...]:
    return tuple(float(p) for p in np.geomspace(first, last, count))


DESIGNS: dict[int, TaskDesign] = {
    1: TaskDesign(
        version=1,
        arm=ArmDesign(motor_gear=0.04, base_armature=5e-3, periods=_geometric(0.05, 0.5), damping_ratio=0.1,
                      stop=1.0, stop_timeconst=0.02),
        thrower=ThrowerDesign(puck_distance=0.15, puck_angle=math.pi / 2, puck_angle_spread=0.0, puck_friction=0.1,
                              success_displacements=(0.1,) * 9),
    ),
    2: TaskDesign(
        version=2,
        # The periods: the rigid-tuned PD keeps 96, 92, 87, 83, 79, 75, 70 and 66% of its level-0 margin over
        # random on `stay` (docs/tasks.md, `flexsuite.measure.control_effects.equal_share_periods`).
        arm=ArmDesign(motor_gear=0.02, base_armature=5e-4, periods=(0.5, 0.59, 0.66, 0.73, 0.79, 0.84, 0.875, 0.92),
                      damping_ratio=0.02, stop=1.7, stop_timeconst=0.01, stop_margin=0.1),
        # The puck: anywhere on the far side, more than 1.14 rad from the arm's reference (the half turn +- 2
        # rad), so that only a throw that reads where it lies gets the whole run-up (docs/tasks.md). Success: 80%
        # of the mean distance of the level's best scripted throw, the aimed throw of `flexsuite.measure.baselines`
        # (100 episodes of seed 0: 0.677, 0.476, 0.496, 0.417, 0.475, 0.467, 0.448, 0.444, 0.439 m).
        thrower=ThrowerDesign(puck_distance=0.15, puck_angle=math.pi, puck_angle_spread=2.0, puck_friction=0.45,
                              success_displacements=(0.542, 0.381, 0.397, 0.334, 0.380, 0.374, 0.358, 0.355, 0.351)),
    ),
}


def check_version(version: object) -> int:
    """`version` as an int of `DESIGNS` (`VERSIONS`, and a candidate while `registered`); ValueError naming
    them otherwise."""
    if isinstance(version, bool) or not isinstance(version, numbers.Integral) or int(version) not in DESIGNS:
        raise ValueError(f"unknown tasks version {version!r}; valid versions are {sorted(DESIGNS)} "
                         f"(default {TASKS_VERSION}).")
    return int(version)


@contextlib.contextmanager
def registered(candidate: TaskDesign) -> Iterator[int]:
    """Makes a candidate design loadable as ``version=candidate.version`` for the duration of a ``with``
    block (measuring parameters before they become a version: `flexsuite.measure.control_effects`); yields the
    version number.

    Raises:
      ValueError: if that version number is taken.
    """
    if candidate.version in DESIGNS:
        raise ValueError(f"version {candidate.version} is taken; a candidate takes a free number (not "
                         f"{sorted(DESIGNS)}).")
    DESIGNS[candidate.version] = candidate
    try:
        yield candidate.version
    finally:
        del DESIGNS[candidate.version]


def design(version: object = TASKS_VERSION) -> TaskDesign:
    """The `TaskDesign` of a version (ValueError naming the valid ones)."""
    return DESIGNS[check_version(version)]
