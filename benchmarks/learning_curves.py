"""Learning curves of the runs benchmarks/learning_runs.sh writes: evaluation return against training steps,
one thin line per seed and the median over seeds, one panel per task and flexibility level.

    .venv/bin/python -m benchmarks.learning_curves [LOGDIR] [--out docs/images/learning_curves.png]
"""

from __future__ import annotations

import argparse
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.learning_table import load_runs
from flexsuite import atomic

COLOURS = {"paper": "tab:blue", "modern": "tab:orange"}
RUN_NAME = re.compile(r"(?P<task>.+)-(?P<preset>paper|modern)-s(?P<seed>\d+)")


def eval_curve(rows: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """(steps, mean evaluation returns) of a run's evaluation rows, in step order."""
    ev = [(r["step"], r["return"]) for r in rows if r["kind"] == "eval"]
    return np.array([s for s, _ in ev], float), np.array([r for _, r in ev], float)


def median_curve(curves: list[tuple[np.ndarray, np.ndarray]], grid: np.ndarray) -> np.ndarray:
    """The median over runs of each run's last evaluation at or before each grid step (NaN before the first)."""
    values = []
    for steps, returns in curves:
        idx = np.searchsorted(steps, grid, side="right") - 1
        values.append(np.where(idx >= 0, returns[np.maximum(idx, 0)], np.nan))
    values = np.array(values)
    out = np.full(grid.shape, np.nan)
    seen = ~np.all(np.isnan(values), axis=0)  # grid steps before any run's first evaluation stay NaN
    out[seen] = np.nanmedian(values[:, seen], axis=0)
    return out


def _title(task: str) -> str:
    """'flex_reacher-reach-flex4-angles' -> 'flex_reacher/reach, flex 4, angles'."""
    parts = task.split("-")
    title = "/".join(parts[:2])
    for p in parts[2:]:
        title += ", " + (f"flex {p[4:]}" if re.fullmatch(r"flex\d", p) else p)
    return title


def plot(logdir: Path, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for name, _, rows, _ in load_runs(logdir):
        m = RUN_NAME.fullmatch(name)
        if m:  # runs with other suffixes (e.g. "-paper-updcritic-") are left out
            panels[m["task"]][m["preset"]].append(eval_curve(rows))
    if not panels:
        raise SystemExit(f"no finished runs named <task>-<paper|modern>-s<seed> in {logdir}")
    cols = min(2, len(panels))
    rows_ = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows_, cols, figsize=(5.5 * cols, 3.6 * rows_), squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax, (task, by_preset) in zip(axes.flat, sorted(panels.items()), strict=False):
        for preset, curves in sorted(by_preset.items(), key=lambda kv: kv[0] != "paper"):
            for steps, returns in curves:
                ax.plot(steps, returns, color=COLOURS[preset], alpha=0.25, lw=0.8)
            grid = np.linspace(0, max(steps[-1] for steps, _ in curves if len(steps)), 201)  # not past the runs
            ax.plot(grid, median_curve(curves, grid), color=COLOURS[preset], lw=2,
                    label=f"{preset} (median of {len(curves)} seeds)")
        ax.set_title(_title(task), fontsize=10)
        ax.set_xlabel("training steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    for ax in axes[:, 0]:
        ax.set_ylabel("mean evaluation return (5 episodes)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic.savefig(fig, out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("logdir", nargs="?", type=Path, default=Path("logs/learning"))
    p.add_argument("--out", type=Path, default=Path("docs/images/learning_curves.png"))
    args = p.parse_args(argv)
    print(plot(args.logdir, args.out))


if __name__ == "__main__":
    main()
