"""`flexsuite-experiment report`: a sweep's `report.md` (what ran, what is done, the aggregate table) and its
figures, written into the sweep's results folder from the tables (`analysis.experiments.tables`)."""

from __future__ import annotations

from pathlib import Path

from analysis.experiments import figures, layout, tables
from analysis.experiments.sweep import Sweep

PERFORMANCE_PNG, ROBUSTNESS_PNG, REPORT = "performance.png", "robustness.png", "report.md"


def _number(value, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _with_ci(row: dict, metric: str) -> str:
    mean, ci = row[f"{metric}_mean"], row[f"{metric}_ci95"]
    return _number(mean) + ("" if ci is None else f" +- {ci:.1f}")


# (column title, metric, shown as: "ci" mean +- CI, "rate" a mean with 2 digits)
_COLUMNS = {
    False: (("best eval return", "best_eval_return", "ci"), ("final return", "final_eval_return", "ci"),
            ("success", "final_success_rate", "rate")),
    True: (("best policy", "best_policy_return", "ci"), ("final policy", "final_policy_return", "ci"),
           ("best success", "best_policy_success_rate", "rate")),
}


def markdown_table(aggregate: list[dict], robustness: bool) -> str:
    """The aggregate rows as a Markdown table: mean +- 95% CI over seeds of the returns, success, references."""
    columns = _COLUMNS[robustness]
    head = ["task", "level", "sensors", "inputs", "eval level", *(c[0] for c in columns), "scripted ref", "seeds"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in aggregate:
        values = [_with_ci(r, m) if how == "ci" else _number(r[f"{m}_mean"], 2) for _, m, how in columns]
        cells = [f"{r['domain']}/{r['task']}", str(r["level"]), r["sensors"], r["task_inputs"], str(r["eval_level"]),
                 *values, _number(r["ref_scripted_return_mean"]), str(r["best_eval_return_n"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_report(sweep: Sweep, root: Path) -> Path:
    """Write the tables, the figures and report.md into the sweep's folder; report.md's path."""
    folder = sweep.folder(root)
    _, aggregate_path = tables.write_tables(sweep, root)
    aggregate = tables.read_csv(aggregate_path)
    state = layout.status(sweep, root)
    exp, scale = sweep.experiment, sweep.scale
    lines = [f"# {exp.name}: {exp.title} (scale {scale.name}, version {sweep.version})", "",
             f"Scale: {scale.about}.", ""]
    for kind, counts in state["counts"].items():
        if sum(counts.values()):
            lines.append(f"- {kind}: {counts['done']} of {sum(counts.values())} done, {counts['failed']} failed")
    lines += [f"- failed: {key}: {error}" for key, error in state["failed"]]
    lines += ["", "Mean over seeds +- the half-width of the 95% t interval; returns are undiscounted episode "
              "returns; the scripted reference is flexsuite.baselines' PD / open-loop throw / trot.", ""]
    lines.append(markdown_table(aggregate, exp.robustness) if aggregate else "No results yet.")
    if aggregate:
        png = ROBUSTNESS_PNG if exp.robustness else PERFORMANCE_PNG
        (figures.plot_robustness if exp.robustness else figures.plot_performance)(aggregate, folder / png)
        lines += ["", f"![{png}]({png})"]
    path = folder / REPORT
    path.write_text("\n".join(lines) + "\n")
    return path
