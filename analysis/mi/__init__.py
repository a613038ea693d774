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
from analysis.mi.resampling import (  # noqa: F401
    block_bootstrap,
    block_halfsample,
    episode_blocks,
    episode_permutation,
    is_permutation,
)

__all__ = [
    "MIResult",
    "SparseCellsWarning",
    "ash_counts",
    "ash_entropy",
    "ash_grids",
    "ash_mutual_information",
    "bin_indices",
    "equal_interval_boundaries",
    "mutual_information",
    "plugin_entropy_bits",
]
