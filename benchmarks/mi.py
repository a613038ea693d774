"""Benchmark: our ASH estimator (analysis.mi) against infotheory's InfoTools on the same data.

    python -m benchmarks.mi                      # N = 2k..32k (infotheory up to 8k), then ours at N = 10^6
    python -m benchmarks.mi --infotheory-max 32000  # infotheory at 32k: many minutes (quadratic)

Data: 6-D correlated Gaussian (X 4-D, Y 2-D, true MI 0.644 bits), 50 bins, nreps 3 (7 grids), data ranges.
infotheory runs in a subprocess (`benchmarks.infotheory_ref`, ctypes.PyDLL workaround); its time is measured
inside that process around add_data + mutual_info (import excluded); ours is the best of ``--repeats`` runs
of `analysis.mi.ash_mutual_information`. Ours at N = 10^6 runs in a fresh subprocess that reports wall time,
tracemalloc peak of the estimator (numpy allocations included) and the process's peak RSS.
Prints a markdown table and, with --json, writes the raw numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

from analysis.mi import ash_mutual_information
from benchmarks.infotheory_ref import ROOT, reference_values, unavailable_reason
from flexsuite import atomic


def gaussian(n: int, seed: int = 0, rho: float = 0.6) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, 4))
    y = rho * x[:, :2] + np.sqrt(1 - rho**2) * rng.standard_normal((n, 2))
    return x, y


_BIG = """
import json, resource, sys, time, tracemalloc
import numpy as np
from analysis.mi import ash_mutual_information
rng = np.random.default_rng({seed})
x = rng.standard_normal(({n}, 4))
y = 0.6 * x[:, :2] + 0.8 * rng.standard_normal(({n}, 2))
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
ash_mutual_information(x[:1000], y[:1000], {bins}, {nreps})  # warm-up
tracemalloc.start()
t = time.perf_counter()
v = ash_mutual_information(x, y, {bins}, {nreps})
dt = time.perf_counter() - t
peak = tracemalloc.get_traced_memory()[1]
tracemalloc.stop()
t = time.perf_counter()
ash_mutual_information(x, y, {bins}, {nreps})
dt2 = time.perf_counter() - t
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps(dict(value=v, seconds=min(dt, dt2), seconds_traced=dt, estimator_peak_bytes=peak,
                      process_peak_rss_kib=rss, rss_before_kib=rss0)))
"""


def machine() -> str:
    model = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{os.cpu_count()} cores (nproc {len(os.sched_getaffinity(0))}), {model}, Python {platform.python_version()}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", nargs="+", type=int, default=[2000, 4000, 8000, 16000, 32000])
    p.add_argument("--infotheory-max", type=int, default=8000,
                   help="largest N given to infotheory (quadratic: 32k takes minutes)")
    p.add_argument("--big", type=int, default=1_000_000, help="N for ours alone (0: skip)")
    p.add_argument("--bins", type=int, default=50)
    p.add_argument("--nreps", type=int, default=3)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)

    reason = unavailable_reason()
    out = dict(machine=machine(), date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
               command="python -m benchmarks.mi " + " ".join(argv if argv is not None else sys.argv[1:]),
               bins=args.bins, nreps=args.nreps, grids=2 * args.nreps + 1, rows=[])
    print(f"# {out['machine']}\n# {out['date']}\n# {out['command']}")
    if reason:
        print(f"# infotheory unavailable: {reason}")
    print("| N | ours (s) | infotheory (s) | speed-up | ours (bits) | infotheory (bits) | abs diff |")
    print("|---|---|---|---|---|---|---|")
    for n in args.sizes:
        x, y = gaussian(n, args.seed)
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            ours = ash_mutual_information(x, y, args.bins, args.nreps)
            times.append(time.perf_counter() - t)
        row = dict(n=n, ours_s=min(times), ours=ours, infotheory_s=None, infotheory=None)
        if reason is None and n <= args.infotheory_max:
            ref = reference_values([dict(data=np.hstack([x, y]), var_ids=[0] * 4 + [1] * 2, bins=args.bins,
                                         nreps=args.nreps)], timeout=3600)[0]
            row.update(infotheory_s=ref["seconds"], infotheory=ref["value"])
        out["rows"].append(row)
        if row["infotheory"] is None:
            print(f"| {n:,} | {row['ours_s']:.3f} | not run | | {ours:.6f} | | |", flush=True)
        else:
            print(f"| {n:,} | {row['ours_s']:.3f} | {row['infotheory_s']:.1f} | "
                  f"{row['infotheory_s'] / row['ours_s']:,.0f}x | {ours:.9f} | {row['infotheory']:.9f} | "
                  f"{abs(ours - row['infotheory']):.1e} |", flush=True)
    if args.big:
        code = _BIG.format(seed=args.seed, n=args.big, bins=args.bins, nreps=args.nreps)
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
        big = json.loads(proc.stdout.strip().splitlines()[-1])
        out["big"] = dict(n=args.big, **big)
        print(f"\nours at N = {args.big:,} (6-D, {args.bins} bins, {2 * args.nreps + 1} grids): "
              f"{big['seconds']:.2f} s (best of 2), estimator peak {big['estimator_peak_bytes'] / 2**20:.0f} MiB "
              f"(tracemalloc), process peak RSS {big['process_peak_rss_kib'] / 1024:.0f} MiB "
              f"(data alone {big['rss_before_kib'] / 1024:.0f} MiB), MI {big['value']:.4f} bits")
    if args.json:
        atomic.write_json(args.json, out, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
