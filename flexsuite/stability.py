"""Which springs and tip payloads the simulation integrates: the bounds `flexsuite.suite.load` checks at load.

**Springs.** MuJoCo's ``implicitfast`` integrator (`flexsuite.entities.arena`) takes joint damping implicitly
and joint stiffness explicitly: one step of length h is, for the linearised dynamics
``M a = -K x - C v`` (``K`` the springs' ``jnt_stiffness``, ``C`` the ``dof_damping`` and ``M`` the joint-space
inertia, armature included),

    v' = (M + h C)^-1 (M v - h K x),     x' = x + h v'.

For one mode of angular frequency w and damping ratio zeta that map is stable exactly when
``w h < 2 zeta + 2 sqrt(1 + zeta^2)`` (Jury's test on its 2 x 2 matrix: determinant ``1 / (1 + 2 zeta w h)``,
trace ``1 + (1 - w^2 h^2) / (1 + 2 zeta w h)``), so a single spring of period T needs

    T > pi h / (zeta + sqrt(1 + zeta^2))       (0.00569 s at h = 0.002 s, zeta = 0.1).

A robot's springs couple through its inertia (the ant's isotropic ball springs also twist each segment about
its own, light axis), so `spectral_radius` takes the whole linearised map of the compiled model (its timestep,
``M`` at the reference pose, ``K``, ``C``) and `shortest_stable_period` finds the period below which its
largest eigenvalue leaves the unit circle, with the spring written exactly as an episode writes it (the
robot's ``set_spring``). Measured (tests/test_flex_parameter.py, a free release of the springs in MuJoCo): the
reacher's pseudo-joint grows at 0.98 times that bound and decays at 1.02 times it, for damping ratios 0.01,
0.1 and 1 (the bound is the closed form above: 0.00569 s at zeta = 0.1); the ant's bound is 0.0295 s at
zeta = 0.1 (its ball springs twist the light segments about their axes), and its release grows at 0.9 times
it and not at 1.1 times it.

**Payloads.** A tip payload heavier than `MAX_PAYLOAD_RATIO` times the arm's own mass (the compiled model's
masses) is refused. MuJoCo itself stops near 1.5e5 times it (today's 0.071 kg arm: ``mjWARN_INERTIA`` at the
first step from 1.0e4 kg at level 1 to 1.3e4 kg at level 8, 1.2e4 kg on the thrower, measured by bisection),
so the bound sits far inside what the integrator takes; and at 100 times its mass the loaded arm is no longer
an arm task: its motor at full torque (0.04 N m) turns it by about one radian in a whole 4 s episode.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from flexsuite.levels import FlexLevel

MAX_PAYLOAD_RATIO = 100.0  # the heaviest tip payload, in multiples of the arm's own mass
_BISECTIONS = 40
# A joint without a spring is a double eigenvalue 1 of the step (a Jordan block), which floating point moves
# by about sqrt(machine epsilon); growth rates below this are that rounding, not an unstable spring.
_TOLERANCE = 1e-6


def single_mode_period_bound(timestep: float, damping_ratio: float) -> float:
    """The shortest period (s) of one spring-damper mode (damping ratio `damping_ratio`) that
    ``implicitfast`` integrates stably at `timestep` (s): ``pi h / (zeta + sqrt(1 + zeta^2))``."""
    return math.pi * timestep / (damping_ratio + math.sqrt(1.0 + damping_ratio**2))


def spectral_radius(model, data) -> float:
    """The largest eigenvalue modulus of one ``implicitfast`` step of the model's linearised springs
    (module docstring) at `data`'s pose: > 1 means the springs' oscillation grows every step."""
    nv = model.nv
    mujoco.mj_forward(model, data)
    mass = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, mass)
    stiffness = np.zeros(nv)
    for joint in np.flatnonzero(model.jnt_stiffness > 0):
        adr, width = model.jnt_dofadr[joint], {0: 6, 1: 3, 2: 1, 3: 1}[int(model.jnt_type[joint])]
        stiffness[adr:adr + width] = model.jnt_stiffness[joint]
    if not stiffness.any():
        return 0.0
    h = model.opt.timestep
    solve = np.linalg.inv(mass + h * np.diag(model.dof_damping))
    velocity_from_x = -h * solve @ np.diag(stiffness)
    velocity_from_v = solve @ mass
    step = np.block([[np.eye(nv) + h * velocity_from_x, h * velocity_from_v],
                     [velocity_from_x, velocity_from_v]])
    return float(np.max(np.abs(np.linalg.eigvals(step))))


def stable(robot, physics, level: FlexLevel) -> bool:
    """Whether `robot`'s springs at `level` (written by its ``set_spring``) are integrated stably; the model's
    springs are put back as they were."""
    model = physics.model.ptr
    saved = model.jnt_stiffness.copy(), model.dof_damping.copy()
    try:
        robot.set_spring(physics, level)
        return spectral_radius(model, mujoco.MjData(model)) <= 1.0 + _TOLERANCE
    finally:
        model.jnt_stiffness[:], model.dof_damping[:] = saved


def shortest_stable_period(robot, physics, damping_ratio: float) -> float:
    """The shortest period (s) of `robot`'s springs at `damping_ratio` that the compiled model's timestep
    and integrator take (bisection on `stable`, to 1e-6 relative)."""
    timestep = physics.model.opt.timestep
    low = single_mode_period_bound(timestep, damping_ratio) / 100.0  # unstable: 100 times too short
    high = 100.0 * timestep
    while not stable(robot, physics, FlexLevel(None, high, damping_ratio)):
        high *= 2.0
    for _ in range(_BISECTIONS):
        mid = math.sqrt(low * high)
        low, high = (low, mid) if stable(robot, physics, FlexLevel(None, mid, damping_ratio)) else (mid, high)
    return high


def check_spring(robot, physics, period: float, damping_ratio: float, what: str) -> None:
    """ValueError unless `robot`'s springs of `period` (s) and `damping_ratio` are integrated stably, naming
    `what` (the task keyword that asked for them), the shortest stable period and why."""
    if stable(robot, physics, FlexLevel(None, period, damping_ratio)):
        return
    bound = shortest_stable_period(robot, physics, damping_ratio)
    timestep = physics.model.opt.timestep
    raise ValueError(
        f"{what} asks for a spring of period {period:.6g} s (damping ratio {damping_ratio:.6g}), which MuJoCo's "
        f"implicitfast integrator cannot integrate at the {timestep:g} s timestep: the oscillation grows every "
        f"step (springs are explicit in position: one mode needs omega h < 2 zeta + 2 sqrt(1 + zeta^2)); valid "
        f"periods at this damping ratio are >= {bound:.6g} s for this robot (derived from the linearised step; "
        "measured, MuJoCo diverges just below it: flexsuite.stability).")


def max_payload(robot, physics) -> float:
    """The heaviest tip payload, kg, for `robot`: `MAX_PAYLOAD_RATIO` times its own mass in the compiled
    model (its bodies' ``body_mass``, the payload's 0 at compile time)."""
    bodies = robot.mjcf_model.find_all("body")
    return MAX_PAYLOAD_RATIO * float(np.sum(physics.bind(bodies).mass))


def check_payload_bound(robot, physics, heaviest: float, what: str) -> None:
    """ValueError if a payload of `heaviest` kg (asked for by `what`) exceeds `max_payload`, naming the range."""
    bound = max_payload(robot, physics)
    if heaviest > bound:
        raise ValueError(f"{what} asks for a tip payload of {heaviest:.6g} kg; valid payloads are 0 to "
                         f"{bound:.6g} kg ({MAX_PAYLOAD_RATIO:g} times the arm's own mass; MuJoCo itself fails "
                         "near 1.5e5 times it, and heavier payloads leave the motor unable to move the arm).")


def check_load(env, level: FlexLevel, draws, payload=None, payload_range=None) -> None:
    """The checks `flexsuite.suite.load` makes on a built environment `env` whose user asked for an explicit
    spring (`level` with no table level), spring draws (`draws`: `flexsuite.flexibility.EpisodeDraws`) or a
    payload: the shortest period and smallest damping ratio it can meet are integrated stably, and the
    heaviest payload is at most `max_payload`. Table levels are not checked here: a test
    checks every one of them."""
    robot, physics = env.task.robot, env.physics
    if not level.rigid and level.level is None:
        check_spring(robot, physics, level.period, level.damping_ratio,
                     f"flex=dict(period={level.period:.6g}, damping_ratio={level.damping_ratio:.6g})")
    if draws is not None and (draws.period_range is not None or draws.damping_ratio_range is not None):
        period = draws.fixed.period if draws.period_range is None else draws.period_range[0]
        if draws.period_range is None and draws.fixed.level is not None:
            period = None  # a table level's own period (the ant compresses it): read back from the model
        zeta = draws.fixed.damping_ratio if draws.damping_ratio_range is None else draws.damping_ratio_range[0]
        if period is None:
            period = float(np.min(robot.flexibility(physics)["period"]))
        check_spring(robot, physics, period, zeta, f"period_range={draws.period_range}, damping_ratio_range="
                     f"{draws.damping_ratio_range}")
    heaviest = payload if payload is not None else (None if payload_range is None else payload_range[1])
    if heaviest is not None:
        check_payload_bound(robot, physics, float(heaviest),
                            f"payload={payload!r}" if payload is not None else f"payload_range={payload_range!r}")
