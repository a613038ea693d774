"""Binned mutual information: the paper's estimator (infotheory's ASH), made fast, and its bias handled.

The package, by job (imports flow down this list; nothing below `api` imports it):

- `analysis.mi.api`: the front door, `mutual_information` and its `MIResult` record (null, corrected
  estimate, interval, Miller-Madow);
- `analysis.mi.ash`: infotheory's averaged-shifted-histogram estimator, reproduced exactly (boundaries,
  shifted grids, bins, entropy, MI);
- `analysis.mi.ksg`: the Kraskov-Stoegbauer-Grassberger k-nearest-neighbour estimator (needs scipy; loaded
  only when asked for);
- `analysis.mi.resampling`: whole-episode shuffles, the episode-block bootstrap and half-samples;
- `analysis.mi.checks`: input validation.

The analysis of a robot's sensors, the library call behind ``flexsuite-mi``:

- `analysis.mi.spec`: `MISpec`, one analysis as a typed value (robots, task, levels, sensor sets,
  estimators, samples, ...), its checks (`plan`, `SpecError` naming the setting and its valid choices);
- `analysis.mi.pipeline`: `analyse(spec)`, random-policy rollouts and every estimate, as table rows;
- `analysis.mi.csv_table`, `analysis.mi.markdown_table`, `analysis.mi.outputs`: the rows as CSV, as Markdown,
  and the files ``flexsuite-mi`` writes (`write_outputs`).

    rows = analysis.mi.analyse(analysis.mi.MISpec(robots=("flex_reacher",), levels=(0, 8), samples=20_000))
    analysis.mi.write_outputs(rows, ("flex_reacher",), "results/mi")

This module re-exports the names other code uses from ``analysis.mi``. See ``docs/mutual_information.md``.
"""

from analysis.mi.api import MIResult, mutual_information
from analysis.mi.ash import (  # noqa: F401
    SPARSE_RATIO,
    SparseCellsWarning,
    ash_counts,
    ash_entropy,
    ash_grids,
    ash_mutual_information,
    bin_indices,
    combine_keys,
    equal_interval_boundaries,
    plugin_entropy_bits,
)
from analysis.mi.checks import as_samples, check_episodes, check_pair, data_ranges  # noqa: F401
from analysis.mi.outputs import write_outputs
from analysis.mi.pipeline import analyse
from analysis.mi.resampling import (  # noqa: F401
    block_bootstrap,
    block_halfsample,
    episode_blocks,
    episode_permutation,
    is_permutation,
)
from analysis.mi.spec import MISpec, SpecError

__all__ = [
    "MIResult",
    "MISpec",
    "SparseCellsWarning",
    "SpecError",
    "analyse",
    "ash_counts",
    "ash_entropy",
    "ash_grids",
    "ash_mutual_information",
    "bin_indices",
    "equal_interval_boundaries",
    "mutual_information",
    "plugin_entropy_bits",
    "write_outputs",
]
