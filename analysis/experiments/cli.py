"""``flexsuite-experiment``: run the paper's experiments as sweeps, see what is done, write the tables.

    flexsuite-experiment run exp1 --scale smoke                 # an embedded local Ray on this machine
    flexsuite-experiment run exp2 --scale paper --address head:6379 --root /mnt/nfs/logs   # a cluster
    flexsuite-experiment run exp3 --scale laptop --only information   # Fig. 4's jobs alone
    flexsuite-experiment run exp3 --scale laptop --tasks flex_thrower/throw   # one task's jobs alone
    flexsuite-experiment status exp1 --scale smoke
    flexsuite-experiment tables exp1 --scale smoke
    flexsuite-experiment report exp1 --scale smoke               # report.md and the figures
    flexsuite-experiment report exp1 exp2 exp3 --scale laptop    # each one's report.md, and report-laptop.md
    flexsuite-experiment export exp2 --scale laptop --to docs/experiments   # the small results, to commit

`export` copies the small results (no checkpoints) into `--to`, a folder of the same layout to commit, which
`report --root` reads and from which a sweep continues elsewhere (`analysis.experiments.export`).
`report` writes each experiment's report.md into its folder and, for several experiments, the combined
`<root>/report-<scale>.md` with the paper's claims tested (`analysis.experiments.report`); the paths printed.
`run` runs every job not yet done (`analysis.experiments.runner`), then writes the tables; its exit status
is 0 when every job is done, 1 when some failed (each named with its error). A damaged result file
(`analysis.experiments.results`) is not done: `run` moves it aside and redoes its job, `status` lists it,
`tables` and `report` leave it out and name it on stderr (exit status 1). Ctrl-C (exit status 130) and SIGTERM
(143, what a cluster scheduler or `kill` sends) stop the sweep with one line saying how to resume. Bad input (an unknown
experiment or scale, an address with no cluster behind it) is one line, ``flexsuite-experiment: error: ...``,
exit status 2, with nothing written. docs/experiments.md describes the experiments, scales and outputs.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import signal
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from agents.cli import Parser, run
from analysis.experiments import export, layout, report, runner, tables, work
from analysis.experiments.definitions import EXPERIMENTS, SCALES, get_scale
from analysis.experiments.progress import RUN_TIME_NOTE, run_time_text
from analysis.experiments.registry import independent_kinds
from analysis.experiments.sweep import build_sweep
from flexsuite.argtypes import bounded_int
from flexsuite.versions import TASKS_VERSION, VERSIONS

PROG = "flexsuite-experiment"
DEFAULT_ROOT = Path("logs")


def _choice(kind: str, valid: dict):
    def parse(text: str) -> str:
        if text not in valid:
            raise argparse.ArgumentTypeError(f"unknown {kind} {text!r}; valid: {', '.join(valid)}")
        return text
    parse.__name__ = kind
    return parse


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value >= 0 or math.isinf(value):
        raise argparse.ArgumentTypeError(f"expected a number of seconds >= 0, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog=PROG, description="The paper's experiments as resumable sweeps on Ray "
                    "(docs/experiments.md).")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for name, text in (("run", "run what is not done yet, then write the tables"),
                       ("status", "print what is done, failed, started and pending"),
                       ("tables", "write the CSV tables from the results so far"),
                       ("report", "write the tables, the figures and report.md from the results so far"),
                       ("export", "copy the small results (no checkpoints) into --to, a folder to commit")):
        sub = commands.add_parser(name, help=text, description=text)
        if name == "report":
            sub.add_argument("experiment", type=_choice("experiment", EXPERIMENTS), nargs="+",
                             help=f"one or more of {', '.join(EXPERIMENTS)}; several also write the combined "
                                  "<root>/report-<scale>.md")
        else:
            sub.add_argument("experiment", type=_choice("experiment", EXPERIMENTS),
                             help=f"one of {', '.join(EXPERIMENTS)}")
        sub.add_argument("--scale", type=_choice("scale", SCALES), default="smoke",
                         help=f"one of {', '.join(SCALES)} (default smoke)")
        sub.add_argument("--root", type=Path, default=DEFAULT_ROOT,
                         help="results root: <root>/<experiment>/<scale>-<version>/ (default logs)")
        sub.add_argument("--tasks-version", type=int, choices=VERSIONS, default=TASKS_VERSION,
                         help=f"the tasks version of the runs and references (default {TASKS_VERSION}; the "
                              "committed laptop results are version 1's)")
        if name == "export":
            sub.add_argument("--to", type=Path, required=True,
                             help="the folder to copy into, with the results root's layout (e.g. docs/experiments)")
        if name == "run":
            sub.add_argument("--address", default=None,
                             help="a running Ray cluster (host:port, ray://host:port, auto); default "
                                  "$RAY_ADDRESS, else an embedded local Ray")
            sub.add_argument("--num-cpus", type=bounded_int(1), default=None,
                             help="CPUs of the embedded local Ray (default: all of this machine's)")
            sub.add_argument("--cpus-per-run", type=bounded_int(1), default=1,
                             help="CPUs each job declares and threads its worker runs (default 1: one run per "
                                  "core, the fastest layout on a laptop: benchmarks/RESULTS.md)")
            sub.add_argument("--retries", type=bounded_int(0), default=runner.DEFAULT_RETRIES,
                             help=f"retries of a failed job (default {runner.DEFAULT_RETRIES})")
            sub.add_argument("--lock-wait", type=_seconds, default=work.LOCK_WAIT_S, metavar="SECONDS",
                             help="how long a job waits for a run directory another trainer holds before it "
                                  f"fails, once (default {work.LOCK_WAIT_S:g})")
            sub.add_argument("--only", nargs="+", choices=independent_kinds(), default=None, metavar="KIND",
                             help="run only the jobs of these kinds (of "
                                  f"{', '.join(independent_kinds())}: those that need no other job), e.g. "
                                  "exp3's information jobs alone")
            sub.add_argument("--tasks", nargs="+", default=None, metavar="DOMAIN/TASK",
                             help="run only the jobs of these tasks (e.g. flex_thrower/throw; the sweep's tasks "
                                  "are named where one is not its): the cheap ones first, so that a sweep cut "
                                  "short leaves whole tasks done")
    return parser


def _print_status(sweep, root: Path) -> None:
    state = layout.status(sweep, root)
    print(f"{sweep.experiment.name} ({sweep.experiment.title}) at scale {sweep.scale.name}, version "
          f"{sweep.version}: {sweep.folder(root)}")
    for kind, counts in state["counts"].items():
        total = sum(counts.values())
        if total:
            print(f"  {kind}: {counts['done']}/{total} done, {counts['failed']} failed, {counts['started']} "
                  f"started, {counts['pending']} pending")
            if kind == "train":
                for task, times in state["run_times"].items():
                    print(f"    {task}: {run_time_text(times)} ({RUN_TIME_NOTE})")
    for key, error in state["failed"]:
        print(f"  failed: {key}: {error}")
    for other in state["other_versions"]:
        print(f"  another version's results (not read): {other}")
    for path, problem in state["damaged"]:
        print(f"  damaged: {path}: {problem} (`run` moves it aside and redoes its job)")
    for path in state["set_aside"]:
        print(f"  set aside earlier (damaged, kept for you): {path}")


class Terminated(KeyboardInterrupt):
    """SIGTERM (a cluster scheduler's or `kill`'s): handled as Ctrl-C is. A KeyboardInterrupt, because Ray's
    driver checks for signals inside its blocking calls (``ray.wait``) and passes only that one through; no
    `except Exception` of the sweep takes it for a job's error."""


EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM, what a shell reports for a process SIGTERM ended


def _check_root(root: Path) -> None:
    """ValueError for a --root that exists and is not a folder (or lies under a file)."""
    probe = next((p for p in (root, *root.absolute().parents) if os.path.lexists(p)), None)
    if probe is not None and not probe.is_dir():
        what = "is a file" if probe == root else f"lies under {probe}, which is a file"
        raise ValueError(f"--root {root} {what}, not a folder: give the folder of the results")


def _report_damaged(sweeps, root: Path) -> int:
    """One stderr line per damaged file the sweeps read (left out of the tables); 1 if any, else 0."""
    found = 0
    for sweep in sweeps:
        for path, problem in layout.damaged(sweep, root):
            print(f"{PROG}: damaged: {path}: {problem} (left out; `{PROG} run {sweep.experiment.name} --scale "
                  f"{sweep.scale.name}` moves it aside and redoes its job)", file=sys.stderr)
            found += 1
    return 1 if found else 0


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)

    def body() -> int:
        args = build_parser().parse_args(args_list)
        _check_root(args.root)
        scale = dataclasses.replace(get_scale(args.scale), tasks_version=args.tasks_version)
        if args.command == "report":
            names = list(dict.fromkeys(args.experiment))  # a name given twice is reported once
            sweeps = [build_sweep(n, scale) for n in names]
            for path in report.write_reports(sweeps, args.root):
                print(path)
            return _report_damaged(sweeps, args.root)
        sweep = build_sweep(args.experiment, scale)
        if args.command == "export":
            _check_root(args.to)
            done = export.export(sweep, args.root, args.to)
            print(f"{sweep.folder(args.to)}: {done.runs} finished training runs and {done.results} other results "
                  f"copied; {done.left_out} jobs not done left out")
            return _report_damaged([sweep], args.root)
        if args.command == "status":
            _print_status(sweep, args.root)
            return 0
        if args.command == "run":
            if sweep.runs_nothing:
                raise ValueError(f"{sweep.experiment.name} {report.nothing_to_run(sweep)}")
            address = args.address or os.environ.get("RAY_ADDRESS") or None
            if address:  # before anything is written
                runner.check_reachable(address)
            result = runner.run_sweep(sweep, args.root, address=address, num_cpus=args.num_cpus,
                                      retries=args.retries, cpus_per_run=args.cpus_per_run,
                                      lock_wait_s=args.lock_wait,
                                      kinds=None if args.only is None else tuple(args.only),
                                      tasks=None if args.tasks is None else tuple(args.tasks))
        else:
            result = {"failures": {}}
        per_run, aggregate = tables.write_tables(sweep, args.root)
        print(f"{per_run}\n{aggregate}")
        for key, error in result["failures"].items():
            print(f"{PROG}: failed: {key}: {error}", file=sys.stderr)
        damaged = _report_damaged([sweep], args.root)
        return 1 if result["failures"] or damaged else 0

    received: list[int] = []  # SIGTERM seen (should Ray re-raise our Terminated as a plain KeyboardInterrupt)

    def terminate(signum, frame):
        received.append(signum)
        raise Terminated

    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, terminate) if in_main_thread else None
    try:
        return run(PROG, body)
    except KeyboardInterrupt as e:  # Ctrl-C, or SIGTERM's Terminated: Ray's workers stop with this process
        terminated = isinstance(e, Terminated) or bool(received)
        what = "terminated (SIGTERM)" if terminated else "interrupted"
        print(f"{PROG}: {what}; every finished job is kept and started runs resume from their checkpoints: "
              "run the same command again", file=sys.stderr)
        return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
