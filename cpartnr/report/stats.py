"""The statistics of the report: bootstrap intervals and paired tests, numpy only.

Every function takes its seed explicitly, so a report is the same every time it is built.

- :func:`bootstrap_mean_ci`: the percentile bootstrap interval of a mean. Resampling n
  values with replacement and taking the mean only depends on how often each distinct value
  is drawn, so when the data have few distinct values (rates, paired differences of 0/1
  outcomes) the counts are drawn from one multinomial: the same distribution as index
  resampling, at a cost that does not grow with n.
- :func:`mcnemar_exact`: the exact McNemar test of paired 0/1 outcomes (a two-sided binomial
  test on the discordant pairs), computed with integers.
- :func:`paired_permutation_test`: the sign-flip test of paired differences, exact over all
  sign patterns when few differences are non-zero, Monte Carlo otherwise (drawing, for
  repeated values, how many of each get a plus sign from one binomial).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

N_RESAMPLES = 10_000
CONFIDENCE = 0.95
EXACT_MAX_NONZERO = 16
"""Up to this many non-zero differences the permutation test enumerates all 2**m signs."""
_CHUNK_CELLS = 2_000_000
"""Resampling works in blocks of at most this many cells, to bound memory."""


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval (NaN when there are no values)."""

    estimate: float
    low: float
    high: float

    @property
    def is_empty(self) -> bool:
        """Whether there were no values to estimate from."""
        return math.isnan(self.estimate)


@dataclass(frozen=True)
class McNemar:
    """The exact McNemar test of paired successes.

    Attributes:
        only_a: pairs where only the first member succeeded.
        only_b: pairs where only the second member succeeded.
        p_value: two-sided p-value (1.0 without discordant pairs).
    """

    only_a: int
    only_b: int
    p_value: float


def derive_seed(seed: int, *parts: str) -> int:
    """A seed for one named computation, independent of the order computations run in."""
    key = "\x1f".join((str(seed), *parts)).encode("utf-8")
    return zlib.crc32(key)


def _as_float_array(values: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=np.float64).ravel()
    return arr[~np.isnan(arr)]


def _resampled_means(
    arr: NDArray[np.float64], n_resamples: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    n = arr.size
    uniques, counts = np.unique(arr, return_counts=True)
    if uniques.size * 4 <= n:
        draws = rng.multinomial(n, counts / n, size=n_resamples)
        means: NDArray[np.float64] = draws @ uniques / n
        return means
    out = np.empty(n_resamples, dtype=np.float64)
    rows = max(1, _CHUNK_CELLS // n)
    for start in range(0, n_resamples, rows):
        stop = min(n_resamples, start + rows)
        idx = rng.integers(0, n, size=(stop - start, n))
        out[start:stop] = arr[idx].mean(axis=1)
    return out


def bootstrap_mean_ci(
    values: ArrayLike,
    *,
    seed: int,
    n_resamples: int = N_RESAMPLES,
    confidence: float = CONFIDENCE,
) -> Interval:
    """The mean of ``values`` with its percentile bootstrap interval.

    NaN values are dropped. A constant sample gives a point (low == high == estimate);
    an empty one gives NaN everywhere.

    Args:
        values: the sample (booleans count as 0/1).
        seed: seed of the resampling.
        n_resamples: number of bootstrap resamples.
        confidence: the interval's coverage, e.g. 0.95.
    """
    arr = _as_float_array(values)
    if arr.size == 0:
        return Interval(math.nan, math.nan, math.nan)
    if np.all(arr == arr[0]):
        point = float(arr[0])
        return Interval(point, point, point)
    estimate = float(arr.mean())
    means = _resampled_means(arr, n_resamples, np.random.default_rng(seed))
    tail = (1.0 - confidence) / 2.0 * 100.0
    low, high = np.percentile(means, [tail, 100.0 - tail])
    # The percentile of a sorted float array can sit a rounding error outside the mean.
    return Interval(estimate, min(float(low), estimate), max(float(high), estimate))


def binomial_two_sided_half(k: int, n: int) -> float:
    """Two-sided p-value of k successes in n fair coin flips (doubling the smaller tail)."""
    if n == 0:
        return 1.0
    small = min(k, n - k)
    tail = sum(math.comb(n, i) for i in range(small + 1))
    # Integers throughout: exact for any n, one rounding in the final division.
    return min(1.0, float(2 * tail / 2**n))


def mcnemar_exact(a: ArrayLike, b: ArrayLike) -> McNemar:
    """Exact McNemar test of paired 0/1 outcomes ``a`` and ``b`` (same length, same order).

    Raises:
        ValueError: if the two samples differ in length.
    """
    xa = np.asarray(a, dtype=bool).ravel()
    xb = np.asarray(b, dtype=bool).ravel()
    if xa.shape != xb.shape:
        raise ValueError(f"paired samples differ in length: {xa.size} and {xb.size}")
    only_a = int(np.count_nonzero(xa & ~xb))
    only_b = int(np.count_nonzero(~xa & xb))
    return McNemar(only_a, only_b, binomial_two_sided_half(only_a, only_a + only_b))


def _exact_sign_flip(d: NDArray[np.float64], observed: float, tol: float) -> float:
    m = d.size
    hits = 0
    rows = max(1, _CHUNK_CELLS // m)
    bits = np.arange(m, dtype=np.int64)
    for start in range(0, 2**m, rows):
        # Row k of the block is the sign pattern whose bits are the binary digits of k.
        codes = np.arange(start, min(2**m, start + rows), dtype=np.int64)
        signs = ((codes[:, None] >> bits) & 1) * 2 - 1
        hits += int(np.count_nonzero(np.abs(signs @ d) >= observed - tol))
    return float(hits / 2**m)


def _random_sign_sums(
    d: NDArray[np.float64], n: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    uniques, counts = np.unique(d, return_counts=True)
    if uniques.size * 4 <= d.size:
        # c equal differences with random signs sum to v * (2 * Binomial(c, 1/2) - c):
        # the same distribution as flipping each one, at a cost independent of c.
        heads = rng.binomial(counts, 0.5, size=(n, uniques.size))
        sums: NDArray[np.float64] = (2 * heads - counts) @ uniques
        return sums
    signs = rng.integers(0, 2, size=(n, d.size), dtype=np.int8) * 2 - 1
    flipped: NDArray[np.float64] = signs @ d
    return flipped


def _monte_carlo_sign_flip(
    d: NDArray[np.float64], observed: float, tol: float, n_resamples: int, seed: int
) -> float:
    rng = np.random.default_rng(seed)
    hits = 0
    rows = max(1, _CHUNK_CELLS // d.size)
    for start in range(0, n_resamples, rows):
        sums = _random_sign_sums(d, min(rows, n_resamples - start), rng)
        hits += int(np.count_nonzero(np.abs(sums) >= observed - tol))
    # The observed labelling counts as one of the resamples, so p is never 0.
    return (hits + 1) / (n_resamples + 1)


def paired_permutation_test(
    x: ArrayLike,
    y: ArrayLike,
    *,
    seed: int,
    n_resamples: int = N_RESAMPLES,
    exact_max_nonzero: int = EXACT_MAX_NONZERO,
) -> float:
    """Two-sided paired permutation (sign-flip) test of ``mean(x - y) == 0``.

    Under the null hypothesis each pair's difference is as likely positive as negative.
    Pairs with no difference do not change the statistic and are left out. With at most
    ``exact_max_nonzero`` non-zero differences every sign pattern is enumerated; beyond
    that ``n_resamples`` random patterns are drawn.

    Raises:
        ValueError: if the two samples differ in length.
    """
    ax = np.asarray(x, dtype=np.float64).ravel()
    ay = np.asarray(y, dtype=np.float64).ravel()
    if ax.shape != ay.shape:
        raise ValueError(f"paired samples differ in length: {ax.size} and {ay.size}")
    d = ax - ay
    d = d[d != 0]
    if d.size == 0:
        return 1.0
    observed = abs(float(d.sum()))
    tol = 1e-9 * float(np.abs(d).sum())
    if d.size <= exact_max_nonzero:
        return _exact_sign_flip(d, observed, tol)
    return _monte_carlo_sign_flip(d, observed, tol, n_resamples, seed)
