"""The learning tables of docs/agents.md from finished runs: one row per run, then one row per setting over seeds.

    .venv/bin/python -m benchmarks.learning_table [LOGDIR] [--claims]          (default logs/learning)

`--learnability` adds the table of tasks version 2's learnability criteria (docs/agents.md): per task and level,
each seed's final result against the references of `flexsuite.measure.baselines` on 100 episodes of the same
level and version (seed 0, as docs/baselines.md): reach and stay meet it at `LEARNABLE_SHARE` of the level-aware
PD's margin over random, the thrower when its mean puck displacement beats every constant action's
(`push_plus`, `push_minus`); a level passes with `LEARNABLE_SEEDS` of its seeds.

`--claims` adds the table of the task claims: for `flex_thrower/throw`, `flex_reacher/stay` and
`flex_ant/walk`, each seed's final result (the best policy's 100-episode re-evaluation: its mean puck
displacement, return, or forward progress) against the reference policy of `flexsuite.measure.baselines` at the same
level (the best scripted throw's distance x 0.8; the PD controller's return; the trot's forward progress).
Runs whose `summary.json` predates `final_outcomes` are re-evaluated exactly as their trainer did (best policy,
the trainer's final-evaluation seed), and the re-evaluation's return is checked against the summary's.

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
from typing import NamedTuple

CARTPOLE_THRESHOLDS = {"paper": 600.0, "modern": 850.0}
# The task claims: (domain, task) -> (what is compared, the reference policy, the factor on its score). A seed
# meets the claim when its final result is at least factor x the reference's (above it, for factor 1).
TASK_CLAIMS = {
    ("flex_thrower", "throw"): ("puck_displacement", "open_loop_throw", 0.8),
    ("flex_reacher", "stay"): ("return", "pd", 1.0),
    ("flex_ant", "walk"): ("forward_progress", "trot", 1.0),
}
# Tasks version 2's learnability criteria: (domain, task) -> (what is compared, how a seed's bar is made from the
# references, the seeds a level needs out of those run).
LEARNABLE_SHARE = 0.8
LEARNABILITY = {
    ("flex_reacher", "reach"): ("return", "margin", (2, 3)),
    ("flex_reacher", "stay"): ("return", "margin", (2, 3)),
    ("flex_thrower", "throw"): ("puck_displacement", "constants", (3, 3)),
}
REFERENCE_EPISODES = 100
RUN_SETTING = re.compile(r"(?P<domain>[a-z_]+)-(?P<task>[a-z]+)-flex(?P<flex>\d)-.+-s(?P<seed>\d+)")


class Run(NamedTuple):
    name: str  # the single-run name, <setting>-s<seed> (a multi-seed member's too)
    summary: dict
    rows: list[dict]
    path: Path


MEMBER_DIR = re.compile(r"seed_\d+")


def load_runs(logdir: Path) -> list[Run]:
    """Every finished run under `logdir`, sorted by name: its directories (`<setting>-s<seed>`) and the members
    of multi-seed runs (`<run>/seed_<k>`, `<run>/flex<L>/seed_<k>`, named from their config.json as a single
    run of theirs would be)."""
    from agents import run_dir as rundir
    from agents.trainer import run_name

    out = []
    for p in logdir.rglob("summary.json"):
        rows = [json.loads(x) for x in (p.parent / "metrics.jsonl").read_text().splitlines()]
        name = run_name(rundir.read_config(p.parent)) if MEMBER_DIR.fullmatch(p.parent.name) else p.parent.name
        out.append(Run(name, json.loads(p.read_text()), rows, p.parent))
    return sorted(out, key=lambda run: run.name)


def curve(rows: list[dict], window: int = 10_000, windows: int = 10) -> list[float | None]:
    """The last evaluation return in each `window`-step window (the last window also takes the budget's end)."""
    points: dict[int, float] = {}
    for r in rows:
        if r["kind"] == "eval":
            points[min((r["step"] - 1) // window, windows - 1)] = r["return"]
    return [points.get(i) for i in range(windows)]


def per_run_table(runs) -> list[str]:
    lines = ["| run | best mean eval return (step) | final 100-ep return | final success | "
             "eval return at each tenth of the budget | wall time (min) |", "| --- | --- | --- | --- | --- | --- |"]
    for name, s, rows, _ in runs:
        budget = s.get("steps", 100_000)
        pts = ", ".join("-" if x is None else f"{x:.0f}" for x in curve(rows, window=max(budget // 10, 1)))
        succ = "null" if s["final_success_rate"] is None else f"{100 * s['final_success_rate']:.0f}%"
        wall = f"{s['train_time_s'] / 60:.0f}" if "train_time_s" in s else "-"
        lines.append(f"| {name} | {s['best_eval_return']:.1f} ({s['best_step']}) | "
                     f"{s['final_eval_return']:.1f} +- {s['final_eval_return_std']:.1f} | {succ} | {pts} | {wall} |")
    return lines


def per_setting_table(runs) -> list[str]:
    groups: dict[str, list[tuple[int, dict]]] = defaultdict(list)
    for name, s, _, _ in runs:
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


def final_result(run_dir: Path, summary: dict, measure: str) -> float:
    """A finished run's final result: its summary's ``final_eval_return`` or ``final_outcomes[measure]``; a
    summary written before outcomes existed gets the same final evaluation again (best policy, the trainer's
    final-evaluation seed and episode count), whose return must equal the summary's."""
    if measure == "return":
        return summary["final_eval_return"]
    if measure in summary.get("final_outcomes", {}):
        return summary["final_outcomes"][measure]
    from agents.evaluate import evaluate_run
    from agents.trainer import seeds

    res = evaluate_run(run_dir, episodes=summary["final_eval_episodes"], seed=seeds(summary["seed"])["final_env"],
                       which="best" if (run_dir / "best").exists() else "latest")
    if abs(res["return"] - summary["final_eval_return"]) > 1e-6 * max(1.0, abs(res["return"])):
        raise ValueError(f"{run_dir}: the re-evaluation returned {res['return']}, the summary says "
                         f"{summary['final_eval_return']}: not the same evaluation")
    return res["outcomes"][measure]


def claim_rows(results: dict[str, dict[int, float]], references: dict[str, float], factors: dict[str, float]
               ) -> list[str]:
    """The claims table from {setting: {seed: final result}}, {setting: reference score} and {setting: factor}:
    a seed meets the claim when its result >= factor x the reference (> the reference where the factor is 1)."""
    lines = ["| setting | seeds | final result per seed | reference | claim | seeds meeting it |",
             "| --- | --- | --- | --- | --- | --- |"]
    for setting in sorted(results):
        seeds_ = sorted(results[setting])
        values = [results[setting][k] for k in seeds_]
        ref, factor = references[setting], factors[setting]
        bar = factor * ref
        ok = sum(v > bar if factor == 1 else v >= bar for v in values)
        claim = f"> {ref:.3g}" if factor == 1 else f">= {factor:g} x {ref:.3g} = {bar:.3g}"
        lines.append(f"| {setting} | {', '.join(map(str, seeds_))} | {', '.join(f'{v:.3g}' for v in values)} | "
                     f"{ref:.3g} | {claim} | {ok} of {len(values)} |")
    return lines


def claims_table(logdir: Path, runs) -> list[str]:
    """The task claims of every finished thrower, stay and ant run in `logdir` (see the module docstring)."""
    from flexsuite.measure.baselines import reference_scores
    from flexsuite.versions import UNVERSIONED

    results: dict[str, dict[int, float]] = defaultdict(dict)
    references: dict[str, float] = {}
    factors: dict[str, float] = {}
    cache: dict[tuple, dict] = {}
    for name, summary, _, path in runs:
        m = RUN_SETTING.fullmatch(name)
        if not m or (m["domain"], m["task"]) not in TASK_CLAIMS:
            continue
        measure, policy, factor = TASK_CLAIMS[m["domain"], m["task"]]
        setting = name[: name.rindex("-s")]
        results[setting][int(m["seed"])] = final_result(path, summary, measure)
        # the references of the tasks version the run trained on (a summary without one: version 1)
        version = (summary or {}).get("env", {}).get("tasks_version", UNVERSIONED)
        key = (m["domain"], m["task"], int(m["flex"]), version)
        if key not in cache:
            cache[key] = reference_scores(*key[:3], episodes=20, seed=0, version=version)
        references[setting], factors[setting] = cache[key][policy][measure], factor
    return claim_rows(results, references, factors)


def learnability_bar(rule: str, measure: str, references: dict[str, dict[str, float]]) -> tuple[float, str]:
    """A seed's bar under a learnability rule, from a level's reference scores (`reference_scores`' rows), and
    how it was made: ``margin``, random + LEARNABLE_SHARE x (level-aware PD - random) on `measure`;
    ``constants``, the better of the two constant actions (a seed must exceed it)."""
    if rule == "margin":
        lo, hi = references["random"][measure], references["pd"][measure]
        bar = lo + LEARNABLE_SHARE * (hi - lo)
        return bar, f">= {lo:.1f} + {LEARNABLE_SHARE:g} x ({hi:.1f} - {lo:.1f}) = {bar:.1f}"
    if rule == "constants":
        plus, minus = references["push_plus"][measure], references["push_minus"][measure]
        bar = max(plus, minus)
        return bar, f"> max(+1: {plus:.3f}, -1: {minus:.3f}) = {bar:.3f}"
    raise ValueError(f"unknown learnability rule {rule!r}; valid: margin, constants")


def learnability_rows(results: dict[tuple[str, str, int], dict[int, float]],
                      references: dict[tuple[str, str, int], dict[str, dict[str, float]]]) -> list[str]:
    """The learnability table from {(domain, task, level): {seed: final result}} and the references of each
    (domain, task, level): per row the seeds' results, the bar, the seeds meeting it and the verdict."""
    lines = ["| task | level | seeds | final result per seed (100 episodes) | bar | seeds meeting it | met |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for key in sorted(results):
        domain, task, level = key
        measure, rule, (need, of) = LEARNABILITY[domain, task]
        bar, how = learnability_bar(rule, measure, references[key])
        seeds_ = sorted(results[key])
        values = [results[key][k] for k in seeds_]
        ok = sum(v > bar if rule == "constants" else v >= bar for v in values)
        verdict = "yes" if len(values) >= of and ok >= need * len(values) / of else "no"
        fmt = ".3f" if measure != "return" else ".1f"
        lines.append(f"| {domain}/{task} | {level} | {', '.join(map(str, seeds_))} | "
                     f"{', '.join(format(v, fmt) for v in values)} ({measure}) | {how} | {ok} of {len(values)} | "
                     f"{verdict} (needs {need} of {of}) |")
    return lines


def learnability_table(runs, reference=None) -> list[str]:
    """Tasks version 2's learnability table of every finished reach, stay and throw run (the module
    docstring); `reference` scores a (domain, task, level, version) (default: `reference_scores` on
    REFERENCE_EPISODES episodes, seed 0)."""
    if reference is None:
        from flexsuite.measure.baselines import reference_scores

        def reference(domain, task, level, version):
            return reference_scores(domain, task, level, episodes=REFERENCE_EPISODES, seed=0, version=version)

    results: dict[tuple[str, str, int], dict[int, float]] = defaultdict(dict)
    references: dict[tuple[str, str, int], dict] = {}
    for name, summary, _, path in runs:
        m = RUN_SETTING.fullmatch(name)
        if not m or (m["domain"], m["task"]) not in LEARNABILITY:
            continue
        version = summary.get("env", {}).get("tasks_version")
        if version != 2:
            continue  # the criteria are tasks version 2's
        key = (m["domain"], m["task"], int(m["flex"]))
        results[key][int(m["seed"])] = final_result(path, summary, LEARNABILITY[key[:2]][0])
        if key not in references:
            references[key] = reference(*key, version)
    return learnability_rows(results, references)


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    claims, learnability = "--claims" in argv, "--learnability" in argv
    argv = [a for a in argv if a not in ("--claims", "--learnability")]
    logdir = Path(argv[0] if argv else "logs/learning")
    if not logdir.is_dir():
        raise SystemExit(f"{logdir} is not a directory of learning runs (benchmarks/learning_runs.sh writes one)")
    runs = load_runs(logdir)
    print("\n".join(per_setting_table(runs)))
    print()
    print("\n".join(per_run_table(runs)))
    if claims:
        print()
        print("\n".join(claims_table(logdir, runs)))
    if learnability:
        print()
        print("\n".join(learnability_table(runs)))


if __name__ == "__main__":
    main()
