"""Speed of this tree against an earlier revision, measured in one run, interleaved: is a change free?

    python -m benchmarks.revisions --base f615d21 [--what env_step ddpg_update] [--repeats 3] [--steps 3000]

The base revision is exported (``git archive``) into a temporary folder; every measurement runs in a fresh
subprocess with ``PYTHONPATH`` set to one tree, the trees alternating (base, head, base, head, ...), so both
see the same machine load. Two measurements:

- ``env_step``: control steps/s of every flexsuite task at levels 0 and 8 (``suite.load(...).step`` with
  uniform random actions, resets included, after 200 warm-up steps). The measuring code is the same for both
  trees (it uses only ``suite.load`` and ``dm_env``), so only the environment differs.
- ``ddpg_update``: each tree's own ``ddpg_update`` benchmark (``--ks 50 --skip-e2e``): our fused update's
  updates/s at K = 50 and the same run's two-jit baseline, whose ratio removes the machine's speed.

Prints a Markdown table: medians per tree and the head / base ratio (median of the per-repeat ratios).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TASKS = (("flex_reacher", "reach"), ("flex_reacher", "stay"), ("flex_thrower", "throw"), ("flex_ant", "walk"))
LEVELS = (0, 8)
WARMUP_STEPS = 200

ENV_STEP_SNIPPET = f"""
import json, sys, time
import numpy as np
from flexsuite import suite
domain, task, level, steps = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
env = suite.load(domain, task, task_kwargs=dict(flex=level, random=0))
spec = env.action_spec()
actions = np.random.RandomState(0).uniform(spec.minimum, spec.maximum, size=(steps + {WARMUP_STEPS}, *spec.shape))
env.reset()
for i, action in enumerate(actions):
    if i == {WARMUP_STEPS}:
        start = time.perf_counter()
    if env.step(action).last():
        env.reset()
print(json.dumps({{"steps_per_s": steps / (time.perf_counter() - start)}}))
"""


def export(rev: str, into: Path) -> Path:
    """The tree of git revision `rev`, written under `into` (``git archive``)."""
    into.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def run_in(tree: Path, args: list[str]) -> dict:
    """Runs ``python args`` with `tree` first on the path, in `tree`; the last stdout line parsed as JSON (or
    the whole stdout, for a benchmark that prints one indented JSON object)."""
    env = {**os.environ, "PYTHONPATH": str(tree), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "disable")}
    out = subprocess.run([sys.executable, *args], cwd=tree, env=env, check=True, capture_output=True,
                         text=True).stdout
    try:
        return json.loads(out)
    except json.JSONDecodeError:
        return json.loads(out.strip().splitlines()[-1])


def ddpg_args(tree: Path, updates: int, rounds: int) -> list[str]:
    """The command of `tree`'s own DDPG update benchmark (a module in newer trees, a script in older ones)."""
    entry = ["-m", "benchmarks.ddpg_update"] if (tree / "benchmarks" / "__init__.py").exists() else [
        "benchmarks/ddpg_update.py"]
    return [*entry, "--ks", "50", "--skip-e2e", "--updates", str(updates), "--rounds", str(rounds)]


def interleaved(trees: dict[str, Path], measure, repeats: int) -> dict[str, list[float]]:
    """`measure(tree) -> float` for each tree in turn, `repeats` times: {tree name: values}."""
    values: dict[str, list[float]] = {name: [] for name in trees}
    for _ in range(repeats):
        for name, tree in trees.items():
            values[name].append(measure(tree))
    return values


def row(label: str, values: dict[str, list[float]], digits: int = 0) -> str:
    base, head = values["base"], values["head"]
    ratio = statistics.median(h / b for b, h in zip(base, head, strict=True))
    return (f"| {label} | {statistics.median(base):.{digits}f} | {statistics.median(head):.{digits}f} "
            f"| {ratio:.2f} |")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--base", required=True, help="the earlier git revision (e.g. a commit hash)")
    p.add_argument("--what", nargs="+", choices=("env_step", "ddpg_update"), default=["env_step", "ddpg_update"])
    p.add_argument("--repeats", type=int, default=3, help="alternations of the two trees per row")
    p.add_argument("--steps", type=int, default=3000, help="timed control steps per env_step measurement")
    p.add_argument("--updates", type=int, default=300, help="updates per round of the DDPG benchmark")
    p.add_argument("--rounds", type=int, default=3, help="rounds of the DDPG benchmark per repeat")
    args = p.parse_args(argv)
    if args.repeats < 1 or args.steps < 1:
        p.error("--repeats and --steps must be >= 1")
    head_rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], check=True,
                              capture_output=True, text=True).stdout.strip()
    print(f"Machine: {platform.node()}, {os.cpu_count()} CPUs, {platform.machine()}; "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; load before {os.getloadavg()[0]:.2f}; "
          f"base {args.base}, head {head_rev} (working tree); {args.repeats} alternations per row.\n")
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"base": export(args.base, Path(tmp) / "base"), "head": ROOT}
        if "env_step" in args.what:
            print("| task, level: control steps/s | base | head | head / base |\n| --- | --- | --- | --- |")
            for domain, task in TASKS:
                for level in LEVELS:
                    values = interleaved(trees, lambda tree, d=domain, t=task, lv=level: run_in(
                        tree, ["-c", ENV_STEP_SNIPPET, d, t, str(lv), str(args.steps)])["steps_per_s"],
                        args.repeats)
                    print(row(f"{domain}/{task}, level {level}", values), flush=True)
            print()
        if "ddpg_update" in args.what:
            reports = interleaved(trees, lambda tree: run_in(tree, ddpg_args(tree, args.updates, args.rounds)),
                                  args.repeats)
            print("| DDPG update (K = 50, paper preset) | base | head | head / base |\n| --- | --- | --- | --- |")
            ours = {n: [r["updates"]["ours_k50"]["median_updates_per_s"] for r in reps] for n, reps in
                    reports.items()}
            print(row("ours, updates/s", ours))
            speedup = {n: [r["updates"]["ours_k50"]["ratio_to_baseline_median"] for r in reps]
                       for n, reps in reports.items()}
            print(row("ours / the same run's two-jit baseline", speedup, digits=2))
    print(f"\nload after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
