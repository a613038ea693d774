"""Rewards as pure functions of arrays.

Each function broadcasts over leading batch dimensions, so the composer tasks and any batched path use the
same code. Units: distances in metres, actions in the actuators' control units ([-1, 1]); the tasks pass the
action as the motors apply it, clipped to the action spec (`flexsuite.tasks.base.FlexTask.before_step`).
"""

from __future__ import annotations

import numpy as np

GOAL_THRESHOLD = 0.05  # metres: the tip is "at the goal" within this Euclidean distance (the paper's value)
ENERGY_WEIGHT = 0.1  # per unit of squared action (the paper's 0.1 * action^2)
THROW_REWARD_PER_METRE = 100.0  # ours (1 per cm): the paper says "proportional to the distance"
# Ant (Gymnasium Ant-v5 weights; the paper names the terms, not the weights):
ANT_CONTROL_WEIGHT = 0.5
ANT_CONTACT_WEIGHT = 5e-4
ANT_HEALTHY_REWARD = 1.0
ANT_HEALTHY_Z_RANGE = (0.2, 1.0)  # metres, torso height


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


def ant_healthy(torso_height: np.ndarray) -> np.ndarray:
    """True where the torso height (metres) lies in `ANT_HEALTHY_Z_RANGE`."""
    low, high = ANT_HEALTHY_Z_RANGE
    torso_height = np.asarray(torso_height)
    return (torso_height >= low) & (torso_height <= high)


def ant_reward(
    forward_velocity: np.ndarray,
    action: np.ndarray,
    contact_forces: np.ndarray,
    torso_height: np.ndarray,
) -> np.ndarray:
    """Reward of `walk` (Gymnasium Ant-v5 terms): forward velocity (m/s along +x) minus
    ``0.5 * sum(action^2)``, minus ``5e-4 * sum(clip(contact_forces, -1, 1)^2)`` over the last axis
    (external contact forces, N and N m, flattened per step), plus 1 while the torso height is healthy."""
    contact = np.clip(np.asarray(contact_forces, dtype=float), -1.0, 1.0)
    contact_cost = ANT_CONTACT_WEIGHT * np.sum(np.square(contact), axis=-1)
    healthy = np.where(ant_healthy(torso_height), ANT_HEALTHY_REWARD, 0.0)
    return np.asarray(forward_velocity) - energy_penalty(action, ANT_CONTROL_WEIGHT) - contact_cost + healthy
