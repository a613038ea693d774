"""How much of the hidden bend the arm tasks' inputs give away.

The pseudo-joint is never observed, but the paper's task inputs (``task_inputs="tip"``: the tip-to-goal or
tip-to-puck vector, copied from Gym's Reacher) move with the tip, and the tip moves with the bend. With the
base angle (the ``angles`` sensors) and the task's geometry the bend follows in closed form:

* thrower, while the puck rests at its known start: tip = puck - tip_to_puck, and the bend is the angle of
  the distal half (tip minus the pseudo-joint at 0.1 m along the base angle) relative to the base angle;
* reacher: the goal lies on the 0.2 m circle around the base, so |tip(bend) + tip_to_goal - base| = 0.2 m,
  one equation in the bend with one or two roots within the stop.

``task_inputs="goal"`` observes the goal or puck in the base frame instead, a function of the base angle and
the goal only: `input_bend_sensitivity` bends the arm in place and checks that the inputs do not move.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from flexsuite.entities.arm import HALF_LENGTH
from flexsuite.tasks.reacher import GOAL_RADIUS
from flexsuite.tasks.thrower import PUCK_START

PINNED = 1e-3  # radians: a recovered bend within this of the true one counts as "pinned down"
RESTING = 1e-5  # metres: the puck counts as resting at its start while it has moved less than this
_ROOT_GRID = 2001  # bend values searched for the reacher's roots, over +- the pseudo-joint's stop


def _unit(angle: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def thrower_bend(base_angle: np.ndarray, tip_to_puck: np.ndarray, puck: np.ndarray = PUCK_START[:2]) -> np.ndarray:
    """The bend (radians, shape (N,)) from the base angle (N,), tip_to_puck (N, 2) and the resting puck's
    position relative to the base ((2,) or per step (N, 2)), metres."""
    distal = np.asarray(puck) - tip_to_puck - HALF_LENGTH * _unit(base_angle)
    bend = np.arctan2(distal[:, 1], distal[:, 0]) - base_angle
    return (bend + np.pi) % (2 * np.pi) - np.pi


def reacher_bend_roots(base_angle: float, tip_to_goal: np.ndarray, radius: float = GOAL_RADIUS,
                       stop: float = 1.0) -> np.ndarray:
    """Every bend within the stop (+-`stop` radians) for which the goal, tip_to_goal (2,) metres from the tip,
    lies on the goal circle of `radius` metres around the base."""
    bends = np.linspace(-stop, stop, _ROOT_GRID)

    def miss(bend: np.ndarray) -> np.ndarray:
        tip = HALF_LENGTH * (_unit(np.full_like(bend, base_angle)) + _unit(base_angle + bend))
        return np.sum((tip + tip_to_goal) ** 2, axis=-1) - radius**2

    values = miss(bends)
    roots = []
    for i in np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:])):
        lo, hi = bends[i], bends[i + 1]
        for _ in range(40):  # bisection to ~1e-15 rad
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if np.sign(miss(np.array([mid]))[0]) == np.sign(miss(np.array([lo]))[0]) else (lo, mid)
        roots.append(0.5 * (lo + hi))
    return np.array(roots)


@dataclasses.dataclass(frozen=True)
class Recovery:
    """The bend recovered in closed form from single observations of a random-policy rollout.

    Attributes: samples (steps used), pinned (share of steps where the only candidate is within `PINNED` of
    the true bend), two_candidates (share of steps left with two candidates, one of them right),
    median_error (radians, true bend minus the nearest candidate), bend_std (radians, spread of the bend).
    """

    samples: int
    pinned: float
    two_candidates: float
    median_error: float
    bend_std: float


def random_rollout(domain: str, task: str, level: int, task_inputs: str, episodes: int, seed: int):
    """Per step of a uniformly random policy (sensors ``angles``): (observation dict of (N, d) arrays,
    true bends (N,) radians, puck displacement (N,) metres or zeros, the puck's start (N, 2) metres relative
    to the base or zeros, the pseudo-joint's stop in radians)."""
    from flexsuite import suite
    from flexsuite.rollout import random_policy, run_episodes

    env = suite.load(domain, task, task_kwargs=dict(flex=level, sensors="angles", task_inputs=task_inputs,
                                                    random=seed))
    obs: dict[str, list[np.ndarray]] = {k: [] for k in env.observation_spec()}
    bends, moved, starts = [], [], []

    def collect(timestep, action) -> None:
        if action is None:  # the reset: no step taken yet
            return
        for key, value in timestep.observation.items():
            obs[key].append(np.array(value, dtype=float).ravel())
        diagnostics = env.task.diagnostics(env.physics)
        bends.append(float(diagnostics["pseudo_joint_angles"][0]))
        moved.append(float(diagnostics.get("puck_displacement", 0.0)))
        start = diagnostics.get("puck_start_position", diagnostics["base_position"])
        starts.append(np.array(start - diagnostics["base_position"])[:2])

    run_episodes(env, random_policy(env.action_spec(), seed), episodes, on_step=collect)
    return ({k: np.array(v) for k, v in obs.items()}, np.array(bends), np.array(moved), np.array(starts),
            env.task.arm.design.stop)


def closed_form_recovery(domain: str, task: str, level: int = 8, episodes: int = 5, seed: int = 0) -> Recovery:
    """Recovers the bend from the paper's inputs (``task_inputs="tip"``) plus the base angle, step by step
    (the thrower's steps while the puck still rests)."""
    obs, bends, moved, starts, stop = random_rollout(domain, task, level, "tip", episodes, seed)
    base_angle = np.arctan2(obs["arm/base_angle"][:, 1], obs["arm/base_angle"][:, 0])
    if domain == "flex_thrower":
        resting = moved < RESTING
        errors = np.abs(thrower_bend(base_angle[resting], obs["tip_to_puck"][resting], starts[resting])
                        - bends[resting])
        pinned, two = float(np.mean(errors < PINNED)), 0.0
        truth = bends[resting]
    else:
        errors, counts = [], []
        for angle, vector, bend in zip(base_angle, obs["tip_to_goal"], bends, strict=True):
            roots = reacher_bend_roots(angle, vector, stop=stop)
            errors.append(np.min(np.abs(roots - bend)) if roots.size else np.inf)
            counts.append(roots.size)
        errors, counts = np.array(errors), np.array(counts)
        pinned = float(np.mean((counts == 1) & (errors < PINNED)))
        two = float(np.mean((counts == 2) & (errors < PINNED)))
        truth = bends
    return Recovery(samples=int(truth.size), pinned=pinned, two_candidates=two,
                    median_error=float(np.median(errors)), bend_std=float(np.std(truth)))


def input_bend_sensitivity(domain: str, task: str, task_inputs: str, level: int = 8, bend: float = 0.1) -> float:
    """How far the task inputs move (metres, max abs change) when the arm, at rest at its first state, is bent
    by `bend` radians in place (base angle, goal and puck unchanged)."""
    from flexsuite import suite

    env = suite.load(domain, task, task_kwargs=dict(flex=level, task_inputs=task_inputs, random=0))
    env.reset()
    observables = env.task.task_observables
    before = {k: np.array(o(env.physics)) for k, o in observables.items()}
    env.physics.bind(env.task.arm.pseudo_joint).qpos = bend
    env.physics.forward()
    return max(float(np.max(np.abs(np.array(o(env.physics)) - before[k]))) for k, o in observables.items())
