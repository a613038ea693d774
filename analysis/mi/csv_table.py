"""The rows of an information analysis (`analysis.mi.pipeline.analyse`) as CSV: every field, one row each."""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence

from flexsuite import atomic

FIELDS = ("robot", "task", "level", "sensors", "target", "y", "label", "estimator", "estimate", "null_mean",
          "null_std", "corrected", "ci_low", "ci_high", "miller_madow", "n", "n_episodes", "x_dims", "y_dims",
          "bins", "nreps", "grids", "k", "occupied_cells", "n_null", "n_boot", "ci_method", "confidence",
          "h_y", "r2", "decoder", "folds", "nesting", "nesting_note", "seconds", "dropped", "warnings")


def write_csv(rows: Sequence[dict[str, object]], path: str | os.PathLike) -> None:
    """Write `rows` as CSV to `path` (`flexsuite.atomic.replacing`: renamed into place): the `FIELDS` columns,
    floats to 6 significant digits, NaN as an empty cell."""
    with atomic.replacing(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS, extrasaction="ignore")
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) and not math.isnan(v) else
                            ("" if isinstance(v, float) else v)) for k, v in row.items()})
