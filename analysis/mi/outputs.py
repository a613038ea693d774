"""The files of an information analysis: ``mi_<robots>.csv`` (every field), ``mi_<robots>.md`` (the summary
tables) and ``mi_<robots>.png`` (the paper's Fig. 4 layout, `analysis.figure.plot_fig4`)."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

from analysis.mi.csv_table import write_csv
from analysis.mi.markdown_table import markdown_tables
from flexsuite import atomic


def output_stem(out: str | os.PathLike, robots: Sequence[str]) -> str:
    """``<out>/mi_<robots without flex_, joined by _>``: the files' path without their suffix."""
    return os.path.join(out, "mi_" + "_".join(r.replace("flex_", "") for r in robots))


def write_outputs(rows: Sequence[dict[str, object]], robots: Sequence[str], out: str | os.PathLike,
                  figure: bool = True, log: Callable[[str], None] = lambda message: None) -> list[str]:
    """Write the rows' CSV, Markdown and (`figure`, when there are rows) figure into `out` (made when
    missing); the paths written, each announced on `log`."""
    os.makedirs(out, exist_ok=True)  # only once there is something to write
    stem = output_stem(out, robots)
    write_csv(rows, stem + ".csv")
    log(f"wrote {stem}.csv ({len(rows)} rows)")
    atomic.write_text(stem + ".md", markdown_tables(rows))
    log(f"wrote {stem}.md")
    written = [stem + ".csv", stem + ".md"]
    if figure and rows:
        from analysis.figure import plot_fig4

        plot_fig4(rows, stem + ".png")
        log(f"wrote {stem}.png")
        written.append(stem + ".png")
    return written
