"""The estimators against known mutual information (analysis.mi.synthetic), at small sizes.

Tolerances come from docs/mutual_information.md's validation table (benchmarks/mi_validation.csv, three seeds
per cell): at n = 2,000 KSG (k = 3) misses 4.5 bits in 5 x 2 dimensions by -1.94 +- 0.28 and in 8 x 2 by
-2.75 +- 0.17; the decoder bound (k-NN decoder) by -1.89 +- 0.27 and -2.12 +- 0.07. The tests assert those
errors to within about three of their standard deviations, and that no bound exceeds the truth.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.mi.consistency import HOLDS, UNKNOWN, VIOLATED, WITHIN, nesting_status
from analysis.mi.decoder import decoder_bound, gaussian_error_bound, gaussianize
from analysis.mi.ksg import ksg_mutual_information, mixed_ksg_mutual_information
from analysis.mi.synthetic import (
    gaussian_mi_bits,
    gaussian_pair,
    mixed_pair,
    nonlinear_pair,
    skew_normal_entropy,
    synthetic,
)


def _episodes(n: int, length: int = 50) -> np.ndarray:
    return np.arange(n) // length


# ---- the synthetic truths -----------------------------------------------------------------------------------

def test_gaussian_pairs_have_the_mi_they_are_built_with():
    x, y, bits = gaussian_pair(200_000, 6, 2, 3.0, seed=4)
    cov = np.cov(np.hstack([x, y]), rowvar=False)
    assert bits == 3.0
    assert math.isclose(gaussian_mi_bits(cov, range(6), range(6, 8)), 3.0, abs_tol=0.03)
    assert x.shape == (200_000, 6) and y.shape == (200_000, 2)
    # Y's columns are mixed (dependent), as a tip's x and y are
    assert abs(np.corrcoef(y, rowvar=False)[0, 1]) > 0.1


def test_the_nonlinear_family_is_the_gaussian_one_through_invertible_maps():
    xg, yg, _ = gaussian_pair(1000, 5, 2, 2.0, seed=3)
    xn, yn, bits = nonlinear_pair(1000, 5, 2, 2.0, seed=3)
    assert bits == 2.0 and xn.shape == xg.shape and yn.shape == yg.shape
    assert np.all(np.isfinite(xn)) and np.all(np.isfinite(yn))
    # heavy tails: sinh of a mixed Gaussian
    assert np.max(np.abs(xn)) > 3 * np.max(np.abs(xg))


def test_skew_normal_entropy_matches_scipy():
    from scipy.stats import skewnorm

    for delta in (0.0, 0.3, 0.6, 0.9):
        alpha = delta / math.sqrt(1 - delta**2)
        assert math.isclose(skew_normal_entropy(delta), float(skewnorm(alpha).entropy()), abs_tol=1e-9)


def test_mixed_pairs_have_an_atom_at_zero_and_a_continuous_part_apart_from_it():
    _, y, bits = mixed_pair(100_000, 6, 2.5, seed=1)
    zero = y[:, 0] == 0
    assert abs(zero.mean() - 0.5) < 0.01 and np.all((y[~zero, 0] > 0.5) & (y[~zero, 0] < 1.5))
    assert bits == 2.5
    with pytest.raises(ValueError, match="reaches"):
        mixed_pair(10, 6, 1.0)


def test_synthetic_refuses_unknown_families_and_bad_shapes():
    with pytest.raises(ValueError, match="unknown family"):
        synthetic("uniform", 10, 3, 1, 1.0)
    with pytest.raises(ValueError, match="y_dims 1"):
        synthetic("mixed", 10, 3, 2, 2.0)
    with pytest.raises(ValueError, match="y_dims <= x_dims"):
        gaussian_pair(10, 2, 3, 1.0)


# ---- KSG's bias at the dimensions used (the table's rows) ---------------------------------------------------

@pytest.mark.parametrize("x_dims, error, spread", [(5, -1.94, 0.28), (8, -2.75, 0.17)])
def test_ksg_underestimates_4_5_bits_as_the_table_says(x_dims, error, spread):
    x, y, bits = gaussian_pair(2000, x_dims, 2, 4.5, seed=0)
    got = ksg_mutual_information(x, y, 3) - bits
    assert abs(got - error) < 3 * spread + 0.15, got


def test_ksg_loses_more_in_more_dimensions_so_it_can_invert_a_nested_ranking():
    """The superset (8 columns: the 5 that carry all of the information and 3 of noise) has the same true
    MI as its 5-column subset, but KSG gives it less: the inversion the nesting check catches."""
    rng = np.random.default_rng(0)
    x5, y, bits = gaussian_pair(4000, 5, 2, 4.5, seed=1)
    x8 = np.hstack([x5, rng.standard_normal((4000, 3))])
    sub, sup = ksg_mutual_information(x5, y, 3), ksg_mutual_information(x8, y, 3)
    assert sup < sub - 0.3 and sub < bits


def test_the_mixed_ksg_counts_ties_and_is_consistent_on_an_atom():
    """Gao et al.'s estimator on a discrete X (atoms only): I(X; X) = H(X) exactly in the limit; KSG with its
    jitter breaks the ties instead."""
    rng = np.random.default_rng(0)
    d = rng.integers(0, 4, size=5000).astype(float)
    y = d + 0.0
    assert math.isclose(mixed_ksg_mutual_information(d, y, 3, transform="none"), 2.0, abs_tol=0.05)
    x, y, bits = mixed_pair(4000, 5, 2.0, seed=0)
    got = mixed_ksg_mutual_information(x, y, 3)
    assert 0 < got < bits


# ---- the decoder bound --------------------------------------------------------------------------------------

def test_gaussianize_makes_each_column_standard_normal_and_breaks_ties_at_random():
    rng = np.random.default_rng(0)
    y = np.stack([np.repeat([0.0, 1.0], 500), rng.exponential(size=1000)], axis=1)
    g = gaussianize(y, np.random.default_rng(1))
    assert np.unique(g[:, 0]).size == 1000  # ties broken
    assert np.all(g[:500, 0] < g[500:, 0].min())  # order kept
    np.testing.assert_allclose(np.sort(g[:, 0]), np.sort(g[:, 1]))
    assert abs(g.mean()) < 1e-12 and abs(g.std() - 1) < 0.01


def test_the_gaussian_error_bound_is_exact_for_a_gaussian_channel():
    rng = np.random.default_rng(0)
    y = rng.standard_normal((100_000, 1))
    noise = rng.standard_normal((100_000, 1)) * 0.25
    bound = gaussian_error_bound(y, y + noise, 0.5 * math.log(2 * math.pi * math.e))
    assert math.isclose(bound, -math.log2(0.25), abs_tol=0.01)  # -(1/2) log2 var(E)


@pytest.mark.parametrize("family, x_dims, y_dims, bits", [("gaussian", 8, 2, 4.5), ("gaussian", 8, 1, 1.5),
                                                          ("nonlinear", 8, 2, 4.5), ("mixed", 8, 1, 2.0)])
def test_the_bound_stays_below_the_truth(family, x_dims, y_dims, bits):
    x, y, truth = synthetic(family, 3000, x_dims, y_dims, bits, seed=2)
    b = decoder_bound(x, y, episodes=_episodes(3000), decoder="knn", n_boot=10)
    assert b.bound < truth and b.ci_high < truth + 0.1
    assert b.bound > 0.2 and b.ci_low <= b.bound <= b.ci_high
    assert b.bound == max(b.joint, *b.columns) and len(b.columns) == y_dims


def test_the_bound_ranks_a_superset_above_its_subset():
    """X_a carries part of the information, X_b the rest; the superset (X_a, X_b, and noise columns) carries
    all of it. The bound with an MLP decoder keeps superset >= subset, below the closed-form truths."""
    rng = np.random.default_rng(3)
    n = 4000
    z = rng.standard_normal((n, 2))
    y = (0.8 * z[:, 0] + 0.55 * z[:, 1] + 0.23 * rng.standard_normal(n))[:, None]
    x_sub = np.hstack([z[:, :1] + 0.1 * rng.standard_normal((n, 1)), rng.standard_normal((n, 4))])
    x_sup = np.hstack([x_sub, z[:, 1:] + 0.1 * rng.standard_normal((n, 1)), rng.standard_normal((n, 2))])
    # closed-form truths from the construction's covariance
    cov = np.cov(np.hstack([x_sup, y]), rowvar=False, bias=True)
    truth_sub = gaussian_mi_bits(cov, range(5), [8])
    truth_sup = gaussian_mi_bits(cov, range(8), [8])
    ep = _episodes(n)
    sub = decoder_bound(x_sub, y, episodes=ep, decoder="mlp", n_boot=10, steps=1000)
    sup = decoder_bound(x_sup, y, episodes=ep, decoder="mlp", n_boot=10, steps=1000)
    assert sub.bound < truth_sub + 0.05 and sup.bound < truth_sup + 0.05
    assert sup.bound > sub.bound + 0.3 and sup.ci_low > sub.ci_high


def test_decoder_bound_refuses_bad_folds_and_decoders():
    x, y, _ = gaussian_pair(200, 3, 1, 1.0)
    with pytest.raises(ValueError, match="folds must be"):
        decoder_bound(x, y, episodes=_episodes(200), folds=5)  # 4 episodes
    with pytest.raises(ValueError, match="decoder must be one of mlp, knn"):
        decoder_bound(x, y, decoder="forest")


# ---- the nesting check --------------------------------------------------------------------------------------

def test_the_nesting_check_flags_a_superset_below_a_subset_beyond_both_intervals():
    nan = math.nan
    assert nesting_status({"angles": (4.5, 4.4, 4.6), "imu": (1.7, 1.6, 1.8), "both": (3.4, 3.3, 3.5)}) == (
        VIOLATED, "both < angles beyond both intervals: the estimate is biased here and ranks nothing")
    assert nesting_status({"angles": (1.0, 0.8, 1.2), "imu": (0.5, 0.4, 0.6), "both": (0.9, 0.7, 1.1)})[0] == WITHIN
    assert nesting_status({"angles": (1.0, 0.8, 1.2), "imu": (0.5, 0.4, 0.6), "both": (1.3, 1.1, 1.5)}) == (HOLDS, "")
    # without intervals (the raw ASH number) any shortfall is beyond them
    assert nesting_status({"angles": (2.0, nan, nan), "both": (1.9, nan, nan)})[0] == VIOLATED
    assert nesting_status({"angles": (2.0, nan, nan), "imu": (1.0, nan, nan)}) == (UNKNOWN, "")
    # a lower bound below a subset's is loose there, not biased: it ranks nothing either
    assert nesting_status({"angles": (4.5, 4.4, 4.6), "both": (3.4, 3.3, 3.5)}, lower_bound=True) == (
        VIOLATED, "both < angles beyond both intervals: the bound is loose here (its decoder did worse on the "
                  "superset) and ranks nothing")


def test_the_front_door_runs_the_mixed_ksg_with_its_null_and_interval():
    from analysis.mi import mutual_information

    x, y, bits = mixed_pair(2000, 5, 2.0, seed=3)
    r = mutual_information(x, y, estimator="mixed_ksg", episodes=_episodes(2000), n_null=2, n_boot=3)
    assert r.estimator == "mixed_ksg" and r.k == 3 and r.n_null == 2
    assert math.isclose(r.estimate, mixed_ksg_mutual_information(x, y, 3), rel_tol=1e-12)
    # on independent data with an atom in Y it is biased low (log for digamma, <= counts): its null is
    # negative, and the corrected estimate adds that back
    assert -0.6 < r.null_mean < -0.1 and r.corrected > r.estimate
    assert r.ci_low <= r.corrected <= r.ci_high and r.corrected < bits
    with pytest.raises(ValueError, match="'ash', 'ksg', 'mixed_ksg'"):
        mutual_information(x, y, estimator="gao")
