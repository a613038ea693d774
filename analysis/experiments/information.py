"""exp3's information jobs read back: the paper's Fig. 4 as a report section and a figure.

    lines = report_section(build_sweep("exp3", "laptop"), Path("logs"))   # Markdown; writes information.png
    fig = plot_information(information_rows(sweep, root), path)          # a matplotlib Figure

An information job (`analysis.experiments.work.information`) runs `flexsuite-mi`'s analysis of one robot at one
level: under a random policy, the mutual information in bits between each sensor set's whole observation
(task inputs included, as in the paper) and the end-effector position (the reacher's tip, the thrower's puck,
the ant's four feet) and the reward. Two numbers are read from it:

* the paper's: raw ASH with 50 bins and 7 grids (`ash50x7`, infotheory's estimator, "3 shifts" read as
  nreps = 3), which grows with the observation's dimension and in 5+ dimensions is mostly bias;
* the honest one: KSG (k = 3) less its whole-episode shuffle null, with its episode-block interval
  (docs/mutual_information.md: which number to quote); ASH less its null beside it in the table.

The section ranks the sensor sets by each number and reads them against the paper's claim (iii), that
learning is sensitive to the sensor choice and that more information does not mean better learning: per task
and level, does the set that carries the most information also learn best (exp3's best evaluation return,
the default ``tip`` task inputs, mean over seeds)?
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from analysis.experiments import layout, results, tables
from analysis.experiments.definitions import InformationSize
from analysis.experiments.sweep import Sweep
from flexsuite import atomic
from flexsuite.sensors import SENSOR_SETS

INFORMATION_PNG = "information.png"
TARGETS = ("end_effector", "reward")  # analysis.mi_cli.TARGETS: the figure's columns
TARGET_TEXT = {"end_effector": "end-effector position", "reward": "reward"}
RAW, HONEST = "raw", "honest"


def _labels() -> tuple[str, str]:
    """flexsuite-mi's labels of the paper's estimator and of KSG at its default settings (ash50x7, ksg3)."""
    from analysis import mi_cli

    parser = mi_cli._parser()
    bins, nreps, k = parser.get_default("bins")[0], parser.get_default("nreps")[0], parser.get_default("ksg_k")
    return f"ash{bins}x{2 * nreps + 1}", f"ksg{k}"


def mi_arguments(robot: str, task: str, level: int, size: InformationSize, seed: int) -> list[str]:
    """The `flexsuite-mi` command line of one information job (what `work.information` parses and runs)."""
    return ["--robot", robot, "--task", task, "--levels", str(level), "--samples", str(size.samples),
            "--null", str(size.null), "--boot", str(size.boot), "--ksg-samples", str(size.ksg_samples),
            "--ksg-null", str(size.ksg_null), "--ksg-boot", str(size.ksg_boot), "--seed", str(seed), "--quiet",
            "--no-figure"]


def information_rows(sweep: Sweep, root: Path) -> list[dict]:
    """The rows of every finished information job (`flexsuite-mi`'s fields; NaN read back as None), in job
    order."""
    out = []
    for job in layout.jobs(sweep, root):
        if job.kind == "information" and job.done:
            out += results.read(job.result, "information")["rows"]
    return out


def _index(rows: Sequence[dict]) -> dict[tuple, dict]:
    return {(r["robot"], r["level"], r["sensors"], r["target"], r["label"]): r for r in rows}


def _value(row: dict | None, field: str) -> float:
    value = None if row is None else row.get(field)
    return math.nan if value is None else float(value)


def _sensor_sets(rows: Sequence[dict]) -> list[str]:
    present = {r["sensors"] for r in rows}
    return [s for s in SENSOR_SETS if s in present]


def ranking(rows: Sequence[dict], robot: str, level: int, target: str, which: str) -> list[str]:
    """The sensor sets, most information first, by the paper's raw ASH number (`which` = "raw") or by KSG
    less its null ("honest"); sets without that number are left out."""
    raw, honest = _labels()
    label, field = (raw, "estimate") if which == RAW else (honest, "corrected")
    index = _index(rows)
    values = {s: _value(index.get((robot, level, s, target, label)), field) for s in _sensor_sets(rows)}
    return sorted((s for s, v in values.items() if not math.isnan(v)), key=lambda s: -values[s])


def _ranked(rows, robot, level, target, which) -> str:
    order = ranking(rows, robot, level, target, which)
    if which == HONEST and len(order) > 1:
        index, label = _index(rows), _labels()[1]
        first, second = (index[(robot, level, s, target, label)] for s in order[:2])
        if first["ci_low"] is not None and second["ci_high"] is not None and first["ci_low"] <= second["ci_high"]:
            return " > ".join(order) + " (the first two's intervals overlap)"
    return " > ".join(order) or "-"


def _bits(row: dict | None, field: str, interval: bool = False) -> str:
    value = _value(row, field)
    if math.isnan(value):
        return "-"
    text = f"{value:.2f}"
    if interval and row.get("ci_low") is not None:
        text += f" [{row['ci_low']:.2f}, {row['ci_high']:.2f}]"
    return text


def plot_information(rows: Sequence[dict], path: Path | str | None = None):
    """Fig. 4 as grouped bars: one row of panels per robot, one panel per target (end-effector position,
    reward); per level a group of two bars per sensor set (its colour, `analysis.figure.colour`): the paper's
    raw ASH number (light, hatched) and KSG less its shuffle null (solid, with its interval as whiskers), in
    bits on one axis. Returns the `matplotlib.figure.Figure` (its axes in robot, target order; per panel two
    `BarContainer`s per sensor set, raw then corrected, one bar per level); writes it to `path` if given."""
    import numpy as np
    from matplotlib.patches import Patch

    from analysis.experiments.figures import pyplot
    from analysis.figure import colour, title

    plt = pyplot()
    raw, honest = _labels()
    robots = list(dict.fromkeys(r["robot"] for r in rows))
    if not robots:
        raise ValueError("no information rows to plot")
    sensors = _sensor_sets(rows)
    index = _index(rows)
    fig, axes = plt.subplots(len(robots), len(TARGETS), figsize=(5.5 * len(TARGETS), 3.4 * len(robots)),
                             squeeze=False)
    width = 0.8 / (2 * len(sensors))
    for axes_row, robot in zip(axes, robots, strict=True):
        levels = sorted({r["level"] for r in rows if r["robot"] == robot})
        x = np.arange(len(levels), dtype=float)
        for ax, target in zip(axes_row, TARGETS, strict=True):
            for j, s in enumerate(sensors):
                got_raw = [index.get((robot, lv, s, target, raw)) for lv in levels]
                got = [index.get((robot, lv, s, target, honest)) for lv in levels]
                left = x - 0.4 + width / 2 + 2 * j * width
                ax.bar(left, [_value(r, "estimate") for r in got_raw], width, color=colour(s), alpha=0.3,
                       hatch="///", edgecolor=colour(s), linewidth=0.8)
                corrected = np.array([_value(r, "corrected") for r in got])
                low, high = np.array([_value(r, "ci_low") for r in got]), np.array([_value(r, "ci_high") for r in got])
                whiskers = np.nan_to_num(np.stack([corrected - low, high - corrected]), nan=0.0).clip(min=0.0)
                ax.bar(left + width, corrected, width, color=colour(s), yerr=whiskers, capsize=2,
                       error_kw={"elinewidth": 0.8, "ecolor": "black"})
            ax.axhline(0.0, color="black", linewidth=0.6)
            ax.set_xticks(x, [f"level {lv}" for lv in levels])
            ax.set_ylabel("bits")
            ax.set_title(f"{title(robot)}: I(observation; {TARGET_TEXT[target]})", fontsize=10)
            ax.grid(axis="y", alpha=0.3)
    handles = [Patch(color=colour(s), label=s) for s in sensors]
    handles += [Patch(facecolor="white", edgecolor="grey", hatch="///", label=f"raw {raw} (the paper's number)"),
                Patch(facecolor="grey", label=f"{honest} less its shuffle null, with its interval")]
    fig.legend(handles=handles, loc="upper center", ncol=len(handles), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / (3.4 * len(robots))))
    if path is not None:
        atomic.savefig(fig, path, dpi=110)
    return fig


def _learning(sweep: Sweep, root: Path) -> dict[tuple, list[tuple[str, float, float | None]]]:
    """Per (domain, task, level): (sensors, mean best evaluation return, its 95% CI half-width) of the runs
    with the default ``tip`` task inputs, best first (exp3's table, exp1's ``angles`` rows in it)."""
    out: dict[tuple, list] = {}
    for row in tables.aggregate(tables.rows(sweep, root)):
        if row["task_inputs"] == "tip" and row["best_eval_return_mean"] is not None:
            out.setdefault((row["domain"], row["task"], row["level"]), []).append(
                (row["sensors"], row["best_eval_return_mean"], row["best_eval_return_ci95"]))
    return {key: sorted(v, key=lambda t: -t[1]) for key, v in out.items()}


def _claim_lines(sweep: Sweep, root: Path, rows: Sequence[dict]) -> list[str]:
    learning = _learning(sweep, root)
    head = ["task", "level", "learns best (best eval return, mean +- CI)", "end effector: most by raw",
            "most by corrected", "reward: most by raw", "most by corrected"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    agree = {(t, w): 0 for t in TARGETS for w in (RAW, HONEST)}
    cells = 0
    for (domain, task, level), learned in learning.items():
        if not any(r["robot"] == domain and r["level"] == level for r in rows):
            continue
        tops = {(t, w): (ranking(rows, domain, level, t, w) or ["-"])[0] for t in TARGETS for w in (RAW, HONEST)}
        best = " > ".join(f"{s} {m:.1f}" + ("" if ci is None else f" +- {ci:.1f}") for s, m, ci in learned)
        complete = len(learned) == len(_sensor_sets(rows))
        if complete:
            cells += 1
            for key, top in tops.items():
                agree[key] += top == learned[0][0]
        lines.append(f"| {domain}/{task} | {level} | {best}{'' if complete else ' (not every set yet)'} | "
                     + " | ".join(tops[(t, w)] for t in TARGETS for w in (RAW, HONEST)) + " |")
    if len(lines) == 2:
        return ["No task has both learning results and information results yet: claim (iii) cannot be read."]
    lines.append("")
    if cells:
        lines.append(f"Of {cells} (task, level) cells with every sensor set trained, the set that learns best is "
                     "the one with the most information about the end effector in "
                     f"{agree['end_effector', RAW]} by the raw number and {agree['end_effector', HONEST]} by the "
                     f"corrected one; about the reward in {agree['reward', RAW]} and {agree['reward', HONEST]}. "
                     "Learning means here are over seeds; when their intervals overlap the best set is not "
                     "settled.")
    return lines


def report_section(sweep: Sweep, root: Path) -> list[str]:
    """The ``## Information (Fig. 4)`` section of a sweep's report.md, as Markdown lines: what was measured at
    which size, the table of the paper's raw ASH and the corrected estimates with intervals per robot, level,
    sensor set and target, the sensor sets ranked by each, claim (iii) read against exp3's learning results,
    and the figure (written to the sweep's folder as `INFORMATION_PNG`). Says what is missing when some or
    all of the information results are."""
    root = Path(root)
    lines = ["## Information (Fig. 4)", ""]
    size = sweep.scale.information
    if not sweep.information:
        why = "the experiment has none" if not sweep.experiment.information else \
            f"scale {sweep.scale.name} does not size them"
        return [*lines, f"No information jobs in {sweep.experiment.name} at scale {sweep.scale.name} ({why})."]
    raw, honest = _labels()
    jobs = [job for job in layout.jobs(sweep, root) if job.kind == "information"]
    done = [job for job in jobs if job.done]
    robot, task, level = sweep.information[0]
    example = " ".join(mi_arguments(robot, task, level, size, 0))
    lines += [f"Under a random policy, per robot and level, the mutual information (bits) between each sensor "
              "set's whole observation (task inputs included, as in the paper) and the end-effector position "
              "(the reacher's tip, the thrower's puck, the ant's four feet) and the reward: `flexsuite-mi`'s "
              f"analysis, {size.samples} samples per level ({size.samples // 200} episodes of 200 steps), "
              f"{size.null} whole-episode shuffles and {size.boot} bootstrap resamples for ASH, KSG on at most "
              f"{size.ksg_samples} of the samples with {size.ksg_null} shuffles and {size.ksg_boot} half-samples "
              f"({size.reason}). One job is `flexsuite-mi {example}`.", "",
              f"raw {raw} is the paper's number (infotheory's ASH, 50 bins, 3 shifts); in 5+ dimensions it is "
              "mostly bias and grows with the observation's dimension, so it cannot rank sensor sets of "
              f"different size. corrected is the estimate less its whole-episode shuffle null, with its "
              f"episode-block interval; {honest} corrected is the number to quote (docs/mutual_information.md).",
              "", f"- information: {len(done)} of {len(jobs)} done"]
    missing = [job.key + (f" (failed: {(results.read_if_sound(job.failure, 'failure') or {}).get('error', '')})"
                          if job.failure.exists()
                          else "") for job in jobs if not job.done]
    if missing:
        lines.append(f"- missing: {', '.join(missing)}")
    rows = information_rows(sweep, root)
    if not rows:
        return [*lines, "", "No information results yet."]
    index = _index(rows)
    head = ["robot", "level", "target", "sensors", "dims", f"raw {raw} (paper)", f"{raw} corrected [CI]",
            f"{honest} corrected [CI]"]
    lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    cells = sorted({(r["robot"], r["level"], r["target"]) for r in rows},
                   key=lambda c: ([r["robot"] for r in rows].index(c[0]), c[1], TARGETS.index(c[2])))
    for robot, level, target in cells:
        for s in _sensor_sets(rows):
            a, k = index.get((robot, level, s, target, raw)), index.get((robot, level, s, target, honest))
            some = a or k
            if some is None:
                continue
            lines.append(f"| {robot} | {level} | {target} | {s} | {some['x_dims']}x{some['y_dims']} | "
                         f"{_bits(a, 'estimate')} | {_bits(a, 'corrected', True)} | {_bits(k, 'corrected', True)} |")
    lines += ["", "Sensor sets ranked, most information first:", "",
              f"| robot | level | target | by raw {raw} (paper) | by {honest} corrected |", "|---|---|---|---|---|"]
    for robot, level, target in cells:
        lines.append(f"| {robot} | {level} | {target} | {_ranked(rows, robot, level, target, RAW)} | "
                     f"{_ranked(rows, robot, level, target, HONEST)} |")
    first = {w: sum((ranking(rows, *cell, w) or [""])[0] == "both" for cell in cells) for w in (RAW, HONEST)}
    lines += ["", f"The paper's reading, more sensors carry more information (`both` first): by the raw number in "
              f"{first[RAW]} of {len(cells)} (robot, level, target) cells, by {honest} corrected in {first[HONEST]}."]
    lines += ["", "Claim (iii): does the sensor set that carries the most information also learn best? (the "
              "paper: more information with more sensors is not indicative of better performance)", ""]
    lines += _claim_lines(sweep, root, rows)
    import matplotlib.pyplot as plt

    plt.close(plot_information(rows, sweep.folder(root) / INFORMATION_PNG))
    lines += ["", f"![{INFORMATION_PNG}]({INFORMATION_PNG})"]
    return lines
