"""Time and memory of one laptop-size information job per robot: today's settings against the old defaults.

    python -m benchmarks.mi_job --out logs/mi_job                 # reacher, thrower, ant at level 4
    python -m benchmarks.mi_job --robot flex_reacher --level 0    # one robot

A job is exp3's information job at ``laptop`` (`analysis.experiments.information.mi_arguments` with the
laptop's `InformationSize`, the robot's own values applied): `flexsuite-mi` on 200,000 random-policy samples,
ASH with its shuffles and bootstrap, KSG on a subsample, the decoder bound. The baseline, in the same run, is
the same command with the settings before the validation (KSG on 10,000 samples, no decoder bound; the ant's
end-effector its four feet). Each command runs in its own process (``python -m analysis.mi_cli``); its wall
time, CPU time (user + system, all threads: on cores shared with other work the steadier of the two) and peak
resident memory (``os.wait4``'s ``ru_utime``, ``ru_stime``, ``ru_maxrss``), the 1-minute load average before and
after, and the seconds its rows spent per estimator (ASH, KSG, the decoder bound; its CSV's ``seconds``)
are printed and written to ``<out>/mi_job.csv``, with the command's tables in ``<out>/<robot>-<setting>/``.
"""

from __future__ import annotations

import argparse
import csv
import glob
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


ESTIMATORS = ("ash", "ksg", "decoder")  # the CSV's ``estimator`` values summed (decoder: the bound), in order


def run(arguments: list[str], out: str) -> tuple[float, float, float, int]:
    """(wall seconds, CPU seconds (user + system, all threads), peak resident MiB, exit status) of
    ``python -m analysis.mi_cli arguments --out out``."""
    t0 = time.perf_counter()
    with open(os.path.join(out + ".log"), "w") as log:
        proc = subprocess.Popen([sys.executable, "-m", "analysis.mi_cli", *arguments, "--out", out],
                                stdout=subprocess.DEVNULL, stderr=log)
        _, status, usage = os.wait4(proc.pid, 0)
    return (time.perf_counter() - t0, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024,
            os.waitstatus_to_exitcode(status))


def estimator_seconds(out: str) -> dict[str, float]:
    """Seconds the rows of the command's CSV in `out` spent per estimator (`ESTIMATORS`; wall time summed over
    sensor sets and targets, shuffles and resamples included); empty when it wrote none."""
    totals: dict[str, float] = {}
    for path in glob.glob(os.path.join(out, "mi_*.csv")):
        with open(path, newline="", encoding="utf-8") as f:
            for row in csv.DictReader(f):
                totals[row["estimator"]] = totals.get(row["estimator"], 0.0) + float(row["seconds"] or 0.0)
    return totals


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
            w.writerow(["robot", "level", "setting", "seconds", "cpu_seconds", "peak_mib", "status", "load_before",
                        "load_after", *(f"{e}_seconds" for e in ESTIMATORS), "arguments"])
        for robot in args.robot:
            for setting, arguments in commands(robot, args.level).items():
                out = os.path.join(args.out, f"{robot}-{setting}")
                os.makedirs(out, exist_ok=True)
                load_before = os.getloadavg()[0]
                seconds, cpu, mib, status = run(arguments, out)
                load_after = os.getloadavg()[0]
                parts = estimator_seconds(out)
                w.writerow([robot, args.level, setting, f"{seconds:.1f}", f"{cpu:.1f}", f"{mib:.0f}", status,
                            f"{load_before:.1f}", f"{load_after:.1f}",
                            *(f"{parts[e]:.1f}" if e in parts else "" for e in ESTIMATORS), " ".join(arguments)])
                f.flush()
                print(f"{robot} level {args.level} {setting}: {seconds:.0f} s, {cpu:.0f} s CPU, {mib:.0f} MiB peak, "
                      f"exit {status}, load {load_before:.1f} -> {load_after:.1f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
