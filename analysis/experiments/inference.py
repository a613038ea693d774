"""The statistics of the claims' tests, as pure functions of numbers and arrays (numpy and scipy only).

    holm([0.01, 0.04, 0.03], alpha=0.05)                  # step-down adjusted p-values and decisions
    noninferiority(differences, margin=2.0)               # one-sided: mean difference > -margin?
    noninferiority_ratio(off, on, fraction=0.9)           # one-sided: off keeps >= 90% of on?
    clopper_pearson(7, 8), wilson(7, 8)                   # intervals of a proportion
    binomial_greater(7, 8, p0=0.5)                        # exact one-sided test of a count
    blocked_mean(values), blocked_slope(levels, values)   # seeds as blocks: values (seeds, levels)
    margin_with_reference(scores, mean, se, n)            # a score minus a reference that is itself a mean
    paired_margin(episode_scores, episode_reference)      # the same, paired on the same episodes
    mean_test_with_reference(values, 0.0, se, n)          # a one-sided test of a mean with a common reference term
    detectable_shift(n, sd), detectable_proportion(n, p0) # the power line: the smallest effect a test detects

Conventions, shared by every function:

* "Higher is better": a difference is the tested policy minus what it is compared with, so non-inferiority is
  the one-sided alternative mean > -margin. Returns of reach and stay are costs (negative) and follow the same
  rule: a return of -30 beats -40.
* A decision is strict: a test rejects when its p-value is strictly below its level, i.e. when its one-sided
  confidence bound lies strictly beyond the threshold. A bound exactly at the margin decides nothing, as the
  project's verdict rule has it (an interval touching its threshold is inconclusive).
* Seeds are the replicates. A seed fixes the initialisation, exploration noise, replay and environment streams
  at every level of a run (`agents.trainer.SEED_STREAMS`), so the runs of one seed at several levels are
  correlated; a statistic over levels is computed per seed first and its interval taken over seeds
  (`blocked_mean`, `blocked_slope`). With every seed at every level this is the same estimate and the same
  exact t interval as a linear mixed model fitted by REML with a random intercept per seed (a mean) or a
  random intercept and slope per seed (a slope); `pooled_mean` and `pooled_slope`, which treat every run as
  independent, are here to show the difference, not to be used for a claim.

Every interval is an `Interval`: the estimate, its bounds (None on the side a one-sided interval leaves open),
the number of replicates n, the degrees of freedom, the confidence and which sides are bounded.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from scipy import optimize, stats

SIDES = ("two", "lower", "upper")


@dataclasses.dataclass(frozen=True)
class Interval:
    """`estimate` with a confidence interval: `low` and `high` (None where `sided` leaves that side open, or
    where n is too small for any interval), `n` replicates, `dof` degrees of freedom (None for an exact or a
    normal interval), `confidence` (0.95: a 95% interval), `sided` one of SIDES, `se` its standard error
    (None for a binomial interval)."""

    estimate: float | None
    low: float | None
    high: float | None
    n: int
    confidence: float
    sided: str = "two"
    dof: float | None = None
    se: float | None = None

    def text(self, digits: int = 2) -> str:
        """``estimate [low, high]``, with an open side written as -inf / inf, or ``no data``."""
        if self.estimate is None:
            return "no data"
        low = "-inf" if self.low is None else f"{self.low:.{digits}f}"
        high = "inf" if self.high is None else f"{self.high:.{digits}f}"
        return f"{self.estimate:.{digits}f} [{low}, {high}]"


@dataclasses.dataclass(frozen=True)
class Decision:
    """A one-sided test's outcome: `interval` (its one-sided confidence bound at 1 - alpha), `threshold` (the
    value the alternative says the estimate exceeds; `binomial_less`: lies below), `p` (its p-value), `alpha`,
    `reject` (p < alpha: the alternative shown) and `detectable` (the power line: the smallest true distance
    beyond `threshold` the test detects with the stated power at this n; None where it cannot be computed)."""

    interval: Interval
    threshold: float
    p: float | None
    alpha: float
    reject: bool
    detectable: float | None = None


def _check_confidence(confidence: float) -> None:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), not {confidence!r}")


def _check_sided(sided: str) -> None:
    if sided not in SIDES:
        raise ValueError(f"sided must be one of {', '.join(SIDES)}, not {sided!r}")


def _values(values: Sequence[float] | np.ndarray) -> np.ndarray:
    """`values` (any iterable of numbers and None, or an array) as a 1-D float array, NaN and None left out."""
    flat = np.ravel(values) if isinstance(values, np.ndarray) else list(values)
    array = np.array([np.nan if v is None else v for v in flat], dtype=float)
    return array[~np.isnan(array)]


def t_interval(estimate: float, se: float, dof: float, n: int, confidence: float = 0.95,
               sided: str = "two") -> Interval:
    """The t interval estimate +- t(q, dof) se: two-sided at q = (1 + confidence) / 2, one-sided ("lower":
    [estimate - t(confidence, dof) se, inf); "upper": the other way) at q = confidence."""
    _check_confidence(confidence)
    _check_sided(sided)
    q = (1 + confidence) / 2 if sided == "two" else confidence
    half = float(stats.t.ppf(q, dof)) * se
    low = estimate - half if sided in ("two", "lower") else None
    high = estimate + half if sided in ("two", "upper") else None
    return Interval(estimate, low, high, n, confidence, sided, dof, se)


def _empty(n: int, confidence: float, sided: str, estimate: float | None = None) -> Interval:
    return Interval(estimate, None, None, n, confidence, sided)


def mean_interval(values: Sequence[float] | np.ndarray, confidence: float = 0.95, sided: str = "two") -> Interval:
    """The mean of `values` (shape (n,); None / NaN left out) and its t interval with n - 1 degrees of freedom
    (the standard deviation with ddof 1). n = 1: the mean with no bounds; n = 0: no data."""
    x = _values(values)
    if len(x) < 2:
        return _empty(len(x), confidence, sided, float(x[0]) if len(x) else None)
    return t_interval(float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x))), len(x) - 1, len(x),
                      confidence, sided)


# ---- multiple comparisons ----------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Holm:
    """Holm's step-down correction of m p-values: `adjusted` (shape (m,), in the input's order) and `reject`
    (shape (m,), adjusted p < alpha), at family-wise error rate `alpha`."""

    adjusted: np.ndarray
    reject: np.ndarray
    alpha: float


def holm(p_values: Sequence[float], alpha: float = 0.05) -> Holm:
    """Holm's step-down correction (Holm 1979). Sort the m p-values ascending, p_(1) <= ... <= p_(m); the
    adjusted p_(i) is max over j <= i of min(1, (m - j + 1) p_(j)); hypothesis (i) is rejected when its
    adjusted p-value is below `alpha`, which is the step-down rule: reject while p_(j) < alpha / (m - j + 1),
    stop at the first that is not. Controls the family-wise error rate at `alpha` under any dependence.
    Ties keep their input order. `p_values`: shape (m,), each in [0, 1]."""
    p = np.asarray(p_values, dtype=float)
    if p.ndim != 1:
        raise ValueError(f"p_values must be one-dimensional, not of shape {p.shape}")
    if np.any(np.isnan(p)) or np.any((p < 0) | (p > 1)):
        raise ValueError(f"p-values must be numbers in [0, 1], not {p.tolist()}")
    m = len(p)
    order = np.argsort(p, kind="stable")
    stepped = np.minimum(1.0, (m - np.arange(m)) * p[order])
    adjusted = np.empty(m)
    adjusted[order] = np.maximum.accumulate(stepped) if m else stepped
    return Holm(adjusted, adjusted < alpha, alpha)


# ---- the power line ----------------------------------------------------------------------------------------

def detectable_shift(n: int, sd: float, alpha: float = 0.05, power: float = 0.8, sided: str = "lower",
                     dof: float | None = None) -> float | None:
    """The smallest true shift of a mean beyond the tested threshold that a t test of n replicates with
    standard deviation `sd` detects with probability `power` at level `alpha`: the delta solving
    P(T' > t(1 - a, dof)) = power, T' noncentral t with dof degrees of freedom (n - 1 unless given) and
    noncentrality delta sqrt(n) / sd; a = alpha for a one-sided test ("lower" or "upper"), alpha / 2 for a
    two-sided one (its far tail neglected). In the units of `sd` (sd = 1: Cohen's d). None for n < 2 or an
    sd that is not positive."""
    _check_sided(sided)
    if n < 2 or not sd > 0:
        return None
    dof = n - 1 if dof is None else dof
    critical = stats.t.ppf(1 - (alpha / 2 if sided == "two" else alpha), dof)

    def shortfall(delta: float) -> float:
        return float(stats.nct.sf(critical, dof, delta * math.sqrt(n) / sd)) - power

    high = sd
    while shortfall(high) < 0:
        high *= 2
    return float(optimize.brentq(shortfall, 0.0, high, xtol=1e-12 * sd))


def binomial_critical(n: int, p0: float, alpha: float = 0.05) -> int | None:
    """The smallest count k whose exact one-sided p-value P(X >= k | n, p0) is below `alpha`: the count the
    exact test of "proportion > p0" needs at n; None when even k = n is not enough."""
    for k in range(n + 1):
        if stats.binom.sf(k - 1, n, p0) < alpha:
            return k
    return None


def detectable_proportion(n: int, p0: float, alpha: float = 0.05, power: float = 0.8) -> float | None:
    """The smallest true proportion at which the exact one-sided binomial test of "proportion > p0" at n
    trials rejects with probability `power`: with k = `binomial_critical(n, p0, alpha)`, the p solving
    P(X >= k | n, p) = power. None when no count at this n can reject (e.g. n = 3, p0 = 0.5: 3 of 3 has p =
    0.125)."""
    k = binomial_critical(n, p0, alpha)
    if k is None:
        return None
    return float(optimize.brentq(lambda p: stats.binom.sf(k - 1, n, p) - power, p0, 1.0, xtol=1e-12))


# ---- one-sided tests of a mean: non-inferiority --------------------------------------------------------------

def _mean_test(values: np.ndarray, threshold: float, alpha: float, power: float) -> Decision:
    """The one-sided t test of mean(values) > threshold (values: shape (n,))."""
    return _one_sided(mean_interval(values, 1 - alpha, "lower"), threshold, alpha, power)


def _one_sided(interval, threshold: float, alpha: float, power: float, dof: float | None = None) -> Decision:
    """The one-sided t test of `interval`'s estimate > threshold from its standard error and degrees of
    freedom, with the power line at the standard deviation se sqrt(n) (`detectable_shift`, at `dof` where
    given)."""
    if interval.se is None:
        return Decision(interval, threshold, None, alpha, False)
    if interval.se == 0:
        p = 0.0 if interval.estimate > threshold else 1.0
    else:
        p = float(stats.t.sf((interval.estimate - threshold) / interval.se, interval.dof))
    extra = {} if dof is None else {"dof": dof}
    detectable = detectable_shift(interval.n, interval.se * math.sqrt(interval.n), alpha, power, **extra)
    return Decision(interval, threshold, p, alpha, p < alpha, detectable)


def noninferiority(differences: Sequence[float] | np.ndarray, margin: float, alpha: float = 0.05,
                   power: float = 0.8) -> Decision:
    """One-sided non-inferiority of a paired difference (tested minus compared, higher better; shape (n,),
    one per replicate): H0 mean <= -margin against H1 mean > -margin, a t test with n - 1 degrees of freedom.
    `reject` (non-inferior) when p < alpha, equivalently when the one-sided 1 - alpha lower bound is strictly
    above -margin. `detectable`: the power line, how far above -margin the true mean must be for the test to
    show it with probability `power`. `margin` >= 0 (0: a one-sided superiority test)."""
    if margin < 0:
        raise ValueError(f"a non-inferiority margin must be >= 0, not {margin!r}")
    return _mean_test(_values(differences), -margin, alpha, power)


def noninferiority_ratio(off: Sequence[float] | np.ndarray, on: Sequence[float] | np.ndarray, fraction: float,
                         alpha: float = 0.05, power: float = 0.8) -> tuple[Decision, float | None]:
    """One-sided test that `off` keeps at least `fraction` of `on` (shapes (n,), paired per replicate: e.g. a
    seed's off-level and on-level margins over random): H0 mean(off) <= fraction mean(on) against H1 mean(off)
    > fraction mean(on), as the t test of the per-replicate contrast off - fraction on > 0. This is Fieller's
    test of the ratio of means at the value `fraction` (the one-sided Fieller bound of mean(off) / mean(on)
    lies above `fraction` exactly when this test rejects), and it stays defined when an on-level margin is 0
    or negative. Returns the Decision of the contrast (in the units of off and on) and the ratio of the means
    sum(off) / sum(on) (None when sum(on) is 0)."""
    off, on = np.asarray(off, dtype=float), np.asarray(on, dtype=float)
    if off.shape != on.shape or off.ndim != 1:
        raise ValueError(f"off and on must be paired 1-D arrays, not of shapes {off.shape} and {on.shape}")
    ratio = float(off.sum() / on.sum()) if on.sum() != 0 else None
    return _mean_test(off - fraction * on, 0.0, alpha, power), ratio


def fieller_lower_bound(off: Sequence[float] | np.ndarray, on: Sequence[float] | np.ndarray,
                        alpha: float = 0.05) -> float | None:
    """Fieller's one-sided 1 - alpha lower confidence bound of the ratio of means mean(off) / mean(on) (shapes
    (n,), paired per replicate): the smaller root rho of (a - rho b)^2 = t^2 (s_aa - 2 rho s_ab + rho^2 s_bb) / n,
    a, b the means, s the sample (co)variances (ddof 1), t = t(1 - alpha, n - 1). It lies above a fraction f
    exactly when `noninferiority_ratio(off, on, f, alpha)` rejects. None when mean(on) is not shown positive
    (b^2 <= t^2 s_bb / n: the bound is unbounded) or n < 2."""
    a_, b_ = np.asarray(off, dtype=float), np.asarray(on, dtype=float)
    n = len(a_)
    if n < 2 or b_.shape != a_.shape or b_.mean() <= 0:
        return None
    t2 = float(stats.t.ppf(1 - alpha, n - 1)) ** 2 / n
    cov = np.cov(a_, b_, ddof=1)
    a, b = float(a_.mean()), float(b_.mean())
    qa, qb, qc = b * b - t2 * cov[1, 1], -2 * (a * b - t2 * cov[0, 1]), a * a - t2 * cov[0, 0]
    if qa <= 0:
        return None
    root = max(qb * qb - 4 * qa * qc, 0.0)
    return float((-qb - math.sqrt(root)) / (2 * qa))


# ---- a count: exact and Wilson intervals, the exact test -------------------------------------------------------

def _check_count(k: int, n: int) -> None:
    if not (isinstance(k, (int, np.integer)) and isinstance(n, (int, np.integer)) and 0 <= k <= n):
        raise ValueError(f"a count needs integers 0 <= k <= n, not k = {k!r}, n = {n!r}")


def clopper_pearson(k: int, n: int, confidence: float = 0.95, sided: str = "two") -> Interval:
    """The exact (Clopper-Pearson) interval of a proportion from k successes in n trials: the low end is the
    Beta(k, n - k + 1) quantile and the high end the Beta(k + 1, n - k) quantile, at (1 - confidence) / 2
    each for a two-sided interval, at 1 - confidence for the one side of a one-sided one; 0 for k = 0 and 1
    for k = n. Its coverage is at least `confidence` for every true proportion."""
    _check_count(k, n)
    _check_confidence(confidence)
    _check_sided(sided)
    if n == 0:
        return _empty(0, confidence, sided)
    tail = (1 - confidence) / 2 if sided == "two" else 1 - confidence
    low = 0.0 if k == 0 else float(stats.beta.ppf(tail, k, n - k + 1))
    high = 1.0 if k == n else float(stats.beta.ppf(1 - tail, k + 1, n - k))
    return Interval(k / n, low if sided != "upper" else None, high if sided != "lower" else None, n, confidence,
                    sided)


def wilson(k: int, n: int, confidence: float = 0.95) -> Interval:
    """The Wilson score interval (two-sided) of a proportion: (p + z^2 / 2n +- z sqrt(p (1 - p) / n + z^2 /
    4n^2)) / (1 + z^2 / n), p = k / n, z the normal (1 + confidence) / 2 quantile. Shorter than the exact
    interval, with coverage near (not at least) `confidence`."""
    _check_count(k, n)
    _check_confidence(confidence)
    if n == 0:
        return _empty(0, confidence, "two")
    z = float(stats.norm.ppf((1 + confidence) / 2))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return Interval(p, max(0.0, centre - half), min(1.0, centre + half), n, confidence)


def binomial_greater(k: int, n: int, p0: float, alpha: float = 0.05, power: float = 0.8) -> Decision:
    """The exact one-sided test of "proportion > p0" from k successes in n trials: p = P(X >= k | n, p0);
    `reject` when p < alpha, which is when the one-sided 1 - alpha Clopper-Pearson lower bound is above p0.
    `detectable`: the power line as a proportion (`detectable_proportion`) minus p0. n = 0: no test."""
    _check_count(k, n)
    interval = clopper_pearson(k, n, 1 - alpha, "lower")
    if n == 0:
        return Decision(interval, p0, None, alpha, False)
    p = float(stats.binom.sf(k - 1, n, p0))
    found = detectable_proportion(n, p0, alpha, power)
    return Decision(interval, p0, p, alpha, p < alpha, None if found is None else found - p0)


def binomial_less(k: int, n: int, p0: float, alpha: float = 0.05) -> Decision:
    """The exact one-sided test of "proportion < p0": p = P(X <= k | n, p0), `reject` when p < alpha (the
    one-sided upper Clopper-Pearson bound below p0). Its Decision's threshold is p0 and its interval the upper
    bound."""
    _check_count(k, n)
    interval = clopper_pearson(k, n, 1 - alpha, "upper")
    if n == 0:
        return Decision(interval, p0, None, alpha, False)
    p = float(stats.binom.cdf(k, n, p0))
    return Decision(interval, p0, p, alpha, p < alpha)


# ---- seeds as blocks -------------------------------------------------------------------------------------------

def _matrix(values: Sequence[Sequence[float]] | np.ndarray) -> np.ndarray:
    array = np.array([[np.nan if v is None else v for v in row] for row in values], dtype=float)
    if array.ndim != 2:
        raise ValueError(f"values must be a (seeds, levels) matrix, not of shape {array.shape}")
    return array


def blocked_mean(values: Sequence[Sequence[float]] | np.ndarray, confidence: float = 0.95,
                 sided: str = "two") -> Interval:
    """The mean over seeds of each seed's mean over levels, with its t interval over seeds (n = the seeds with
    a value, n - 1 degrees of freedom). `values`: shape (seeds, levels), NaN where a cell has no run."""
    array = _matrix(values)
    present = ~np.all(np.isnan(array), axis=1)
    return mean_interval(np.nanmean(array[present], axis=1), confidence, sided)


def pooled_mean(values: Sequence[Sequence[float]] | np.ndarray, confidence: float = 0.95) -> Interval:
    """The naive interval: every cell of `values` (shape (seeds, levels)) an independent replicate, a t interval
    with (cells - 1) degrees of freedom. Too narrow when the seeds' cells are correlated: for comparison only."""
    return mean_interval(_matrix(values).ravel(), confidence)


def least_squares_slope(x: np.ndarray, y: np.ndarray) -> float:
    """The least-squares slope of y on x (shapes (m,)); ValueError for fewer than 2 distinct x."""
    if len(np.unique(x)) < 2:
        raise ValueError("a slope needs at least 2 distinct x values")
    dx = x - x.mean()
    return float(dx @ (y - y.mean()) / (dx @ dx))


def blocked_slope(levels: Sequence[float], values: Sequence[Sequence[float]] | np.ndarray,
                  confidence: float = 0.95, sided: str = "two") -> Interval:
    """The trend over levels with seeds as blocks: each seed's least-squares slope of its values on `levels`
    (shape (levels,); `values` shape (seeds, levels), NaN where no run), over the seeds with at least 2
    distinct levels, and the t interval of their mean (per unit of level). A seed's own offset drops out of
    its slope, so a seed that is better at every level does not widen the interval."""
    x, array = np.asarray(levels, dtype=float), _matrix(values)
    if array.shape[1] != len(x):
        raise ValueError(f"values has {array.shape[1]} levels, levels {len(x)}")
    slopes = []
    for row in array:
        keep = ~np.isnan(row)
        if len(np.unique(x[keep])) >= 2:
            slopes.append(least_squares_slope(x[keep], row[keep]))
    return mean_interval(slopes, confidence, sided)


def pooled_slope(levels: Sequence[float], values: Sequence[Sequence[float]] | np.ndarray,
                 confidence: float = 0.95) -> Interval:
    """The naive trend: ordinary least squares on every (level, value) cell as independent, its standard error
    from the residuals with (cells - 2) degrees of freedom. The seeds' offsets land in its residuals: for
    comparison only."""
    x, array = np.asarray(levels, dtype=float), _matrix(values)
    xs, ys = np.broadcast_to(x, array.shape).ravel(), array.ravel()
    keep = ~np.isnan(ys)
    xs, ys = xs[keep], ys[keep]
    if len(ys) < 3:
        return _empty(len(ys), confidence, "two")
    b = least_squares_slope(xs, ys)
    residuals = ys - ys.mean() - b * (xs - xs.mean())
    se = math.sqrt(float(residuals @ residuals) / (len(ys) - 2) / float(((xs - xs.mean()) ** 2).sum()))
    return t_interval(b, se, len(ys) - 2, len(ys), confidence)


# ---- a reference's own uncertainty -------------------------------------------------------------------------------

def welch_dof(variances: Sequence[float], dofs: Sequence[float]) -> float:
    """Welch-Satterthwaite: the degrees of freedom of a sum of independent variance estimates v_i (a term
    subtracted is a negative v_i) with d_i degrees of freedom each, (sum v_i)^2 / sum (v_i^2 / d_i); terms with
    v_i = 0 carry none."""
    total = sum(variances)
    denominator = sum(v * v / d for v, d in zip(variances, dofs, strict=True) if v != 0)
    return math.inf if denominator == 0 else total * total / denominator


def margin_with_reference(scores: Sequence[float] | np.ndarray, reference_mean: float, reference_se: float,
                          reference_n: int, confidence: float = 0.95, sided: str = "two") -> Interval:
    """The mean of `scores` (shape (n,), one per seed) minus a reference that is itself the mean of
    `reference_n` episodes with standard error `reference_se` (its standard deviation, ddof 1, over
    sqrt(reference_n)), scored independently of the runs. The reference is one number subtracted from every
    seed, so its error is common to all of them and adds its variance once: se^2 = s^2 / n + reference_se^2,
    with the Welch-Satterthwaite degrees of freedom (n - 1 and reference_n - 1). reference_se = 0: the plain
    t interval of the scores, shifted."""
    x = _values(scores)
    if len(x) < 2 or reference_n < 2:
        return _empty(len(x), confidence, sided, float(x.mean()) - reference_mean if len(x) else None)
    seeds = float(x.var(ddof=1)) / len(x)
    reference = reference_se ** 2
    return t_interval(float(x.mean()) - reference_mean, math.sqrt(seeds + reference),
                      welch_dof((seeds, reference), (len(x) - 1, reference_n - 1)), len(x), confidence, sided)


def mean_test_with_reference(values: Sequence[float] | np.ndarray, threshold: float, reference_se: float,
                             reference_n: int, alpha: float = 0.05, power: float = 0.8) -> Decision:
    """The one-sided t test of mean(values) > `threshold` where every value has the same reference term in it,
    itself a mean of `reference_n` episodes with standard error `reference_se` (already weighted: the term's
    coefficient times the reference's own standard error): se^2 = s^2 / n + reference_se^2, Welch-
    Satterthwaite degrees of freedom (`margin_with_reference`, its lower bound at 1 - alpha). reference_se =
    0: the plain t test. `values`: shape (n,). The power line (`detectable`) is the plain test's at the
    combined standard deviation se sqrt(n) and the Welch degrees of freedom."""
    interval = margin_with_reference(values, 0.0, reference_se, reference_n, 1 - alpha, "lower")
    return _one_sided(interval, threshold, alpha, power, dof=interval.dof)


def paired_margin(episode_scores: Sequence[Sequence[float]] | np.ndarray,
                  episode_reference: Sequence[float] | np.ndarray, confidence: float = 0.95,
                  sided: str = "two") -> Interval:
    """A score minus a reference, paired on the same episodes: `episode_scores` shape (seeds, episodes), each
    seed's policy on episodes 1..E (the same seeds of the environment for every policy), `episode_reference`
    shape (episodes,), the reference on those episodes. The estimate is the mean of d = score - reference over
    every cell; its variance counts the seeds and the episodes as two random samples (a two-way layout without
    replication: d_se = mu + a_s + b_e + e_se):

        Var = (MS_seed + MS_episode - MS_residual) / (S E),

    the mean squares of seeds (S - 1 degrees of freedom), episodes (E - 1) and their interaction ((S - 1)(E -
    1)), with Satterthwaite's degrees of freedom for that combination. An episode that is hard for the
    policies and the reference alike cancels in d: that is what pairing buys. One seed (S = 1): the paired t
    interval over episodes."""
    d = np.asarray(episode_scores, dtype=float) - np.asarray(episode_reference, dtype=float)[None, :]
    if d.ndim != 2 or np.any(np.isnan(d)):
        raise ValueError(f"episode_scores must be a complete (seeds, episodes) matrix, not of shape {d.shape}")
    seeds, episodes = d.shape
    if seeds == 1:
        return mean_interval(d[0], confidence, sided)
    if episodes < 2:
        raise ValueError("a paired margin needs at least 2 episodes")
    grand, seed_means, episode_means = d.mean(), d.mean(axis=1), d.mean(axis=0)
    ms_seed = episodes * float(((seed_means - grand) ** 2).sum()) / (seeds - 1)
    ms_episode = seeds * float(((episode_means - grand) ** 2).sum()) / (episodes - 1)
    residual = d - seed_means[:, None] - episode_means[None, :] + grand
    ms_residual = float((residual ** 2).sum()) / ((seeds - 1) * (episodes - 1))
    if ms_episode > ms_residual:
        combined = ms_seed + ms_episode - ms_residual
        dof = welch_dof((ms_seed, ms_episode, -ms_residual), (seeds - 1, episodes - 1, (seeds - 1) * (episodes - 1)))
    else:  # the episodes' own variance estimates at or below 0: it is 0, and Var = MS_seed / (S E)
        combined, dof = ms_seed, seeds - 1
    return t_interval(float(grand), math.sqrt(combined / (seeds * episodes)), dof, seeds, confidence, sided)
