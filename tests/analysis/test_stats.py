"""fpfm_cli.analysis.stats against closed forms: the normal interval, Wilson's formula, exact
Wilcoxon p-values, coverage, and the verdict rule's cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fpfm_cli.analysis import stats

Z = 1.959963984540054  # the normal 97.5 % quantile


def test_bootstrap_interval_approaches_the_normal_interval_on_a_large_sample():
    x = np.random.default_rng(1).normal(3.0, 2.0, 400)
    half = Z * x.std(ddof=1) / math.sqrt(x.size)
    ci = stats.mean_interval(x, resamples=4000)
    assert ci.n == 400 and ci.mean == pytest.approx(x.mean())
    assert ci.low == pytest.approx(x.mean() - half, abs=0.05 * half)
    assert ci.high == pytest.approx(x.mean() + half, abs=0.05 * half)


def test_bootstrap_interval_covers_the_true_mean_about_95_percent_of_the_time():
    rng = np.random.default_rng(0)
    covered = [ci.low < 1.0 < ci.high
               for ci in (stats.mean_interval(rng.normal(1.0, 1.0, 20), 1999)
                          for _ in range(300))]  # fmt: skip
    assert 0.89 <= np.mean(covered) <= 0.98  # BCa at n = 20 undercovers slightly (~0.93)


def test_bootstrap_is_reproducible_and_degenerate_cases_are_explicit():
    x = np.random.default_rng(2).exponential(2.0, 20)
    assert stats.mean_interval(x) == stats.mean_interval(x.copy())
    assert stats.mean_interval([4.0] * 7) == stats.Interval(7, 4.0, 4.0, 4.0)
    one = stats.mean_interval([4.0])
    assert one.mean == 4.0 and math.isnan(one.low) and math.isnan(one.high)
    assert math.isnan(stats.mean_interval([]).mean)


@pytest.mark.parametrize(("count", "n"), [(0, 20), (3, 20), (20, 20), (7, 9)])
def test_proportion_interval_is_wilsons_formula(count: int, n: int):
    p = count / n
    centre = (p + Z**2 / (2 * n)) / (1 + Z**2 / n)
    half = Z / (1 + Z**2 / n) * math.sqrt(p * (1 - p) / n + Z**2 / (4 * n**2))
    ci = stats.proportion_interval(count, n)
    assert ci.mean == p
    assert (ci.low, ci.high) == pytest.approx((centre - half, centre + half), abs=1e-9)


def test_paired_difference_and_exact_wilcoxon_p_value():
    b = np.arange(10.0)
    a = b + np.arange(1.0, 11.0)  # ten positive differences 1..10, no ties
    test = stats.paired(a, b)
    assert test.difference.mean == pytest.approx(5.5)
    assert test.p_value == pytest.approx(2 / 2**10)  # all ranks positive: 2 · (1/2)^10
    assert test.difference.low > 0
    assert math.isnan(stats.paired(b, b).p_value)  # no non-zero difference: no test


@pytest.mark.parametrize(("outcomes", "non_inferior", "expected"), [
    (["same", "same"], [True, True], "not supported"),
    (["better", "same"], [True, True], "supported"),
    (["better", "inconclusive"], [True, True], "supported"),  # inconclusive, but within margin
    (["better", "inconclusive"], [True, False], "inconclusive"),
    (["better", "worse"], [True, False], "not supported"),
    (["same", "inconclusive"], [True, False], "inconclusive"),
    (["inconclusive", "inconclusive"], [False, False], "inconclusive"),
])  # fmt: skip
def test_verdict_rule(outcomes: list[str], non_inferior: list[bool], expected: str):
    assert stats.verdict(outcomes, non_inferior) == expected


def test_interval_text():
    assert stats.Interval(20, 1.25, 0.5, 2.0).text(2) == "1.25 [0.50, 2.00]"
    assert stats.Interval(20, -1.0, -2.0, 0.5).text(1, sign=True) == "-1.0 [-2.0, +0.5]"
    assert stats.Interval(1, 3.0, math.nan, math.nan).text(1) == "3.0"
    assert stats.Interval(0, math.nan, math.nan, math.nan).text(1) == "—"
