"""Input checks of the mutual-information estimators: sample arrays, binning options, episode labels, ranges.

Every check raises ``ValueError`` with a message that names what is wrong and what is valid; the estimators
(`analysis.mi.ash`, `analysis.mi.ksg`) and the front door (`analysis.mi.api`) call these before any work.
"""

from __future__ import annotations

import numbers

import numpy as np


def as_samples(a: object, name: str) -> np.ndarray:
    """Returns ``a`` as a float64 array of shape (N, d) (a 1-D array is one column).

    Raises:
      ValueError: for arrays that are not 1-D/2-D, have no columns, or hold NaN or inf.
    """
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError(f"{name} must be 1-D (N,) or 2-D (N, d); got shape {arr.shape}.")
    if arr.shape[1] == 0:
        raise ValueError(f"{name} has no columns (shape {arr.shape}).")
    bad = ~np.isfinite(arr)
    if bad.any():
        rows, cols = np.nonzero(bad)
        raise ValueError(
            f"{name} holds {int(bad.sum())} NaN/inf value(s) (first at row {rows[0]}, column {cols[0]}); "
            "drop or impute those samples before estimating MI."
        )
    return arr


def check_pair(x: object, y: object, *, min_samples: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Validates a pair of sample arrays: same length, finite, no constant column, enough samples."""
    x = as_samples(x, "x")
    y = as_samples(y, "y")
    if x.shape[0] != y.shape[0]:
        raise ValueError(f"x and y must have the same number of samples; got {x.shape[0]} and {y.shape[0]}.")
    n = x.shape[0]
    if n < min_samples:
        raise ValueError(f"too few samples: got {n}, need at least {min_samples}.")
    for name, arr in (("x", x), ("y", y)):
        const = np.flatnonzero(arr.max(axis=0) == arr.min(axis=0))
        if const.size:
            raise ValueError(
                f"{name} column(s) {const.tolist()} have zero variance (constant); they carry no "
                "information and make the bin width zero: drop them."
            )
    return x, y


def check_bins(bins: object) -> int:
    """Returns ``bins`` as an int; it must be an integer >= 2 (bins per dimension)."""
    if isinstance(bins, bool) or not isinstance(bins, numbers.Integral) or int(bins) < 2:
        raise ValueError(f"bins must be an integer >= 2; got {bins!r}.")
    return int(bins)


def check_nreps(nreps: object) -> int:
    """Returns ``nreps`` as an int; it must be an integer >= 0 (it gives 2 * nreps + 1 shifted grids)."""
    if isinstance(nreps, bool) or not isinstance(nreps, numbers.Integral) or int(nreps) < 0:
        raise ValueError(f"nreps must be an integer >= 0 (it gives 2 * nreps + 1 grids); got {nreps!r}.")
    return int(nreps)


def check_episodes(episodes: object, n: int) -> np.ndarray:
    """Returns episode labels as an int array of length n (None: every sample its own episode)."""
    if episodes is None:
        return np.arange(n)
    ep = np.asarray(episodes)
    if ep.shape != (n,):
        raise ValueError(f"episodes must have shape ({n},), one label per sample; got {ep.shape}.")
    if not np.issubdtype(ep.dtype, np.integer):
        raise ValueError(f"episodes must be integer labels; got dtype {ep.dtype}.")
    return ep


def data_ranges(z: np.ndarray, ranges: object = None) -> tuple[np.ndarray, np.ndarray]:
    """Returns per-column (lo, hi): the data's min and max, or the given ``(mins, maxs)`` pair."""
    if ranges is None:
        return z.min(axis=0), z.max(axis=0)
    lo, hi = (np.asarray(r, dtype=np.float64).reshape(-1) for r in ranges)
    if lo.shape != (z.shape[1],) or hi.shape != (z.shape[1],):
        raise ValueError(f"ranges must be (mins, maxs), each of length {z.shape[1]} (x columns then y columns).")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise ValueError("ranges must be finite with maxs > mins in every column.")
    return lo, hi


def check_count(name: str, value: object) -> int:
    """Returns a resample count (shuffles, bootstrap resamples) as an int; it must be an integer >= 0."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ValueError(f"{name} must be an integer >= 0; got {value!r}.")
    return int(value)
