"""The report's statistics on small samples with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

from cpartnr.report.stats import (
    binomial_two_sided_half,
    bootstrap_mean_ci,
    derive_seed,
    mcnemar_exact,
    paired_permutation_test,
)


def test_interval_of_a_constant_is_a_point() -> None:
    iv = bootstrap_mean_ci([0.7] * 25, seed=1)
    assert (iv.estimate, iv.low, iv.high) == (0.7, 0.7, 0.7)


def test_interval_of_all_successes_is_the_point_one() -> None:
    iv = bootstrap_mean_ci(np.ones(40, dtype=bool), seed=3)
    assert (iv.low, iv.high) == (1.0, 1.0)


def test_empty_sample_gives_nan_and_nans_are_dropped() -> None:
    assert bootstrap_mean_ci([], seed=0).is_empty
    assert bootstrap_mean_ci([math.nan, math.nan], seed=0).is_empty
    assert bootstrap_mean_ci([1.0, math.nan, 1.0], seed=0).estimate == 1.0


def test_bootstrap_is_seeded() -> None:
    data = np.random.default_rng(1).normal(size=50)
    assert bootstrap_mean_ci(data, seed=5) == bootstrap_mean_ci(data, seed=5)
    assert bootstrap_mean_ci(data, seed=5) != bootstrap_mean_ci(data, seed=6)


def test_rate_interval_matches_the_normal_approximation() -> None:
    # 400 coin flips with 200 heads: the 95% interval is 0.5 +- 1.96 * 0.025.
    data = np.array([1] * 200 + [0] * 200)
    iv = bootstrap_mean_ci(data, seed=0)
    assert iv.estimate == 0.5
    assert iv.low == pytest.approx(0.451, abs=0.006)
    assert iv.high == pytest.approx(0.549, abs=0.006)


def test_continuous_sample_uses_index_resampling_with_the_same_coverage() -> None:
    rng = np.random.default_rng(0)
    data = rng.normal(10.0, 2.0, size=400)
    iv = bootstrap_mean_ci(data, seed=0, n_resamples=4000)
    se = data.std(ddof=1) / math.sqrt(data.size)
    assert iv.low == pytest.approx(data.mean() - 1.96 * se, abs=0.05)
    assert iv.high == pytest.approx(data.mean() + 1.96 * se, abs=0.05)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(min_value=0, max_value=5), min_size=1, max_size=60), st.integers(0, 99))
def test_interval_brackets_the_mean_inside_the_sample_range(values: list[int], seed: int) -> None:
    iv = bootstrap_mean_ci(values, seed=seed, n_resamples=500)
    assert min(values) <= iv.low <= iv.estimate <= iv.high <= max(values)


def test_mcnemar_on_a_known_table() -> None:
    # 1 pair only a succeeded, 9 only b: two-sided binomial p = 2 * (1 + 10) / 2**10.
    a = [True] * 1 + [False] * 9 + [True] * 20 + [False] * 5
    b = [False] * 1 + [True] * 9 + [True] * 20 + [False] * 5
    result = mcnemar_exact(a, b)
    assert (result.only_a, result.only_b) == (1, 9)
    assert result.p_value == 22 / 1024


def test_mcnemar_without_discordant_pairs_is_one() -> None:
    assert mcnemar_exact([True, False], [True, False]).p_value == 1.0
    assert mcnemar_exact([True, False, True, False], [False, True, False, True]).p_value == 1.0


def test_mcnemar_rejects_unpaired_samples() -> None:
    with pytest.raises(ValueError, match="differ in length"):
        mcnemar_exact([True], [True, False])


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 60), st.integers(0, 60))
def test_exact_binomial_agrees_with_scipy(k: int, extra: int) -> None:
    n = k + extra
    if n == 0:
        assert binomial_two_sided_half(0, 0) == 1.0
        return
    expected = sps.binomtest(k, n, 0.5).pvalue
    assert binomial_two_sided_half(k, n) == pytest.approx(expected, rel=1e-9)


def test_permutation_exact_all_positive() -> None:
    # 5 positive differences: only all-plus and all-minus are as extreme: 2 / 32.
    x, y = [3.0, 4.0, 5.0, 6.0, 7.0], [1.0, 1.0, 1.0, 1.0, 1.0]
    assert paired_permutation_test(x, y, seed=0) == 2 / 32


def test_permutation_exact_symmetric_differences_is_one() -> None:
    assert paired_permutation_test([1.0, 0.0], [0.0, 1.0], seed=0) == 1.0
    assert paired_permutation_test([2.0, 2.0], [2.0, 2.0], seed=0) == 1.0


def test_permutation_exact_known_small_case() -> None:
    # d = (1, 2, 3): |sum| over the 8 sign patterns: 6,0,2,4,4,2,0,6 -> 2 of 8 reach 6.
    assert paired_permutation_test([1.0, 2.0, 3.0], [0.0, 0.0, 0.0], seed=0) == 0.25
    # Zero differences are left out and do not change the answer.
    assert paired_permutation_test([1.0, 2.0, 3.0, 5.0], [0.0, 0.0, 0.0, 5.0], seed=0) == 0.25


def test_permutation_monte_carlo_strong_effect_hits_its_floor() -> None:
    x = np.arange(100, dtype=float) + 10.0
    y = np.zeros(100)
    assert paired_permutation_test(x, y, seed=0) == 1 / 10_001


def test_permutation_monte_carlo_is_seeded_and_near_the_exact_answer() -> None:
    rng = np.random.default_rng(4)
    x = rng.normal(0.1, 1.0, size=18)
    y = np.zeros(18)
    exact = paired_permutation_test(x, y, seed=0, exact_max_nonzero=18)
    mc = paired_permutation_test(x, y, seed=7, exact_max_nonzero=10)
    assert mc == paired_permutation_test(x, y, seed=7, exact_max_nonzero=10)
    assert mc == pytest.approx(exact, abs=0.015)


def test_derive_seed_depends_on_the_key_only() -> None:
    assert derive_seed(0, "a", "b") == derive_seed(0, "a", "b")
    assert derive_seed(0, "a", "b") != derive_seed(0, "ab")
    assert derive_seed(0, "a") != derive_seed(1, "a")


def test_permutation_monte_carlo_of_repeated_values_matches_the_sign_test() -> None:
    # 30 differences of +1 and 20 of -1: the sign-flip test is then the exact sign test.
    x = np.array([1.0] * 30 + [0.0] * 20 + [0.5] * 10)
    y = np.array([0.0] * 30 + [1.0] * 20 + [0.5] * 10)
    mc = paired_permutation_test(x, y, seed=0)
    assert mc == pytest.approx(binomial_two_sided_half(20, 50), abs=0.012)
