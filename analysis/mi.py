"""Binned mutual information: the paper's estimator (infotheory's ASH), made fast, and its bias handled.

The paper ("On Training Flexible Robots using Deep Reinforcement Learning", Fig. 4) measured mutual
information with the ``infotheory`` package (Candadai & Izquierdo 2019): equal-interval binning, averaged
shifted histograms (ASH) with "3 shifts", 50 bins per dimension, results in bits. This module reproduces that
estimator exactly (same boundaries, same shifted grids, same averaging; checked against ``infotheory`` to
1e-9 in ``tests/test_mi_infotheory.py``), but with sparse integer cell keys and ``np.unique`` instead of
infotheory's list search, so 10^6 samples in 6-D take seconds rather than hours.

Raw plug-in MI with 50 bins in 5+ dimensions is mostly bias (independent data score several bits), so
`mutual_information` returns a `MIResult` record carrying, next to the raw number: a shuffle null (whole
episodes permuted, since rollouts are autocorrelated), the null-corrected estimate, a block-bootstrap
confidence interval and a Miller-Madow corrected value. `analysis.ksg` holds the k-nearest-neighbour
estimator, the headline number for continuous data. See ``docs/mutual_information.md``.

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

import dataclasses
import math
import numbers
import warnings
from collections.abc import Callable, Sequence

import numpy as np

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

# The joint histogram is called sparse (and its MI mostly bias) once occupied cells reach N / SPARSE_RATIO.
SPARSE_RATIO = 5
_KEY_LIMIT = 1 << 62  # mixed-radix cell keys stay below this; beyond it they are re-ranked densely


class SparseCellsWarning(UserWarning):
    """The joint histogram has about as many occupied cells as samples: the binned MI is bias, not signal."""


# --------------------------------------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------------------------------------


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


def _check_bins(bins: object) -> int:
    if isinstance(bins, bool) or not isinstance(bins, numbers.Integral) or int(bins) < 2:
        raise ValueError(f"bins must be an integer >= 2; got {bins!r}.")
    return int(bins)


def _check_nreps(nreps: object) -> int:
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


# --------------------------------------------------------------------------------------------------------
# infotheory's binning, exactly
# --------------------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------------------
# The paper's estimator
# --------------------------------------------------------------------------------------------------------


def _single_variable_keys(x: object, bins: int, nreps: int, ranges: object) -> np.ndarray:
    """Validated samples of one variable x (N, d) binned into the cell keys of every shifted grid."""
    x = as_samples(x, "x")
    bins, nreps = _check_bins(bins), _check_nreps(nreps)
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


class _BinnedMI:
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
    bins, nreps = _check_bins(bins), _check_nreps(nreps)
    return _BinnedMI(x, y, bins, nreps, ranges).mi()


# --------------------------------------------------------------------------------------------------------
# Resampling by episodes
# --------------------------------------------------------------------------------------------------------


def episode_blocks(episodes: np.ndarray) -> list[np.ndarray]:
    """Sample indices of each episode, in order of first appearance."""
    _, first, inv = np.unique(episodes, return_index=True, return_inverse=True)
    order = np.argsort(first)
    groups = np.argsort(inv, kind="stable")
    bounds = np.cumsum(np.bincount(inv))
    blocks = np.split(groups, bounds[:-1])
    return [blocks[i] for i in order]


def episode_permutation(blocks: Sequence[np.ndarray], rng: np.random.Generator) -> np.ndarray:
    """Sample indices that re-pair every episode's X with the Y of another whole episode.

    Sample t of episode i is paired with sample t of episode pi(i), pi a random derangement within each group
    of equal-length episodes, so the within-episode autocorrelation of each variable is kept and only the
    pairing between X and Y is destroyed. A derangement, because with few episodes a plain permutation leaves
    some paired with themselves and their real dependence leaks into the null. Episodes whose length no
    other episode shares are deranged among themselves (or, if only one, paired with a random other
    episode), taking sample ``t mod L`` of an episode of length L: then the result is not a permutation
    and Y's marginal changes slightly (callers recount it; see `is_permutation`).
    """
    n = sum(len(b) for b in blocks)
    perm = np.empty(n, dtype=np.int64)
    by_len: dict[int, list[int]] = {}
    for i, b in enumerate(blocks):
        by_len.setdefault(len(b), []).append(i)
    odd = [m[0] for m in by_len.values() if len(m) == 1]
    for members in by_len.values():
        if len(members) > 1:
            table = np.stack([blocks[i] for i in members])  # (episodes, length) sample indices
            order = _derangement(np.arange(len(members)), rng)
            perm[table] = table[order]
    if len(odd) == 1 and len(blocks) > 1:
        others = [i for i in range(len(blocks)) if i != odd[0]]
        sources = [others[int(rng.integers(len(others)))]]
    else:
        sources = list(_derangement(np.asarray(odd, dtype=np.int64), rng))
    for dst, src in zip(odd, sources, strict=True):
        b_dst, b_src = blocks[dst], blocks[src]
        perm[b_dst] = b_src[np.arange(len(b_dst)) % len(b_src)]
    return perm


def is_permutation(index: np.ndarray) -> bool:
    """Whether an index array of length n uses each of 0..n-1 exactly once."""
    return bool(np.all(np.bincount(index, minlength=index.size) == 1))


def _derangement(members: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A uniformly random permutation of ``members`` without fixed points (rejection; ~e tries)."""
    if members.size < 2:
        return members
    while True:
        shuffled = rng.permutation(members)
        if not np.any(shuffled == members):
            return shuffled


def block_bootstrap(blocks: Sequence[np.ndarray], rng: np.random.Generator) -> np.ndarray:
    """Sample indices of a bootstrap resample: episodes drawn with replacement, kept whole."""
    pick = rng.integers(0, len(blocks), size=len(blocks))
    return np.concatenate([blocks[i] for i in pick])


def block_halfsample(blocks: Sequence[np.ndarray], rng: np.random.Generator) -> np.ndarray:
    """Sample indices of a half-sample: half of the episodes drawn without replacement, kept whole.

    For estimators that duplicated samples would break (nearest-neighbour distances of zero): the spread of
    half-sample estimates around their mean estimates the full sample's standard error (half-sampling,
    McCarthy 1969; the finite-population factor 1 - 1/2 cancels the halved sample size).
    """
    pick = rng.choice(len(blocks), size=max(1, len(blocks) // 2), replace=False)
    return np.concatenate([blocks[i] for i in np.sort(pick)])


# --------------------------------------------------------------------------------------------------------
# The result record and the front door
# --------------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class MIResult:
    """One mutual-information estimate with its bias and uncertainty, all in bits.

    Attributes:
      estimator: "ash" (infotheory's averaged shifted histogram; ``nreps=0`` is the plain histogram) or "ksg".
      estimate: the raw estimate (for "ash" the paper's number).
      null_mean, null_std: mean and spread of the estimate over ``n_null`` whole-episode shuffles of Y against
        X (the estimate of data that share every marginal but no information); NaN when ``n_null == 0``.
      corrected: ``estimate - null_mean`` (``estimate`` when there is no null).
      ci_low, ci_high: ``confidence`` interval of ``corrected`` from episode-block resampling
        (``ci_method``); NaN when ``n_boot == 0``.
      miller_madow: for "ash", the estimate with the Miller-Madow correction (m_x + m_y - m_xy - 1) / (2 N ln 2)
        on the occupied cells of the (averaged) histograms; NaN for "ksg".
      n, n_episodes, x_dims, y_dims: the data.
      bins, nreps, grids: binning ("ash"); k: neighbours ("ksg").
      occupied_cells: occupied cells of the joint (averaged) histogram ("ash").
      warnings: messages about unreliable numbers (sparse cells, few episodes).
    """

    estimator: str
    estimate: float
    null_mean: float
    null_std: float
    corrected: float
    ci_low: float
    ci_high: float
    miller_madow: float
    n: int
    n_episodes: int
    x_dims: int
    y_dims: int
    bins: int | None = None
    nreps: int | None = None
    grids: int | None = None
    k: int | None = None
    occupied_cells: int | None = None
    n_null: int = 0
    n_boot: int = 0
    ci_method: str = ""
    confidence: float = 0.95
    warnings: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, object]:
        d = dataclasses.asdict(self)
        d["warnings"] = "; ".join(self.warnings)
        return d


def _interval(point: float, replicates: np.ndarray, confidence: float) -> tuple[float, float]:
    """Basic-bootstrap style interval: the replicates' spread about their mean, reflected onto ``point``."""
    if replicates.size == 0:
        return math.nan, math.nan
    a = (1 - confidence) / 2
    lo_q, hi_q = np.quantile(replicates, [a, 1 - a])
    centre = float(np.mean(replicates))
    return point - (hi_q - centre), point + (centre - lo_q)


def _null_and_ci(
    stat: Callable[[np.ndarray | None, np.ndarray | None], float],
    permuted: Callable[[np.ndarray], float],
    estimate: float,
    blocks: list[np.ndarray],
    n_null: int,
    n_boot: int,
    ci_method: str,
    confidence: float,
    rng: np.random.Generator,
) -> tuple[float, float, float, float, float]:
    nulls = np.array([permuted(episode_permutation(blocks, rng)) for _ in range(n_null)])
    null_mean = float(nulls.mean()) if n_null else math.nan
    null_std = float(nulls.std(ddof=1)) if n_null > 1 else math.nan
    corrected = estimate - null_mean if n_null else estimate
    resample = block_bootstrap if ci_method == "bootstrap" else block_halfsample
    reps = []
    for _ in range(n_boot):
        idx = resample(blocks, rng)
        reps.append(stat(idx, idx))
    lo, hi = _interval(corrected, np.asarray(reps), confidence)
    return null_mean, null_std, corrected, lo, hi


def _resampling_warnings(blocks: list[np.ndarray], n_null: int, n_boot: int) -> list[str]:
    out = []
    if (n_null or n_boot) and len(blocks) < 10:
        out.append(f"only {len(blocks)} episodes: the shuffle null and the interval are coarse")
    if n_null:
        lengths = np.array([len(b) for b in blocks])
        _, inv, cnt = np.unique(lengths, return_inverse=True, return_counts=True)
        alone = int(lengths[cnt[inv] == 1].sum())
        if alone > lengths.sum() / 10:
            out.append(
                f"{alone} of {int(lengths.sum())} samples are in episodes of a unique length: the shuffle pairs "
                "them with other episodes' Y wrapped around in time"
            )
    return out


def mutual_information(
    x: object,
    y: object,
    *,
    estimator: str = "ash",
    bins: int = 50,
    nreps: int = 3,
    ranges: object = None,
    k: int = 3,
    episodes: object = None,
    n_null: int = 20,
    n_boot: int = 50,
    confidence: float = 0.95,
    ci_method: str | None = None,
    seed: int = 0,
    warn: bool = True,
) -> MIResult:
    """I(X; Y) in bits with a shuffle null, the null-corrected estimate and an episode-block interval.

    Args:
      x, y: samples, shape (N,) or (N, d); finite, same length, no constant column.
      estimator: "ash" (the paper's binned estimator, `ash_mutual_information`) or "ksg" (`analysis.ksg`).
      bins, nreps, ranges: binning of "ash" (see `ash_mutual_information`); ranges are fixed from the full
        data for every resample so all resamples share one grid.
      k: neighbours of "ksg".
      episodes: an integer episode label per sample (None: samples are independent). Shuffles move whole
        episodes; resamples draw whole episodes.
      n_null: shuffles for the null distribution (0: none).
      n_boot: resamples for the interval (0: none).
      confidence: coverage of the interval.
      ci_method: "bootstrap" (episodes with replacement; the default for "ash") or "halfsample" (half the
        episodes without replacement; the default for "ksg", whose neighbour distances duplicates would zero).
      seed: seeds the shuffles, the resamples and KSG's tie-breaking jitter.
      warn: also emit `SparseCellsWarning` (the record's ``warnings`` field is filled either way).

    Raises:
      ValueError: NaN/inf, mismatched lengths, constant columns, bins < 2, fewer samples than bins (ash) or
        than k + 1 (ksg), fewer than 2 episodes when a null or an interval is asked for, unknown options.
    """
    if estimator not in ("ash", "ksg"):
        raise ValueError(f"estimator must be 'ash' or 'ksg'; got {estimator!r}.")
    ci_method = ci_method or ("bootstrap" if estimator == "ash" else "halfsample")
    if ci_method not in ("bootstrap", "halfsample"):
        raise ValueError(f"ci_method must be 'bootstrap' or 'halfsample'; got {ci_method!r}.")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1); got {confidence!r}.")
    for name, v in (("n_null", n_null), ("n_boot", n_boot)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 0:
            raise ValueError(f"{name} must be an integer >= 0; got {v!r}.")
    x, y = check_pair(x, y)
    n = x.shape[0]
    ep = check_episodes(episodes, n)
    blocks = episode_blocks(ep)
    if (n_null or n_boot) and len(blocks) < 2:
        raise ValueError("a shuffle null or an interval needs at least 2 episodes; pass n_null=0, n_boot=0.")
    rng = np.random.default_rng(seed)
    notes = _resampling_warnings(blocks, n_null, n_boot)
    common = dict(n=n, n_episodes=len(blocks), x_dims=x.shape[1], y_dims=y.shape[1], n_null=n_null,
                  n_boot=n_boot, ci_method=ci_method if n_boot else "", confidence=confidence)

    if estimator == "ash":
        bins, nreps = _check_bins(bins), _check_nreps(nreps)
        if n < bins:
            raise ValueError(f"too few samples for {bins} bins: got {n}, need at least {bins} (one per bin).")
        b = _BinnedMI(x, y, bins, nreps, ranges)
        t = b.terms()
        estimate = t["hx"] + t["hy"] - t["hxy"]
        mm = estimate + (t["mx"] + t["my"] - t["mxy"] - 1) / (2 * n * math.log(2))
        if t["mxy"] * SPARSE_RATIO >= n:
            msg = (f"{t['mxy']} occupied joint cells for {n} samples (>= N/{SPARSE_RATIO}): the binned MI is "
                   "mostly bias; quote the null-corrected or the KSG estimate")
            notes.append(msg)
            if warn:
                warnings.warn(msg, SparseCellsWarning, stacklevel=2)
        null_mean, null_std, corrected, lo, hi = _null_and_ci(
            b.mi, lambda p: b.mi_permuted(p, t["hx"], t["hy"]), estimate, blocks, n_null, n_boot,
            ci_method, confidence, rng)
        return MIResult("ash", estimate, null_mean, null_std, corrected, lo, hi, mm, bins=bins, nreps=nreps,
                        grids=b.grids, occupied_cells=t["mxy"], warnings=tuple(notes), **common)

    # Imported here so the binned estimators need no scipy.
    from analysis.ksg import ksg_mutual_information, prepare

    if n <= k + 1:
        raise ValueError(f"too few samples for KSG with k={k}: got {n}, need more than {k + 1}.")
    xs, ys = prepare(x, y, seed=seed)

    def stat(ix: np.ndarray | None, iy: np.ndarray | None) -> float:
        return ksg_mutual_information(xs if ix is None else xs[ix], ys if iy is None else ys[iy], k=k,
                                      transform="none", jitter=0.0)

    estimate = stat(None, None)
    null_mean, null_std, corrected, lo, hi = _null_and_ci(
        stat, lambda p: stat(None, p), estimate, blocks, n_null, n_boot, ci_method, confidence, rng)
    return MIResult("ksg", estimate, null_mean, null_std, corrected, lo, hi, math.nan, k=k,
                    warnings=tuple(notes), **common)
