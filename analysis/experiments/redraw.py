"""Redraw the experiments' figures from their committed tables, without the results they were made from.

    python -m analysis.experiments.redraw docs/experiments      # every <exp>/<version>/ folder under it

`flexsuite-experiment report` draws each experiment's figures from the aggregate table it writes from the
results in `logs/` (which is never committed); `docs/experiments/` holds the tables and figures only. This
draws the same figures, with the same functions (`analysis.experiments.report.REPORTS`: each experiment's
`Figure`s, drawn from ``<exp>_aggregate.csv``; exp4's `analysis.experiments.randomised.plot_randomised`, from
``exp4.csv``), into the folder each table is in, so a change to the figure code can be seen on the committed
results. The information figure (exp3's ``information.png``) is drawn from the information jobs' rows, which
`analysis.experiments.information` reads from the results; it is left as it is.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from analysis.experiments import randomised, report, tables


def redraw_folder(folder: Path) -> list[Path]:
    """Draws the figures of the experiment whose tables `folder` (``<root>/<exp>/<scale>-<version>``) holds;
    the PNGs written (none where it holds no table)."""
    experiment = folder.parent.name
    written = []
    aggregate = folder / f"{experiment}_aggregate.csv"
    if aggregate.is_file():
        rows = tables.read_csv(aggregate)
        for entry in report.report_of(experiment).figures:
            entry.draw(rows, folder / entry.file)
            written.append(folder / entry.file)
    per_run = folder / "exp4.csv"
    if experiment == "exp4" and per_run.is_file():
        written.append(randomised.plot_randomised(tables.read_csv(per_run), folder / randomised.RANDOMISED_PNG))
    return written


def redraw(root: Path) -> list[Path]:
    """`redraw_folder` for every ``<exp>/<scale>-<version>/`` folder under `root`, in name order.

    Raises:
      FileNotFoundError: `root` has no experiment folder with a table.
    """
    written = [png for folder in sorted(p for p in Path(root).glob("*/*") if p.is_dir())
               for png in redraw_folder(folder)]
    if not written:
        raise FileNotFoundError(f"{root}: no <experiment>/<scale>-<version>/ folder with an aggregate table")
    return written


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m analysis.experiments.redraw", description=__doc__.split("\n")[0])
    parser.add_argument("root", type=Path, help="a results or docs folder: <root>/<exp>/<scale>-<version>/")
    root = parser.parse_args(argv).root
    if not root.is_dir():
        parser.error(f"{root} is not a folder")
    try:
        written = redraw(root)
    except FileNotFoundError as error:
        parser.error(str(error))
    print("\n".join(map(str, written)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
