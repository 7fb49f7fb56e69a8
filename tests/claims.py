"""Conclusions over seeded runs, with their uncertainty (for the scenario tests).

Written with scipy directly, independently of fpfm's own statistics module: a t-interval
for a mean, a Clopper–Pearson interval for a rate, and the three-way reading of an interval
against a claim.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

CONFIDENCE = 0.95


@dataclass(frozen=True)
class Interval:
    """An estimate and its 95 % confidence interval, over ``n`` runs."""

    estimate: float
    low: float
    high: float
    n: int

    def __str__(self) -> str:
        return f"{self.estimate:.4g} [{self.low:.4g}, {self.high:.4g}] over {self.n} runs"


def mean_interval(values: np.ndarray) -> Interval:
    """Student-t 95 % interval of the mean of independent runs."""
    x = np.asarray(values, dtype=float)
    half = stats.t.ppf(0.5 + CONFIDENCE / 2, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
    return Interval(float(x.mean()), float(x.mean() - half), float(x.mean() + half), len(x))


def median_interval(values: np.ndarray) -> Interval:
    """Distribution-free 95 % interval of the median: the order statistics whose ranks a
    Binomial(n, 1/2) count brackets (robust to the heavy tail of stuck episodes)."""
    x = np.sort(np.asarray(values, dtype=float))
    n = len(x)
    rank = max(int(stats.binom.ppf((1 - CONFIDENCE) / 2, n, 0.5)), 1)  # 1-based lower rank
    return Interval(float(np.median(x)), float(x[rank - 1]), float(x[n - rank]), n)


def rate_interval(hits: np.ndarray) -> Interval:
    """Clopper–Pearson 95 % interval of the rate of ``True`` among independent runs."""
    k, n = int(np.sum(hits)), len(hits)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=CONFIDENCE, method="exact")
    return Interval(k / n, float(ci.low), float(ci.high), n)


def below(interval: Interval, limit: float) -> str:
    """``supported`` (all of the interval below ``limit``), ``contradicted`` (all above) or
    ``inconclusive``."""
    if interval.high < limit:
        return "supported"
    return "contradicted" if interval.low > limit else "inconclusive"


def within(interval: Interval, low: float, high: float) -> str:
    """``supported`` (the interval inside [low, high]), ``contradicted`` (disjoint from it)
    or ``inconclusive``."""
    if low <= interval.low and interval.high <= high:
        return "supported"
    return "contradicted" if interval.high < low or interval.low > high else "inconclusive"
