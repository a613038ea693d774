"""Time and memory of one laptop-size information job per robot: today's settings against the old defaults.

    python -m benchmarks.mi_job --out logs/mi_job                 # reacher, thrower, ant at level 4
    python -m benchmarks.mi_job --robot flex_reacher --level 0    # one robot

A job is exp3's information job at ``laptop`` (`analysis.experiments.information.mi_arguments` with the
laptop's `InformationSize`, the robot's own values applied): `flexsuite-mi` on 200,000 random-policy samples,
ASH with its shuffles and bootstrap, KSG on a subsample, the decoder bound. The baseline, in the same run, is
the same command with the settings before the validation (KSG on 10,000 samples, no decoder bound; the ant's
end-effector its four feet). Each command runs in its own process (``python -m analysis.mi_cli``); its wall
time and peak resident memory (``os.wait4``'s ``ru_maxrss``) are printed and written to
``<out>/mi_job.csv``, with the command's tables in ``<out>/<robot>-<setting>/``.
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import subprocess
import sys
import time

from analysis.experiments.definitions import INFORMATION_SEED, SCALES
from analysis.experiments.information import mi_arguments
from flexsuite import atomic

ROBOTS = ("flex_reacher", "flex_thrower", "flex_ant")
OLD = {"--ksg-samples": "10000", "--decoder": "none"}
OLD_ANT = {"--position": "feet_position"}


def commands(robot: str, level: int) -> dict[str, list[str]]:
    """{"baseline": the old defaults' arguments, "current": today's} of a laptop information job."""
    from flexsuite.suite import mi_task

    current = mi_arguments(robot, mi_task(robot), level, SCALES["laptop"].information, INFORMATION_SEED)
    old = list(current)
    for flag, value in {**OLD, **(OLD_ANT if robot == "flex_ant" else {})}.items():
        if flag in old:
            old[old.index(flag) + 1] = value
        else:
            old += [flag, value]
    return {"baseline": old, "current": current}


def run(arguments: list[str], out: str) -> tuple[float, float, int]:
    """(wall seconds, peak resident MiB, exit status) of ``python -m analysis.mi_cli arguments --out out``."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "analysis.mi_cli", *arguments, "--out", out],
                            stdout=subprocess.DEVNULL, stderr=open(os.path.join(out + ".log"), "w"))
    _, status, usage = os.wait4(proc.pid, 0)
    return time.perf_counter() - t0, usage.ru_maxrss / 1024, os.waitstatus_to_exitcode(status)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.mi_job", description=__doc__.split("\n\n")[0])
    p.add_argument("--robot", nargs="+", default=list(ROBOTS), choices=ROBOTS)
    p.add_argument("--level", type=int, default=4)
    p.add_argument("--out", default="logs/mi_job")
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "mi_job.csv")
    with io.TextIOWrapper(atomic.open_append(path), encoding="utf-8", newline="") as f:  # never through a link
        w = csv.writer(f)
        if f.tell() == 0:
            w.writerow(["robot", "level", "setting", "seconds", "peak_mib", "status", "arguments"])
        for robot in args.robot:
            for setting, arguments in commands(robot, args.level).items():
                out = os.path.join(args.out, f"{robot}-{setting}")
                os.makedirs(out, exist_ok=True)
                seconds, mib, status = run(arguments, out)
                w.writerow([robot, args.level, setting, f"{seconds:.1f}", f"{mib:.0f}", status, " ".join(arguments)])
                f.flush()
                print(f"{robot} level {args.level} {setting}: {seconds:.0f} s, {mib:.0f} MiB peak, exit {status}",
                      flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
