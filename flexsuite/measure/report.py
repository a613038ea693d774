"""Tables for `docs/tasks.md`, computed from the models themselves (so the docs cannot drift).

    python -m flexsuite.measure.report                          # prints the generated tables as Markdown
    python -m flexsuite.measure.report --write docs/tasks.md    # rewrites the generated block of the docs
    python -m flexsuite.measure.report --effects --write docs/tasks.md   # the control effects' block (100 episodes:
                                                                 # 2 min 48 s of CPU, 9 min 19 s wall on 2 shared
                                                                 # cores, 2026-12-24)

The arm's tables are the current tasks version's (`flexsuite.versions.TASKS_VERSION`); the ant is the same in
every version.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from flexsuite import atomic, suite, versions
from flexsuite.entities.ant import BALL_STOP, ball_bending_inertias, ball_period, ball_spring_constants
from flexsuite.levels import LEVELS, FlexLevel, ladder
from flexsuite.measure import ant_dynamics, control_effects, doc_tables, dynamics
from flexsuite.measure.baselines import reference_scores
from flexsuite.measure.dynamics import pulse_response
from flexsuite.sensors import SENSOR_SETS, constant_channels
from flexsuite.tasks.base import CONTROL_TIMESTEP
from flexsuite.versions import TASKS_VERSION


@dataclasses.dataclass(frozen=True)
class CompiledSpring:
    """The pseudo-joint spring of the arm as MuJoCo compiled it.

    Attributes: stiffness (N m / rad), damping (N m s / rad), inertia (effective, kg m^2, 1/dof_invweight0),
    period (s, 2 pi sqrt(inertia / stiffness)).
    """

    stiffness: float
    damping: float
    inertia: float
    period: float


def compiled_arm_spring(level: FlexLevel, version: int = TASKS_VERSION) -> CompiledSpring | None:
    """Reads the arm's pseudo-joint stiffness and damping back from the compiled model (None if rigid)."""
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=level.level, random=0, version=version))
    joint = env.task.arm.pseudo_joint
    if joint is None:
        return None
    bound = env.physics.bind(joint)
    model = env.physics.model
    dof = int(model.jnt_dofadr[bound.element_id])
    stiffness = float(model.jnt_stiffness[bound.element_id])
    inertia = 1.0 / float(model.dof_invweight0[dof])
    return CompiledSpring(
        stiffness=stiffness,
        damping=float(model.dof_damping[dof]),
        inertia=inertia,
        period=2 * math.pi * math.sqrt(inertia / stiffness),
    )


def arm_design_markdown(version: int = TASKS_VERSION) -> str:
    """The version's arm: motor, rotor, link, stop (`flexsuite.versions.ArmDesign`)."""
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=0, random=0, version=version))
    model = env.physics.model
    arm = versions.design(version).arm
    link_mass = sum(float(model.body_mass[i]) for i in range(model.nbody) if model.body(i).name.startswith("arm/"))
    base_dof = int(env.physics.bind(env.task.arm.base_joint).dofadr)
    inverse = float(model.dof_invweight0[base_dof])  # 1 / the rigid arm's inertia about the base, rotor included
    link_inertia = 1.0 / inverse - arm.base_armature
    rows = ["| quantity | value |", "|---|---|",
            f"| motor torque at ctrl 1 (N m) | {arm.motor_gear:g} |",
            f"| rotor inertia, reflected (kg m^2) | {arm.base_armature:.3g} |",
            f"| link mass (kg) | {link_mass:.4f} |",
            f"| link inertia about the base (kg m^2) | {link_inertia:.3g} |",
            f"| rotor / link inertia | {arm.base_armature / link_inertia:.2f} |",
            f"| rigid arm's acceleration at full torque (rad/s^2) | {arm.motor_gear / (1 / inverse):.1f} |",
            f"| damping ratio of the spring | {arm.damping_ratio:g} |",
            f"| pseudo-joint stop (rad), stop time constant (s) | +-{arm.stop:g}, {arm.stop_timeconst:g} |",
            f"| the stop engages this far inside it (rad, MuJoCo's joint margin) | {arm.stop_margin:g} |"]
    return "\n".join(rows)


def levels_markdown(version: int = TASKS_VERSION) -> str:
    rows = [
        "| level | natural period (s) | damping ratio | timeconst (s) | stiffness k (N m/rad)"
        " | damping b (N m s/rad) | effective inertia (kg m^2) | compiled period (s)"
        " | peak bend, 0.1 s pulse (rad) | peak tip deflection (mm) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for level in ladder(version):
        response = pulse_response(level.level, version=version)
        spring = compiled_arm_spring(level, version)
        if spring is None:
            physical = "rigid | - | - | - | - | - | -"
        else:
            physical = (
                f"{level.period:.4f} | {level.damping_ratio:.2f} | {level.time_constant:.4f} | {spring.stiffness:.4g}"
                f" | {spring.damping:.3g} | {spring.inertia:.3g} | {spring.period:.4f}"
            )
        rows.append(
            f"| {level.level} | {physical} | {response['peak_bend']:.4f}"
            f" | {1000 * response['peak_tip_deflection']:.2f} |"
        )
    return "\n".join(rows)


def arm_dynamics_markdown(version: int = TASKS_VERSION) -> str:
    """The arm's measured dynamics per level (`flexsuite.measure.dynamics`) beside the table's promise."""
    stop = versions.design(version).arm.stop
    rows = [
        "Free: base free, motor off; held: base hinge locked. Both released from a 0.1 rad bend; period from"
        " successive peaks, damping ratio from their logarithmic decrement. Pulse: 0.1 s of full torque from"
        f" rest. Bang-bang: full torque for one episode, switching sign every half-period (searched in"
        f" steps of {dynamics.BANG_BANG_STEP * CONTROL_TIMESTEP:.2f} s, the worst shown); near stop: share of the"
        f" episode with |bend| above {dynamics.NEAR_STOP_FRACTION:g} of the {stop:g} rad stop.",
        "",
        "| level | table period (s) | table damping ratio | free period (s) | free damping ratio"
        " | held period (s) | held damping ratio | pulse peak bend (rad) | bang-bang half-period (s)"
        " | bang-bang peak bend (rad) | bang-bang near stop (%) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for level in ladder(version):
        pulse = pulse_response(level.level, version=version)["peak_bend"]
        if level.rigid:
            rows.append(f"| 0 | rigid | - | - | - | - | - | {pulse:.4f} | - | 0 | 0 |")
            continue
        free = dynamics.free_release(level.level, version=version)
        held = dynamics.held_release(level.level, version=version)
        worst = dynamics.worst_bang_bang(level.level, version=version)
        rows.append(
            f"| {level.level} | {level.period:.4f} | {level.damping_ratio:.3f} | {free.period:.4f}"
            f" | {free.damping_ratio:.3f} | {held.period:.4f} | {held.damping_ratio:.3f} | {pulse:.4f}"
            f" | {worst.half_period * CONTROL_TIMESTEP:.2f} | {worst.peak_bend:.3f} | {100 * worst.near_stop:.1f} |"
        )
    return "\n".join(rows)


def task_inputs_markdown(level: int = 8, episodes: int = 5) -> str:
    """How much of the bend each variant of the arm tasks' inputs gives away (`flexsuite.measure.leak`)."""
    from flexsuite.measure import leak

    rows = [
        f"Level {level}, sensors `angles`, a uniformly random policy ({episodes} episodes, seed 0). Moved by a"
        " 0.1 rad bend: how far the inputs move when the arm is bent in place. Pinned: share of steps where"
        f" the base angle plus the inputs leave one candidate bend, within {leak.PINNED:g} rad of the true one"
        " (thrower: while the puck rests); two: two candidates, one of them right.",
        "",
        "| task | task_inputs | observation | moved by a 0.1 rad bend (mm) | pinned (%) | two candidates (%)"
        " | median error (rad) | bend spread (rad) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for domain, task, tip_key, goal_key in (("flex_reacher", "stay", "tip_to_goal", "goal_in_base"),
                                            ("flex_thrower", "throw", "tip_to_puck", "puck_in_base")):
        found = leak.closed_form_recovery(domain, task, level=level, episodes=episodes, seed=0)
        moved = 1000 * leak.input_bend_sensitivity(domain, task, "tip", level=level)
        rows.append(f"| {domain}/{task} | tip | `{tip_key}` | {moved:.1f} | {100 * found.pinned:.0f}"
                    f" | {100 * found.two_candidates:.0f} | {found.median_error:.1e} | {found.bend_std:.3f} |")
        moved = 1000 * leak.input_bend_sensitivity(domain, task, "goal", level=level)
        rows.append(f"| {domain}/{task} | goal | `{goal_key}` | {moved:.1f} | 0 | 0 | - | {found.bend_std:.3f} |")
    return "\n".join(rows)


def ant_springs_markdown() -> str:
    """The ant's ball-joint springs per level (thigh and shin balls; the four legs are alike)."""
    thigh_inertia, shin_inertia = ball_bending_inertias()[:2]
    rows = [
        f"Bending inertia about a ball (kg m^2): thigh {thigh_inertia:.4g}, shin {shin_inertia:.4g}. Ant period:"
        " `flexsuite.entities.ant.ball_period`, the level table's geometric ladder compressed to"
        f" {ball_period(LEVELS[1]):.2f}-{ball_period(LEVELS[-1]):.2f} s.",
        "",
        "| level | table period (s) | ant period (s) | k thigh (N m/rad) | b thigh (N m s/rad) | k shin (N m/rad)"
        " | b shin (N m s/rad) |",
        "|---|---|---|---|---|---|---|",
        "| 0 | rigid | rigid | - | - | - | - |",
    ]
    for level in LEVELS[1:]:
        (k_thigh, b_thigh), (k_shin, b_shin) = ball_spring_constants(level)[:2]
        rows.append(f"| {level.level} | {level.period:.4f} | {ball_period(level):.4f} | {k_thigh:.4g}"
                    f" | {b_thigh:.4g} | {k_shin:.4g} | {b_shin:.4g} |")
    return "\n".join(rows)


def ant_dynamics_markdown() -> str:
    """The ant's ball joints measured per level: free bending (torso held), peak bends, time at the stop."""
    rows = [
        f"Stop at {BALL_STOP} rad; \"near\" is within 10% of it. Free bending: every ball released from a"
        f" {ant_dynamics.RELEASE_BEND} rad bend, torso held in the air, no gravity, no torque (thigh and shin"
        " balls move in one mode). Peaks over every ball in `walk` (seed 0): a 0.1 s full-torque pulse of all"
        " motors, then 1 s; 200 steps of bang-bang at the measured period (half-period in control steps;"
        " at least 1: the stiff levels' periods are shorter than 2 steps); 200 steps of the reference trot."
        " Standing height: the torso centre after 10 s with no torque (the healthy band starts at 0.28 m).",
        "",
        "| level | ant period (s) | measured period (s) | measured damping ratio | peak bend, pulse (rad)"
        " | bang-bang half-period (steps) | peak bend, bang-bang (rad) | peak bend, trot (rad)"
        " | near the stop, bang-bang | near the stop, trot | standing height (m) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        f"| 0 | rigid | - | - | 0 | - | 0 | 0 | 0 | 0 | {ant_dynamics.standing_height(0):.3f} |",
    ]
    for level in LEVELS[1:]:
        thigh, _ = ant_dynamics.free_bending(level.level)
        bends = ant_dynamics.bend_summary(level.level)
        rows.append(
            f"| {level.level} | {ball_period(level):.4f} | {thigh.period:.4f} | {thigh.damping_ratio:.3f}"
            f" | {bends['pulse']:.3f} | {ant_dynamics.resonant_half_period(level.level)} | {bends['resonant']:.3f}"
            f" | {bends['trot']:.3f} | {bends['resonant_near_stop']:.0%} | {bends['trot_near_stop']:.0%}"
            f" | {ant_dynamics.standing_height(level.level):.3f} |")
    return "\n".join(rows)


ANT_REFERENCE_LEVELS = (0, 4, 8)
ANT_REFERENCE_EPISODES = 3


def ant_references_markdown() -> str:
    """Mean return, distance and length of the zero, random and trot references at a few levels."""
    rows = [
        f"Means over {ANT_REFERENCE_EPISODES} episodes (seed 0; early termination on) of"
        " `flexsuite.measure.baselines.reference_scores`.",
        "",
        "| level | policy | return | forward distance (m) | episode length (steps) |",
        "|---|---|---|---|---|",
    ]
    for level in ANT_REFERENCE_LEVELS:
        for name, score in reference_scores("flex_ant", "walk", level, ANT_REFERENCE_EPISODES, seed=0).items():
            rows.append(f"| {level} | {name} | {score['return']:.1f} | {score['forward_progress']:.2f}"
                        f" | {score['length']:.0f} |")
    return "\n".join(rows)


def observations_markdown() -> str:
    """Every observation per task and sensor set, with the channels constant by construction (declared by the
    entity, `flexsuite.sensors.constant_channels`)."""
    rows = ["| task | sensors | observation | shape | constant channels |", "|---|---|---|---|---|"]
    for domain, task in suite.ALL_TASKS:
        for sensors in SENSOR_SETS:
            env = suite.load(domain, task, task_kwargs=dict(sensors=sensors, random=0))
            constant = constant_channels(env)
            for name, array_spec in env.observation_spec().items():
                indices = ", ".join(map(str, constant.get(name, ()))) or "-"
                rows.append(f"| {domain}/{task} | {sensors} | `{name}` | {array_spec.shape} | {indices} |")
    return "\n".join(rows)


GENERATED_START = "<!-- generated by `python -m flexsuite.measure.report --write docs/tasks.md`: do not edit below -->"
GENERATED_END = "<!-- end of generated tables -->"


# The generated sections, robot by robot: (heading, function returning the Markdown). A robot's measured
# dynamics go in its own entries (the arm's from `flexsuite.measure.dynamics`); add the ant's beside its springs.
ARM_SECTIONS: tuple[tuple[str, Callable[[], str]], ...] = (
    ("The arm of the current tasks version", arm_design_markdown),
    ("Flexibility levels of the arm (read back from the compiled models)", levels_markdown),
    ("Measured dynamics of the arm", arm_dynamics_markdown),
)
ANT_SECTIONS: tuple[tuple[str, Callable[[], str]], ...] = (
    ("Ball-joint springs of the ant", ant_springs_markdown),
    ("Ball-joint dynamics of the ant (measured)", ant_dynamics_markdown),
    ("Reference scores of the ant", ant_references_markdown),
)
TASK_SECTIONS: tuple[tuple[str, Callable[[], str]], ...] = (
    ("Observations per task and sensor set", observations_markdown),
    ("The bend in the arm tasks' inputs (`task_inputs`)", task_inputs_markdown),
)


def generated_markdown() -> str:
    """The generated part of docs/tasks.md, between `GENERATED_START` and `GENERATED_END`."""
    sections = [part for heading, make in (*ARM_SECTIONS, *ANT_SECTIONS, *TASK_SECTIONS)
                for part in (f"### {heading}", make())]
    return "\n\n".join([GENERATED_START, *sections, GENERATED_END])


EFFECTS_START = ("<!-- generated by `python -m flexsuite.measure.report --effects --write docs/tasks.md`: do not edit"
                 " below -->")
EFFECTS_END = "<!-- end of generated control effects -->"
EFFECTS_EPISODES = 100


def effects_markdown(episodes: int = EFFECTS_EPISODES, seed: int = 0, version: int = TASKS_VERSION) -> str:
    """The control effects' block (`flexsuite.measure.control_effects`): the arm's criteria on ``stay`` and ``reach``
    and the thrower's, per level, every figure a mean over `episodes` seeded episodes +- its standard error."""
    parts = [EFFECTS_START,
             f"Tasks version {version}; {episodes} episodes per figure (seed {seed}; every policy plays the same"
             " episodes), mean +- standard error. keep: the rigid-tuned PD's margin over random as a share of"
             " its level-0 margin; recovers: the level-aware PD's gain over the rigid-tuned one as a share of the"
             " rigid-tuned one's loss since level 0 (- where there is no loss beyond twice its error). Peaks:"
             " the largest tip deflection and |bend| of each episode, averaged.",
             *(part for task in ("stay", "reach") for part in (
                 f"#### `flex_reacher/{task}`",
                 control_effects.arm_markdown(control_effects.arm_effects(task, episodes=episodes, seed=seed,
                                                                          version=version), task))),
             "#### `flex_thrower/throw`",
             control_effects.thrower_markdown(control_effects.thrower_effects(episodes=episodes, seed=seed,
                                                                            version=version)),
             EFFECTS_END]
    return "\n\n".join(parts)


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description="Print or rewrite the generated tables of docs/tasks.md.")
    parser.add_argument("--write", metavar="PATH", help="rewrite the generated block of this Markdown file")
    parser.add_argument("--effects", action="store_true",
                        help="the control effects' block instead (`flexsuite.measure.control_effects`; slow)")
    parser.add_argument("--episodes", type=int, default=EFFECTS_EPISODES, help="episodes per figure (--effects)")
    args = parser.parse_args(argv)
    if args.effects:
        generated, markers = effects_markdown(args.episodes), (EFFECTS_START, EFFECTS_END)
    else:
        generated, markers = generated_markdown(), (GENERATED_START, GENERATED_END)
    if args.write:
        with open(args.write, encoding="utf-8") as f:
            document = f.read()
        atomic.write_text(args.write, doc_tables.splice(document, generated, *markers))
    else:
        print(generated)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
