"""The report's statistics against known values and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import binomtest

from sgnav.report.stats import (
    bootstrap_ci,
    bootstrap_ratio_ci,
    discordant_pairs,
    mcnemar_exact,
    paired_bootstrap,
)


@pytest.mark.parametrize("b, c", [(1, 9), (9, 1), (5, 5), (3, 0), (10, 2), (0, 12), (17, 30)])
def test_mcnemar_exact_is_the_two_sided_binomial_test_of_discordant_pairs(b, c):
    assert mcnemar_exact(b, c).p_value == pytest.approx(binomtest(b, b + c, 0.5).pvalue, rel=1e-12)


def test_mcnemar_known_values():
    assert mcnemar_exact(1, 9).p_value == pytest.approx(0.021484375)  # 2 * (1 + 10) / 1024
    assert mcnemar_exact(0, 0).p_value == 1.0
    with pytest.raises(ValueError, match="b=-1"):
        mcnemar_exact(-1, 2)


def test_discordant_pairs():
    assert discordant_pairs([1, 1, 0, 0, 1], [1, 0, 1, 1, 0]) == (2, 2)
    assert discordant_pairs([0, 0, 0], [1, 1, 0]) == (0, 2)


def test_bootstrap_ci_matches_scipy_percentile_bootstrap():
    from scipy.stats import bootstrap

    values = np.random.default_rng(1).random(200)
    low, high = bootstrap_ci(values, resamples=20_000, seed=3)
    reference = bootstrap((values,), np.mean, confidence_level=0.95, n_resamples=20_000, method="percentile",
                          random_state=0).confidence_interval
    assert low == pytest.approx(reference.low, abs=0.004) and high == pytest.approx(reference.high, abs=0.004)
    normal = 1.96 * values.std(ddof=1) / np.sqrt(values.size)  # the normal approximation for n = 200
    assert high - low == pytest.approx(2 * normal, rel=0.06)


def test_bootstrap_ci_is_seeded_and_degenerate_cases():
    values = [0, 1, 1, 0, 1, 1, 1, 0]
    assert bootstrap_ci(values, seed=5) == bootstrap_ci(values, seed=5)
    assert bootstrap_ci([0.4] * 6) == pytest.approx((0.4, 0.4))
    assert all(np.isnan(bootstrap_ci([])))


def test_paired_bootstrap():
    rng = np.random.default_rng(0)
    base = rng.random(100)
    same = paired_bootstrap(base, base)
    assert (same.difference, same.low, same.high, same.p_value) == (0.0, 0.0, 0.0, 1.0)
    better = paired_bootstrap(base, base + 0.2 + rng.normal(0, 0.05, 100), resamples=2000)
    assert better.difference == pytest.approx(0.2, abs=0.02)
    assert better.low < better.difference < better.high
    assert better.p_value == pytest.approx(1 / 2001)  # no zero-centred resample reaches 0.2
    noise = paired_bootstrap(base, base + rng.normal(0, 0.3, 100), resamples=4000)
    assert noise.low < 0 < noise.high and noise.p_value > 0.05
    with pytest.raises(ValueError, match="differ in length"):
        paired_bootstrap([1, 2], [1])


def test_bootstrap_ratio_ci_resamples_whole_episodes():
    """The ratio of sums over episodes, resampled episode by episode: the same interval as scipy's percentile
    bootstrap of that statistic; clustered rounds (all right or all wrong within an episode) widen it against
    the same rounds spread evenly."""
    from scipy.stats import bootstrap

    rng = np.random.default_rng(4)
    judged = rng.integers(0, 30, 60).astype(float)
    correct = np.floor(judged * rng.random(60))
    low, high = bootstrap_ratio_ci(correct, judged, resamples=20_000, seed=1)
    reference = bootstrap((correct, judged), lambda c, j: c.sum() / j.sum(), paired=True, vectorized=False,
                          confidence_level=0.95, n_resamples=20_000, method="percentile",
                          random_state=0).confidence_interval
    assert low == pytest.approx(reference.low, abs=0.01) and high == pytest.approx(reference.high, abs=0.01)
    assert low < correct.sum() / judged.sum() < high
    clustered = bootstrap_ratio_ci(np.array([20.0, 0.0] * 10), np.full(20, 20.0), resamples=4000)
    spread = bootstrap_ratio_ci(np.full(20, 10.0), np.full(20, 20.0), resamples=4000)
    assert spread == pytest.approx((0.5, 0.5)) and clustered[1] - clustered[0] > 0.3


def test_bootstrap_ratio_ci_degenerate_cases():
    assert all(np.isnan(bootstrap_ratio_ci([], [])))
    assert all(np.isnan(bootstrap_ratio_ci([0, 0], [0, 0])))  # nothing judged
    low, high = bootstrap_ratio_ci([1, 0, 0], [1, 0, 0], resamples=500)  # most resamples judge nothing: left out
    assert (low, high) == (1.0, 1.0)
