"""The learning tables of docs/agents.md from finished runs: one row per run, then one row per setting over seeds.

    .venv/bin/python -m benchmarks.learning_table [LOGDIR]          (default logs/learning)

Run names follow benchmarks/learning_runs.sh: `<setting>-s<seed>`; a setting's row lists every seed's final
100-episode success rate (or, for tasks without success, the best mean evaluation return) and how many seeds
reach the thresholds of docs/agents.md's claims (success >= 90%; cartpole best eval >= 600 with paper, >= 850
with modern).
"""

from __future__ import annotations

import json
import re
import statistics
import sys
from collections import defaultdict
from pathlib import Path

CARTPOLE_THRESHOLDS = {"paper": 600.0, "modern": 850.0}


def load_runs(logdir: Path) -> list[tuple[str, dict, list[dict]]]:
    """(run name, summary, metrics rows) of every finished run, sorted by name."""
    out = []
    for p in sorted(logdir.glob("*/summary.json")):
        rows = [json.loads(x) for x in (p.parent / "metrics.jsonl").read_text().splitlines()]
        out.append((p.parent.name, json.loads(p.read_text()), rows))
    return out


def curve(rows: list[dict], window: int = 10_000, windows: int = 10) -> list[float | None]:
    """The last evaluation return in each `window`-step window (the last window also takes step 100k)."""
    points: dict[int, float] = {}
    for r in rows:
        if r["kind"] == "eval":
            points[min((r["step"] - 1) // window, windows - 1)] = r["return"]
    return [points.get(i) for i in range(windows)]


def per_run_table(runs) -> list[str]:
    lines = ["| run | best mean eval return (step) | final 100-ep return | final success | "
             "eval return at 10k, 20k, ... 100k |", "| --- | --- | --- | --- | --- |"]
    for name, s, rows in runs:
        pts = ", ".join("-" if x is None else f"{x:.0f}" for x in curve(rows))
        succ = "null" if s["final_success_rate"] is None else f"{100 * s['final_success_rate']:.0f}%"
        lines.append(f"| {name} | {s['best_eval_return']:.1f} ({s['best_step']}) | "
                     f"{s['final_eval_return']:.1f} +- {s['final_eval_return_std']:.1f} | {succ} | {pts} |")
    return lines


def per_setting_table(runs) -> list[str]:
    groups: dict[str, list[tuple[int, dict]]] = defaultdict(list)
    for name, s, _ in runs:
        m = re.fullmatch(r"(.+)-s(\d+)", name)
        if m:
            groups[m.group(1)].append((int(m.group(2)), s))
    lines = ["| setting | seeds | final success per seed | seeds >= 90% success | best eval return per seed | "
             "seeds at the cartpole threshold |", "| --- | --- | --- | --- | --- | --- |"]
    for setting, items in sorted(groups.items()):
        items.sort()
        best = [s["best_eval_return"] for _, s in items]
        rates = [s["final_success_rate"] for _, s in items]
        has_success = all(r is not None for r in rates)
        succ = ", ".join(f"{100 * r:.0f}%" for r in rates) if has_success else "-"
        n_ok = f"{sum(r >= 0.9 for r in rates)} of {len(rates)}" if has_success else "-"
        preset = items[0][1]["preset"]
        threshold = CARTPOLE_THRESHOLDS.get(preset) if setting.startswith("cartpole-balance") else None
        n_cp = f"{sum(b >= threshold for b in best)} of {len(best)} (>= {threshold:.0f})" if threshold else "-"
        seeds = ", ".join(str(i) for i, _ in items)
        lines.append(f"| {setting} | {seeds} | {succ} | {n_ok} | {', '.join(f'{b:.1f}' for b in best)} "
                     f"(mean {statistics.mean(best):.1f}) | {n_cp} |")
    return lines


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    logdir = Path(argv[0] if argv else "logs/learning")
    if not logdir.is_dir():
        raise SystemExit(f"{logdir} is not a directory of learning runs (benchmarks/learning_runs.sh writes one)")
    runs = load_runs(logdir)
    print("\n".join(per_setting_table(runs)))
    print()
    print("\n".join(per_run_table(runs)))


if __name__ == "__main__":
    main()
