"""The estimators' bias and spread against known mutual information, at the dimensions and magnitudes used.

    python -m benchmarks.mi_validation --out benchmarks/mi_validation.csv       # the grid (about 30 CPU-minutes)
    python -m benchmarks.mi_validation --table benchmarks/mi_validation.csv     # the table into the docs

Data (`analysis.mi.synthetic`): correlated Gaussians, the same through invertible non-linear maps, and a
reward-like Y with an atom, at X of 5 and 8 dimensions (the arm's `angles` / `imu` and `both` observations),
Y of 1-2 (the reward; the tip's x, y) and 1.5-6 bits (the tip: 4-5 bits; the reward: 0.2-2). Estimators:
KSG (`analysis.mi.ksg.ksg_mutual_information`, k = 3 and 10), the mixed KSG of Gao et al.
(`mixed_ksg_mutual_information`, k = 3), and the cross-validated decoder bound
(`analysis.mi.decoder.decoder_bound`, MLP and k-NN decoders, 5 folds of 50-sample "episodes"), each at
n = 2,000, 10,000 and 50,000 over three seeds (KSG k = 10 to 10,000), and the MLP bound at 200,000 once. Every
estimate is one CSV row, appended as it is made (a killed run keeps what it did; a rerun skips what the CSV
has). ``--table`` writes the summary (mean error, standard deviation over seeds) between the markers of
docs/mutual_information.md.
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import time
from collections import defaultdict

import numpy as np

from analysis.mi.decoder import decoder_bound
from analysis.mi.ksg import ksg_mutual_information, mixed_ksg_mutual_information
from analysis.mi.synthetic import synthetic
from flexsuite import atomic

# (family, x_dims, y_dims, true bits): the cases of the table
CASES = (("gaussian", 5, 2, 4.5), ("gaussian", 8, 2, 4.5), ("gaussian", 8, 2, 1.5), ("gaussian", 8, 1, 6.0),
         ("nonlinear", 8, 2, 4.5), ("mixed", 8, 1, 2.0), ("mixed", 5, 1, 1.5))
SIZES = (2_000, 10_000, 50_000, 200_000)
SEEDS = (0, 1, 2)
EPISODE = 50  # samples per synthetic "episode" (the folds and the bootstrap hold whole episodes)


def estimators(family: str):
    """(label, function of (x, y, seed) -> bits, largest n, seeds) per estimator of the grid."""
    ksg = [("ksg3", lambda x, y, s: ksg_mutual_information(x, y, 3, seed=s), 50_000, SEEDS),
           ("ksg10", lambda x, y, s: ksg_mutual_information(x, y, 10, seed=s), 10_000, SEEDS)]
    mixed = [("mixed_ksg3", lambda x, y, s: mixed_ksg_mutual_information(x, y, 3), 50_000, SEEDS)]
    bounds = [(f"bound_{d}", lambda x, y, s, d=d: decoder_bound(x, y, episodes=np.arange(len(x)) // EPISODE,
                                                                decoder=d, n_boot=0, seed=s).bound, most, seeds)
              for d, most, seeds in (("mlp", 200_000, (0,)), ("knn", 50_000, SEEDS))]
    return ksg + (mixed if family in ("mixed", "gaussian") else []) + bounds


FIELDS = ("family", "x_dims", "y_dims", "true_bits", "n", "estimator", "seed", "estimate", "seconds")


def run_grid(out: str, log=print, cases=CASES, seeds=None) -> None:
    """Runs the grid (or the given `cases`, and only `seeds` where given), appending to the CSV `out`."""
    done = set()
    if os.path.exists(out):
        with open(out) as f:
            done = {(r["family"], int(r["x_dims"]), int(r["y_dims"]), float(r["true_bits"]), int(r["n"]),
                     r["estimator"], int(r["seed"])) for r in csv.DictReader(f)}
    new = not os.path.exists(out)
    with io.TextIOWrapper(atomic.open_append(out), encoding="utf-8", newline="") as f:  # never through a link
        w = csv.DictWriter(f, fieldnames=FIELDS)
        if new:
            w.writeheader()
        for n in SIZES:  # small sizes first: a short run covers the whole table at small n
            for family, dx, dy, bits in cases:
                for label, fn, most, own_seeds in estimators(family):
                    if n > most:
                        continue
                    for s in [s for s in own_seeds if seeds is None or s in seeds]:
                        key = (family, dx, dy, float(bits), n, label, s)
                        if key in done:
                            continue
                        x, y, _ = synthetic(family, n, dx, dy, bits, seed=s)
                        t0 = time.perf_counter()
                        value = fn(x, y, s)
                        row = dict(zip(FIELDS, (*key[:6], s, f"{value:.5f}", f"{time.perf_counter() - t0:.2f}"),
                                       strict=True))
                        w.writerow(row)
                        f.flush()
                        done.add(key)
                        log(" ".join(f"{k}={v}" for k, v in row.items()))


BEGIN, END = "<!-- validation table: begin (python -m benchmarks.mi_validation --table) -->", \
    "<!-- validation table: end -->"


def table(csv_path: str) -> str:
    """Markdown: per case and n, each estimator's mean error (estimate - truth) +- its standard deviation over
    seeds (a single seed: no spread), bits."""
    cells: dict[tuple, list[float]] = defaultdict(list)
    with open(csv_path) as f:
        for r in csv.DictReader(f):
            key = (r["family"], int(r["x_dims"]), int(r["y_dims"]), float(r["true_bits"]), int(r["n"]))
            cells[(*key, r["estimator"])].append(float(r["estimate"]) - float(r["true_bits"]))
    labels = [e for e in ("ksg3", "ksg10", "mixed_ksg3", "bound_mlp", "bound_knn")
              if any(k[-1] == e for k in cells)]
    head = ["data", "X x Y dims", "true bits", "n", *labels]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for family, dx, dy, bits in CASES:
        for n in SIZES:
            got = [cells.get((family, dx, dy, float(bits), n, e)) for e in labels]
            if not any(got):
                continue
            text = ["" if not v else (f"{np.mean(v):+.2f} +- {np.std(v, ddof=1):.2f}" if len(v) > 1 else
                                      f"{v[0]:+.2f} (1 seed)") for v in got]
            lines.append(f"| {family} | {dx}x{dy} | {bits:g} | {n:,} | " + " | ".join(text) + " |")
    return "\n".join(lines) + "\n"


def write_table(csv_path: str, doc: str) -> None:
    text = open(doc).read()
    if BEGIN not in text or END not in text:
        raise ValueError(f"{doc} has no validation-table markers ({BEGIN!r} ... {END!r})")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    atomic.write_text(doc, head + BEGIN + "\n" + table(csv_path) + END + tail)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.mi_validation", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=None, help="run the grid, appending to this CSV")
    p.add_argument("--table", default=None, metavar="CSV", help="write the table of this CSV into --doc")
    p.add_argument("--doc", default="docs/mutual_information.md")
    p.add_argument("--case", action="append", default=None, metavar="FAMILY:XDIMS:YDIMS:BITS",
                   help="only this case of CASES (repeatable), e.g. gaussian:8:2:4.5")
    p.add_argument("--seeds", nargs="+", type=int, default=None, help="only these seeds")
    args = p.parse_args(argv)
    if not args.out and not args.table:
        p.error("give --out CSV (run the grid) or --table CSV (write the table)")
    cases = CASES
    if args.case:
        wanted = {tuple(c.split(":")) for c in args.case}
        cases = tuple(c for c in CASES if (c[0], str(c[1]), str(c[2]), f"{c[3]:g}") in wanted)
        if len(cases) != len(wanted):
            p.error(f"--case: valid cases are {', '.join(f'{f}:{x}:{y}:{b:g}' for f, x, y, b in CASES)}")
    if args.out:
        run_grid(args.out, log=lambda m: print(m, flush=True), cases=cases, seeds=args.seeds)
    if args.table:
        write_table(args.table, args.doc)
        print(f"wrote the table of {args.table} into {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
