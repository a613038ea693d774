"""Rewards as pure functions of arrays.

Each function broadcasts over leading batch dimensions, so the composer tasks and any batched path use the
same code. Units: distances in metres, actions in the actuators' control units ([-1, 1]); the tasks pass the
action as the motors apply it, clipped to the action spec (`flexsuite.tasks.base.FlexTask.before_step`).
"""

from __future__ import annotations

import numpy as np

from flexsuite.entities.ant import GEAR, GYMNASIUM_GEAR

GOAL_THRESHOLD = 0.05  # metres: the tip is "at the goal" within this Euclidean distance (the paper's value)
ENERGY_WEIGHT = 0.1  # per unit of squared action (the paper's 0.1 * action^2)
THROW_REWARD_PER_METRE = 100.0  # ours (1 per cm): the paper says "proportional to the distance"
# Ant: Gymnasium Ant-v5's terms and weights (the paper names the terms, not the weights), except the control
# cost's weight, scaled to our motor gear (`ant_control_weight`), and the healthy rule (`ant_healthy`).
GYMNASIUM_ANT_CONTROL_WEIGHT = 0.5  # per unit of squared ctrl at Gymnasium's gear of 150 N m
ANT_CONTACT_WEIGHT = 5e-4
ANT_HEALTHY_REWARD = 1.0
# Metres, torso-centre height. Measured (docs/tasks.md): the ant stands at 0.40-0.42 m at every level and its
# lowest crouch under bang-bang actions is 0.31 m; lying on its torso (the sphere's radius is 0.25 m) or
# upside down it is at 0.24-0.25 m. 0.28 m lies between, so lying down or flipping forfeits the healthy term;
# 1.0 m is Gymnasium's upper bound (a jump). Gymnasium's lower bound of 0.2 m is below the torso's radius:
# it can never be left.
ANT_HEALTHY_Z_RANGE = (0.28, 1.0)
# The torso's z axis must point at most 60 degrees from world up (its up component at least cos 60 = 0.5):
# a flipped ant (-1) or one lying on its side (about 0) is unhealthy; bang-bang and trotting ants keep the
# up component above 0.9 (measured).
ANT_MIN_UPRIGHT = 0.5


def ant_control_weight(gear: float, gymnasium_gear: float = GYMNASIUM_GEAR) -> float:
    """Weight of ``sum(ctrl^2)`` in the ant's control cost for motors of `gear` N m at ctrl = 1.

    Gymnasium charges ``0.5 * ctrl^2`` at a gear of 150 N m, i.e. ``0.5 / 150^2`` per squared N m of motor
    torque. Charging the same per squared torque at our gear gives ``0.5 * (gear / 150)^2``: 0.02 at 30 N m.
    """
    return GYMNASIUM_ANT_CONTROL_WEIGHT * (gear / gymnasium_gear) ** 2


ANT_CONTROL_WEIGHT = ant_control_weight(GEAR)  # 0.02 per unit of squared ctrl

def energy_penalty(action: np.ndarray, weight: float = ENERGY_WEIGHT) -> np.ndarray:
    """``weight * sum(action^2)`` over the last axis; shape (...,) for actions of shape (..., A)."""
    action = np.asarray(action, dtype=float)
    return weight * np.sum(np.square(action), axis=-1)


def at_goal(distance: np.ndarray, threshold: float = GOAL_THRESHOLD) -> np.ndarray:
    """True where the tip-to-goal distance (metres) is within the threshold (inclusive)."""
    return np.asarray(distance) <= threshold


def reacher_reward(distance: np.ndarray, action: np.ndarray) -> np.ndarray:
    """Reward of `reach` and `stay`: 0 at the goal, -1 away from it, minus the energy penalty."""
    return np.where(at_goal(distance), 0.0, -1.0) - energy_penalty(action)


def thrower_reward(action: np.ndarray, puck_displacement: np.ndarray, last_step: np.ndarray) -> np.ndarray:
    """Reward of `throw`: minus the energy penalty each step, plus, on the last step only,
    `THROW_REWARD_PER_METRE` times the horizontal distance (metres) between the puck's initial and current
    positions."""
    bonus = np.where(last_step, THROW_REWARD_PER_METRE * np.asarray(puck_displacement), 0.0)
    return bonus - energy_penalty(action)


def ant_healthy(torso_height: np.ndarray, torso_up: np.ndarray) -> np.ndarray:
    """True where the ant is healthy: the torso-centre height (metres) lies in `ANT_HEALTHY_Z_RANGE`
    (inclusive) and the torso's up component (the world-z component of its z axis, in [-1, 1]) is at least
    `ANT_MIN_UPRIGHT`. Broadcasts over the two arguments."""
    low, high = ANT_HEALTHY_Z_RANGE
    torso_height = np.asarray(torso_height)
    return (torso_height >= low) & (torso_height <= high) & (np.asarray(torso_up) >= ANT_MIN_UPRIGHT)


def ant_reward(
    forward_velocity: np.ndarray,
    action: np.ndarray,
    contact_forces: np.ndarray,
    torso_height: np.ndarray,
    torso_up: np.ndarray,
) -> np.ndarray:
    """Reward of `walk`: forward velocity (m/s along +x) minus ``ANT_CONTROL_WEIGHT * sum(action^2)`` (0.02,
    Gymnasium's cost per squared torque at our gear), minus ``5e-4 * sum(clip(contact_forces, -1, 1)^2)``
    over the last axis (external contact forces, N and N m, flattened per step), plus 1 while `ant_healthy`
    (torso height in metres, torso up component). Shape (...,) for actions of shape (..., 8)."""
    contact = np.clip(np.asarray(contact_forces, dtype=float), -1.0, 1.0)
    contact_cost = ANT_CONTACT_WEIGHT * np.sum(np.square(contact), axis=-1)
    healthy = np.where(ant_healthy(torso_height, torso_up), ANT_HEALTHY_REWARD, 0.0)
    return np.asarray(forward_velocity) - energy_penalty(action, ANT_CONTROL_WEIGHT) - contact_cost + healthy
