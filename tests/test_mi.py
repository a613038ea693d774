"""analysis.mi and analysis.mi.ksg against known truth, on bad input, and the resampling helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis import mi
from analysis.mi import (
    SparseCellsWarning,
    ash_counts,
    ash_entropy,
    ash_grids,
    ash_mutual_information,
    bin_indices,
    equal_interval_boundaries,
    mutual_information,
)
from analysis.mi.ksg import ksg_mutual_information


def gaussian_mi_bits(cov: np.ndarray, dx: int) -> float:
    """0.5 log2(det Sx det Sy / det S) for a jointly Gaussian (X, Y) with X the first dx coordinates."""
    cov = np.asarray(cov)
    return 0.5 * math.log2(np.linalg.det(cov[:dx, :dx]) * np.linalg.det(cov[dx:, dx:]) / np.linalg.det(cov))


def correlated_gaussian(n: int, rho: float = 0.6, dx: int = 4, dy: int = 2, seed: int = 0):
    """X (n, dx) standard normal; Y_j = rho X_j + sqrt(1 - rho^2) noise for j < dy; and the true MI."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, dx))
    y = rho * x[:, :dy] + math.sqrt(1 - rho**2) * rng.standard_normal((n, dy))
    cov = np.eye(dx + dy)
    for j in range(dy):
        cov[j, dx + j] = cov[dx + j, j] = rho
    return x, y, gaussian_mi_bits(cov, dx)


# ------------------------------------------------------------------------------------------------ binning


def test_boundaries_follow_infotheory_formula():
    np.testing.assert_array_equal(equal_interval_boundaries(0.0, 4.0, 4), [1.0, 2.0, 3.0])
    b = equal_interval_boundaries(-1.3, 2.9, 50)
    assert b.size == 49 and np.all(np.diff(b) > 0)


def test_ash_grids_are_infotheory_shifts():
    grids = ash_grids(np.array([1.0, 2.0, 3.0]), nreps=1)
    # unit = half width / (nreps + 1) = 0.25; left by 1 unit, right by nreps + 1 = 2 units (not symmetric)
    np.testing.assert_allclose(grids, [[1, 2, 3], [0.75, 1.75, 2.75], [1.5, 2.5, 3.5]])
    g3 = ash_grids(np.array([1.0, 2.0, 3.0]), nreps=3)
    assert g3.shape == (7, 3)
    np.testing.assert_allclose(g3[:, 0], [1, 1 - 0.125, 1 - 0.25, 1 - 0.375, 1.5, 1.625, 1.75])
    assert ash_grids(np.array([1.0, 2.0]), nreps=0).shape == (1, 2)


def test_outer_bins_open_and_boundary_values_go_up():
    grids = ash_grids(equal_interval_boundaries(0.0, 4.0, 4), nreps=0)
    idx = bin_indices(np.array([-100.0, 0.0, 0.999, 1.0, 2.5, 3.0, 4.0, 100.0]), grids)[0]
    np.testing.assert_array_equal(idx, [0, 0, 0, 1, 2, 3, 3, 3])


@pytest.mark.parametrize("nreps", [0, 1, 3, 5])
def test_shifts_never_change_the_number_of_samples(nreps):
    x = np.random.default_rng(nreps).normal(size=(997, 3))
    counts = ash_counts(x, bins=11, nreps=nreps)
    assert counts.sum() == pytest.approx(997, abs=1e-9)
    scaled = counts * (2 * nreps + 1)
    np.testing.assert_allclose(scaled, np.round(scaled), atol=1e-9)


def test_integer_entropy_grows_with_shifts_as_design_md_says():
    z = np.arange(11.0)
    got = [ash_entropy(z, bins=50, nreps=r) for r in (0, 1, 3)]
    np.testing.assert_allclose(got, [3.459, 4.211, 4.266], atol=1e-3)


def test_sparse_keys_handle_many_dimensions():
    # 20 dimensions of 50 bins: 50^20 cells would overflow int64 and any dense array; keys re-rank instead.
    rng = np.random.default_rng(0)
    x = rng.normal(size=(3000, 12))
    y = rng.normal(size=(3000, 8))
    with pytest.warns(SparseCellsWarning):
        plain = mutual_information(x, y, bins=50, nreps=0, n_null=0, n_boot=0)
    # every sample is alone in its cell of X, of Y and of (X, Y): the plain histogram's MI is exactly
    # log2(N) whatever the data, and ASH's is bounded by log2(grids * N)
    assert plain.estimate == pytest.approx(math.log2(3000), abs=1e-9)
    ash = mutual_information(x, y, bins=50, nreps=1, n_null=0, n_boot=0, warn=False)
    assert math.log2(3000) < ash.estimate <= math.log2(3 * 3000) + 1e-9


# ------------------------------------------------------------------------------------------------ truth


def test_bivariate_gaussian_binned_close_to_truth():
    x, y, true = correlated_gaussian(40_000, rho=0.8, dx=1, dy=1, seed=1)
    assert true == pytest.approx(-0.5 * math.log2(1 - 0.64))
    r = mutual_information(x, y, bins=25, nreps=1, n_null=3, n_boot=3, seed=0)
    assert abs(r.estimate - true) < 0.05
    assert abs(r.corrected - true) < 0.05
    assert r.warnings == ()


def test_deterministic_relation_binned_mi_is_the_entropy():
    x = np.random.default_rng(2).uniform(size=5000)
    for nreps in (0, 3):
        assert ash_mutual_information(x, x, bins=20, nreps=nreps) == pytest.approx(
            ash_entropy(x, bins=20, nreps=nreps), abs=1e-12)
    assert ash_mutual_information(x, x, bins=20, nreps=0) == pytest.approx(math.log2(20), abs=0.01)


def test_deterministic_relation_ksg_is_large():
    x = np.random.default_rng(3).normal(size=(4000, 1))
    assert ksg_mutual_information(x, np.sinh(x)) > math.log2(4000 / 3) - 1.5


def test_ksg_multivariate_gaussian_within_tolerance_at_1e4():
    x, y, true = correlated_gaussian(10_000, rho=0.6, seed=4)
    assert abs(ksg_mutual_information(x, y) - true) < 0.05


@pytest.mark.slow
def test_ksg_multivariate_gaussian_within_tolerance_at_1e5():
    x, y, true = correlated_gaussian(100_000, rho=0.6, seed=5)
    assert abs(ksg_mutual_information(x, y) - true) < 0.02


def test_independent_ash_corrected_within_ci_of_zero_but_raw_is_bias():
    rng = np.random.default_rng(6)
    x, y = rng.normal(size=(10_000, 4)), rng.normal(size=(10_000, 2))
    episodes = np.repeat(np.arange(100), 100)
    with pytest.warns(SparseCellsWarning):
        r = mutual_information(x, y, bins=50, nreps=1, episodes=episodes, n_null=10, n_boot=20, seed=1)
    assert r.estimate > 5  # several bits of pure bias: why the raw number must not be quoted
    assert r.ci_low <= 0 <= r.ci_high
    assert abs(r.corrected) < 4 * r.null_std + 1e-3
    assert r.occupied_cells * mi.SPARSE_RATIO >= r.n and r.warnings


def test_independent_ksg_near_zero_and_within_ci():
    rng = np.random.default_rng(7)
    x, y = rng.normal(size=(2000, 4)), rng.normal(size=(2000, 2))
    r = mutual_information(x, y, estimator="ksg", episodes=np.repeat(np.arange(20), 100), n_null=2, n_boot=4)
    assert abs(r.estimate) < 0.05
    assert r.ci_low <= 0 <= r.ci_high
    assert r.ci_method == "halfsample" and math.isnan(r.miller_madow)


def test_dependent_gaussian_record_fields():
    x, y, true = correlated_gaussian(4000, rho=0.7, dx=2, dy=1, seed=8)
    episodes = np.repeat(np.arange(40), 100)
    r = mutual_information(x, y, bins=10, nreps=3, episodes=episodes, n_null=8, n_boot=10)
    assert (r.estimator, r.bins, r.nreps, r.grids, r.n, r.n_episodes, r.x_dims, r.y_dims) == (
        "ash", 10, 3, 7, 4000, 40, 2, 1)
    assert r.null_mean < 0.1 < true - 0.2 < r.corrected
    assert r.ci_low < r.corrected < r.ci_high
    assert r.miller_madow < r.estimate
    d = r.as_dict()
    assert {"estimate", "null_mean", "null_std", "corrected", "ci_low", "ci_high", "n", "bins",
            "estimator"} <= set(d)
    k = mutual_information(x, y, estimator="ksg", episodes=episodes, n_null=2, n_boot=4)
    assert abs(k.estimate - true) < 0.06 and k.k == 3 and k.bins is None


def test_miller_madow_matches_its_formula_for_the_plain_histogram():
    rng = np.random.default_rng(9)
    x, y = rng.integers(0, 4, 500).astype(float), rng.integers(0, 3, 500).astype(float)
    r = mutual_information(x, y, bins=4, nreps=0, n_null=0, n_boot=0)
    mx, my = len(np.unique(x)), len(np.unique(y))
    mxy = len(np.unique(x * 10 + y))
    assert r.miller_madow == pytest.approx(r.estimate + (mx + my - mxy - 1) / (2 * 500 * math.log(2)))


# ------------------------------------------------------------------------------------------------ bad input


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_and_inf_are_rejected(bad):
    x = np.random.default_rng(0).normal(size=(100, 2))
    x[17, 1] = bad
    with pytest.raises(ValueError, match=r"NaN/inf.*row 17, column 1"):
        ash_mutual_information(x, np.arange(100.0))
    with pytest.raises(ValueError, match="NaN/inf"):
        ksg_mutual_information(np.arange(100.0), x)


def test_bad_shapes_lengths_and_constant_columns():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="same number of samples"):
        ash_mutual_information(rng.normal(size=100), rng.normal(size=99))
    with pytest.raises(ValueError, match="same number of samples"):
        ksg_mutual_information(rng.normal(size=100), rng.normal(size=99), transform="none", jitter=0.0)
    with pytest.raises(ValueError, match=r"column\(s\) \[1\] have zero variance"):
        ash_mutual_information(np.c_[rng.normal(size=100), np.ones(100)], rng.normal(size=100))
    with pytest.raises(ValueError, match="zero variance"):
        mutual_information(rng.normal(size=100), np.zeros(100), estimator="ksg")
    with pytest.raises(ValueError, match="1-D"):
        ash_mutual_information(np.zeros((4, 2, 2)), np.zeros(4))
    with pytest.raises(ValueError, match="no columns"):
        ash_mutual_information(np.zeros((4, 0)), np.zeros(4))


@pytest.mark.parametrize("bins", [1, 0, -3, 2.5, True, "50"])
def test_bins_must_be_an_integer_of_at_least_two(bins):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="bins must be an integer >= 2"):
        ash_mutual_information(rng.normal(size=100), rng.normal(size=100), bins=bins)


def test_too_few_samples_and_bad_options():
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=30), rng.normal(size=30)
    with pytest.raises(ValueError, match="too few samples for 50 bins"):
        mutual_information(x, y, bins=50)
    with pytest.raises(ValueError, match="too few samples"):
        ash_mutual_information(x[:1], y[:1])
    with pytest.raises(ValueError, match="too few samples for KSG"):
        ksg_mutual_information(x[:4], y[:4], k=3)
    with pytest.raises(ValueError, match="nreps"):
        ash_mutual_information(x, y, bins=5, nreps=-1)
    with pytest.raises(ValueError, match="at least 2 episodes"):
        mutual_information(x, y, bins=5, episodes=np.zeros(30, dtype=int))
    with pytest.raises(ValueError, match="episodes must have shape"):
        mutual_information(x, y, bins=5, episodes=np.zeros(29, dtype=int))
    with pytest.raises(ValueError, match="estimator"):
        mutual_information(x, y, estimator="kde")
    with pytest.raises(ValueError, match="ranges"):
        ash_mutual_information(x, y, bins=5, ranges=([0, 0], [1, -1]))
    with pytest.raises(ValueError, match="k must be"):
        ksg_mutual_information(x, y, k=0)


# ------------------------------------------------------------------------------------------------ resampling


def test_episode_permutation_moves_whole_episodes_of_equal_length_and_none_stays():
    episodes = np.r_[np.repeat([5, 3, 9, 1], 4), np.repeat([7], 3)]
    blocks = mi.episode_blocks(episodes)
    assert [len(b) for b in blocks] == [4, 4, 4, 4, 3]
    rng = np.random.default_rng(0)
    for _ in range(20):
        perm = mi.episode_permutation(blocks, rng)
        for b in blocks[:4]:
            src = perm[b]
            assert np.all(np.diff(src) == 1)  # kept whole and in order
            assert episodes[src[0]] in {5, 3, 9, 1} - {episodes[b[0]]}
        # the only 3-step episode takes another episode's first 3 steps
        src = perm[blocks[4]]
        assert np.all(np.diff(src) == 1) and episodes[src[0]] != 7
    equal = mi.episode_blocks(np.repeat(np.arange(6), 5))
    assert mi.is_permutation(mi.episode_permutation(equal, rng))


def test_unique_length_episodes_are_shuffled_with_wrap_around():
    episodes = np.repeat(np.arange(4), [3, 5, 6, 2])
    blocks = mi.episode_blocks(episodes)
    perm = mi.episode_permutation(blocks, np.random.default_rng(1))
    assert not mi.is_permutation(perm)
    for b in blocks:
        src_episodes = set(episodes[perm[b]])
        assert len(src_episodes) == 1 and src_episodes != {episodes[b[0]]}
    rng = np.random.default_rng(2)
    x = rng.normal(size=16)
    r = mutual_information(x, x + rng.normal(size=16), bins=3, nreps=1, episodes=episodes, n_null=5, n_boot=0,
                           warn=False)
    assert np.isfinite(r.null_mean) and any("unique length" in w for w in r.warnings)


def test_block_resamples_draw_whole_episodes():
    episodes = np.repeat(np.arange(10), 7)
    blocks = mi.episode_blocks(episodes)
    rng = np.random.default_rng(1)
    idx = mi.block_bootstrap(blocks, rng)
    assert len(idx) == 70 and np.all(np.bincount(episodes[idx], minlength=10) % 7 == 0)
    half = mi.block_halfsample(blocks, rng)
    assert len(half) == 35 and len(np.unique(half)) == 35


def test_episode_shuffle_null_sees_shared_slow_structure_that_a_sample_shuffle_misses():
    # X and Y both drift slowly within each episode but are independent across episodes: a sample-level
    # shuffle would call the drift "information"; whole-episode shuffles do not.
    rng = np.random.default_rng(11)
    n_ep, t = 60, 50
    x = np.cumsum(rng.normal(size=(n_ep, t)), axis=1).ravel()
    y = np.cumsum(rng.normal(size=(n_ep, t)), axis=1).ravel()
    episodes = np.repeat(np.arange(n_ep), t)
    r = mutual_information(x, y, bins=10, nreps=1, episodes=episodes, n_null=20, n_boot=20, seed=2)
    assert r.ci_low <= 0 <= r.ci_high
