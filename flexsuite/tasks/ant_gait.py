"""Scripted references for `flex_ant/walk`: an open-loop trot, zero actions and uniform-random actions.

The trot drives every hip and knee with one sinusoid of `TROT_FREQUENCY` Hz and amplitude `TROT_AMPLITUDE`
(ctrl in [-1, 1]); the two diagonal leg pairs run half a cycle apart, each knee a quarter cycle behind its hip,
and the hip signs make the feet push backwards on the ground. One parameter set serves every level: it was
chosen from a grid of 16 hip-sign patterns x 3 frequencies x 2 knee phases, then 5 frequencies (0.5-1.5 Hz) x
3 hip amplitudes x 2 knee amplitudes x 3 knee offsets, as the set with the best worst return over levels 0, 4
and 8 (seed 0). At full amplitude that trot hopped the torso above the healthy band (1.0 m) within 22 steps in
one of three episodes at the stiff levels 1 and 2; of 8 variants (0.5, 0.75, 1 Hz; hip and knee amplitudes
0.75 or 1; knee offsets +-0.25) over levels 0, 1, 2, 4 and 8, amplitude 0.75 on every hinge had the best worst
mean return (259, at level 1) and never fell. docs/tasks.md lists their scores at levels 0, 4, 8
(`flexsuite.measure.baselines.reference_scores`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import dm_env
import numpy as np
from dm_env import specs

from flexsuite import rollout
from flexsuite.levels import get_level
from flexsuite.tasks.ant import CONTROL_TIMESTEP

TROT_FREQUENCY = 0.75  # Hz: one stride per 1.33 s (27 control steps)
TROT_HIP_SIGNS = (1.0, -1.0, -1.0, 1.0)  # per leg, `LEG_NAMES` order
TROT_LEG_PHASES = (0.0, math.pi, 0.0, math.pi)  # radians: diagonal pairs (legs 0, 2 and 1, 3) in phase
TROT_KNEE_PHASE = -math.pi / 2  # radians, knee relative to its hip
TROT_AMPLITUDE = 0.75  # ctrl, every hinge
NUM_ACTIONS = 8
ACTION_SPEC = specs.BoundedArray((NUM_ACTIONS,), float, -1.0, 1.0)  # the walk's: ctrl in [-1, 1] per hinge

Policy = Callable[[dm_env.TimeStep], np.ndarray]


def trot_action(step: int) -> np.ndarray:
    """The trot's action (shape (8,), hip, knee per leg) at control step `step` of an episode."""
    phase = 2.0 * math.pi * TROT_FREQUENCY * step * CONTROL_TIMESTEP + np.asarray(TROT_LEG_PHASES)
    action = np.empty(NUM_ACTIONS)
    action[0::2] = np.asarray(TROT_HIP_SIGNS) * np.sin(phase)
    action[1::2] = np.sin(phase + TROT_KNEE_PHASE)
    return TROT_AMPLITUDE * action


class _OpenLoop:
    """A policy that plays `action(step)`, counting control steps from each episode's FIRST timestep."""

    def __init__(self, action: Callable[[int], np.ndarray]) -> None:
        self._action = action
        self._step = 0

    def __call__(self, timestep: dm_env.TimeStep) -> np.ndarray:
        if timestep.first():
            self._step = 0
        action = self._action(self._step)
        self._step += 1
        return action


def trot_policy(level: int) -> Policy:
    """The open-loop trot at flexibility `level` (0..8; the same gait at every level): a callable from the
    current timestep to the next action, shape (8,). It restarts its clock at every FIRST timestep."""
    get_level(level)  # validates
    return _OpenLoop(trot_action)


def zero_policy(level: int) -> Policy:
    """No torque at all: the ant stands, its knees on their stops (at 0.34-0.36 m at every level)."""
    get_level(level)
    return _OpenLoop(lambda step: np.zeros(NUM_ACTIONS))


def random_policy(level: int, seed: int = 0) -> Policy:
    """Independent uniform actions in [-1, 1]^8 every control step (`flexsuite.rollout.random_policy`, from
    ``np.random.default_rng(seed)``)."""
    get_level(level)
    return rollout.random_policy(ACTION_SPEC, seed)
