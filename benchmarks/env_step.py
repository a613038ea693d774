"""Control steps per second of every flexsuite task, beside dm_control's reacher and raw mj_step.

    python -m benchmarks.env_step [--steps 4000] [--repeats 5] [--randomise]
    python -m benchmarks.env_step --versions [--steps 4000] [--repeats 5]

For each task at levels 0 and 8 it measures, in the same run: the `dm_env` step time of the flexsuite task
(random actions, resets included), the raw `mujoco.mj_step` time of one physics substep of the same model,
the step time of `dm_control.suite.load("reacher", "easy")` (1 substep per control step), and the same
flexsuite task stepped by composer's own substep loop (``stock_composer_stepping=True``). The budget of
a flexsuite arm task is "dm_control's reacher step plus the raw cost of our extra substeps":
``budget = t_reacher + (n_substeps - 1) * t_raw_substep``; the goal is ``t_flexsuite / budget <= 1.5``.
Times are medians over `--repeats` repeats. ``--randomise`` adds a row per task, beside its fixed levels in the
same run, for the spring drawn every episode (``flex_range=(1, 8)``, `RANDOMISED`) and, on the arm tasks, a tip
payload drawn too (``payload_range``): the per-episode writes into the model's fields, what exp4 trains on.
``--versions`` instead times every task at levels 0 and 8 in tasks version 1 and in the current version
(`flexsuite.versions`), interleaved repeat by repeat, and prints the ratio of their step times.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import mujoco
import numpy as np
from dm_control import suite as dm_suite

from flexsuite import suite

# The randomised rows' task_kwargs: the level row's label, and the per-episode draws (payload on arm tasks only).
RANDOMISED = ("1to8", {"flex_range": (1, 8)})
ARM_PAYLOAD_RANGE = (0.0, 0.05)  # kg, a tip mass drawn per episode


def configurations(domain: str, randomise: bool) -> list[tuple[str, dict]]:
    """(level label, task_kwargs) of a task's rows: levels 0 and 8, then with `randomise` the spring drawn per
    episode (and a tip payload on the arm domains)."""
    rows = [(str(flex), {"flex": flex}) for flex in (0, 8)]
    if randomise:
        label, kwargs = RANDOMISED
        rows.append((label, dict(kwargs)))
        if domain != "flex_ant":
            rows.append((f"{label}+payload", {**kwargs, "payload_range": ARM_PAYLOAD_RANGE}))
    return rows


def env_step_seconds(env, steps: int, seed: int = 0) -> float:
    """Median-free single measurement: seconds per control step over `steps` random-action steps."""
    spec = env.action_spec()
    actions = np.random.RandomState(seed).uniform(spec.minimum, spec.maximum, size=(steps, *spec.shape))
    env.reset()
    start = time.perf_counter()
    for action in actions:
        if env.step(action).last():
            env.reset()
    return (time.perf_counter() - start) / steps


def raw_substep_seconds(physics, substeps: int) -> float:
    model, data = physics.model.ptr, physics.data.ptr
    start = time.perf_counter()
    mujoco.mj_step(model, data, substeps)
    return (time.perf_counter() - start) / substeps


def median_of(function, repeats: int) -> float:
    return statistics.median(function() for _ in range(repeats))


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def versions_table(steps: int, repeats: int) -> None:
    """Prints, per task and level 0 and 8, the control steps/s of tasks version 1 and of the current one and
    the ratio of their step times (median of interleaved pairs, so a change of load moves both)."""
    from flexsuite.versions import TASKS_VERSION

    print(f"| task | level | version 1 steps/s | version {TASKS_VERSION} steps/s | step time, version {TASKS_VERSION}"
          " / version 1 |")
    print("|---|---|---|---|---|")
    for domain, task in suite.ALL_TASKS:
        for flex in (0, 8):
            old, new = (suite.load(domain, task, task_kwargs=dict(flex=flex, random=0, version=v))
                        for v in (1, TASKS_VERSION))
            pairs = [(env_step_seconds(old, steps), env_step_seconds(new, steps)) for _ in range(repeats)]
            t_old, t_new = (statistics.median(p[i] for p in pairs) for i in (0, 1))
            ratio = statistics.median(p[1] / p[0] for p in pairs)
            print(f"| {domain}/{task} | {flex} | {1 / t_old:,.0f} | {1 / t_new:,.0f} | {ratio:.2f} |", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--randomise", action="store_true",
                        help="also time each task with its spring (and the arm's payload) drawn every episode")
    parser.add_argument("--versions", action="store_true",
                        help="time tasks version 1 against the current version instead (levels 0 and 8)")
    args = parser.parse_args(argv)
    if args.versions:
        print(f"# {cpu_name()}, {os.cpu_count()} cores, mujoco {mujoco.__version__}, "
              f"{time.strftime('%Y-%m-%d')}, steps={args.steps} repeats={args.repeats}")
        versions_table(args.steps, args.repeats)
        return 0

    reacher = dm_suite.load("reacher", "easy", task_kwargs={"random": 0})
    t_reacher = median_of(lambda: env_step_seconds(reacher, args.steps), args.repeats)
    t_reacher_raw = median_of(lambda: raw_substep_seconds(reacher.physics, 20 * args.steps), args.repeats)
    print(f"# {cpu_name()}, {os.cpu_count()} cores, mujoco {mujoco.__version__}, "
          f"{time.strftime('%Y-%m-%d')}, steps={args.steps} repeats={args.repeats}")
    print(f"dm_control reacher/easy (at the start): {1 / t_reacher:,.0f} control steps/s (1 substep); "
          f"raw mj_step {1 / t_reacher_raw:,.0f} substeps/s")
    print("| task | level | control steps/s | composer's substep loop, steps/s | fused speed-up | substeps"
          " | raw substeps/s | dm_control reacher steps/s (same row) | budget steps/s | cost / budget |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for domain, task in suite.ALL_TASKS:
        for flex, kwargs in configurations(domain, args.randomise):
            env = suite.load(domain, task, task_kwargs=dict(kwargs, random=0))
            substeps = env.task.physics_steps_per_control_step
            # The baseline is measured again, interleaved with each row, so that a change of machine load
            # during the run moves both sides of the ratio.
            pairs = [(env_step_seconds(env, args.steps), env_step_seconds(reacher, args.steps))
                     for _ in range(args.repeats)]
            t_env = statistics.median(p[0] for p in pairs)
            t_row_reacher = statistics.median(p[1] for p in pairs)
            t_raw = median_of(lambda env=env, n=substeps: raw_substep_seconds(env.physics, n * args.steps),
                              args.repeats)
            stock = suite.load(domain, task, task_kwargs=dict(kwargs, random=0),
                               environment_kwargs={"stock_composer_stepping": True})
            t_stock = median_of(lambda env=stock: env_step_seconds(env, args.steps), args.repeats)
            budget = t_row_reacher + (substeps - 1) * t_raw
            print(f"| {domain}/{task} | {flex} | {1 / t_env:,.0f} | {1 / t_stock:,.0f} | {t_stock / t_env:.2f}"
                  f" | {substeps} | {1 / t_raw:,.0f} | {1 / t_row_reacher:,.0f} | {1 / budget:,.0f}"
                  f" | {t_env / budget:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
