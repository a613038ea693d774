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
from analysis.mi.spec import MISpec
from flexsuite import atomic
from flexsuite.sensors import SENSOR_SETS

INFORMATION_PNG = "information.png"
TARGETS = ("end_effector", "reward")  # analysis.mi.spec.TARGETS: the figure's columns
TARGET_TEXT = {"end_effector": "end-effector position", "reward": "reward"}
RAW, HONEST, BOUND = "raw", "honest", "bound"
WHICH = (RAW, HONEST, BOUND)
WHICH_TEXT = {RAW: "raw ASH (paper)", HONEST: "k-NN corrected", BOUND: "decoder bound"}
MARK_TEXT = {RAW: "raw", HONEST: "k-NN", BOUND: "bound"}  # Fig. 4's nesting marks under each level


def _labels(target: str = "end_effector") -> tuple[str, str, str]:
    """The row labels, at `analysis.mi.MISpec`'s defaults, of the paper's estimator (ash50x7), of the k-NN
    estimate of `target` (ksg3, or mksg3 where the reward's is the mixed KSG) and of the decoder bound
    (bound_mlp)."""
    spec = MISpec()
    return spec.ash_label(spec.bins[0], spec.nreps[0]), spec.knn_label(target), spec.bound_label()


def _label(which: str, target: str) -> tuple[str, str]:
    """(row label, field) of number `which` of `target`: the raw ASH estimate, or the corrected k-NN estimate
    or decoder bound (a bound is its own corrected value)."""
    raw, honest, bound = _labels(target)
    return {RAW: (raw, "estimate"), HONEST: (honest, "corrected"), BOUND: (bound, "corrected")}[which]


# the InformationSize fields an information job sets, each the MISpec field (and flexsuite-mi flag) of its name
SIZE_FIELDS = ("samples", "null", "boot", "ksg_samples", "ksg_null", "ksg_boot", "decoder_steps")


def information_spec(robot: str, task: str, level: int, size: InformationSize, seed: int) -> MISpec:
    """The `analysis.mi.MISpec` of one information job (what `work.information` analyses): `robot`'s rollouts
    of `task` at `level`, with the robot's own size (`InformationSize.for_robot`), every other setting at its
    default."""
    own = size.for_robot(robot)
    return MISpec(robots=(robot,), task=task, levels=(level,), seed=seed,
                  **{name: getattr(own, name) for name in SIZE_FIELDS})


def mi_arguments(robot: str, task: str, level: int, size: InformationSize, seed: int) -> list[str]:
    """The `flexsuite-mi` command line of one information job: the same analysis as `information_spec`'s
    (tests/test_mi_spec.py parses it back), without its figure."""
    own = size.for_robot(robot)
    sized = [word for name in SIZE_FIELDS for word in ("--" + name.replace("_", "-"), str(getattr(own, name)))]
    return ["--robot", robot, "--task", task, "--flex", str(level), *sized, "--seed", str(seed), "--quiet",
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


def nesting(rows: Sequence[dict], robot: str, level: int, target: str, which: str) -> tuple[str, str]:
    """The nesting check of number `which` in one cell (`analysis.mi.consistency.nesting_status`): whether
    ``both >= angles, imu`` holds, within the intervals, or is violated beyond them (the estimate biased there;
    a bound loose there, its decoder doing worse on the superset)."""
    from analysis.mi.consistency import nesting_status

    label, field = _label(which, target)
    index = _index(rows)
    values = {}
    for s in _sensor_sets(rows):
        r = index.get((robot, level, s, target, label))
        if r is not None:
            lo, hi = (math.nan, math.nan) if which == RAW else (_value(r, "ci_low"), _value(r, "ci_high"))
            values[s] = (_value(r, field), lo, hi)
    return nesting_status(values, lower_bound=which == BOUND)


def ranking(rows: Sequence[dict], robot: str, level: int, target: str, which: str) -> list[str]:
    """The sensor sets, most information first, by the paper's raw ASH number (`which` = "raw"), by the k-NN
    estimate less its null ("honest") or by the decoder bound ("bound"); sets without that number are left
    out, and every set where the number fails the nesting check beyond its intervals (`nesting`: it ranks
    nothing there)."""
    from analysis.mi.consistency import VIOLATED

    if which != RAW and nesting(rows, robot, level, target, which)[0] == VIOLATED:
        return []
    label, field = _label(which, target)
    index = _index(rows)
    values = {s: _value(index.get((robot, level, s, target, label)), field) for s in _sensor_sets(rows)}
    return sorted((s for s, v in values.items() if not math.isnan(v)), key=lambda s: -values[s])


def _ranked(rows, robot, level, target, which) -> str:
    from analysis.mi.consistency import VIOLATED

    status, note = nesting(rows, robot, level, target, which)
    if which != RAW and status == VIOLATED:
        return f"not ranked: {note}"
    order = ranking(rows, robot, level, target, which)
    if which != RAW and len(order) > 1:
        index, label = _index(rows), _label(which, target)[0]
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


def _mark(status: str) -> str:
    from analysis.mi.consistency import HOLDS, VIOLATED, WITHIN

    return {HOLDS: "ok", WITHIN: "~", VIOLATED: "X"}.get(status, "-")


def plot_information(rows: Sequence[dict], path: Path | str | None = None):
    """Fig. 4 as grouped bars: one row of panels per robot, one panel per target (end-effector position,
    reward); per level a group of three bars per sensor set (its colour, `analysis.figure.colour`): the paper's
    raw ASH number (light, hatched: it grows with the observation's dimension whatever the sensors carry), the
    k-NN estimate less its shuffle null (solid) and the cross-validated decoder lower bound (dark edge, dotted
    hatch), the last two with their intervals as whiskers, in bits on one axis. Under each level the nesting
    check ``both >= angles, imu`` of each number (`nesting`), e.g. "raw ok k-NN X bound ~": "ok" (holds), "~"
    (within the intervals) or "X" (violated: a k-NN estimate biased there, a bound whose decoder did worse on
    the superset; either ranks nothing). Returns the
    `matplotlib.figure.Figure` (its axes in robot, target order; per panel three `BarContainer`s per sensor
    set, raw, corrected, bound, one bar per level); writes it to `path` if given."""
    import numpy as np
    from matplotlib.patches import Patch

    from analysis.experiments.figures import pyplot
    from analysis.figure import colour, title

    plt = pyplot()
    robots = list(dict.fromkeys(r["robot"] for r in rows))
    if not robots:
        raise ValueError("no information rows to plot")
    sensors = _sensor_sets(rows)
    index = _index(rows)
    fig, axes = plt.subplots(len(robots), len(TARGETS), figsize=(6.0 * len(TARGETS), 3.8 * len(robots)),
                             squeeze=False)
    width = 0.8 / (3 * len(sensors))
    for axes_row, robot in zip(axes, robots, strict=True):
        levels = sorted({r["level"] for r in rows if r["robot"] == robot})
        x = np.arange(len(levels), dtype=float)
        for ax, target in zip(axes_row, TARGETS, strict=True):
            (raw, _), (honest, _), (bound, _) = (_label(w, target) for w in WHICH)
            for j, s in enumerate(sensors):
                left = x - 0.4 + width / 2 + 3 * j * width
                got_raw = [index.get((robot, lv, s, target, raw)) for lv in levels]
                ax.bar(left, [_value(r, "estimate") for r in got_raw], width, color=colour(s), alpha=0.3,
                       hatch="///", edgecolor=colour(s), linewidth=0.8)
                for offset, label, style in ((1, honest, {}), (2, bound, {"hatch": "..", "edgecolor": "black"})):
                    got = [index.get((robot, lv, s, target, label)) for lv in levels]
                    value = np.array([_value(r, "corrected") for r in got])
                    low = np.array([_value(r, "ci_low") for r in got])
                    high = np.array([_value(r, "ci_high") for r in got])
                    whiskers = np.nan_to_num(np.stack([value - low, high - value]), nan=0.0).clip(min=0.0)
                    ax.bar(left + offset * width, value, width, color=colour(s), yerr=whiskers, capsize=2,
                           linewidth=0.6, error_kw={"elinewidth": 0.8, "ecolor": "black"}, **style)
            ax.axhline(0.0, color="black", linewidth=0.6)
            ticks = [f"level {lv}\n" + " ".join(f"{MARK_TEXT[w]} {_mark(nesting(rows, robot, lv, target, w)[0])}"
                                                for w in WHICH) for lv in levels]
            ax.set_xticks(x, ticks, fontsize=8)
            ax.set_ylabel("bits")
            ax.set_title(f"{title(robot)}: I(observation; {TARGET_TEXT[target]})", fontsize=10)
            ax.grid(axis="y", alpha=0.3)
    raw, honest, bound = _labels()
    handles = [Patch(color=colour(s), label=s) for s in sensors]
    handles += [Patch(facecolor="white", edgecolor="grey", hatch="///", label=f"raw {raw} (paper; grows with dims)"),
                Patch(facecolor="grey", label="k-NN (KSG) less its shuffle null"),
                Patch(facecolor="grey", edgecolor="black", hatch="..", label=f"{bound} lower bound"),
                Patch(facecolor="white", label="under each level, both >= angles, imu by each number: "
                                               "ok holds, ~ within intervals, X violated")]
    fig.legend(handles=handles, loc="upper center", ncol=4, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.6 / (3.8 * len(robots))))
    if path is not None:
        atomic.savefig(fig, path, dpi=110)
    return fig


def _learning(sweep: Sweep, root: Path) -> tuple[str, dict[tuple, list[tuple[str, float, float | None]]]]:
    """The score's label, and per (domain, task, level): (sensors, mean score, its 95% CI half-width) of the
    runs with the default ``tip`` task inputs, best first (exp3's table, exp1's ``angles`` rows in it). The
    score is the primary one (`figures.figure_score`: the chosen policy on fresh episodes), or on tasks version
    1, which has none, the best in-training evaluation (biased up)."""
    from analysis.experiments.figures import figure_score

    aggregate = tables.aggregate(tables.rows(sweep, root))
    metric, label = figure_score(aggregate)
    out: dict[tuple, list] = {}
    for row in aggregate:
        if row["task_inputs"] == "tip" and row[f"{metric}_mean"] is not None:
            out.setdefault((row["domain"], row["task"], row["level"]), []).append(
                (row["sensors"], row[f"{metric}_mean"], row[f"{metric}_ci95"]))
    return label, {key: sorted(v, key=lambda t: -t[1]) for key, v in out.items()}


def _claim_lines(sweep: Sweep, root: Path, rows: Sequence[dict]) -> list[str]:
    """Claim (iii) read against the information: per (task, level) with both, every trained set by its score,
    and the set each number ranks first. A cell counts where every sensor set the information measured was
    trained (sets it did not measure, such as ``imu_orientation``, are shown and left out of the agreement)."""
    label, learning = _learning(sweep, root)
    head = ["task", "level", f"learns best ({label.split(' (')[0]}, mean +- CI)",
            *(f"{'end effector' if t == 'end_effector' else t}: most by {WHICH_TEXT[w]}"
              for t in TARGETS for w in WHICH)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    agree = {(t, w): 0 for t in TARGETS for w in WHICH}
    cells = 0
    measured = _sensor_sets(rows)
    for (domain, task, level), learned in learning.items():
        if not any(r["robot"] == domain and r["level"] == level for r in rows):
            continue
        tops = {(t, w): (ranking(rows, domain, level, t, w) or ["-"])[0] for t in TARGETS for w in WHICH}
        best = " > ".join(f"{s} {m:.1f}" + ("" if ci is None else f" +- {ci:.1f}") for s, m, ci in learned)
        trained = [s for s, _, _ in learned if s in measured]
        complete = len(trained) == len(measured)
        if complete:
            cells += 1
            for key, top in tops.items():
                agree[key] += top == trained[0]
        missing = "" if complete else " (not every sensor set trained here)"
        lines.append(f"| {domain}/{task} | {level} | {best}{missing} | "
                     + " | ".join(tops[(t, w)] for t in TARGETS for w in WHICH) + " |")
    if len(lines) == 2:
        return ["No task has both learning results and information results yet: claim (iii) cannot be read."]
    lines.append("")
    if cells:
        lines.append(f"Of {cells} (task, level) cells with every sensor set trained ({', '.join(measured)}), the "
                     "set of those that learns best is "
                     "the one with the most information about the end effector in "
                     + ", ".join(f"{agree['end_effector', w]} by the {WHICH_TEXT[w]}" for w in WHICH)
                     + "; about the reward in " + ", ".join(f"{agree['reward', w]}" for w in WHICH)
                     + " (a '-' where the number fails the nesting check ranks nothing). Learning means here are "
                     "over seeds; when their intervals overlap the best set is not settled.")
    return lines


def report_section(sweep: Sweep, root: Path) -> list[str]:
    """The ``## Information (Fig. 4)`` section of a sweep's report.md, as Markdown lines: what was measured at
    which size, the table of the paper's raw ASH, the corrected estimates and the decoder bound with intervals
    per robot, level, sensor set and target, the nesting check ``both >= angles, imu`` of each number per cell
    (where it fails beyond the intervals the number is biased there and ranks nothing), the sensor sets ranked
    by each, claim (iii) read against exp3's learning results, and the figure (written to the sweep's folder as
    `INFORMATION_PNG`). Says what is missing when some or all of the information results are."""
    from analysis.rollouts import MI_END_EFFECTOR

    root = Path(root)
    lines = ["## Information (Fig. 4)", ""]
    size = sweep.scale.information
    if not sweep.information:
        why = "the experiment has none" if not sweep.experiment.information else \
            f"scale {sweep.scale.name} does not size them"
        return [*lines, f"No information jobs in {sweep.experiment.name} at scale {sweep.scale.name} ({why})."]
    raw, honest, bound = _labels()
    reward_knn = _labels("reward")[1]
    jobs = [job for job in layout.jobs(sweep, root) if job.kind == "information"]
    done = [job for job in jobs if job.done]
    robot, task, level = sweep.information[0]
    example = " ".join(mi_arguments(robot, task, level, size, 0))
    own = "; ".join(f"{r}: " + ", ".join(f"{k} {v}" for k, v in fields) for r, fields in size.per_robot)
    lines += [f"Under a random policy, per robot and level, the mutual information (bits) between each sensor "
              "set's whole observation (task inputs included, as in the paper) and the end-effector position "
              "(the reacher's tip, the thrower's puck, the ant's "
              f"{MI_END_EFFECTOR.get('flex_ant', 'feet')}: one foot, where the paper puts an IMU) and the "
              f"reward: `flexsuite-mi`'s analysis, {size.samples} samples per level ({size.samples // 200} "
              f"episodes of 200 steps), {size.null} whole-episode shuffles and {size.boot} bootstrap resamples "
              f"for ASH, KSG on at most {size.ksg_samples} of the samples with {size.ksg_null} shuffles and "
              f"{size.ksg_boot} half-samples, the decoder bound with {size.decoder_steps} MLP steps per fold"
              + (f" ({own})" if own else "") + f" ({size.reason}). One job is `flexsuite-mi {example}`.", "",
              f"raw {raw} is the paper's number (infotheory's ASH, 50 bins, 3 shifts); in 5+ dimensions it is "
              "mostly bias and grows with the observation's dimension whatever the sensors carry, so it cannot "
              f"rank sensor sets of different size. corrected is the estimate less its whole-episode shuffle "
              f"null, with its episode-block interval ({honest} for the end effector, {reward_knn} for the "
              f"reward); {bound} is the cross-validated decoder lower bound, which cannot put `both` below its "
              "parts where its decoder is at least as good (docs/mutual_information.md).",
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
            "k-NN corrected [CI]", f"{bound} [CI]"]
    lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    cells = sorted({(r["robot"], r["level"], r["target"]) for r in rows},
                   key=lambda c: ([r["robot"] for r in rows].index(c[0]), c[1], TARGETS.index(c[2])))
    for robot, level, target in cells:
        for s in _sensor_sets(rows):
            a, k, b = (index.get((robot, level, s, target, _label(w, target)[0])) for w in WHICH)
            some = a or k or b
            if some is None:
                continue
            lines.append(f"| {robot} | {level} | {target} | {s} | {some['x_dims']}x{some['y_dims']} | "
                         f"{_bits(a, 'estimate')} | {_bits(a, 'corrected', True)} | {_bits(k, 'corrected', True)} | "
                         f"{_bits(b, 'corrected', True)} |")
    lines += ["", "The nesting check: `both` holds every key of `angles` and of `imu`, so the true "
              "I(both; Y) >= I(angles; Y), I(imu; Y). Per cell and number: holds, within intervals (`both` "
              "below a part, intervals overlapping) or violated (below beyond both intervals: the estimate is "
              "biased there, or for the decoder bound loose there, its decoder doing worse on the superset; "
              "either way it ranks nothing):", "",
              "| robot | level | target | " + " | ".join(WHICH_TEXT[w] for w in WHICH) + " |",
              "|---|---|---|---|---|---|"]
    for robot, level, target in cells:
        checks = [nesting(rows, robot, level, target, w) for w in WHICH]
        lines.append(f"| {robot} | {level} | {target} | "
                     + " | ".join(status + (f": {note}" if note else "") for status, note in checks) + " |")
    lines += ["", "Sensor sets ranked, most information first:", "",
              "| robot | level | target | " + " | ".join(f"by {WHICH_TEXT[w]}" for w in WHICH) + " |",
              "|---|---|---|---|---|---|"]
    for robot, level, target in cells:
        lines.append(f"| {robot} | {level} | {target} | "
                     + " | ".join(_ranked(rows, robot, level, target, w) for w in WHICH) + " |")
    first = {w: sum((ranking(rows, *cell, w) or [""])[0] == "both" for cell in cells) for w in WHICH}
    lines += ["", f"The paper's reading, more sensors carry more information (`both` first), in {len(cells)} "
              "(robot, level, target) cells: " + ", ".join(f"by the {WHICH_TEXT[w]} in {first[w]}" for w in WHICH)
              + "."]
    lines += ["", "Claim (iii): does the sensor set that carries the most information also learn best? (the "
              "paper: more information with more sensors is not indicative of better performance)", ""]
    lines += _claim_lines(sweep, root, rows)
    import matplotlib.pyplot as plt

    plt.close(plot_information(rows, sweep.folder(root) / INFORMATION_PNG))
    lines += ["", f"![{INFORMATION_PNG}]({INFORMATION_PNG})"]
    return lines
