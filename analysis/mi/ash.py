"""infotheory's averaged-shifted-histogram (ASH) estimator, exactly: boundaries, shifted grids, bins, entropy, MI.

The paper ("On Training Flexible Robots using Deep Reinforcement Learning", Fig. 4) measured mutual
information with the ``infotheory`` package (Candadai & Izquierdo 2019): equal-interval binning, averaged
shifted histograms (ASH) with "3 shifts", 50 bins per dimension, results in bits. This module reproduces that
estimator exactly (same boundaries, same shifted grids, same averaging; checked against ``infotheory`` to
1e-9 in ``tests/test_mi_infotheory.py``), but with sparse integer cell keys and ``np.unique`` instead of
infotheory's list search, so 10^6 samples in 6-D take seconds rather than hours (``benchmarks/RESULTS.md``).

infotheory's conventions (its C++ ``InfoTools.h``, reproduced here):

- inner boundaries ``b_j = lo + (j * (hi - lo)) / nbins`` for j = 1..nbins-1; the outer bins are open (values
  beyond lo/hi fall in the first/last bin); a value equal to a boundary goes to the upper bin;
- ``nreps`` gives ``2 * nreps + 1`` grids: the original, ``nreps`` shifted left by 1..nreps units and
  ``nreps`` shifted right by nreps+1..2*nreps units (not symmetric), one unit being half the bin width
  divided by ``nreps + 1``; every dimension is shifted together;
- a cell is a tuple of bin indices; its count is averaged over the grids (cells matched by index, not by
  position) and MI is the plug-in value of that averaged joint histogram, marginals summed from it.
"""

from __future__ import annotations

import math

import numpy as np

from analysis.mi.checks import as_samples, check_bins, check_nreps, check_pair, data_ranges
from analysis.mi.resampling import is_permutation

# The joint histogram is called sparse (and its MI mostly bias) once occupied cells reach N / SPARSE_RATIO.
SPARSE_RATIO = 5
_KEY_LIMIT = 1 << 62  # mixed-radix cell keys stay below this; beyond it they are re-ranked densely


class SparseCellsWarning(UserWarning):
    """The joint histogram has about as many occupied cells as samples: the binned MI is bias, not signal."""


def equal_interval_boundaries(lo: float, hi: float, nbins: int) -> np.ndarray:
    """The nbins - 1 inner boundaries ``lo + (j * (hi - lo)) / nbins``, evaluated as infotheory's C++ does."""
    j = np.arange(1, nbins, dtype=np.float64)
    return lo + (j * (hi - lo)) / nbins


def ash_grids(boundaries: np.ndarray, nreps: int, lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """The ``2 * nreps + 1`` shifted boundary lists of infotheory's ASH, shape (grids, nbins - 1).

    Row 0 is the original grid; rows 1..nreps are shifted left by 1..nreps units, rows nreps+1..2*nreps are
    shifted right by nreps+1..2*nreps units, where a boundary's unit is half the width of the bin above it
    divided by nreps + 1 (the last boundary reuses the last but one's half width). infotheory leaves that
    half width uninitialised when there is a single boundary (2 bins); here it is then (hi - lo) / 4.
    """
    b = np.asarray(boundaries, dtype=np.float64)
    nb = b.size
    if nb >= 2:
        half = (b[1:] - b[:-1]) / 2
        half = np.append(half, half[-1])
    else:
        if lo is None or hi is None:
            raise ValueError("a single boundary (2 bins) needs lo and hi to define the shift width.")
        half = np.full(nb, (hi - lo) / 2 / 2)
    unit = (b - (b - half)) / (nreps + 1)
    rows = [b]
    rows += [b - unit * r for r in range(1, nreps + 1)]
    rows += [b + unit * r for r in range(nreps + 1, 2 * nreps + 1)]
    return np.stack(rows)


def _uniform_bin_index(values: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """``np.searchsorted(bounds, values, side="right")`` for nearly uniform ``bounds``, without a search.

    A floor division by the mean width guesses the index; exact comparisons against the boundaries then fix
    the rare off-by-one of the division (the loop runs until the guess satisfies the definition).
    """
    nb = bounds.shape[0]
    padded = np.concatenate([[-np.inf], bounds, [np.inf]])
    width = (bounds[-1] - bounds[0]) / (nb - 1) if nb > 1 else 1.0
    with np.errstate(over="ignore", invalid="ignore"):
        guess = np.floor((values - bounds[0]) / width) + 1
    idx = np.clip(np.nan_to_num(guess, nan=0.0), 0, nb).astype(np.int64)
    while True:  # invariant wanted: padded[idx] <= value < padded[idx + 1]
        low = values < padded[idx]
        idx -= low
        high = values >= padded[idx + 1]
        idx += high
        if not (low.any() or high.any()):
            return idx


def bin_indices(values: np.ndarray, grids: np.ndarray) -> np.ndarray:
    """Bin index (0..nbins-1) of each value on each grid, shape (grids, N); a boundary value goes up.

    Equal to ``np.searchsorted(grid, values, side="right")`` per grid (the number of boundaries <= value).
    Grid 0 is indexed directly (`_uniform_bin_index`); a grid shifted by less than one bin width then moves
    an index by at most one, so one comparison per sample decides it: a left-shifted grid adds
    ``value >= shifted[idx]``, a right-shifted one subtracts ``value < shifted[idx - 1]``. infotheory's shifts
    are all below one bin width (at most 2 nreps / (nreps + 1) half widths); other grids are searched.
    """
    values = np.asarray(values, dtype=np.float64)
    out = np.empty((grids.shape[0], values.shape[0]), dtype=np.int64)
    base = grids[0]
    idx0 = out[0] = _uniform_bin_index(values, base)
    below = np.concatenate([[-np.inf], base[:-1]])  # boundary below each original boundary
    above = np.concatenate([base[1:], [np.inf]])
    for g in range(1, grids.shape[0]):
        shifted = grids[g]
        if np.all((shifted < base) & (shifted > below)):  # left shift by less than a bin
            out[g] = idx0 + (values >= np.append(shifted, np.inf)[idx0])
        elif np.all((shifted > base) & (shifted < above)):  # right shift by less than a bin
            out[g] = idx0 - (values < np.concatenate([[-np.inf], shifted])[idx0])
        else:
            out[g] = np.searchsorted(shifted, values, side="right")
    return out


def _cell_keys(z: np.ndarray, lo: np.ndarray, hi: np.ndarray, nbins: int, nreps: int) -> tuple[np.ndarray, int]:
    """Integer cell keys of every sample on every grid, shape (grids, N), and an upper bound on the keys.

    Keys are mixed-radix numbers of the per-dimension bin indices, re-ranked densely (``np.unique``) whenever
    the radix would overflow 2^62, so the histogram stays sparse in any number of dimensions.
    """
    key = None
    size = 1
    for d in range(z.shape[1]):
        grids = ash_grids(equal_interval_boundaries(lo[d], hi[d], nbins), nreps, lo[d], hi[d])
        idx = bin_indices(z[:, d], grids)
        if key is None:
            key, size = idx, nbins
            continue
        if size * nbins >= _KEY_LIMIT:
            uniq, inv = np.unique(key, return_inverse=True)
            key, size = inv.reshape(key.shape).astype(np.int64), uniq.size
        key = key * nbins + idx
        size *= nbins
    return key, size


def combine_keys(kx: np.ndarray, sx: int, ky: np.ndarray, sy: int) -> np.ndarray:
    """Joint keys of two key arrays (re-ranking either side first if the product would overflow)."""
    if sx * sy >= _KEY_LIMIT:
        kx, sx = _rerank(kx)
        ky, sy = _rerank(ky)
        if sx * sy >= _KEY_LIMIT:  # cannot happen below ~3e9 samples x grids
            raise ValueError("too many distinct cells to key the joint histogram.")
    return kx * sy + ky


def _rerank(k: np.ndarray) -> tuple[np.ndarray, int]:
    uniq, inv = np.unique(k, return_inverse=True)
    return inv.reshape(k.shape).astype(np.int64), int(uniq.size)


def _cell_counts(keys: np.ndarray) -> np.ndarray:
    """Counts of each distinct key (order irrelevant)."""
    flat = keys.ravel()
    if flat.size and flat.min() >= 0 and flat.max() < 4 * flat.size + 1024:
        counts = np.bincount(flat)
        return counts[counts > 0]
    return np.unique(flat, return_counts=True)[1]


def plugin_entropy_bits(counts: np.ndarray, total: float | None = None) -> float:
    """Plug-in entropy in bits of a histogram given by (possibly fractional) cell counts."""
    c = np.asarray(counts, dtype=np.float64)
    c = c[c > 0]
    t = float(c.sum()) if total is None else float(total)
    return float(math.log2(t) - np.dot(c, np.log2(c)) / t)


def _ash_entropy_from_keys(keys: np.ndarray) -> tuple[float, int]:
    """Entropy (bits) of the grid-averaged histogram of keys (grids, N), and its number of occupied cells."""
    grids, n = keys.shape
    counts = _cell_counts(keys) / grids
    return plugin_entropy_bits(counts, total=n), int(counts.size)


def _single_variable_keys(x: object, bins: int, nreps: int, ranges: object) -> np.ndarray:
    """Validated samples of one variable x (N, d) binned into the cell keys of every shifted grid."""
    x = as_samples(x, "x")
    bins, nreps = check_bins(bins), check_nreps(nreps)
    lo, hi = data_ranges(x, ranges)
    if np.any(hi <= lo):
        raise ValueError("x has a constant column; its bin width would be zero: drop it.")
    keys, _ = _cell_keys(x, lo, hi, bins, nreps)
    return keys


def ash_counts(x: object, bins: int = 50, nreps: int = 3, ranges: object = None) -> np.ndarray:
    """The grid-averaged counts of the occupied cells of x (N, d): what infotheory's plug-in sums run over.

    Every grid holds all N samples, so the counts sum to N for any nreps and are multiples of 1 / grids.
    """
    keys = _single_variable_keys(x, bins, nreps, ranges)
    return _cell_counts(keys) / keys.shape[0]


def ash_entropy(x: object, bins: int = 50, nreps: int = 3, ranges: object = None) -> float:
    """Entropy in bits of x (N, d) under infotheory's ASH (``InfoTools.entropy``)."""
    return _ash_entropy_from_keys(_single_variable_keys(x, bins, nreps, ranges))[0]


class BinnedMI:
    """Cell keys of X and Y on every grid, precomputed once, so resamples only re-count cells."""

    def __init__(self, x: np.ndarray, y: np.ndarray, bins: int, nreps: int, ranges: object):
        z = np.concatenate([x, y], axis=1)
        self.lo, self.hi = data_ranges(z, ranges)
        dx = x.shape[1]
        kx, sx = _cell_keys(x, self.lo[:dx], self.hi[:dx], bins, nreps)
        ky, sy = _cell_keys(y, self.lo[dx:], self.hi[dx:], bins, nreps)
        if sx * sy >= _KEY_LIMIT:
            kx, sx = _rerank(kx)
            ky, sy = _rerank(ky)
        self.kx, self.sx, self.ky, self.sy = kx, sx, ky, sy
        self.grids = kx.shape[0]

    def terms(self, ix: np.ndarray | None = None, iy: np.ndarray | None = None) -> dict[str, float]:
        """H(X), H(Y), H(X,Y) and occupied cells for the samples ix of X paired with the samples iy of Y."""
        kx = self.kx if ix is None else self.kx[:, ix]
        ky = self.ky if iy is None else self.ky[:, iy]
        hx, mx = _ash_entropy_from_keys(kx)
        hy, my = _ash_entropy_from_keys(ky)
        hxy, mxy = _ash_entropy_from_keys(combine_keys(kx, self.sx, ky, self.sy))
        return dict(hx=hx, hy=hy, hxy=hxy, mx=mx, my=my, mxy=mxy, n=kx.shape[1])

    def mi(self, ix: np.ndarray | None = None, iy: np.ndarray | None = None) -> float:
        t = self.terms(ix, iy)
        return t["hx"] + t["hy"] - t["hxy"]

    def mi_permuted(self, perm: np.ndarray, hx: float, hy: float) -> float:
        """MI with Y's samples re-indexed by perm; for a true permutation only H(X,Y) is recounted."""
        ky = self.ky[:, perm]
        if not is_permutation(perm):
            hy, _ = _ash_entropy_from_keys(ky)
        hxy, _ = _ash_entropy_from_keys(combine_keys(self.kx, self.sx, ky, self.sy))
        return hx + hy - hxy


def ash_mutual_information(
    x: object, y: object, bins: int = 50, nreps: int = 3, ranges: object = None
) -> float:
    """I(X; Y) in bits under infotheory's equal-interval ASH: the paper's raw number.

    Equals ``InfoTools(dx + dy, nreps)`` with ``set_equal_interval_binning([bins] * d, mins, maxs)``, all
    samples added and ``mutual_info([0] * dx + [1] * dy)``. ``ranges`` is ``(mins, maxs)`` over the x columns
    then the y columns; by default the data's min and max. ``nreps=0`` is the plain histogram.
    """
    x, y = check_pair(x, y)
    bins, nreps = check_bins(bins), check_nreps(nreps)
    return BinnedMI(x, y, bins, nreps, ranges).mi()
