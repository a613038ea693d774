"""The claims' statistics (`analysis.experiments.inference`) on hand-made data, each answer computed by hand in
the comment beside it (t and normal quantiles from scipy.stats, quoted to 6 digits)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.experiments import inference

# t(0.95, 2) = 2.919986, t(0.975, 2) = 4.302653, t(0.975, 7) = 2.364624, t(0.975, 8) = 2.306004
T95_2, T975_2, T975_7, T975_8 = 2.919986, 4.302653, 2.364624, 2.306004


# ---- Holm ------------------------------------------------------------------------------------------------------

def test_holm_steps_down_and_keeps_the_adjusted_p_values_monotone():
    # p = (0.01, 0.04, 0.03, 0.005), m = 4. Sorted: 0.005 (4th), 0.01 (1st), 0.03 (3rd), 0.04 (2nd).
    # step 1: 4 x 0.005 = 0.02 < 0.05 reject; step 2: 3 x 0.01 = 0.03 < 0.05 reject;
    # step 3: 2 x 0.03 = 0.06 >= 0.05 stop; step 4: 1 x 0.04 = 0.04, but the running maximum keeps 0.06.
    # Adjusted, input order: 0.03, 0.06, 0.06, 0.02; rejected: 1st and 4th.
    result = inference.holm([0.01, 0.04, 0.03, 0.005], alpha=0.05)
    np.testing.assert_allclose(result.adjusted, [0.03, 0.06, 0.06, 0.02])
    assert result.reject.tolist() == [True, False, False, True]
    # Uncorrected, 0.04 and 0.03 would both pass 0.05: Holm is what stops them.
    # the case: both - angles on stay p = 0.027 among 4 comparisons with imu - angles tiny:
    # sorted 0.001, 0.027, ...: step 2 is 3 x 0.027 = 0.081 >= 0.05, not rejected.
    stay = inference.holm([0.001, 0.027, 0.4, 0.6])
    assert stay.reject.tolist() == [True, False, False, False]
    assert stay.adjusted[1] == pytest.approx(0.081)


def test_holm_caps_at_one_rejects_strictly_and_refuses_bad_p_values():
    # (0.5, 0.9): 2 x 0.5 = 1.0, then max(1.0, 0.9) = 1.0
    np.testing.assert_allclose(inference.holm([0.5, 0.9]).adjusted, [1.0, 1.0])
    # a single p-value exactly at alpha is not rejected (strict, as the verdict rule)
    assert not inference.holm([0.05]).reject[0]
    assert inference.holm([]).adjusted.shape == (0,)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        inference.holm([0.2, 1.5])


# ---- non-inferiority ---------------------------------------------------------------------------------------------

def test_noninferiority_decides_at_its_margin():
    # differences (-1, 0, 1): mean 0, sd 1, se 1 / sqrt(3) = 0.577350;
    # one-sided 95% lower bound = 0 - 2.919986 x 0.577350 = -1.685854.
    diffs = [-1.0, 0.0, 1.0]
    wide = inference.noninferiority(diffs, margin=1.7)  # -1.685854 > -1.7: non-inferior
    narrow = inference.noninferiority(diffs, margin=1.68)  # -1.685854 < -1.68: not shown
    assert wide.interval.low == pytest.approx(-T95_2 / math.sqrt(3), rel=1e-6)
    assert wide.reject and not narrow.reject
    # p = P(T_2 > (0 + margin) / se): just under 0.05 for 1.7, just over for 1.68
    assert wide.p < 0.05 < narrow.p
    # exactly at the margin the bound equals -margin and p = alpha: not shown (strict)
    at = inference.noninferiority(diffs, margin=T95_2 / math.sqrt(3))
    assert at.p == pytest.approx(0.05, abs=1e-6)
    margin = -inference.noninferiority(diffs, margin=0.0).interval.low  # the bound, computed by the module
    assert not inference.noninferiority(diffs, margin=margin).reject
    assert inference.noninferiority(diffs, margin=margin * (1 + 1e-9)).reject
    # None and NaN are left out, and a generator is read like a list
    assert inference.noninferiority((d for d in [-1.0, None, 0.0, float("nan"), 1.0]), margin=1.7).p == wide.p
    # the true mean at the margin itself (mean -margin): t = 0, p = 0.5
    assert inference.noninferiority([-3.0, -2.0, -1.0], margin=2.0).p == pytest.approx(0.5)
    with pytest.raises(ValueError, match=">= 0"):
        inference.noninferiority(diffs, margin=-1.0)


def test_noninferiority_of_a_ratio_is_the_test_of_its_contrast():
    # off = (9, 8, 10), on = (10, 10, 10), fraction 0.9: contrasts off - 0.9 on = (0, -1, 1): mean 0, so the
    # ratio 27 / 30 = 0.9 sits on the fraction and nothing is shown (p = 0.5).
    test, ratio = inference.noninferiority_ratio([9.0, 8.0, 10.0], [10.0, 10.0, 10.0], 0.9)
    assert ratio == pytest.approx(0.9)
    assert test.p == pytest.approx(0.5) and not test.reject
    # off = (9.5, 9.6, 9.7): contrasts (0.5, 0.6, 0.7), mean 0.6, sd 0.1, se 0.057735;
    # lower bound 0.6 - 2.919986 x 0.057735 = 0.431418 > 0: keeps at least 90%.
    test, ratio = inference.noninferiority_ratio([9.5, 9.6, 9.7], [10.0, 10.0, 10.0], 0.9)
    assert test.interval.low == pytest.approx(0.6 - T95_2 * 0.1 / math.sqrt(3), rel=1e-6)
    assert test.reject and ratio == pytest.approx(0.96)
    # Fieller's lower bound with on constant: (9.6 - 2.919986 x 0.1 / sqrt(3)) / 10 = (9.6 - 0.168585) / 10
    # = 0.943141 > 0.9, the same decision as the contrast's test
    assert inference.fieller_lower_bound([9.5, 9.6, 9.7], [10.0, 10.0, 10.0]) == pytest.approx(0.943141, abs=1e-6)
    # on = (9, 10, 11), off = 0.9 on + (0.2, 0.0, 0.4): the bound is above 0.9 exactly when the test rejects
    off, on = [8.3, 9.0, 10.3], [9.0, 10.0, 11.0]
    bound = inference.fieller_lower_bound(off, on)
    for fraction in (bound - 1e-6, bound + 1e-6):
        assert inference.noninferiority_ratio(off, on, fraction)[0].reject == (bound > fraction)
    # an on-level mean not shown positive: no bound
    assert inference.fieller_lower_bound([1.0, 2.0, 3.0], [-1.0, 0.5, 1.0]) is None
    # a collapsed policy (on-level margin -2, off-level -3) stays in: contrast -3 - 0.9 x -2 = -1.2
    test, _ = inference.noninferiority_ratio([9.5, 9.6, -3.0], [10.0, 10.0, -2.0], 0.9)
    assert test.interval.estimate == pytest.approx((0.5 + 0.6 - 1.2) / 3)


# ---- a count ----------------------------------------------------------------------------------------------------

def test_exact_and_wilson_intervals_of_a_count():
    # 8 of 8: the low end solves p^8 = 0.025, p = 0.025^(1/8) = exp(ln(0.025) / 8) = 0.630583; high 1.
    # 0 of 8: the mirror, high = 1 - 0.630583 = 0.369417.
    full, none = inference.clopper_pearson(8, 8), inference.clopper_pearson(0, 8)
    assert (full.low, full.high) == (pytest.approx(0.025 ** (1 / 8)), 1.0)
    assert (none.low, none.high) == (0.0, pytest.approx(1 - 0.025 ** (1 / 8)))
    # one-sided 95%, 8 of 8: 0.05^(1/8) = 0.687656
    assert inference.clopper_pearson(8, 8, sided="lower").low == pytest.approx(0.05 ** (1 / 8))
    # Wilson, 4 of 8, z = 1.959964 (z^2 = 3.841459): centre (0.5 + 3.841459 / 16) / (1 + 3.841459 / 8) = 0.5;
    # half-width 1.959964 / 1.480182 x sqrt(0.5 x 0.5 / 8 + 3.841459 / 256) = 1.324138 x 0.215071 = 0.284784
    w = inference.wilson(4, 8)
    assert (w.low, w.high) == (pytest.approx(0.5 - 0.284784, abs=2e-6), pytest.approx(0.5 + 0.284784, abs=2e-6))
    # the exact interval is the wider one
    cp = inference.clopper_pearson(4, 8)
    assert cp.low < w.low and cp.high > w.high
    with pytest.raises(ValueError, match="0 <= k <= n"):
        inference.clopper_pearson(9, 8)


def test_the_exact_test_of_a_count_and_its_power_line():
    # 7 of 8 against p0 = 0.5: P(X >= 7) = (8 + 1) / 256 = 0.035156 < 0.05: shown;
    # 6 of 8: P(X >= 6) = (28 + 8 + 1) / 256 = 0.144531: not.
    seven, six = inference.binomial_greater(7, 8, 0.5), inference.binomial_greater(6, 8, 0.5)
    assert seven.p == pytest.approx(9 / 256) and seven.reject
    assert six.p == pytest.approx(37 / 256) and not six.reject
    # 3 of 3 can never show p > 0.5 at 5%: P(X >= 3) = 1 / 8; no power line
    three = inference.binomial_greater(3, 3, 0.5)
    assert three.p == pytest.approx(0.125) and not three.reject and three.detectable is None
    # the power line at n = 8: the test needs 7 of 8; P(X >= 7 | p) = 8 p^7 (1 - p) + p^8 = 0.8 at p ~ 0.896
    p = inference.detectable_proportion(8, 0.5)
    assert 8 * p ** 7 * (1 - p) + p ** 8 == pytest.approx(0.8, abs=1e-9)
    assert 0.89 < p < 0.90 and seven.detectable == pytest.approx(p - 0.5)
    # the other side: 1 of 8 against 0.5: P(X <= 1) = 9 / 256 < 0.05: the proportion is below one half
    assert inference.binomial_less(1, 8, 0.5).reject


# ---- seeds as blocks ---------------------------------------------------------------------------------------------

# 3 seeds at levels 0, 4, 8, each seed offset by about 10 from the next (correlated cells):
CORRELATED = [[10.0, 11.0, 12.0], [20.0, 21.0, 21.0], [30.0, 31.0, 34.0]]


def test_a_seed_blocked_slope_differs_from_the_pooled_one_on_correlated_data():
    # per seed, 3 equally spaced levels: slope = (y8 - y0) / 8 = 0.25, 0.125, 0.5;
    # mean 0.291667, sd 0.190941, se 0.110240, half 4.302653 x 0.110240 = 0.474320: [-0.182656, 0.765990].
    blocked = inference.blocked_slope([0, 4, 8], CORRELATED)
    assert blocked.estimate == pytest.approx(0.291667, abs=1e-6)
    assert (blocked.low, blocked.high) == (pytest.approx(-0.182656, abs=1e-5), pytest.approx(0.765990, abs=1e-5))
    # pooled: Sxx = 3 x 32 = 96, Sxy = 8 + 4 + 16 = 28, slope 28 / 96 = 0.291667 (the same estimate);
    # Syy = 4664 - 190^2 / 9 = 652.888889, RSS = 652.888889 - 0.291667 x 28 = 644.722222,
    # se = sqrt(644.722222 / 7 / 96) = 0.979494, half 2.364624 x 0.979494 = 2.316136: [-2.024468, 2.607801]:
    # the seeds' offsets land in the residuals, and the interval is about 5 times wider.
    pooled = inference.pooled_slope([0, 4, 8], CORRELATED)
    assert pooled.estimate == pytest.approx(blocked.estimate)
    assert pooled.se == pytest.approx(0.979494, abs=1e-6) and pooled.dof == 7
    assert (pooled.low, pooled.high) == (pytest.approx(-2.024468, abs=1e-5), pytest.approx(2.607801, abs=1e-5))


def test_a_seed_blocked_mean_counts_seeds_not_cells():
    # per seed means 11, 20.666667, 31.666667: mean 21.111111, sd 10.340466, se 5.970090,
    # half 4.302653 x 5.970090 = 25.687224: [-4.576113, 46.798335] (n = 3, 2 degrees of freedom)
    blocked = inference.blocked_mean(CORRELATED)
    assert blocked.n == 3 and blocked.dof == 2
    assert (blocked.low, blocked.high) == (pytest.approx(-4.576113, abs=1e-5), pytest.approx(46.798335, abs=1e-5))
    # pooled over 9 cells: sd sqrt(652.888889 / 8) = 9.033898, se 3.011299, half 2.306004 x 3.011299 = 6.944060:
    # [14.167051, 28.055171]: excludes values the 3 seeds cannot rule out (an interval 3.7 times too narrow)
    pooled = inference.pooled_mean(CORRELATED)
    assert pooled.n == 9
    assert (pooled.low, pooled.high) == (pytest.approx(14.167051, abs=1e-5), pytest.approx(28.055171, abs=1e-5))
    # a seed without a level still counts once, by its own mean: (10 + 12) / 2 = 11 again
    holed = inference.blocked_mean([[10.0, None, 12.0], *CORRELATED[1:]])
    assert holed.estimate == pytest.approx(blocked.estimate)


# ---- a reference's own uncertainty -------------------------------------------------------------------------------

def test_the_references_uncertainty_widens_the_margin():
    # scores (1, 2, 3): mean 2, s^2 / n = 1 / 3; reference mean 0.5 of 4 episodes, se 1:
    # se^2 = 1 / 3 + 1 = 1.333333, se = 1.154701; dof = 1.333333^2 / ((1/3)^2 / 2 + 1 / 3) = 4.571429
    margin = inference.margin_with_reference([1.0, 2.0, 3.0], 0.5, 1.0, 4)
    assert margin.estimate == pytest.approx(1.5)
    assert margin.se == pytest.approx(math.sqrt(4 / 3)) and margin.dof == pytest.approx(4.571429, abs=1e-6)
    # a reference known exactly (se 0): the scores' own t interval, shifted: 2 - 0.5 +- 4.302653 / sqrt(3)
    exact = inference.margin_with_reference([1.0, 2.0, 3.0], 0.5, 0.0, 4)
    assert exact.dof == 2 and exact.high == pytest.approx(1.5 + T975_2 / math.sqrt(3), rel=1e-6)
    assert margin.high - margin.low > exact.high - exact.low


def test_a_margin_paired_on_the_same_episodes_cancels_their_common_difficulty():
    # two seeds on 3 episodes whose difficulty the reference shares (episode 2 is hard for all):
    scores, reference = [[10.0, 2.0, 6.0], [12.0, 3.0, 9.0]], [9.0, 1.0, 4.0]
    # d = [[1, 1, 2], [3, 2, 5]]: grand mean 14 / 6 = 2.333333; seed means 1.333333, 3.333333:
    # MS_seed = 3 x (1 + 1) / 1 = 6; episode means 2, 1.5, 3.5: MS_episode = 2 x 2.166667 / 2 = 2.166667;
    # residuals [[0, 0.5, -0.5], [0, -0.5, 0.5]]: MS_residual = 1 / 2 = 0.5;
    # Var = (6 + 2.166667 - 0.5) / 6 = 1.277778, se = 1.130388;
    # dof = 7.666667^2 / (6^2 / 1 + 2.166667^2 / 2 + 0.5^2 / 2) = 58.777778 / 38.472222 = 1.527798
    paired = inference.paired_margin(scores, reference)
    assert paired.estimate == pytest.approx(7 / 3)
    assert paired.se == pytest.approx(1.130388, abs=1e-6) and paired.dof == pytest.approx(1.527798, abs=1e-6)
    # the same numbers unpaired: seed means 6, 8 (s^2 / n = 2 / 2 = 1); reference mean 4.666667, sd 4.041452,
    # se^2 = 16.333333 / 3 = 5.444444: se = sqrt(6.444444) = 2.538591, more than twice the paired one
    unpaired = inference.margin_with_reference([6.0, 8.0], 14 / 3, math.sqrt(49 / 9), 3)
    assert unpaired.estimate == pytest.approx(paired.estimate)
    assert unpaired.se == pytest.approx(2.538591, abs=1e-6) and unpaired.se > 2 * paired.se
    # one seed: the paired t over episodes, d = (1, 1, 2): mean 4 / 3, se sqrt(1/3) / sqrt(3) = 0.333333
    single = inference.paired_margin(scores[:1], reference)
    assert single.se == pytest.approx(1 / 3) and single.dof == 2


# ---- the power line ----------------------------------------------------------------------------------------------

def test_the_detectable_shift_has_the_stated_power():
    # large n: the normal approximation (z(0.95) + z(0.8)) / sqrt(n) = (1.644854 + 0.841621) / 31.622777
    # = 0.078629 at n = 1000, sd 1
    assert inference.detectable_shift(1000, 1.0) == pytest.approx(0.078629, abs=2e-4)
    # n = 8, sd 2: the noncentral-t answer, close to the approximation (t(0.95, 7) + t(0.8, 7)) x 2 / sqrt(8)
    # = (1.894579 + 0.896030) x 0.707107 = 1.973227; simulated: the one-sided t test of 200,000 samples of 8
    # normal values with mean delta and sd 2 rejects about 80% of the time
    delta = inference.detectable_shift(8, 2.0)
    assert delta == pytest.approx(1.973227, rel=0.02)
    rng = np.random.default_rng(0)
    x = rng.normal(delta, 2.0, size=(200_000, 8))
    t = x.mean(axis=1) / (x.std(axis=1, ddof=1) / math.sqrt(8))
    assert np.mean(t > 1.894579) == pytest.approx(0.8, abs=0.005)
    # twice the sd, twice the shift; no power line without a spread or with one replicate
    assert inference.detectable_shift(8, 4.0) == pytest.approx(2 * delta)
    assert inference.detectable_shift(1, 1.0) is None and inference.detectable_shift(8, 0.0) is None
    # a two-sided test needs more: alpha / 2 in its tail
    assert inference.detectable_shift(8, 2.0, sided="two") > delta


def test_a_one_sided_test_of_a_mean_carries_a_common_reference_term():
    # values (1.2, 1.2, 1.6): mean 4 / 3, s^2 / n = 0.053333 / 3; a common reference term of se sqrt(0.05)
    # from 100 episodes: se = sqrt(0.017778 + 0.05) = 0.260342, Welch dof 25.06, t = 5.121475, p = 1.3514e-5
    decision = inference.mean_test_with_reference([1.2, 1.2, 1.6], 0.0, math.sqrt(0.05), 100)
    assert decision.interval.se == pytest.approx(0.260342, abs=1e-6) and decision.interval.dof == pytest.approx(
        25.0649, abs=1e-3)
    assert decision.p == pytest.approx(1.351438e-5, rel=1e-5) and decision.reject
    # no reference term: the plain one-sided t test (noninferiority at margin 0)
    plain = inference.noninferiority([1.2, 1.2, 1.6], 0.0)
    assert inference.mean_test_with_reference([1.2, 1.2, 1.6], 0.0, 0.0, 100).p == pytest.approx(plain.p)
    # a threshold the mean does not clear, with the term: p above one half
    assert inference.mean_test_with_reference([1.2, 1.2, 1.6], 2.0, 0.1, 100).p > 0.5
