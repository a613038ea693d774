"""The experiments' figures (matplotlib PNG), drawn from the aggregate table (`analysis.experiments.tables`).

* `plot_performance`: exp1 / exp3, one panel per task: the best mean evaluation return (mean over seeds, the
  95% t interval as error bars) against the training level, one line per (sensors, task inputs), the
  ``goal`` variants dashed; the reference policies' mean returns as grey lines (zero dotted, random dashed,
  scripted solid). The paper's Fig. 2 E-H and Fig. 3.
* `plot_robustness`: exp2, one heat map per task and policy (best, final): the mean return over seeds of the
  policy trained at a level (rows) evaluated at each level (columns). The paper's robustness figure.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from analysis.experiments.definitions import ALL_LEVELS
from analysis.figure import colour


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _tasks(rows: Sequence[dict]) -> list[tuple[str, str]]:
    return list(dict.fromkeys((r["domain"], r["task"]) for r in rows))


def plot_performance(aggregate: Sequence[dict], path: Path | str) -> None:
    """Performance vs flexibility (module docstring) from exp1 / exp3 aggregate rows, written to `path`."""
    plt = _pyplot()
    tasks = _tasks(aggregate)
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.4), squeeze=False)
    for ax, (domain, task) in zip(axes[0], tasks, strict=True):
        mine = sorted((r for r in aggregate if (r["domain"], r["task"]) == (domain, task)),
                      key=lambda r: r["level"])
        for sensors, inputs in dict.fromkeys((r["sensors"], r["task_inputs"]) for r in mine):
            line = [r for r in mine if (r["sensors"], r["task_inputs"]) == (sensors, inputs)]
            ci = [r["best_eval_return_ci95"] or 0.0 for r in line]
            ax.errorbar([r["level"] for r in line], [r["best_eval_return_mean"] for r in line], yerr=ci,
                        marker="o", capsize=3, color=colour(sensors), linestyle="--" if inputs == "goal" else "-",
                        label=sensors if inputs == "tip" else f"{sensors}, goal inputs")
        levels = sorted({r["level"] for r in mine})
        for name, style in (("zero", ":"), ("random", "--"), ("scripted", "-")):
            by_level = {r["level"]: r[f"ref_{name}_return_mean"] for r in mine}
            if all(by_level.get(lv) is not None for lv in levels):
                ax.plot(levels, [by_level[lv] for lv in levels], color="0.6", linestyle=style, linewidth=1,
                        label=f"{name} policy")
        ax.set(title=f"{domain}/{task}", xlabel="flexibility level", ylabel="best mean eval return",
               xticks=list(ALL_LEVELS))
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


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


def plot_robustness(aggregate: Sequence[dict], path: Path | str) -> None:
    """The exp2 heat maps (module docstring) from its aggregate rows, written to `path`."""
    plt = _pyplot()
    tasks = _tasks(aggregate)
    fig, axes = plt.subplots(2, len(tasks), figsize=(4.2 * len(tasks), 7.0), squeeze=False)
    for col, (domain, task) in enumerate(tasks):
        for row, policy in enumerate(("best", "final")):
            trained, matrix = robustness_matrix(aggregate, domain, task, policy)
            ax = axes[row][col]
            image = ax.imshow(matrix, aspect="auto", cmap="viridis")
            ax.set(title=f"{domain}/{task}: {policy} policy", xlabel="evaluated at level",
                   ylabel="trained at level", xticks=range(len(ALL_LEVELS)), xticklabels=ALL_LEVELS,
                   yticks=range(len(trained)), yticklabels=trained)
            fig.colorbar(image, ax=ax, label="mean return")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
