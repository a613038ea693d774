"""The front door of the mutual-information analysis: `mutual_information` and its result record `MIResult`.

Raw plug-in MI with 50 bins in 5+ dimensions is mostly bias (independent data score several bits), so
`mutual_information` returns a `MIResult` record carrying, next to the raw number (`analysis.mi.ash`, the
paper's estimator, or `analysis.mi.ksg`, the k-nearest-neighbour estimator and the headline number for
continuous data): a shuffle null (whole episodes permuted, since rollouts are autocorrelated), the
null-corrected estimate, an episode-block confidence interval (`analysis.mi.resampling`) and a Miller-Madow
corrected value. See ``docs/mutual_information.md``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings

import numpy as np

from analysis.mi.ash import SPARSE_RATIO, BinnedMI, SparseCellsWarning
from analysis.mi.checks import check_bins, check_count, check_episodes, check_nreps, check_pair
from analysis.mi.resampling import episode_blocks, null_and_interval, resampling_warnings

ESTIMATORS = ("ash", "ksg", "mixed_ksg")


@dataclasses.dataclass(frozen=True)
class MIResult:
    """One mutual-information estimate with its bias and uncertainty, all in bits.

    Attributes:
      estimator: "ash" (infotheory's averaged shifted histogram; ``nreps=0`` is the plain histogram), "ksg" or
        "mixed_ksg" (Gao et al.'s estimator for discrete-continuous mixtures, `analysis.mi.ksg`).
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
      estimator: "ash" (the paper's binned estimator, `ash_mutual_information`), "ksg" or "mixed_ksg"
        (`analysis.mi.ksg`; the mixed one takes no tie-breaking jitter).
      bins, nreps, ranges: binning of "ash" (see `ash_mutual_information`); ranges are fixed from the full
        data for every resample so all resamples share one grid.
      k: neighbours of "ksg" and "mixed_ksg".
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
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator must be one of {', '.join(map(repr, ESTIMATORS))}; got {estimator!r}.")
    ci_method = ci_method or ("bootstrap" if estimator == "ash" else "halfsample")
    if ci_method not in ("bootstrap", "halfsample"):
        raise ValueError(f"ci_method must be 'bootstrap' or 'halfsample'; got {ci_method!r}.")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1); got {confidence!r}.")
    n_null, n_boot = check_count("n_null", n_null), check_count("n_boot", n_boot)
    x, y = check_pair(x, y)
    n = x.shape[0]
    ep = check_episodes(episodes, n)
    blocks = episode_blocks(ep)
    if (n_null or n_boot) and len(blocks) < 2:
        raise ValueError("a shuffle null or an interval needs at least 2 episodes; pass n_null=0, n_boot=0.")
    rng = np.random.default_rng(seed)
    notes = resampling_warnings(blocks, n_null, n_boot)
    common = dict(n=n, n_episodes=len(blocks), x_dims=x.shape[1], y_dims=y.shape[1], n_null=n_null,
                  n_boot=n_boot, ci_method=ci_method if n_boot else "", confidence=confidence)

    if estimator == "ash":
        bins, nreps = check_bins(bins), check_nreps(nreps)
        if n < bins:
            raise ValueError(f"too few samples for {bins} bins: got {n}, need at least {bins} (one per bin).")
        b = BinnedMI(x, y, bins, nreps, ranges)
        t = b.terms()
        estimate = t["hx"] + t["hy"] - t["hxy"]
        mm = estimate + (t["mx"] + t["my"] - t["mxy"] - 1) / (2 * n * math.log(2))
        if t["mxy"] * SPARSE_RATIO >= n:
            msg = (f"{t['mxy']} occupied joint cells for {n} samples (>= N/{SPARSE_RATIO}): the binned MI is "
                   "mostly bias; quote the null-corrected or the KSG estimate")
            notes.append(msg)
            if warn:
                warnings.warn(msg, SparseCellsWarning, stacklevel=2)
        null_mean, null_std, corrected, lo, hi = null_and_interval(
            b.mi, lambda p: b.mi_permuted(p, t["hx"], t["hy"]), estimate, blocks, n_null, n_boot,
            ci_method, confidence, rng)
        return MIResult("ash", estimate, null_mean, null_std, corrected, lo, hi, mm, bins=bins, nreps=nreps,
                        grids=b.grids, occupied_cells=t["mxy"], warnings=tuple(notes), **common)

    # Imported here so the binned estimators need no scipy.
    from analysis.mi.ksg import ksg_mutual_information, mixed_ksg_mutual_information, prepare

    if n <= k + 1:
        raise ValueError(f"too few samples for KSG with k={k}: got {n}, need more than {k + 1}.")
    mixed = estimator == "mixed_ksg"
    xs, ys = prepare(x, y, seed=seed, jitter=0.0 if mixed else 1e-10)
    fn = mixed_ksg_mutual_information if mixed else functools.partial(ksg_mutual_information, jitter=0.0)

    def stat(ix: np.ndarray | None, iy: np.ndarray | None) -> float:
        return fn(xs if ix is None else xs[ix], ys if iy is None else ys[iy], k=k, transform="none")

    estimate = stat(None, None)
    null_mean, null_std, corrected, lo, hi = null_and_interval(
        stat, lambda p: stat(None, p), estimate, blocks, n_null, n_boot, ci_method, confidence, rng)
    return MIResult(estimator, estimate, null_mean, null_std, corrected, lo, hi, math.nan, k=k,
                    warnings=tuple(notes), **common)
