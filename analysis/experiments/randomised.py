"""exp4's figure and summary: a policy trained across flexibility beside the fixed-level policies.

    table = tables.read_csv(folder / "exp4.csv")              # rows of `tables.rows` with the PAIRED columns
    plot_randomised(table, folder / "randomised.png")        # one panel per task, x = evaluation level
    summary_lines(table)                                     # Markdown: per task, the mean differences

Both read exp4's per-run rows (`analysis.experiments.tables`): the randomised run's mean return at each
evaluation level (``<policy>_policy_return``) beside, for the same task, seed and evaluation level, the
fixed-level policy trained at that level (``on_level_<policy>_policy_return``) and the mean over the trained
levels of the fixed-level policies (``fixed_mean_<policy>_policy_return``). Returns are undiscounted episode
returns; `policy` is "best" (the best checkpoint) or "final".
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from flexsuite import atomic

RANDOMISED_PNG = "randomised.png"
POLICIES = ("best", "final")
BASELINES = {"on_level": "on-level fixed policy", "fixed_mean": "fixed-level average"}


def _check_policy(policy: str) -> None:
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r}; valid: {', '.join(POLICIES)}")


def _tasks(table: list[dict]) -> dict[str, list[dict]]:
    """Rows per task ("domain/task"), in the table's order."""
    out: dict[str, list[dict]] = defaultdict(list)
    for row in table:
        out[f"{row['domain']}/{row['task']}"].append(row)
    return out


def t_interval(values: list[float]) -> tuple[float, float | None]:
    """(mean, half-width of the 95% t interval of the mean, None for fewer than 2 values) of `values`
    (`analysis.experiments.tables.summarise`)."""
    from analysis.experiments.tables import summarise

    stats = summarise(values)
    return stats["mean"], stats["ci95"]


def _paired(rows: list[dict], baseline: str, policy: str) -> list[tuple[dict, float]]:
    """The rows where the randomised policy and `baseline` both have a return, each with randomised minus
    baseline."""
    _check_policy(policy)
    if baseline not in BASELINES:
        raise ValueError(f"unknown baseline {baseline!r}; valid: {', '.join(BASELINES)}")
    metric = f"{policy}_policy_return"
    return [(row, row[metric] - row[f"{baseline}_{metric}"]) for row in rows
            if row.get(metric) is not None and row.get(f"{baseline}_{metric}") is not None]


def seed_differences(rows: list[dict], baseline: str, policy: str = "best") -> dict[int, float]:
    """Per seed, the mean over evaluation levels of (randomised return - `baseline`'s return), over the levels
    where both exist; `baseline` is "on_level" or "fixed_mean". Seeds with no such level are left out."""
    per_seed: dict[int, list[float]] = defaultdict(list)
    for row, difference in _paired(rows, baseline, policy):
        per_seed[row["seed"]].append(difference)
    return {seed: float(np.mean(d)) for seed, d in sorted(per_seed.items())}


def paired_levels(rows: list[dict], baseline: str, policy: str = "best") -> list[int]:
    """The evaluation levels at which the randomised policy and `baseline` both have a return."""
    return sorted({row["eval_level"] for row, _ in _paired(rows, baseline, policy)})


def summary_lines(table: list[dict], policy: str = "best") -> list[str]:
    """Markdown lines: per task, the mean over evaluation levels of randomised minus on-level and randomised
    minus the fixed-level average (`seed_differences`; above 0: the randomised policy earns more), as mean +-
    the 95% t interval over seeds (n seeds), with the number of evaluation levels averaged."""
    lines = []
    for task, rows in _tasks(table).items():
        parts = []
        for baseline, name in BASELINES.items():
            diffs = list(seed_differences(rows, baseline, policy).values())
            if not diffs:
                parts.append(f"minus the {name}: no paired results")
                continue
            mean, ci = t_interval(diffs)
            spread = "" if ci is None else f" +- {ci:.1f}"
            levels = len(paired_levels(rows, baseline, policy))
            parts.append(f"minus the {name} {mean:+.1f}{spread} (n = {len(diffs)} seeds, {levels} levels)")
        lines.append(f"- {task}, {policy} policy: randomised " + "; ".join(parts))
    return lines


SIGN_NOTE = ("Differences of undiscounted returns, randomised minus fixed-level, averaged over the evaluation "
             "levels: above 0, the policy trained across flexibility earns more.")


def level_curves(rows: list[dict], policy: str = "best") -> dict[str, dict]:
    """Per curve ("randomised", "on_level", "fixed_mean"): {"levels", "mean", "std"} over seeds at each
    evaluation level where it has values (std with ddof 1, 0 for one seed)."""
    _check_policy(policy)
    metric = f"{policy}_policy_return"
    columns = {"randomised": metric, **{b: f"{b}_{metric}" for b in BASELINES}}
    out = {}
    for curve, column in columns.items():
        by_level: dict[int, list[float]] = defaultdict(list)
        for row in rows:
            if row.get(column) is not None:
                by_level[row["eval_level"]].append(row[column])
        levels = sorted(by_level)
        out[curve] = {"levels": levels, "mean": [float(np.mean(by_level[lv])) for lv in levels],
                      "std": [float(np.std(by_level[lv], ddof=1)) if len(by_level[lv]) > 1 else 0.0
                              for lv in levels]}
    return out


def plot_randomised(table: list[dict], path: Path, policy: str = "final") -> Path:
    """One panel per task: x the evaluation level, the randomised policy's mean return over seeds with a
    one-std band, the on-level fixed policies (markers) and the fixed-level average (dashed); written to
    `path` (PNG)."""
    from analysis.experiments.figures import layout, legend_below, pyplot

    plt = pyplot()
    tasks = _tasks(table)
    if not tasks:
        raise ValueError("no exp4 rows to plot: run the experiment first (flexsuite-experiment run exp4)")
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.5 * len(tasks), 3.5), squeeze=False)
    for ax, (task, rows) in zip(axes[0], tasks.items(), strict=True):
        curves = level_curves(rows, policy)
        r = curves["randomised"]
        mean, std = np.array(r["mean"]), np.array(r["std"])
        label = f"randomised ({rows[0].get('flex_range') or 'drawn'})"
        ax.plot(r["levels"], mean, "o-", color="C0", label=label)
        ax.fill_between(r["levels"], mean - std, mean + std, color="C0", alpha=0.2)
        on = curves["on_level"]
        ax.plot(on["levels"], on["mean"], "s", color="C1", label=BASELINES["on_level"])
        avg = curves["fixed_mean"]
        ax.plot(avg["levels"], avg["mean"], "--", color="C2", label=BASELINES["fixed_mean"])
        ax.set(title=task, xlabel="evaluation level", ylabel=f"{policy} policy return", xticks=range(9))
        ax.grid(alpha=0.3)
    layout(fig, legend_below(fig, axes[0]))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic.savefig(fig, path, dpi=100)
    plt.close(fig)
    return path


def write_outputs(table: list[dict], folder: Path) -> tuple[Path, list[str]]:
    """The figure (`RANDOMISED_PNG` in `folder`, the sweep's) and the summary lines of the best and final
    policies, from exp4's per-run table (`analysis.experiments.tables`, as written and read back)."""
    png = plot_randomised(table, Path(folder) / RANDOMISED_PNG)
    return png, [SIGN_NOTE, "", *(line for policy in POLICIES for line in summary_lines(table, policy))]
