"""Tables for `docs/tasks.md`, computed from the models themselves (so the docs cannot drift).

    python -m flexsuite.report                          # prints the generated tables as Markdown
    python -m flexsuite.report --write docs/tasks.md    # rewrites the generated block of the docs
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from flexsuite import ant_dynamics, suite
from flexsuite.entities.ant import BALL_STOP, ball_bending_inertias, ball_period, ball_spring_constants
from flexsuite.levels import LEVELS, FlexLevel
from flexsuite.sensors import SENSOR_SETS
from flexsuite.tasks.ant_gait import ant_reference_scores

PULSE_STEPS = 5  # control steps of full torque (0.1 s at 0.02 s per step)
SETTLE_STEPS = 50  # control steps observed after the pulse starts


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


def compiled_arm_spring(level: FlexLevel) -> CompiledSpring | None:
    """Reads the arm's pseudo-joint stiffness and damping back from the compiled model (None if rigid)."""
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=level.level, random=0))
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


def pulse_response(level: int, pulse_steps: int = PULSE_STEPS, steps: int = SETTLE_STEPS) -> dict[str, float]:
    """Peak pseudo-joint bend (radians) and tip deflection (metres) after a full-torque base pulse.

    The arm starts at rest (seed 0 of `stay`), the base motor gets ctrl = +1 for `pulse_steps` control
    steps and 0 after, and the peaks are taken over `steps` control steps.
    """
    env = suite.load("flex_reacher", "stay", task_kwargs=dict(flex=level, random=0))
    env.reset()
    peak_bend = peak_deflection = 0.0
    for i in range(steps):
        env.step(np.array([1.0 if i < pulse_steps else 0.0]))
        diagnostics = env.task.diagnostics(env.physics)
        peak_bend = max(peak_bend, float(np.max(np.abs(diagnostics["pseudo_joint_angles"]))))
        peak_deflection = max(peak_deflection, float(diagnostics["tip_deflection"]))
    return {"peak_bend": peak_bend, "peak_tip_deflection": peak_deflection}


def levels_markdown() -> str:
    rows = [
        "| level | natural period (s) | damping ratio | timeconst (s) | stiffness k (N m/rad)"
        " | damping b (N m s/rad) | effective inertia (kg m^2) | compiled period (s)"
        " | peak bend, 0.1 s pulse (rad) | peak tip deflection (mm) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for level in LEVELS:
        response = pulse_response(level.level)
        spring = compiled_arm_spring(level)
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
        " `flexsuite.tasks.ant_gait.ant_reference_scores`.",
        "",
        "| level | policy | return | forward distance (m) | episode length (steps) |",
        "|---|---|---|---|---|",
    ]
    for level in ANT_REFERENCE_LEVELS:
        for name, score in ant_reference_scores(level, ANT_REFERENCE_EPISODES, seed=0).items():
            rows.append(f"| {level} | {name} | {score['return']:.1f} | {score['distance']:.2f}"
                        f" | {score['steps']:.0f} |")
    return "\n".join(rows)


def observations_markdown() -> str:
    rows = ["| task | sensors | observation | shape |", "|---|---|---|---|"]
    for domain, task in suite.ALL_TASKS:
        for sensors in SENSOR_SETS:
            spec = suite.load(domain, task, task_kwargs=dict(sensors=sensors, random=0)).observation_spec()
            for name, array_spec in spec.items():
                rows.append(f"| {domain}/{task} | {sensors} | `{name}` | {array_spec.shape} |")
    return "\n".join(rows)


GENERATED_START = "<!-- generated by `python -m flexsuite.report --write docs/tasks.md`: do not edit below -->"
GENERATED_END = "<!-- end of generated tables -->"


def generated_markdown() -> str:
    """The generated part of docs/tasks.md, between `GENERATED_START` and `GENERATED_END`."""
    return "\n\n".join([
        GENERATED_START,
        "### Flexibility levels of the arm (read back from the compiled models)",
        levels_markdown(),
        "### Ball-joint springs of the ant",
        ant_springs_markdown(),
        "### Ball-joint dynamics of the ant (measured)",
        ant_dynamics_markdown(),
        "### Reference scores of the ant",
        ant_references_markdown(),
        "### Observations per task and sensor set",
        observations_markdown(),
        GENERATED_END,
    ])


def splice(document: str, generated: str) -> str:
    """Replaces the generated block of `document` (or appends one) with `generated`."""
    if GENERATED_START in document and GENERATED_END in document:
        head = document[: document.index(GENERATED_START)]
        tail = document[document.index(GENERATED_END) + len(GENERATED_END):]
        return head + generated + tail
    return document.rstrip("\n") + "\n\n" + generated + "\n"


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description="Print or rewrite the generated tables of docs/tasks.md.")
    parser.add_argument("--write", metavar="PATH", help="rewrite the generated block of this Markdown file")
    args = parser.parse_args(argv)
    generated = generated_markdown()
    if args.write:
        with open(args.write, encoding="utf-8") as f:
            document = f.read()
        with open(args.write, "w", encoding="utf-8") as f:
            f.write(splice(document, generated))
    else:
        print(generated)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
