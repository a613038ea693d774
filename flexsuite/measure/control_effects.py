"""What flexibility does to control, measured on the compiled tasks: the criteria a tasks version's arm and
thrower were designed to meet (docs/tasks.md, "Version 2: flexibility that matters to control").

    python -m flexsuite.measure.control_effects --version 2 --episodes 100            # the criteria per level
    python -m flexsuite.measure.control_effects --episodes 40 --motor-gear 0.03 --damping-ratio 0.01 --flex 0,8
                                                     # a candidate: version 2 with other parameters

The arm (`arm_effects`), per level, with `flexsuite.measure.baselines`' references playing the same seeded episodes:

* the rigid-tuned controller (``pd_rigid``: level 0's PD gains at every level) keeps ``keep`` of its level-0
  margin over random: ``(R(level) - random(level)) / (R(0) - random(0))``, on ``stay`` and ``reach``;
* the level-aware controller (``pd``: the PD re-tuned at the level) ``recovers`` a share of the rigid-tuned
  controller's loss: ``(pd(level) - pd_rigid(level)) / (pd_rigid(0) - pd_rigid(level))``;
* the peak tip deflection (metres, where the tip is from where a rigid arm's would be) and the peak bend
  (radians, against the pseudo-joint's stop) of each over the episodes.

The thrower (`thrower_effects`), per level: the constant actions, the best single switch, the aimed throw
(the best scripted throw) and level 0's aimed throw replayed, with their ratios.

Every figure is a mean over episodes with its standard error (`Estimate`); a ratio's standard error comes
from its parts' by first-order propagation (the parts are treated as independent). `equal_share_periods`
turns a measured curve of ``keep`` against the spring's period into a ladder whose levels each lose a
comparable share (how version 2's periods were chosen).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from flexsuite import rollout, versions
from flexsuite.argtypes import add_flex
from flexsuite.levels import VALID_LEVELS
from flexsuite.measure import baselines


@dataclasses.dataclass(frozen=True)
class Estimate:
    """A mean and its standard error (same units)."""

    mean: float
    se: float

    @classmethod
    def of(cls, values: Sequence[float]) -> Estimate:
        values = np.asarray(values, dtype=float)
        return cls(float(values.mean()), float(values.std() / math.sqrt(len(values))) if len(values) > 1 else 0.0)

    def __str__(self) -> str:
        return f"{self.mean:.3g} +- {self.se:.2g}"


def ratio(numerator: Estimate, denominator: Estimate) -> Estimate:
    """``numerator / denominator`` with first-order propagated standard error (independent parts)."""
    value = numerator.mean / denominator.mean
    se = abs(value) * math.hypot(numerator.se / numerator.mean if numerator.mean else 0.0,
                                 denominator.se / denominator.mean)
    return Estimate(value, se)


def difference(a: Estimate, b: Estimate) -> Estimate:
    """``a - b`` with the standard errors added in quadrature."""
    return Estimate(a.mean - b.mean, math.hypot(a.se, b.se))


def policy_effects(domain: str, task: str, level: int, policy: str, episodes: int, seed: int = 0,
                   version: int = versions.TASKS_VERSION) -> dict[str, Estimate]:
    """One reference policy of `flexsuite.measure.baselines` on `episodes` seeded episodes: ``return``, ``success``
    (where the task has it), ``peak_deflection`` (metres: the largest tip deflection of each episode, over
    control steps) and ``peak_bend`` (radians: the largest |pseudo-joint angle|), and the task's result
    measure (``puck_displacement`` for the thrower, metres)."""
    factories = baselines.BASELINES[domain, task].for_version(version)
    if policy not in factories:
        raise ValueError(f"no policy {policy!r} for {domain}/{task} in version {version}; valid: {list(factories)}")
    env = baselines._load(domain, task, level, seed, version)
    act = factories[policy](env, level, seed)
    rows: dict[str, list[float]] = {"return": [], "peak_deflection": [], "peak_bend": []}
    peaks = {"peak_deflection": 0.0, "peak_bend": 0.0}

    def track(timestep, action) -> None:
        if action is None:
            peaks.update(peak_deflection=0.0, peak_bend=0.0)
            return
        diagnostics = env.task.diagnostics(env.physics)
        peaks["peak_deflection"] = max(peaks["peak_deflection"], float(diagnostics["tip_deflection"]))
        peaks["peak_bend"] = max(peaks["peak_bend"], float(np.max(np.abs(diagnostics["pseudo_joint_angles"]))))

    for _ in range(episodes):
        result = rollout.run_episode(env, act, on_step=track)
        rows["return"].append(result.episode_return)
        for key, value in peaks.items():
            rows[key].append(value)
        if result.success is not None:
            rows.setdefault("success", []).append(float(result.success))
        for key, value in result.outcomes.items():
            rows.setdefault(key, []).append(value)
    return {key: Estimate.of(values) for key, values in rows.items()}


ARM_POLICIES = ("random", "pd_rigid", "pd")


def arm_effects(task: str, levels: Sequence[int] = VALID_LEVELS, episodes: int = 100, seed: int = 0,
                version: int = versions.TASKS_VERSION) -> list[dict]:
    """Per level of `levels` (level 0 is measured too: the reference of ``keep``): ``level``, each of
    `ARM_POLICIES`' `policy_effects` (under its name), ``keep`` (the rigid-tuned controller's share of its
    level-0 margin over random), ``recovers`` (the level-aware controller's share of the rigid-tuned one's
    loss; None where there is no loss)."""
    measured = {level: {name: policy_effects("flex_reacher", task, level, name, episodes, seed, version)
                        for name in ARM_POLICIES} for level in sorted({0, *levels})}
    base = measured[0]
    margin0 = difference(base["pd_rigid"]["return"], base["random"]["return"])
    rows = []
    for level in levels:
        m = measured[level]
        keep = ratio(difference(m["pd_rigid"]["return"], m["random"]["return"]), margin0)
        loss = difference(base["pd_rigid"]["return"], m["pd_rigid"]["return"])
        gain = difference(m["pd"]["return"], m["pd_rigid"]["return"])
        recovers = ratio(gain, loss) if loss.mean > 2 * loss.se and loss.mean > 0 else None
        rows.append({"level": level, **m, "keep": keep, "recovers": recovers})
    return rows


THROWER_POLICIES = ("aimed_throw", "aimed_throw_level0", "single_switch", "push_minus", "push_plus")


def thrower_effects(levels: Sequence[int] = VALID_LEVELS, episodes: int = 100, seed: int = 0,
                    version: int = versions.TASKS_VERSION) -> list[dict]:
    """Per level: each of `THROWER_POLICIES`' `policy_effects`, ``over_fixed`` (the aimed throw's return over
    the best of the constants and the single switch) and ``replay_keeps`` (level 0's aimed throw's return
    over the level's own)."""
    return [thrower_row(level, {name: policy_effects("flex_thrower", "throw", level, name, episodes, seed, version)
                                for name in THROWER_POLICIES}) for level in levels]


FIXED_THROWS = ("single_switch", "push_minus", "push_plus")  # the constant actions and the best single switch


def thrower_row(level: int, measured: dict[str, dict[str, Estimate]]) -> dict:
    """One `thrower_effects` row from each of `THROWER_POLICIES`' `policy_effects` at `level` (`measured`)."""
    fixed = max((measured[name]["return"] for name in FIXED_THROWS), key=lambda e: e.mean)
    return {"level": level, **measured, "over_fixed": ratio(measured["aimed_throw"]["return"], fixed),
            "replay_keeps": ratio(measured["aimed_throw_level0"]["return"], measured["aimed_throw"]["return"])}


def equal_share_periods(periods: Sequence[float], keeps: Sequence[float], count: int = 8) -> np.ndarray:
    """The periods (s) at which a measured, decreasing curve of ``keep`` against the period (`periods`
    increasing) reaches ``1 - (1 - keep_top) * l / count`` for l = 1..count, ``keep_top`` its value at the
    last period: a ladder whose levels each lose the same share (linear interpolation of the curve; its
    running minimum, so noise cannot make it rise)."""
    periods, keeps = np.asarray(periods, dtype=float), np.minimum.accumulate(np.asarray(keeps, dtype=float))
    targets = 1.0 - (1.0 - keeps[-1]) * np.arange(1, count + 1) / count
    return np.interp(-targets, -keeps, periods)


def candidate(base: int = versions.TASKS_VERSION, number: int = 0, **arm: object) -> versions.TaskDesign:
    """A `flexsuite.versions.TaskDesign` like version `base`'s with other `ArmDesign` fields (`arm`), as
    version `number` (for `flexsuite.versions.registered`)."""
    design = versions.design(base)
    return dataclasses.replace(design, version=number, arm=dataclasses.replace(design.arm, **arm))


def _fmt(value: Estimate | None, scale: float = 1.0) -> str:
    return "-" if value is None else f"{scale * value.mean:.2f} +- {scale * value.se:.2f}"


def arm_markdown(rows: list[dict], task: str) -> str:
    """A Markdown table of `arm_effects` rows."""
    lines = [f"| level | `{task}`: random | rigid-tuned PD | level-aware PD | keep (rigid-tuned) | recovers"
             " | success rigid / aware (%) | peak deflection rigid / aware (mm) | peak bend rigid / aware (rad) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['level']} | {_fmt(r['random']['return'])} | {_fmt(r['pd_rigid']['return'])}"
            f" | {_fmt(r['pd']['return'])} | {_fmt(r['keep'])} | {_fmt(r['recovers'])}"
            f" | {100 * r['pd_rigid']['success'].mean:.0f} / {100 * r['pd']['success'].mean:.0f}"
            f" | {1000 * r['pd_rigid']['peak_deflection'].mean:.0f} / {1000 * r['pd']['peak_deflection'].mean:.0f}"
            f" | {r['pd_rigid']['peak_bend'].mean:.2f} / {r['pd']['peak_bend'].mean:.2f} |")
    return "\n".join(lines)


def thrower_markdown(rows: list[dict]) -> str:
    """A Markdown table of `thrower_effects` rows."""
    lines = ["| level | aimed throw | level 0's aimed throw | single switch | push -1 | push +1 | aimed / best fixed"
             " | level 0's / own | aimed throw distance (m) | success aimed (%) | peak bend aimed (rad) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['level']} | {_fmt(r['aimed_throw']['return'])} | {_fmt(r['aimed_throw_level0']['return'])}"
            f" | {_fmt(r['single_switch']['return'])} | {_fmt(r['push_minus']['return'])}"
            f" | {_fmt(r['push_plus']['return'])} | {_fmt(r['over_fixed'])} | {_fmt(r['replay_keeps'])}"
            f" | {_fmt(r['aimed_throw']['puck_displacement'])} | {100 * r['aimed_throw']['success'].mean:.0f}"
            f" | {r['aimed_throw']['peak_bend'].mean:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m flexsuite.measure.control_effects",
                                     description="The control criteria of a tasks version (or a candidate).")
    parser.add_argument("--version", type=int, choices=versions.VERSIONS, default=versions.TASKS_VERSION)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    add_flex(parser, "flexibility levels 0..8, as flexsuite-train takes them (0-8, 0,4,8); default all")
    parser.add_argument("--tasks", nargs="+", default=["stay", "reach", "throw"], choices=["stay", "reach", "throw"])
    for name, unit in (("motor_gear", "N m"), ("base_armature", "kg m^2"), ("damping_ratio", "1"),
                       ("stop", "rad"), ("stop_timeconst", "s")):
        parser.add_argument(f"--{name.replace('_', '-')}", type=float, default=None,
                            help=f"a candidate's {name} ({unit}), else the version's")
    parser.add_argument("--periods", type=float, nargs=8, default=None, help="a candidate's periods (s), levels 1..8")
    args = parser.parse_args(argv)
    levels = VALID_LEVELS if args.flex is None else args.flex
    changes = {name: getattr(args, name) for name in ("motor_gear", "base_armature", "damping_ratio", "stop",
                                                      "stop_timeconst") if getattr(args, name) is not None}
    if args.periods is not None:
        changes["periods"] = tuple(args.periods)

    def report(version: int) -> None:
        for task in args.tasks:
            if task == "throw":
                print(thrower_markdown(thrower_effects(levels, args.episodes, args.seed, version)), flush=True)
            else:
                print(arm_markdown(arm_effects(task, levels, args.episodes, args.seed, version), task), flush=True)

    if changes:
        number = max(versions.DESIGNS) + 1
        with versions.registered(candidate(args.version, number, **changes)):
            report(number)
    else:
        report(args.version)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
