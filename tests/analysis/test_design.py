"""The group-sequential design, Holm's correction and the paired power (analysis.design)
against published boundaries, simulation and hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from fpfm_cli.analysis import design

# Lan-DeMets O'Brien-Fleming-type boundaries, two-sided alpha = 0.05 (alpha/2 per side),
# equal looks: DeMets & Lan (1994), Stat. Med. 13, Table I; as gsDesign's sfLDOF prints them
LAN_DEMETS = {
    2: [2.9626, 1.9686],
    3: [3.7103, 2.5114, 1.9930],
    4: [4.3326, 2.9631, 2.3590, 2.0141],
    5: [4.8769, 3.3569, 2.6803, 2.2898, 2.0310],
}
# O'Brien & Fleming's constant C_B(K, 0.05), two-sided: Jennison & Turnbull (2000), Table 2.3
OBF_CONSTANT = {1: 1.960, 2: 1.977, 3: 2.004, 4: 2.024, 5: 2.040}


@pytest.mark.parametrize("k", sorted(LAN_DEMETS))
def test_spending_boundaries_are_the_published_ones(k: int) -> None:
    np.testing.assert_allclose(design.spending_boundaries(k), LAN_DEMETS[k], atol=1e-3)


@pytest.mark.parametrize("k", sorted(OBF_CONSTANT))
def test_obrien_fleming_constants_are_jennison_and_turnbulls(k: int) -> None:
    bounds = design.obrien_fleming(k)
    assert bounds[-1] == pytest.approx(OBF_CONSTANT[k], abs=1e-3)
    np.testing.assert_allclose(bounds, bounds[-1] * np.sqrt(k / np.arange(1, k + 1)))


def test_crossing_probabilities_match_a_simulated_brownian_motion() -> None:
    # unequal looks: t = 0.3, 0.7, 1 and the boundaries spent on them
    t = np.array([0.3, 0.7, 1.0])
    bounds = design.spending_boundaries(3, information=t)
    np.testing.assert_allclose(np.cumsum(design.crossing(bounds, t)), design.spent(t), rtol=1e-6)
    rng = np.random.default_rng(23)
    n = 400_000
    score = np.cumsum(rng.normal(size=(n, 3)) * np.sqrt(np.diff(t, prepend=0.0)), axis=1)
    z = np.abs(score) / np.sqrt(t)
    inside = np.cumprod(z < bounds, axis=1).astype(bool)
    first = np.column_stack([~inside[:, 0], inside[:, :-1] & ~inside[:, 1:]]).mean(axis=0)
    p = design.crossing(bounds, t)
    np.testing.assert_allclose(first, p, atol=4 * np.sqrt(p * (1 - p) / n).max() + 1e-6)


def test_the_first_boundary_is_a_closed_form() -> None:
    # look 1 spends alpha(t_1) on |Z_1| alone: c_1 = z at half of alpha(t_1)
    for t1 in (0.2, 0.5):
        c1 = design.spending_boundaries(2, information=[t1, 1.0])[0]
        assert c1 == pytest.approx(sps.norm.isf(design.spent([t1])[0] / 2), abs=1e-9)
    with pytest.raises(ValueError, match="information"):
        design.spending_boundaries(2, information=[0.6, 0.5])


def _differences(mean: float, n: int = 20) -> np.ndarray:
    """n differences with exactly this mean and standard deviation 1."""
    z = np.random.default_rng(5).normal(size=n)
    return mean + (z - z.mean()) / z.std(ddof=1)


def test_a_look_decides_from_the_t_statistic_at_the_boundarys_level() -> None:
    c, n = 2.0, 20
    critical = sps.t.isf(sps.norm.sf(c), n - 1)
    margin = 0.5
    se = 1 / math.sqrt(n)
    for mean, expected in [
        (1.01 * critical * se, "supported"),  # just above the boundary
        (0.99 * critical * se, "inconclusive"),
        (-1.01 * critical * se, "not supported"),  # significantly worse
        (0.0, "not supported"),  # (0.5 - 0) / se = 2.24 > 2.09: equivalent within the margin
    ]:
        result = design.look(_differences(mean, n), margin, c)
        assert result.decision == expected, (mean, result)
        assert result.critical == pytest.approx(critical)
    # lower is better: the same differences with the sign turned
    assert design.look(-_differences(0.5), margin, c, higher_is_better=False).decision == (
        "supported"
    )
    # a wide margin is not needed to be "same" when the data are too few: inconclusive
    assert design.look(_differences(0.0, 5), 0.5, c).decision == "inconclusive"


def test_holm_matches_hand_computed_adjustments() -> None:
    # sorted 0.005, 0.01, 0.03, 0.04 -> 4 x 0.005, 3 x 0.01, 2 x 0.03, max(0.06, 1 x 0.04)
    np.testing.assert_allclose(design.holm([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02])
    np.testing.assert_allclose(design.holm([0.5, 0.9]), [1.0, 1.0])  # capped at 1
    np.testing.assert_allclose(design.holm([0.02]), [0.02])
    # ties: 3 x 0.02, then max(0.06, 2 x 0.02), then 1 x 0.3
    np.testing.assert_allclose(design.holm([0.02, 0.02, 0.3]), [0.06, 0.06, 0.3])
    # Holm never rejects less than Bonferroni and never more than unadjusted tests
    p = np.random.default_rng(1).uniform(0, 0.1, 12)
    adjusted = design.holm(p)
    assert np.all(adjusted <= np.minimum(1, 12 * p)) and np.all(adjusted >= p)


def test_paired_power_against_gpower_and_the_normal_approximation() -> None:
    # G*Power 3: matched pairs, d_z = 0.5, two-sided alpha 0.05, power 0.8 -> 34 pairs (0.8078)
    assert design.pairs_for_power(0.5, 1.0) == 34
    assert design.paired_power(34, 0.5, 1.0) == pytest.approx(0.8078, abs=5e-4)
    assert design.paired_power(33, 0.5, 1.0) < 0.8
    # no effect: the power is the level; large n: the normal approximation
    assert design.paired_power(20, 0.0, 1.0) == pytest.approx(0.05, abs=1e-12)
    z = sps.norm.isf(0.025)
    n, effect = 2000, 0.07
    normal = sps.norm.sf(z - effect * math.sqrt(n)) + sps.norm.cdf(-z - effect * math.sqrt(n))
    assert design.paired_power(n, effect, 1.0) == pytest.approx(normal, abs=2e-3)


def test_the_sequential_design_stops_at_the_first_decision() -> None:
    rng = np.random.default_rng(3)
    strong = rng.normal(1.0, 1.0, 40)  # a large effect: decided at an early look
    looks = design.sequential(strong, block=10, looks=4, margin=0.2)
    assert looks[-1].decision == "supported"
    assert [x.pairs for x in looks] == [10 * (k + 1) for k in range(len(looks))]
    assert all(x.decision == "inconclusive" for x in looks[:-1])
    bounds = design.spending_boundaries(4)
    for k, x in enumerate(looks):
        assert x.critical == pytest.approx(sps.t.isf(sps.norm.sf(bounds[k]), x.pairs - 1))
    # fewer differences than the cap: the looks available, undecided
    noise = rng.normal(0.0, 1.0, 25)
    looks = design.sequential(noise, block=10, looks=4, margin=0.05)
    assert [x.pairs for x in looks] == [10, 20] and looks[-1].decision == "inconclusive"


def test_the_design_keeps_its_level_under_the_null() -> None:
    # no effect, 4 looks of 10 pairs: "supported" at most ~alpha/2 of the time (one side)
    rng = np.random.default_rng(11)
    supported = sum(
        design.sequential(rng.normal(0, 1, 40), 10, 4, margin=0.01)[-1].decision == "supported"
        for _ in range(2000)
    )
    assert supported / 2000 < 0.025 + 3 * math.sqrt(0.025 * 0.975 / 2000)


def test_an_equivalent_difference_is_not_supported_however_significant() -> None:
    """docs/statistics.md: "the same" (inside ±δ) decides first, whatever the difference."""
    rng = np.random.default_rng(3)
    differences = 0.002 + 0.0005 * rng.standard_normal(40)  # > 0 at t ~ 25, yet |d| << δ
    assert design.look(differences, margin=0.01, boundary=2.0).decision == "not supported"


def test_holm_leaves_an_undefined_test_out_of_m() -> None:
    adjusted = design.holm([float("nan"), 0.01, 0.04])
    assert np.isnan(adjusted[0])
    np.testing.assert_allclose(adjusted[1:], [0.02, 0.04])
