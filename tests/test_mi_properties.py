"""Property-based checks of the MI estimators (hypothesis draws sizes, dimensions, bins, shifts and seeds)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.mi import (
    ash_counts,
    ash_grids,
    ash_mutual_information,
    bin_indices,
    equal_interval_boundaries,
    mutual_information,
)
from analysis.mi.ksg import ksg_mutual_information

FAST = settings(max_examples=25, deadline=None, database=None)
# Statistical properties hold with a stated probability: fixed examples keep the suite deterministic.
STAT = settings(max_examples=10, deadline=None, database=None, derandomize=True)


def _pair(seed, n, dx, dy, coupling):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, dx))
    y = coupling * x[:, :1] + rng.normal(size=(n, dy))
    return x, y


shapes = dict(seed=st.integers(0, 2**31), n=st.integers(40, 400), dx=st.integers(1, 4), dy=st.integers(1, 3),
              coupling=st.sampled_from([0.0, 0.5, 2.0]))


@FAST
@given(bins=st.integers(3, 50), nreps=st.integers(0, 4), **shapes)
def test_ash_symmetric_and_invariant_to_sample_order_and_column_order(seed, n, dx, dy, coupling, bins, nreps):
    x, y = _pair(seed, n, dx, dy, coupling)
    if n < bins:
        bins = n
    ref = ash_mutual_information(x, y, bins, nreps)
    assert ash_mutual_information(y, x, bins, nreps) == pytest.approx(ref, abs=1e-9)
    perm = np.random.default_rng(seed + 1).permutation(n)
    assert ash_mutual_information(x[perm], y[perm], bins, nreps) == pytest.approx(ref, abs=1e-9)
    cols = np.random.default_rng(seed + 2).permutation(dx)
    assert ash_mutual_information(x[:, cols], y, bins, nreps) == pytest.approx(ref, abs=1e-9)
    assert ref >= -1e-12  # a plug-in MI of one histogram and its own marginals is never negative


@FAST
@given(bins=st.integers(2, 40), nreps=st.integers(0, 6), seed=st.integers(0, 2**31), n=st.integers(1, 300),
       d=st.integers(1, 5))
def test_more_shifts_never_change_the_number_of_samples(bins, nreps, seed, n, d):
    x = np.random.default_rng(seed).normal(size=(n, d))
    if n > 1:
        assert ash_counts(x, bins, nreps).sum() == pytest.approx(n, abs=1e-9)


@FAST
@given(**shapes)
def test_ksg_symmetric_and_invariant_to_sample_order_and_monotone_maps(seed, n, dx, dy, coupling):
    x, y = _pair(seed, n, dx, dy, coupling)
    ref = ksg_mutual_information(x, y)
    assert ksg_mutual_information(y, x) == pytest.approx(ref, abs=1e-9)
    perm = np.random.default_rng(seed + 1).permutation(n)
    assert ksg_mutual_information(x[perm], y[perm]) == pytest.approx(ref, abs=1e-9)
    # strictly increasing and decreasing maps of single columns
    xm = x.copy()
    xm[:, 0] = np.exp(x[:, 0] / 3)
    ym = -(y**3) - 2 * y
    assert ksg_mutual_information(xm, ym) == pytest.approx(ref, abs=1e-9)


@STAT
@given(estimator=st.sampled_from(["ash", "ksg"]), **shapes)
def test_the_interval_brackets_the_corrected_estimate_and_is_not_significantly_negative(
        seed, n, dx, dy, coupling, estimator):
    x, y = _pair(seed, max(n, 200), dx, dy, coupling)
    episodes = np.arange(x.shape[0]) // 10
    r = mutual_information(x, y, estimator=estimator, bins=8, nreps=1, episodes=episodes, n_null=8, n_boot=10,
                           confidence=0.99, seed=seed, warn=False)
    assert r.corrected == pytest.approx(r.estimate - r.null_mean)
    assert r.ci_low < r.corrected < r.ci_high  # a real interval around the reported number
    assert r.ci_high >= 0


@pytest.mark.parametrize("estimator", ["ash", "ksg"])
def test_the_interval_covers_zero_for_independent_data(estimator):
    """I(X; Y) = 0 for independent X, Y: the 99% interval of the corrected estimate covers 0 in (nearly)
    every one of 20 data sets (seen: 20 of 20 for ash, 19 of 20 for ksg)."""
    covered = 0
    for seed in range(20):
        x, y = _pair(seed, 300, 2, 2, 0.0)
        r = mutual_information(x, y, estimator=estimator, bins=8, nreps=1, episodes=np.arange(300) // 10,
                               n_null=8, n_boot=10, confidence=0.99, seed=seed, warn=False)
        covered += r.ci_low <= 0 <= r.ci_high
    assert covered >= 17


@pytest.mark.parametrize("estimator", ["ash", "ksg"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_interval_narrows_with_more_data_and_ksg_covers_the_true_value(estimator, seed):
    """x ~ N(0, 1), y = x + N(0, 1): I(X; Y) = 0.5 log2(2) = 0.5 bits. Ten times the episodes shrink the
    interval by about sqrt(10) (seen: 0.25..0.47 of the width); KSG's 95% interval covers 0.5 bits at N = 4000
    (8-bin ASH measures the binned variables, about 0.45 bits, below the continuous value)."""
    truth = 0.5 * np.log2(2.0)
    results = []
    for n in (400, 4000):
        x, y = _pair(seed, n, 1, 1, 1.0)
        results.append(mutual_information(x, y, estimator=estimator, bins=8, nreps=1, episodes=np.arange(n) // 10,
                                          n_null=5, n_boot=30, seed=seed, warn=False))
    small, large = results
    for r in results:
        assert r.ci_low < r.corrected < r.ci_high
    assert large.ci_high - large.ci_low < 0.6 * (small.ci_high - small.ci_low)
    if estimator == "ksg":
        assert large.ci_low <= truth <= large.ci_high
    else:
        assert large.ci_high < truth  # binning loses information


@FAST
@given(bins=st.integers(2, 60), nreps=st.integers(0, 5), seed=st.integers(0, 2**31),
       scale=st.floats(1e-3, 1e3), offset=st.floats(-1e3, 1e3))
def test_fast_binning_equals_binary_search_including_values_on_boundaries(bins, nreps, seed, scale, offset):
    rng = np.random.default_rng(seed)
    lo, hi = offset, offset + scale
    grids = ash_grids(equal_interval_boundaries(lo, hi, bins), nreps, lo, hi)
    on = grids.ravel()
    values = np.concatenate([rng.uniform(lo - scale, hi + scale, 300), on, np.nextafter(on, -np.inf),
                             np.nextafter(on, np.inf), [lo, hi]])
    expected = np.stack([np.searchsorted(g, values, side="right") for g in grids])
    np.testing.assert_array_equal(bin_indices(values, grids), expected)
