"""The experiments' figures in the paper's layouts, drawn from the aggregate table (`analysis.experiments.tables`).

Each function draws one figure, writes it to `path` (PNG) when given, and returns the `matplotlib.figure.Figure`
(closed to pyplot, so its axes and lines can be inspected). Shaded bands are one standard deviation over seeds
on either side of the mean (the paper's Figs 1 and 2: "the mean and standard deviations of the best policies");
no band where there is one seed. Returns are undiscounted episode returns (sums of per-step rewards).

Drawn to be printed: one legend per figure, below the panels, outside the data (`legend_below`); a marker at
every level that ran and lines only between neighbouring levels that ran, never through a level that did not
(`gapped`: a NaN point breaks the line), the band over each run of neighbouring levels, and at a level with no
neighbour a vertical one-std bar instead; series at the same levels side by side (`dodge`).

The score Figs 1 E-H and 3 draw (`figure_score`) is the primary score where the rows have one (tasks version 2:
the policy chosen in training, re-evaluated on fresh episodes, the score the claims are tested on), else (tasks
version 1) the paper's best mean evaluation return, which its y label calls biased: the best of several noisy
evaluations overstates the chosen policy.

* `plot_performance` (Fig. 1 E-H, exp1): one panel per task in a row, the score against the training level,
  one solid line per (sensors, task inputs) (``goal`` inputs dashed) with its band; the reference policies'
  mean returns at each level in grey (zero dotted, random dashed, scripted solid).
  Lines per panel: the variants, then the references present at every level.
* `plot_robustness_lines` (Fig. 2, exp2): small multiples, a row per task and a panel per trained level, x the
  evaluation level: that level's policy (mean over seeds, one-std band) at every level, a black diamond at its
  own level, the trained-level line (each level's policy at its own level) in orange for comparison, the random
  and scripted references in grey. The paper draws the policies "from the end of training": the default
  policy is "final" (`latest/`). Lines per panel: the trained-level line, the policy, its diamond, the
  references present.
* `plot_robustness` (exp2): one heat map per task and policy (best, final): the mean return over seeds of the
  policy trained at a level (rows) evaluated at each level (columns), each cell written with its value.
* `plot_sensors` (Fig. 3, exp3): one column per task, one row per task inputs (``tip``, then ``goal``): the
  score against the training level, one line per sensor set with its band (exp3's table
  carries exp1's angles / tip rows); the two rows of a column share their y axis. A panel with no rows (the
  ant takes no goal inputs) says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from analysis.experiments.definitions import ALL_LEVELS
from analysis.figure import colour
from flexsuite import atomic


def level_label(domain: str, prefix: str = "flexibility level") -> str:
    """The x label of a level axis, with the robot's spring periods (seconds) at levels 1 and 8: the arm's
    ladder (`flexsuite.levels`), or the ant's compressed one (`flexsuite.entities.ant.ball_period`)."""
    from flexsuite.levels import FLOPPIEST_PERIOD, STIFFEST_PERIOD

    floppiest = FLOPPIEST_PERIOD
    if domain == "flex_ant":
        from flexsuite.entities.ant import ANT_FLOPPIEST_PERIOD as floppiest
    return f"{prefix} (0 rigid; 1-8 spring period {STIFFEST_PERIOD:g}-{floppiest:g} s)"


RETURN_LABEL = "return (sum of rewards per episode)"
REFERENCE_STYLES = (("zero", ":"), ("random", "--"), ("scripted", "-"))
TASK_INPUTS = ("tip", "goal")


def pyplot():
    """matplotlib.pyplot on the Agg backend (files only, no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _tasks(rows: Sequence[dict]) -> list[tuple[str, str]]:
    return list(dict.fromkeys((r["domain"], r["task"]) for r in rows))


def _rows_of(rows: Sequence[dict], domain: str, task: str) -> list[dict]:
    return sorted((r for r in rows if (r["domain"], r["task"]) == (domain, task)),
                  key=lambda r: (r["level"], r["eval_level"]))


LEGEND_ROW_INCHES = 0.24  # the height of one row of a figure legend below the panels
DODGE = 0.14  # levels between neighbouring series drawn at the same levels (`dodge`)


def layout(fig, legend_rows: int = 0, xlabel: str | None = None) -> None:
    """``tight_layout`` leaving `legend_rows` rows of legend (`legend_below`) under the panels, and above them
    the figure's shared `xlabel` if given."""
    inches = legend_rows * LEGEND_ROW_INCHES + (0.1 if legend_rows else 0.0)
    if xlabel is not None:
        fig.supxlabel(xlabel, y=inches / fig.get_figheight(), va="bottom", fontsize=8)
        inches += LEGEND_ROW_INCHES
    fig.tight_layout(rect=(0.0, inches / fig.get_figheight(), 1.0, 1.0))


def _finish(fig, path: Path | str | None, legend_rows: int = 0, xlabel: str | None = None):
    """Lays `fig` out (`layout`), writes it to `path` (PNG) when given, closes it to pyplot and returns it."""
    plt = pyplot()
    layout(fig, legend_rows, xlabel)
    if path is not None:
        atomic.savefig(fig, path, dpi=110)
    plt.close(fig)
    return fig


def legend_below(fig, axes, ncol: int = 6) -> int:
    """One legend for the whole figure, outside the data: below the panels, centred, each label once (the
    first handle drawn with it, over `axes` in order), in at most `ncol` columns and fewer where its row would
    be wider than the figure (a narrow figure's legend would be cut at the PNG's edges). Returns its number of
    rows (0: nothing labelled), what `_finish` leaves room for."""
    handles: dict[str, object] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    if not handles:
        return 0
    renderer = fig.canvas.get_renderer()
    for columns in range(min(ncol, len(handles)), 0, -1):
        legend = fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=columns, fontsize=8,
                            frameon=False, bbox_to_anchor=(0.5, 0.0))
        if columns == 1 or legend.get_window_extent(renderer).width <= fig.bbox.width:
            break
        legend.remove()
    return -(-len(handles) // columns)


def runs(levels: Sequence[float]) -> list[list[float]]:
    """`levels` (sorted, distinct) split into runs of consecutive levels: [0, 1, 2, 8] -> [[0, 1, 2], [8]]."""
    out: list[list[float]] = []
    for level in levels:
        if out and level - out[-1][-1] == 1:
            out[-1].append(level)
        else:
            out.append([level])
    return out


def gapped(xs: Sequence[float], ys: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """`xs`, `ys` (sorted by x) with a NaN point between levels that are not consecutive, so a line joins
    neighbouring levels only and never passes over a level that did not run."""
    out_x: list[float] = []
    out_y: list[float] = []
    for x, y in zip(xs, ys, strict=True):
        if out_x and x - out_x[-1] != 1:
            out_x.append(np.nan)
            out_y.append(np.nan)
        out_x.append(x)
        out_y.append(y)
    return np.array(out_x, dtype=float), np.array(out_y, dtype=float)


def dodge(index: int, count: int, width: float = DODGE) -> float:
    """The x offset (levels) of series `index` of `count` drawn at the same levels, so that their markers and
    bars sit side by side rather than on top of each other: 0 for a single series."""
    return (index - (count - 1) / 2) * width


def _band_line(ax, line: Sequence[dict], x: str, metric: str, label: str, offset: float = 0.0, **style) -> None:
    """Mean of `metric` against `x` (shifted by `offset` levels, `dodge`): a marker at every level that ran,
    lines between neighbouring levels only (`gapped`), and the one-std band over each run of neighbouring
    levels; a level with no neighbour gets a vertical bar of one std either side instead. Nothing where std
    is missing (one seed)."""
    line = sorted((r for r in line if r[f"{metric}_mean"] is not None), key=lambda r: r[x])
    if not line:
        return
    levels = [r[x] for r in line]
    xs = np.array(levels, dtype=float) + offset
    mean = np.array([r[f"{metric}_mean"] for r in line], dtype=float)
    line_x, line_y = gapped(levels, mean)
    (drawn,) = ax.plot(line_x + offset, line_y, marker="o", markersize=3.5, label=label, **style)
    std = np.array([np.nan if r[f"{metric}_std"] is None else r[f"{metric}_std"] for r in line], dtype=float)
    if not np.isfinite(std).any():
        return
    position = {value: i for i, value in enumerate(levels)}
    for run in runs(levels):
        i = [position[v] for v in run]
        if len(run) > 1:
            ax.fill_between(xs[i], mean[i] - std[i], mean[i] + std[i], color=drawn.get_color(), alpha=0.2,
                            linewidth=0)
        elif np.isfinite(std[i[0]]):
            ax.vlines(xs[i], mean[i] - std[i], mean[i] + std[i], color=drawn.get_color(), alpha=0.45,
                      linewidth=2.5)


def _references(ax, rows: Sequence[dict], x: str, names: Sequence[str]) -> None:
    """The reference policies' mean returns (grey) at each value of `x`, drawn where present at all of them:
    lines over runs of neighbouring levels, a short segment in the reference's style at a level with no
    neighbour (one line per reference, NaN-separated), never across a level that did not run."""
    values = sorted({r[x] for r in rows})
    for name, style in REFERENCE_STYLES:
        if name not in names:
            continue
        by_x = {r[x]: r[f"ref_{name}_return_mean"] for r in rows}
        if not values or not all(by_x.get(v) is not None for v in values):
            continue
        xs: list[float] = []
        ys: list[float] = []
        for run in runs(values):
            if xs:
                xs.append(np.nan)
                ys.append(np.nan)
            if len(run) == 1:  # one level: a short segment, not an invisible point
                xs += [run[0] - 0.35, run[0] + 0.35]
                ys += [by_x[run[0]]] * 2
            else:
                xs += run
                ys += [by_x[v] for v in run]
        ax.plot(xs, ys, color="0.6", linestyle=style, linewidth=1, label=f"{name} policy")


def _label_axes(ax, title: str, domain: str, ylabel: str = RETURN_LABEL, prefix: str = "flexibility level") -> None:
    ax.set(title=title, xlabel=level_label(domain, prefix), ylabel=ylabel, xticks=list(ALL_LEVELS),
           xlim=(min(ALL_LEVELS) - 0.5, max(ALL_LEVELS) + 0.5))
    ax.xaxis.label.set_fontsize(7)


def _variant_label(sensors: str, inputs: str) -> str:
    return sensors if inputs == "tip" else f"{sensors}, goal inputs"


# The score Figs 1 E-H and 3 draw: the primary score where the rows have one (tasks version 2: the policy chosen
# in training, re-evaluated on fresh episodes), else the paper's best in-training evaluation, labelled biased.
PRIMARY_SCORE = ("score_return", "primary score (return per episode)")
BIASED_SCORE = ("best_eval_return", "best mean eval return (per episode; biased up)")


def figure_score(rows: Sequence[dict]) -> tuple[str, str]:
    """(metric, y label) of the score drawn for `rows` (aggregate rows): `PRIMARY_SCORE` where any row has a
    primary score's mean, else `BIASED_SCORE` (tasks version 1's rows, which have none)."""
    return PRIMARY_SCORE if any(r.get("score_return_mean") is not None for r in rows) else BIASED_SCORE


def plot_performance(aggregate: Sequence[dict], path: Path | str | None = None):
    """Fig. 1 E-H (module docstring) from exp1 / exp3 aggregate rows; the Figure."""
    plt = pyplot()
    tasks = _tasks(aggregate)
    metric, ylabel = figure_score(aggregate)
    fig, axes = plt.subplots(1, len(tasks), figsize=(3.6 * len(tasks), 3.4), squeeze=False)
    for ax, (domain, task) in zip(axes[0], tasks, strict=True):
        mine = _rows_of(aggregate, domain, task)
        variants = list(dict.fromkeys((r["sensors"], r["task_inputs"]) for r in mine))
        for j, (sensors, inputs) in enumerate(variants):
            line = [r for r in mine if (r["sensors"], r["task_inputs"]) == (sensors, inputs)]
            _band_line(ax, line, "level", metric, _variant_label(sensors, inputs),
                       offset=dodge(j, len(variants)), color=colour(sensors),
                       linestyle="--" if inputs == "goal" else "-")
        _references(ax, mine, "level", ("zero", "random", "scripted"))
        _label_axes(ax, f"{domain}/{task}", domain, ylabel=ylabel)
    return _finish(fig, path, legend_below(fig, axes[0]))


def plot_robustness_lines(aggregate: Sequence[dict], path: Path | str | None = None, policy: str = "final"):
    """Fig. 2 (module docstring) from exp2 aggregate rows, for `policy` ("best" or "final"); the Figure.

    Small multiples: a row per task (shared y axis), a panel per trained level. Each panel: that level's
    policy at every evaluation level (mean over seeds, one-std band), a black diamond where it is evaluated at
    its own level, the trained-level line (every trained level's policy at its own level: orange markers, joined
    only between consecutive levels) for comparison, and the random and scripted references. Axes row-major
    (task, then trained level); a task with fewer trained levels than another leaves its last panels off."""
    if policy not in ("best", "final"):
        raise ValueError(f"policy must be 'best' or 'final', not {policy!r}")
    plt = pyplot()
    metric = f"{policy}_policy_return"
    tasks = _tasks(aggregate)
    trained = {t: sorted({r["level"] for r in _rows_of(aggregate, *t)}) for t in tasks}
    ncols = max(len(levels) for levels in trained.values())
    fig, axes = plt.subplots(len(tasks), ncols, figsize=(1.75 * ncols + 0.8, 2.0 * len(tasks) + 0.4),
                             squeeze=False, sharey="row")
    for row, (domain, task) in enumerate(tasks):
        mine = _rows_of(aggregate, domain, task)
        on_level = [r for r in mine if r["eval_level"] == r["level"]]
        for col in range(ncols):
            ax = axes[row][col]
            if col >= len(trained[domain, task]):
                ax.remove()
                continue
            level = trained[domain, task][col]
            ax.plot(*gapped([r["level"] for r in on_level if r[f"{metric}_mean"] is not None],
                            [r[f"{metric}_mean"] for r in on_level if r[f"{metric}_mean"] is not None]),
                    color="C1", linewidth=0.9, marker="o", markersize=3.5, zorder=3,
                    label="each trained level's own policy there")
            _band_line(ax, [r for r in mine if r["level"] == level], "eval_level", metric,
                       "this policy at every level (mean, one std)", color="C0")
            own = [r[f"{metric}_mean"] for r in on_level if r["level"] == level and r[f"{metric}_mean"] is not None]
            if own:
                ax.plot([level], own, linestyle="none", marker="D", markersize=5, color="k",
                        label="at its trained level")
            _references(ax, [r for r in mine if r["level"] == level], "eval_level", ("random", "scripted"))
            ax.set(xticks=list(ALL_LEVELS)[::2], xlim=(min(ALL_LEVELS) - 0.5, max(ALL_LEVELS) + 0.5))
            ax.tick_params(labelsize=7)
            ax.set_title(f"trained at {level}", fontsize=8)
            if col == 0:
                ax.set_ylabel(f"{domain}/{task}\n{policy} policy return", fontsize=8)
    return _finish(fig, path, legend_below(fig, fig.axes, ncol=3),
                   xlabel=_shared_level_label({domain for domain, _ in tasks}, "evaluated at flexibility level"))


def _shared_level_label(domains: set[str], prefix: str) -> str:
    """One level axis label for panels of several robots: the arm's periods (`level_label`), and the ant's
    beside them when it is among `domains` (the ant's alone when it is the only one)."""
    if domains == {"flex_ant"}:
        return level_label("flex_ant", prefix)
    label = level_label("flex_reacher", prefix)
    if "flex_ant" in domains:
        from flexsuite.entities.ant import ANT_FLOPPIEST_PERIOD
        from flexsuite.levels import STIFFEST_PERIOD

        label += f"; the ant's springs {STIFFEST_PERIOD:g}-{ANT_FLOPPIEST_PERIOD:g} s"
    return label


def robustness_matrix(aggregate: Sequence[dict], domain: str, task: str, policy: str
                      ) -> tuple[list[int], np.ndarray]:
    """The trained levels present and the (trained levels, 9) matrix of `policy`'s ("best" / "final") mean
    return over seeds at each evaluation level (NaN where missing)."""
    mine = [r for r in aggregate if (r["domain"], r["task"]) == (domain, task)]
    trained = sorted({r["level"] for r in mine})
    matrix = np.full((len(trained), len(ALL_LEVELS)), np.nan)
    for r in mine:
        value = r[f"{policy}_policy_return_mean"]
        if value is not None:
            matrix[trained.index(r["level"]), ALL_LEVELS.index(r["eval_level"])] = value
    return trained, matrix


def plot_robustness(aggregate: Sequence[dict], path: Path | str | None = None):
    """The exp2 heat maps (module docstring) from its aggregate rows; the Figure. Each cell is written with
    its value; a cell that did not run is light grey."""
    plt = pyplot()
    tasks = _tasks(aggregate)
    fig, axes = plt.subplots(2, len(tasks), figsize=(4.2 * len(tasks), 7.0), squeeze=False)
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.88")
    for col, (domain, task) in enumerate(tasks):
        for row, policy in enumerate(("best", "final")):
            trained, matrix = robustness_matrix(aggregate, domain, task, policy)
            ax = axes[row][col]
            image = ax.imshow(np.ma.masked_invalid(matrix), aspect="auto", cmap=cmap)
            ax.set(title=f"{domain}/{task}: {policy} policy", xlabel="evaluated at flexibility level",
                   ylabel="trained at flexibility level", xticks=range(len(ALL_LEVELS)), xticklabels=ALL_LEVELS,
                   yticks=range(len(trained)), yticklabels=trained)
            finite = matrix[np.isfinite(matrix)]
            middle = (finite.min() + finite.max()) / 2 if finite.size else 0.0
            for (i, j), value in np.ndenumerate(matrix):
                if np.isfinite(value):
                    ax.text(j, i, f"{value:.0f}", ha="center", va="center", fontsize=5.5,
                            color="k" if value > middle else "w")
            fig.colorbar(image, ax=ax, label="mean return (per episode)")
    return _finish(fig, path)


def plot_sensors(aggregate: Sequence[dict], path: Path | str | None = None):
    """Fig. 3 (module docstring) from exp3 aggregate rows; the Figure (axes row-major: tip row, then goal)."""
    plt = pyplot()
    tasks = _tasks(aggregate)
    metric, ylabel = figure_score(aggregate)
    fig, axes = plt.subplots(len(TASK_INPUTS), len(tasks), figsize=(3.6 * len(tasks), 3.1 * len(TASK_INPUTS)),
                             squeeze=False, sharey="col")
    for row, inputs in enumerate(TASK_INPUTS):
        for ax, (domain, task) in zip(axes[row], tasks, strict=True):
            mine = [r for r in _rows_of(aggregate, domain, task) if r["task_inputs"] == inputs]
            sensor_sets = list(dict.fromkeys(r["sensors"] for r in mine))
            for j, sensors in enumerate(sensor_sets):
                _band_line(ax, [r for r in mine if r["sensors"] == sensors], "level", metric,
                           sensors, offset=dodge(j, len(sensor_sets)), color=colour(sensors))
            _label_axes(ax, f"{domain}/{task}, {inputs} inputs", domain, ylabel=ylabel)
            if not mine:
                ax.text(0.5, 0.5, f"no runs with {inputs} inputs", transform=ax.transAxes, ha="center")
    return _finish(fig, path, legend_below(fig, axes.ravel()))
