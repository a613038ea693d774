"""Measured dynamics of the flexible arm: what the level table promises, checked on the compiled model.

Pure-ish functions: each takes a flexibility level (an int 0..8, or any ``flex`` of `flexsuite.flexibility`:
a float level, ``dict(period=..., damping_ratio=...)``) and a tasks ``version`` (`flexsuite.versions`, default
the current), builds the arm of `flex_reacher/stay` (no puck, no goal contact; the release functions also take
its other task_kwargs, such as a tip ``payload``), runs MuJoCo on it with the suite's physics and control
timesteps and returns numbers. `flexsuite.measure.report` prints them in
docs/tasks.md and the tests assert them.

* `free_release`: the base free and the motor off, the pseudo-joint bent and let go. The bending mode of
  a free base is the one the table's springdamper is built on (MuJoCo takes the joint's effective inertia
  from ``dof_invweight0``, i.e. with every other joint free).
* `held_release`: the same with the base hinge locked, as a high-gain position controller holds it; the
  distal half then swings about the pseudo-joint on its own, a larger inertia, so the period is longer
  (version 1's heavy rotor kept the two within 7%; version 2's light one lets the base swing: 1.4 times).
* `pulse_response`: the peak bend under a 0.1 s full-torque pulse.
* `bang_bang_response`: the peak bend and the time spent near the stop under full-torque bang-bang,
  switching sign every ``half_period`` control steps; `worst_bang_bang` searches the switching period.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from flexsuite.flexibility import resolve
from flexsuite.levels import ladder
from flexsuite.tasks.base import CONTROL_TIMESTEP, EPISODE_STEPS
from flexsuite.versions import TASKS_VERSION

RELEASE_BEND = 0.1  # radians: the pseudo-joint's initial bend in the release tests
PULSE_STEPS = 5  # control steps of full torque (0.1 s at 0.02 s per step)
SETTLE_STEPS = 50  # control steps observed after the pulse starts
NEAR_STOP_FRACTION = 0.9  # "near the stop": |bend| above this fraction of the stop angle
HELD_ARMATURE = 1e6  # kg m^2 added to the base hinge to hold it (the arm's own is ~1e-3)
BANG_BANG_STEP = 0.5  # control steps: resolution of the switching-period search (5.5 means 5, 6, 5, 6, ...)


@dataclasses.dataclass(frozen=True)
class Release:
    """A free vibration of the pseudo-joint after release from a bend.

    Attributes: period (s, mean spacing of successive same-sign peaks), damping_ratio (from the mean
    logarithmic decrement delta of successive peaks: zeta = delta / sqrt(4 pi^2 + delta^2)), peaks (the
    number of peaks used).
    """

    period: float
    damping_ratio: float
    peaks: int


@dataclasses.dataclass(frozen=True)
class BangBang:
    """Full-torque bang-bang over one episode (`EPISODE_STEPS` control steps).

    Attributes: half_period (control steps between sign flips, mean), peak_bend (radians, max |bend| over every
    physics step), near_stop (fraction of physics steps with |bend| above `NEAR_STOP_FRACTION` of the stop),
    past_stop (fraction of physics steps with |bend| beyond the stop angle).
    """

    half_period: float
    peak_bend: float
    near_stop: float
    past_stop: float


class _Arm:
    """The compiled arm of `flex_reacher/stay` at one level, stepped through raw MuJoCo."""

    def __init__(self, level: object, version: int = TASKS_VERSION, **task_kwargs) -> None:
        from flexsuite import suite  # import here: suite imports the tasks, which import this module's users

        env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=level, random=0, version=version,
                                                                    **task_kwargs))
        env.reset()
        physics = env.physics
        self.model = physics.model.ptr
        self.data = physics.data.ptr
        self._physics = physics
        self.substeps = round(CONTROL_TIMESTEP / self.model.opt.timestep)
        arm = env.task.arm
        self.base_qpos = physics.bind(arm.base_joint).qposadr.item()
        self.base_dof = physics.bind(arm.base_joint).dofadr.item()
        joint = arm.pseudo_joint
        self.pseudo_qpos = None if joint is None else physics.bind(joint).qposadr.item()
        self.pseudo_dof = None if joint is None else physics.bind(joint).dofadr.item()
        self.stop = None if joint is None else float(physics.bind(joint).range[1])
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

    def hold_base(self) -> None:
        self.model.dof_armature[self.base_dof] += HELD_ARMATURE

    def bend(self) -> float:
        return 0.0 if self.pseudo_qpos is None else float(self.data.qpos[self.pseudo_qpos])

    def run(self, controls: np.ndarray) -> np.ndarray:
        """Holds each control for one control step; returns the bend after every physics step (radians)."""
        bends = np.empty(len(controls) * self.substeps)
        i = 0
        for ctrl in controls:
            self.data.ctrl[0] = ctrl
            for _ in range(self.substeps):
                mujoco.mj_step(self.model, self.data)
                bends[i] = self.bend()
                i += 1
        return bends


def _release(level: object, hold: bool, bend: float, seconds: float, version: int, **task_kwargs
             ) -> Release | None:
    arm = _Arm(level, version, **task_kwargs)
    if arm.pseudo_qpos is None:
        return None
    if hold:
        arm.hold_base()
    arm.data.qpos[arm.pseudo_qpos] = bend
    mujoco.mj_forward(arm.model, arm.data)
    steps = round(seconds / CONTROL_TIMESTEP)
    bends = np.concatenate([[bend], arm.run(np.zeros(steps))])
    return _decay(bends, arm.model.opt.timestep)


def _decay(signal: np.ndarray, dt: float) -> Release:
    """Period and damping ratio of a decaying oscillation sampled every `dt` seconds (positive peaks,
    refined by a parabola through each peak and its neighbours)."""
    inner = signal[1:-1]
    idx = np.flatnonzero((inner > signal[:-2]) & (inner >= signal[2:]) & (inner > 0)) + 1
    if len(idx) < 3:
        raise ValueError(f"too few peaks ({len(idx)}) to measure a decay")
    left, mid, right = signal[idx - 1], signal[idx], signal[idx + 1]
    curvature = left - 2 * mid + right
    shift = 0.5 * (left - right) / curvature
    times = (idx + shift) * dt
    heights = mid - 0.25 * (left - right) * shift
    delta = float(np.mean(np.log(heights[:-1] / heights[1:])))
    return Release(period=float(np.mean(np.diff(times))),
                   damping_ratio=delta / math.sqrt(4 * math.pi**2 + delta**2), peaks=len(idx))


def _period(level: object, version: int) -> float | None:
    return resolve(level, ladder(version)).period


def _release_seconds(level: object, version: int) -> float:
    """Long enough for about 8 periods of the held base (the longer of the two; 5 with a 0.02 kg payload)."""
    period = _period(level, version)
    return 0.0 if period is None else 8 * 2.2 * period


def free_release(level: object, bend: float = RELEASE_BEND, version: int = TASKS_VERSION, **task_kwargs
                 ) -> Release | None:
    """Base free, motor off: release the pseudo-joint from `bend` radians (None at level 0); `task_kwargs`
    go to the task (a ``payload``, kg)."""
    return _release(level, False, bend, _release_seconds(level, version), version, **task_kwargs)


def held_release(level: object, bend: float = RELEASE_BEND, version: int = TASKS_VERSION, **task_kwargs
                 ) -> Release | None:
    """Base hinge held: release the pseudo-joint from `bend` radians (None at level 0); `task_kwargs` go to
    the task (a ``payload``, kg)."""
    return _release(level, True, bend, _release_seconds(level, version), version, **task_kwargs)


def pulse_response(level: int, pulse_steps: int = PULSE_STEPS, steps: int = SETTLE_STEPS,
                   version: int = TASKS_VERSION) -> dict[str, float]:
    """Peak pseudo-joint bend (radians) and tip deflection (metres) after a full-torque base pulse.

    The arm starts at rest and straight, the motor gets ctrl = +1 for `pulse_steps` control steps and 0
    after, and the peak is taken over `steps` control steps. The tip deflection of a bend theta at the
    mid-link joint is ``2 * 0.1 m * |sin(theta / 2)|``.
    """
    from flexsuite.entities.arm import HALF_LENGTH

    arm = _Arm(level, version)
    controls = np.where(np.arange(steps) < pulse_steps, 1.0, 0.0)
    peak = float(np.max(np.abs(arm.run(controls))))
    return {"peak_bend": peak, "peak_tip_deflection": 2 * HALF_LENGTH * abs(math.sin(peak / 2))}


def bang_bang_controls(half_period: float, steps: int = EPISODE_STEPS) -> np.ndarray:
    """Full torque, +1 for `half_period` control steps, then -1 as long, and so on; shape (steps,).

    A fractional `half_period` alternates the two nearest whole numbers of steps (5.5: 5, 6, 5, 6, ...), so
    the mean switching period can match a resonance between the control steps.
    """
    return np.where(np.floor(np.arange(steps) / half_period) % 2 == 0, 1.0, -1.0)


def bang_bang_response(level: int, half_period: float, steps: int = EPISODE_STEPS,
                       version: int = TASKS_VERSION) -> BangBang:
    """Bang-bang switching every `half_period` control steps for `steps` steps, from rest."""
    arm = _Arm(level, version)
    bends = np.abs(arm.run(bang_bang_controls(half_period, steps)))
    if not np.all(np.isfinite(bends)):
        raise FloatingPointError(f"level {level}: the bend became non-finite under bang-bang")
    stop = arm.stop or math.inf
    return BangBang(half_period=half_period, peak_bend=float(bends.max()),
                    near_stop=float(np.mean(bends > NEAR_STOP_FRACTION * stop)),
                    past_stop=float(np.mean(bends > stop)))


def bang_bang_half_periods(level: int, version: int = TASKS_VERSION) -> np.ndarray:
    """The switching half-periods searched (control steps): `BANG_BANG_STEP` apart, from one step up to the
    held-base half-period and a bit (version 1: the held period is at most 2.02 times the free one, so a
    half-period up to 1.2 times the free period; version 2: 1.4 times it, searched up to 0.9 times)."""
    period = _period(level, version) or 0.0
    reach = 1.2 if version == 1 else 0.9
    top = max(1.0, math.ceil(reach * period / CONTROL_TIMESTEP))
    return np.arange(1.0, top + BANG_BANG_STEP / 2, BANG_BANG_STEP)


def worst_bang_bang(level: int, half_periods: np.ndarray | None = None, version: int = TASKS_VERSION) -> BangBang:
    """The bang-bang schedule (of `half_periods`, default `bang_bang_half_periods`) with the largest peak."""
    half_periods = bang_bang_half_periods(level, version) if half_periods is None else half_periods
    return max((bang_bang_response(level, float(h), version=version) for h in half_periods),
               key=lambda r: (r.peak_bend, r.near_stop))
