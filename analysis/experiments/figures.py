"""The experiments' figures in the paper's layouts, drawn from the aggregate table (`analysis.experiments.tables`).

Each function draws one figure, writes it to `path` (PNG) when given, and returns the `matplotlib.figure.Figure`
(closed to pyplot, so its axes and lines can be inspected). Shaded bands are one standard deviation over seeds
on either side of the mean (the paper's Figs 1 and 2: "the mean and standard deviations of the best policies");
no band where there is one seed. Returns are undiscounted episode returns (sums of per-step rewards).

* `plot_performance` (Fig. 1 E-H, exp1): one panel per task in a row, the best mean evaluation return against
  the training level, one solid line per (sensors, task inputs) (``goal`` inputs dashed) with its band; the
  reference policies' mean returns at each level in grey (zero dotted, random dashed, scripted solid).
  Lines per panel: the variants, then the references present at every level.
* `plot_robustness_lines` (Fig. 2, exp2): one panel per task, x the evaluation level. The solid line with its
  band is each level's policy evaluated at its own level (the "trained-level line"); one dashed line per
  trained level is that level's policy (mean over seeds) at every evaluation level, coloured by trained level;
  the random and scripted references in grey. The paper draws the policies "from the end of training": the
  default policy is "final" (`latest/`). Lines per panel: 1 + the trained levels + the references present.
* `plot_robustness` (exp2): one heat map per task and policy (best, final): the mean return over seeds of the
  policy trained at a level (rows) evaluated at each level (columns).
* `plot_sensors` (Fig. 3, exp3): one column per task, one row per task inputs (``tip``, then ``goal``): the best
  mean evaluation return against the training level, one line per sensor set with its band (exp3's table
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


def _finish(fig, path: Path | str | None):
    plt = pyplot()
    fig.tight_layout()
    if path is not None:
        atomic.savefig(fig, path, dpi=110)
    plt.close(fig)
    return fig


def _band_line(ax, line: Sequence[dict], x: str, metric: str, label: str, **style) -> None:
    """Mean of `metric` against `x` with a one-std band where std exists."""
    line = [r for r in line if r[f"{metric}_mean"] is not None]
    xs = np.array([r[x] for r in line], dtype=float)
    mean = np.array([r[f"{metric}_mean"] for r in line], dtype=float)
    (drawn,) = ax.plot(xs, mean, marker="o", markersize=3, label=label, **style)
    std = np.array([np.nan if r[f"{metric}_std"] is None else r[f"{metric}_std"] for r in line], dtype=float)
    if np.isfinite(std).any():
        ax.fill_between(xs, mean - std, mean + std, color=drawn.get_color(), alpha=0.2, linewidth=0)


def _references(ax, rows: Sequence[dict], x: str, names: Sequence[str]) -> None:
    """The reference policies' mean returns (grey) at each value of `x`, drawn where present at all of them."""
    values = sorted({r[x] for r in rows})
    for name, style in REFERENCE_STYLES:
        if name not in names:
            continue
        by_x = {r[x]: r[f"ref_{name}_return_mean"] for r in rows}
        if values and all(by_x.get(v) is not None for v in values):
            xs, ys = values, [by_x[v] for v in values]
            if len(values) == 1:  # one level: a short segment in the reference's style, not an invisible point
                xs, ys = [values[0] - 0.35, values[0] + 0.35], ys * 2
            ax.plot(xs, ys, color="0.6", linestyle=style, linewidth=1, label=f"{name} policy")


def _label_axes(ax, title: str, domain: str, ylabel: str = RETURN_LABEL, prefix: str = "flexibility level") -> None:
    ax.set(title=title, xlabel=level_label(domain, prefix), ylabel=ylabel, xticks=list(ALL_LEVELS),
           xlim=(min(ALL_LEVELS) - 0.5, max(ALL_LEVELS) + 0.5))
    ax.xaxis.label.set_fontsize(7)


def _variant_label(sensors: str, inputs: str) -> str:
    return sensors if inputs == "tip" else f"{sensors}, goal inputs"


def plot_performance(aggregate: Sequence[dict], path: Path | str | None = None):
    """Fig. 1 E-H (module docstring) from exp1 / exp3 aggregate rows; the Figure."""
    plt = pyplot()
    tasks = _tasks(aggregate)
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.6), squeeze=False)
    for ax, (domain, task) in zip(axes[0], tasks, strict=True):
        mine = _rows_of(aggregate, domain, task)
        for sensors, inputs in dict.fromkeys((r["sensors"], r["task_inputs"]) for r in mine):
            line = [r for r in mine if (r["sensors"], r["task_inputs"]) == (sensors, inputs)]
            _band_line(ax, line, "level", "best_eval_return", _variant_label(sensors, inputs),
                       color=colour(sensors), linestyle="--" if inputs == "goal" else "-")
        _references(ax, mine, "level", ("zero", "random", "scripted"))
        _label_axes(ax, f"{domain}/{task}", domain, ylabel="best mean eval return (per episode)")
        ax.legend(fontsize=7)
    return _finish(fig, path)


def plot_robustness_lines(aggregate: Sequence[dict], path: Path | str | None = None, policy: str = "final"):
    """Fig. 2 (module docstring) from exp2 aggregate rows, for `policy` ("best" or "final"); the Figure."""
    if policy not in ("best", "final"):
        raise ValueError(f"policy must be 'best' or 'final', not {policy!r}")
    plt = pyplot()
    metric = f"{policy}_policy_return"
    tasks = _tasks(aggregate)
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.6 * len(tasks), 3.8), squeeze=False)
    cmap = plt.get_cmap("viridis")
    for ax, (domain, task) in zip(axes[0], tasks, strict=True):
        mine = _rows_of(aggregate, domain, task)
        trained = sorted({r["level"] for r in mine})
        _band_line(ax, [r for r in mine if r["eval_level"] == r["level"]], "eval_level", metric,
                   "at its trained level", color="k", linewidth=2)
        for level in trained:
            line = [r for r in mine if r["level"] == level and r[f"{metric}_mean"] is not None]
            ax.plot([r["eval_level"] for r in line], [r[f"{metric}_mean"] for r in line], linestyle="--",
                    linewidth=1, color=cmap(level / max(ALL_LEVELS)), label=f"trained at {level}")
        _references(ax, [r for r in mine if r["level"] == trained[0]], "eval_level", ("random", "scripted"))
        _label_axes(ax, f"{domain}/{task}: {policy} policy", domain, prefix="evaluated at flexibility level")
        ax.legend(fontsize=6, ncol=2)
    return _finish(fig, path)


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
    """The exp2 heat maps (module docstring) from its aggregate rows; the Figure."""
    plt = pyplot()
    tasks = _tasks(aggregate)
    fig, axes = plt.subplots(2, len(tasks), figsize=(4.2 * len(tasks), 7.0), squeeze=False)
    for col, (domain, task) in enumerate(tasks):
        for row, policy in enumerate(("best", "final")):
            trained, matrix = robustness_matrix(aggregate, domain, task, policy)
            ax = axes[row][col]
            image = ax.imshow(matrix, aspect="auto", cmap="viridis")
            ax.set(title=f"{domain}/{task}: {policy} policy", xlabel="evaluated at flexibility level",
                   ylabel="trained at flexibility level", xticks=range(len(ALL_LEVELS)), xticklabels=ALL_LEVELS,
                   yticks=range(len(trained)), yticklabels=trained)
            fig.colorbar(image, ax=ax, label="mean return (per episode)")
    return _finish(fig, path)


def plot_sensors(aggregate: Sequence[dict], path: Path | str | None = None):
    """Fig. 3 (module docstring) from exp3 aggregate rows; the Figure (axes row-major: tip row, then goal)."""
    plt = pyplot()
    tasks = _tasks(aggregate)
    fig, axes = plt.subplots(len(TASK_INPUTS), len(tasks), figsize=(4.2 * len(tasks), 3.4 * len(TASK_INPUTS)),
                             squeeze=False, sharey="col")
    for row, inputs in enumerate(TASK_INPUTS):
        for ax, (domain, task) in zip(axes[row], tasks, strict=True):
            mine = [r for r in _rows_of(aggregate, domain, task) if r["task_inputs"] == inputs]
            for sensors in dict.fromkeys(r["sensors"] for r in mine):
                _band_line(ax, [r for r in mine if r["sensors"] == sensors], "level", "best_eval_return",
                           sensors, color=colour(sensors))
            _label_axes(ax, f"{domain}/{task}, {inputs} inputs", domain, ylabel="best mean eval return (per episode)")
            if mine:
                ax.legend(fontsize=7)
            else:
                ax.text(0.5, 0.5, f"no runs with {inputs} inputs", transform=ax.transAxes, ha="center")
    return _finish(fig, path)
