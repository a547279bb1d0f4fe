"""Uncertainty of episode means and paired comparisons of two variants on the same episodes.

- :func:`bootstrap_ci`: percentile bootstrap interval of a mean, resampling episodes.
- :func:`bootstrap_ratio_ci`: the same for a ratio of sums over episodes (e.g. imagined regions judged right over
  those judged): episodes are resampled whole, so that the many rounds of one episode count as the one
  correlated draw they are.
- :func:`mcnemar_exact`: exact McNemar test of two success rates on shared episodes (a two-sided binomial
  test of the discordant pairs, as ``scipy.stats.binomtest(b, b + c, 0.5)``).
- :func:`paired_bootstrap`: the mean paired difference (e.g. of SPL), its percentile interval, and a two-sided
  p-value from the bootstrap distribution of the differences centred on zero (the null of no difference).

Every resampling draws from ``numpy.random.default_rng(seed)``: the same inputs and seed give the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

RESAMPLES = 10_000
CONFIDENCE = 0.95


def resampled_means(values: NDArray[np.float64], resamples: int, seed: int) -> NDArray[np.float64]:
    """Means of ``resamples`` samples of ``len(values)`` episodes drawn with replacement."""
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(values), size=(resamples, len(values)))
    return values[picks].mean(axis=1)


def percentile_interval(samples: NDArray[np.float64], confidence: float) -> tuple[float, float]:
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(samples, [tail, 1.0 - tail])
    return float(low), float(high)


def bootstrap_ci(
    values: ArrayLike, confidence: float = CONFIDENCE, resamples: int = RESAMPLES, seed: int = 0
) -> tuple[float, float]:
    """The ``confidence`` percentile bootstrap interval of the mean of ``values`` (NaN, NaN when empty)."""
    data = np.asarray(values, dtype=np.float64)
    if data.size == 0:
        return float("nan"), float("nan")
    return percentile_interval(resampled_means(data, resamples, seed), confidence)


def ratio_of_sums(numerators: NDArray[np.float64], denominators: NDArray[np.float64]) -> float:
    """``sum(numerators) / sum(denominators)``; NaN when the denominators sum to 0."""
    total = float(denominators.sum())
    return float(numerators.sum()) / total if total > 0 else float("nan")


def bootstrap_ratio_ci(
    numerators: ArrayLike, denominators: ArrayLike, confidence: float = CONFIDENCE, resamples: int = RESAMPLES,
    seed: int = 0,
) -> tuple[float, float]:
    """The ``confidence`` percentile bootstrap interval of ``sum(numerators) / sum(denominators)``, resampling
    episodes (the i-th numerator and denominator together); resamples whose denominators sum to 0 are left out
    (NaN, NaN when there are no episodes or every denominator is 0)."""
    num = np.asarray(numerators, dtype=np.float64)
    den = np.asarray(denominators, dtype=np.float64)
    if num.size == 0 or not den.sum() > 0:
        return float("nan"), float("nan")
    picks = np.random.default_rng(seed).integers(0, len(num), size=(resamples, len(num)))
    totals = den[picks].sum(axis=1)
    kept = totals > 0
    return percentile_interval(num[picks].sum(axis=1)[kept] / totals[kept], confidence)


@dataclass(frozen=True)
class McNemar:
    """Discordant pairs on shared episodes: ``b`` = only the baseline succeeded, ``c`` = only the variant."""

    b: int
    c: int
    p_value: float


def mcnemar_exact(b: int, c: int) -> McNemar:
    """Exact two-sided McNemar test: under the null each discordant pair favours either side with chance 1/2,
    so ``p = min(1, 2 * P[X <= min(b, c)])`` with ``X ~ Binomial(b + c, 1/2)`` (1 when there is no discordant
    pair)."""
    if b < 0 or c < 0:
        raise ValueError(f"discordant counts b={b}, c={c} must be >= 0")
    n = b + c
    if n == 0:
        return McNemar(b, c, 1.0)
    tail = sum(comb(n, k) for k in range(min(b, c) + 1)) / 2**n
    return McNemar(b, c, min(1.0, 2.0 * tail))


def discordant_pairs(baseline: ArrayLike, variant: ArrayLike) -> tuple[int, int]:
    """``(b, c)`` of two success vectors over the same episodes (0/1 each)."""
    base = np.asarray(baseline, dtype=bool)
    other = np.asarray(variant, dtype=bool)
    return int(np.sum(base & ~other)), int(np.sum(~base & other))


@dataclass(frozen=True)
class PairedDifference:
    """``mean(variant - baseline)`` over shared episodes with its interval and two-sided p-value."""

    difference: float
    low: float
    high: float
    p_value: float


def paired_bootstrap(
    baseline: ArrayLike,
    variant: ArrayLike,
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
    seed: int = 0,
) -> PairedDifference:
    """Resample episodes (pairs kept together): the interval of the mean difference is the percentile interval
    of the resampled means; the p-value is the share of resampled means of the zero-centred differences at
    least as far from zero as the observed mean, ``(1 + hits) / (1 + resamples)`` so that it is never 0."""
    base = np.asarray(baseline, dtype=np.float64)
    other = np.asarray(variant, dtype=np.float64)
    if base.shape != other.shape:
        raise ValueError(f"paired samples differ in length: {base.shape} vs {other.shape}")
    if base.size == 0:
        nan = float("nan")
        return PairedDifference(nan, nan, nan, nan)
    differences = other - base
    observed = float(differences.mean())
    means = resampled_means(differences, resamples, seed)
    low, high = percentile_interval(means, confidence)
    centred = means - observed  # the same resamples, shifted to the null of zero mean difference
    hits = int(np.sum(np.abs(centred) >= abs(observed) - 1e-12))
    return PairedDifference(observed, low, high, (1 + hits) / (1 + resamples))
