"""Uncertainty over seeded runs: 95 % intervals, the paired test and the three-way verdict.

Runs are the sampling units: run k of every controller draws the same noise streams, so the
FIS and the baseline form pairs by run index (see ``docs/statistics.md``).

- :func:`mean_interval`: the mean over runs with a bias-corrected and accelerated (BCa)
  bootstrap interval, ``scipy.stats.bootstrap`` with :data:`RESAMPLES` resamples drawn from a
  generator seeded by :data:`SEED`, so a rebuilt report prints the same bounds.
- :func:`proportion_interval`: k of n runs (collisions, stalls) with the Wilson score interval,
  which, unlike a bootstrap, stays open at 0/n and n/n; :func:`run_interval` picks one of the
  two for a per-run value.
- :func:`paired`: the mean of the per-pair differences with its bootstrap interval, and the
  two-sided Wilcoxon signed-rank p-value of the same differences (tune.md's tables).
- :func:`verdict`: a claim's verdict from its measures' outcomes, which
  :mod:`fpfm_cli.analysis.compare` decides by the design's tests (:mod:`.design`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as sps

CONFIDENCE = 0.95
PERCENT = f"{100 * CONFIDENCE:g} %"  # as printed
RESAMPLES = 9999
SEED = 2020  # the bootstrap's generator seed: fixed, so every rebuild prints the same bounds
MIN_PAIRS = 10  # fewer pairs than this decide nothing: the verdict is "inconclusive"

OUTCOMES = ("better", "same", "worse", "inconclusive")
VERDICTS = ("supported", "not supported", "inconclusive")


@dataclass(frozen=True)
class Interval:
    """A mean over ``n`` values and its 95 % interval [low, high] (NaN where undefined)."""

    n: int
    mean: float
    low: float
    high: float

    def text(self, decimals: int, sign: bool = False) -> str:
        """As "mean [low, high]"; the mean alone without an interval, "—" without a mean."""
        form = f"{'+' if sign else ''}.{decimals}f"
        if math.isnan(self.mean):
            return "—"
        if math.isnan(self.low):
            return f"{self.mean:{form}}"
        return f"{self.mean:{form}} [{self.low:{form}}, {self.high:{form}}]"


def mean_interval(values: Sequence[float], resamples: int = RESAMPLES) -> Interval:
    """Mean of ``values`` with its 95 % BCa bootstrap interval.

    The interval is NaN for fewer than two values, and the point itself when every value is
    the same (the bootstrap distribution is then a single point).
    """
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return Interval(0, math.nan, math.nan, math.nan)
    mean = float(x.mean())
    if x.size < 2:
        return Interval(1, mean, math.nan, math.nan)
    if np.ptp(x) == 0:
        return Interval(x.size, mean, mean, mean)
    result = sps.bootstrap(
        (x,),
        np.mean,
        n_resamples=resamples,
        confidence_level=CONFIDENCE,
        method="BCa",
        rng=np.random.default_rng(SEED),
    )
    low, high = result.confidence_interval
    return Interval(x.size, mean, float(low), float(high))


def proportion_interval(count: int, n: int) -> Interval:
    """``count`` of ``n`` runs as a fraction with its 95 % Wilson score interval."""
    if n == 0:
        return Interval(0, math.nan, math.nan, math.nan)
    ci = sps.binomtest(count, n).proportion_ci(CONFIDENCE, method="wilson")
    return Interval(n, count / n, float(ci.low), float(ci.high))


def run_interval(values: Sequence[float], zero_one: bool = False) -> Interval:
    """The mean over runs of a per-run value with its 95 % interval, runs where it is undefined
    (NaN) skipped: Wilson's for a 0/1 value per run (``zero_one``: a count of runs, e.g.
    collisions), else the BCa bootstrap's."""
    x = np.asarray(values, dtype=float)
    x = x[~np.isnan(x)]
    if zero_one:
        return proportion_interval(round(float(x.sum())), x.size)
    return mean_interval(x)


@dataclass(frozen=True)
class Paired:
    """The per-pair differences a − b: their mean with its interval, and Wilcoxon's p-value."""

    difference: Interval
    p_value: float  # two-sided Wilcoxon signed-rank test; NaN when every difference is 0


def paired(a: Sequence[float], b: Sequence[float], resamples: int = RESAMPLES) -> Paired:
    """Compare paired samples (``a[k]`` and ``b[k]`` from the same seed) by their differences."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    p = math.nan
    if np.count_nonzero(d):
        with warnings.catch_warnings():  # scipy warns that exact p-values drop zero differences
            warnings.simplefilter("ignore", UserWarning)
            p = float(sps.wilcoxon(d, zero_method="wilcox").pvalue)
    return Paired(mean_interval(d, resamples), p)


def verdict(outcomes: Sequence[str], non_inferiors: Sequence[bool]) -> str:
    """A claim's verdict from the outcomes of its deciding measures (one entry per measure):

    - ``not supported``: worse on some measure, or the same on every measure;
    - ``supported``: better on some measure and non-inferior on every measure;
    - ``inconclusive``: otherwise.
    """
    if "worse" in outcomes or all(o == "same" for o in outcomes):
        return "not supported"
    if "better" in outcomes and all(non_inferiors):
        return "supported"
    return "inconclusive"
