"""Measured dynamics of the ant's ball joints: free bending oscillation and peak bends under actuation.

Each function measures one thing on the compiled model, so docs/tasks.md (via `flexsuite.measure.report`) and the
tests read the same numbers. Angles in radians, times in seconds.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable

import numpy as np
from dm_control import mjcf

from flexsuite import suite
from flexsuite.entities.ant import BALL_STOP, LEGS, SEGMENTS, FlexAnt, ball_period, horizontal_unit
from flexsuite.flexibility import resolve
from flexsuite.tasks.ant import CONTROL_TIMESTEP
from flexsuite.tasks.ant_gait import trot_action

RELEASE_BEND = 0.1  # radians: the initial bend of every ball in `free_bending`
RELEASE_PERIODS = 5  # ball periods (`ball_period`) simulated after the release
PULSE_STEPS = 2  # control steps of full torque: 0.1 s at 0.05 s per step
NEAR_STOP = 0.9 * BALL_STOP  # radians: a bend this large counts as "at the stop"


@dataclasses.dataclass(frozen=True)
class FreeBending:
    """The free bending oscillation of a ball joint: period (s) and damping ratio (from the log decrement)."""

    period: float
    damping_ratio: float


def _signed_bends(quaternions: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Signed rotation (radians) of unit quaternions (..., 4) about unit axes (..., 3) (small-angle exact for
    rotations about those axes)."""
    return 2.0 * np.arctan2(np.sum(quaternions[..., 1:] * axes, axis=-1), quaternions[..., 0])


def _oscillation(signal: np.ndarray, dt: float) -> FreeBending:
    """Period from the mean spacing of upward zero crossings, damping ratio from the mean log decrement of
    successive positive peaks, of a decaying oscillation about 0 sampled every `dt` seconds."""
    up = np.flatnonzero((signal[:-1] < 0) & (signal[1:] >= 0))
    # Sub-sample crossing times by linear interpolation.
    times = (up + signal[up] / (signal[up] - signal[up + 1])) * dt
    peaks = [signal[a:b].max() for a, b in itertools.pairwise(up)]
    if len(times) < 2 or len(peaks) < 2 or min(peaks) <= 0:
        raise RuntimeError("no oscillation to measure: fewer than two cycles")
    decrement = float(np.mean(np.log(np.asarray(peaks[:-1]) / np.asarray(peaks[1:]))))
    zeta = decrement / math.sqrt(4.0 * math.pi**2 + decrement**2)
    return FreeBending(period=float(np.mean(np.diff(times))), damping_ratio=zeta)


def free_bending(level: object) -> tuple[FreeBending, FreeBending]:
    """The thigh's and the shin's ball released from a `RELEASE_BEND` bend about the knee axis (down), the
    torso held in the air, no gravity, no torque (the hinges free, with their armature and damping): the
    measured (thigh, shin) oscillations of leg 0. Every ball is bent alike; the legs are alike. `level`: an
    integer level or any ``flex`` of `flexsuite.flexibility`."""
    flex_level = resolve(level)
    if flex_level.rigid:
        raise ValueError("level 0 is rigid: it has no ball joints.")
    ant = FlexAnt(flex_level)
    physics = mjcf.Physics.from_mjcf_model(ant.mjcf_model)  # no free joint: the torso is welded in place
    physics.model.opt.gravity[:] = 0.0
    ant.set_joint_state(physics, ant.standing_joint_angles())
    axes = np.array([np.cross((0.0, 0.0, 1.0), horizontal_unit(sx, sy)) for _, sx, sy in LEGS for _ in SEGMENTS])
    half = RELEASE_BEND / 2.0
    for joint, axis in zip(ant.pseudo_joints, axes, strict=True):
        physics.bind(joint).qpos = (math.cos(half), *(math.sin(half) * axis))
    physics.forward()
    ball_qpos = np.concatenate([np.arange(a, a + 4) for a in physics.bind(ant.pseudo_joints).qposadr])
    steps = int(RELEASE_PERIODS * ball_period(flex_level) / physics.timestep()) * 2  # the coupled mode is slower
    bends = np.empty((steps, 2))
    for i in range(steps):
        physics.step()
        quaternions = physics.data.qpos[ball_qpos].reshape(-1, 4)
        bends[i] = _signed_bends(quaternions[:2], axes[:2])
    return tuple(_oscillation(bends[:, j], physics.timestep()) for j in range(2))


def _walk(level: int):
    return suite.load("flex_ant", "walk", task_kwargs=dict(flex=level, random=0, terminate_when_unhealthy=False))


def bends_under(level: int, action: Callable[[int], np.ndarray], steps: int) -> np.ndarray:
    """The largest ball bend (radians) after each of `steps` control steps of `action(step)` in `walk` at
    `level` (seed 0, no early termination), shape (steps,); zeros at level 0."""
    env = _walk(level)
    env.reset()
    peaks = np.empty(steps)
    for i in range(steps):
        env.step(action(i))
        peaks[i] = env.task.ant.pseudo_joint_angles(env.physics).max()
    return peaks


def standing_height(level: int, steps: int = 200) -> float:
    """Torso-centre height (metres) after `steps` control steps with no torque in `walk` at `level` (seed 0,
    no early termination): where the unpowered ant settles (the knees on their stops, the balls sagging)."""
    env = _walk(level)
    env.reset()
    for _ in range(steps):
        env.step(np.zeros(8))
    return env.task.torso_height(env.physics)


def pulse_action(step: int) -> np.ndarray:
    """Full torque (ctrl = 1) on all 8 motors for the first 0.1 s, then none."""
    return np.full(8, 1.0 if step < PULSE_STEPS else 0.0)


def bang_bang_action(half_period_steps: int) -> Callable[[int], np.ndarray]:
    """Full-torque square waves, `half_period_steps` control steps per half, hips and knees of the two
    diagonal leg pairs in opposition (the pattern that bent the balls most in a scan)."""
    pattern = np.array([1.0, 1.0, -1.0, -1.0, 1.0, 1.0, -1.0, -1.0])

    def action(step: int) -> np.ndarray:
        return pattern * (1.0 if (step // half_period_steps) % 2 == 0 else -1.0)

    return action


def resonant_half_period(level: int) -> int:
    """Control steps per half of a square wave at the thigh ball's measured bending period (at least 1: the
    stiff levels' periods are below two control steps and cannot be driven at resonance)."""
    return max(1, round(free_bending(level)[0].period / 2.0 / CONTROL_TIMESTEP))


def bend_summary(level: int, steps: int = 200) -> dict[str, float]:
    """Peak ball bends (radians) at `level`: ``pulse`` (0.1 s full torque then 1 s of rest), ``resonant``
    (bang-bang at the measured bending period, `steps` steps), ``trot`` (the reference trot, `steps` steps),
    and the fractions of the resonant and trot episodes' control steps with a ball within 10% of the stop."""
    if resolve(level).rigid:
        return {"pulse": 0.0, "resonant": 0.0, "trot": 0.0, "resonant_near_stop": 0.0, "trot_near_stop": 0.0}
    resonant = bends_under(level, bang_bang_action(resonant_half_period(level)), steps)
    trot = bends_under(level, trot_action, steps)
    return {
        "pulse": float(bends_under(level, pulse_action, 22).max()),
        "resonant": float(resonant.max()),
        "trot": float(trot.max()),
        "resonant_near_stop": float(np.mean(resonant >= NEAR_STOP)),
        "trot_near_stop": float(np.mean(trot >= NEAR_STOP)),
    }
