"""Designs fixed before any result: a group-sequential design over blocks of pairs, Holm's
correction over a claim's measures, and the fixed-n alternative from a power analysis.

- :func:`spending_boundaries`: the Lan–DeMets (1983) O'Brien–Fleming-type boundaries
  ``c_1 … c_K`` (two-sided) at information fractions ``t_k`` (:func:`spent`);
  :func:`obrien_fleming` the original ``c_k = C √(K / k)``. Both from the crossing
  probabilities of the joint normal of the sequential statistics, by the recursive numerical
  integration of Armitage, McPherson & Rowe (1969): the score ``S_k = Z_k √t_k`` is a
  Brownian motion at times ``t_k``; its density on the continuation region is carried look to
  look by convolution with the increment's normal density (:func:`crossing`).
- :func:`look`: supported / not supported / inconclusive at look k from the paired
  differences and the practical equivalence margin (docs/statistics.md's rule, each test
  one-sided at the look's nominal level).
- :func:`sequential`: the looks over blocks of pairs up to the first decision.
- :func:`holm`: Holm's (1979) step-down adjusted p-values.
- :func:`paired_power` and :func:`pairs_for_power`: the fixed-n paired t-test.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize
from scipy import stats as sps

ALPHA = 0.05  # two-sided; each one-sided test of a look at half of it
GRID = 801  # integration points per look (Simpson's rule; boundaries stable to 1e-5)


def _fractions(k: int, information: Sequence[float] | None) -> np.ndarray:
    t = np.arange(1, k + 1) / k if information is None else np.asarray(information, float)
    if len(t) != k or not (np.all(np.diff(t) > 0) and t[0] > 0 and math.isclose(t[-1], 1.0)):
        raise ValueError(f"{k} increasing information fractions in (0, 1] ending at 1, got {t}")
    return t


def _simpson(n: int) -> np.ndarray:
    w = np.ones(n)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    return w / 3.0


class _Walk:
    """The score ``S = Z √t`` (a Brownian motion under the null) kept inside the bounds so
    far: its sub-density on the last continuation region, sampled on a Simpson grid."""

    def __init__(self) -> None:
        self.t = 0.0
        self.s = np.zeros(1)  # S_0 = 0: a point mass
        self.mass = np.ones(1)  # density × quadrature weight

    def exit(self, c: float, t: float) -> float:
        """P(still inside before, |Z| ≥ c at information ``t``)."""
        b, sd = c * math.sqrt(t), math.sqrt(t - self.t)
        return float(
            self.mass @ (sps.norm.sf((b - self.s) / sd) + sps.norm.cdf((-b - self.s) / sd))
        )

    def stay(self, c: float, t: float) -> None:
        """Move on to information ``t`` with |Z| < c."""
        b, sd = c * math.sqrt(t), math.sqrt(t - self.t)
        s = np.linspace(-b, b, GRID)
        density = sps.norm.pdf((s[:, None] - self.s[None, :]) / sd) / sd @ self.mass
        self.t, self.s, self.mass = t, s, density * _simpson(GRID) * (s[1] - s[0])


def crossing(
    bounds: Sequence[float] | np.ndarray, information: Sequence[float] | np.ndarray
) -> np.ndarray:
    """Under the null, ``P(|Z_j| < c_j for j < k, |Z_k| ≥ c_k)`` for each look k, the
    sequential statistics ``Z_k`` standard normal with ``corr(Z_j, Z_k) = √(t_j / t_k)``."""
    walk, out = _Walk(), []
    for c, t in zip(bounds, information, strict=True):
        out.append(walk.exit(c, t))
        walk.stay(c, t)
    return np.array(out)


def spent(information: Sequence[float], alpha: float = ALPHA) -> np.ndarray:
    """Two-sided α spent by information ``t``: each side spends ``α/2`` with Lan & DeMets'
    O'Brien–Fleming-type function ``α_1(t) = 2 − 2 Φ(z_{1−α_1/2} / √t)``, ``α_1 = α/2``
    (the convention of DeMets & Lan 1994, gsDesign's ``sfLDOF``, ldbounds)."""
    t = np.asarray(information, float)
    return 2 * (2 * sps.norm.sf(sps.norm.isf(alpha / 4) / np.sqrt(t)))


def spending_boundaries(
    k: int, alpha: float = ALPHA, information: Sequence[float] | None = None
) -> np.ndarray:
    """Two-sided boundaries ``c_1 … c_K`` on |Z| of the Lan–DeMets O'Brien–Fleming-type
    design: look k spends ``α(t_k) − α(t_{k−1})`` (:func:`spent`; equal blocks unless
    ``information``)."""
    t = _fractions(k, information)
    return np.array(_boundaries(tuple(t.tolist()), alpha))


@functools.lru_cache(maxsize=64)
def _boundaries(t: tuple[float, ...], alpha: float) -> tuple[float, ...]:
    budget = np.diff(spent(t, alpha), prepend=0.0)
    walk, bounds = _Walk(), []
    for tk, spend in zip(t, budget, strict=True):
        c = optimize.brentq(lambda c, t=tk, a=spend: walk.exit(c, t) - a, 0.5, 40.0, xtol=1e-10)
        walk.stay(c, tk)
        bounds.append(c)
    return tuple(bounds)


def obrien_fleming(k: int, alpha: float = ALPHA) -> np.ndarray:
    """O'Brien & Fleming's (1979) boundaries ``C √(K / k)`` at K equal looks, ``C`` such that
    the design's two-sided level is ``alpha`` (Jennison & Turnbull 2000, Table 2.3)."""
    t = _fractions(k, None)

    def excess(c: float) -> float:
        return float(crossing(c / np.sqrt(t), t).sum() - alpha)

    return optimize.brentq(excess, 1.0, 10.0, xtol=1e-8) / np.sqrt(t)


@dataclass(frozen=True)
class Look:
    """One look of a group-sequential design at paired differences."""

    pairs: int
    mean: float
    t_better: float  # t statistic of mean > 0 (the first of the pair better)
    t_within: tuple[float, float]  # of mean > −margin and mean < +margin (equivalence)
    critical: float  # the t quantile the look's boundary converts to
    decision: str  # supported / not supported / inconclusive


def look(
    differences: Sequence[float],
    margin: float,
    boundary: float,
    higher_is_better: bool = True,
) -> Look:
    """The decision at a look from paired differences (first − second) and a margin δ > 0.

    The boundary ``c`` (on the normal scale, two-sided) gives each one-sided test the nominal
    level ``1 − Φ(c)``, converted to Student's t with ``n − 1`` degrees of freedom:

    - **not supported**: equivalent, significantly inside (−δ, +δ) by both one-sided tests
      (TOST: a difference too small to matter, whatever its sign; decided first, as
      docs/statistics.md's "the same"), or significantly unfavourable (< 0);
    - **supported**: otherwise, the mean difference significantly favourable (> 0);
    - **inconclusive**: otherwise — continue to the next block, or, at the last look, stop
      without a decision.
    """
    d = np.asarray(differences, dtype=float) * (1.0 if higher_is_better else -1.0)
    n = len(d)
    if n < 2:
        raise ValueError("a look needs at least two pairs")
    if not margin > 0:
        raise ValueError(f"margin must be > 0, got {margin!r}")
    mean = float(d.mean())
    se = float(d.std(ddof=1)) / math.sqrt(n)
    critical = float(sps.t.isf(sps.norm.sf(boundary), n - 1))

    def t_of(shift: float) -> float:
        if se == 0:
            return math.copysign(math.inf, shift) if shift else 0.0
        return shift / se

    better, above, below = t_of(mean), t_of(mean + margin), t_of(margin - mean)
    if min(above, below) >= critical or -better >= critical:
        decision = "not supported"
    elif better >= critical:
        decision = "supported"
    else:
        decision = "inconclusive"
    return Look(n, mean, better, (above, below), critical, decision)


def sequential(
    differences: Sequence[float],
    block: int,
    looks: int,
    margin: float,
    higher_is_better: bool = True,
    alpha: float = ALPHA,
) -> list[Look]:
    """The looks of the design of ``looks`` equal blocks of ``block`` pairs, taken on the
    first ``k × block`` differences, up to the first decision (or the last look available:
    fewer differences than the cap stop early, still inconclusive)."""
    bounds = spending_boundaries(looks, alpha)
    taken: list[Look] = []
    for k, c in enumerate(bounds, start=1):
        if len(differences) < k * block:
            break
        taken.append(look(differences[: k * block], margin, float(c), higher_is_better))
        if taken[-1].decision != "inconclusive":
            break
    return taken


def holm(p_values: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values (in the given order): with ``p_(1) ≤ … ≤ p_(m)``,
    ``p̃_(i) = max_{j ≤ i} min(1, (m − j + 1) p_(j))``; reject where ``p̃ ≤ α``. An undefined
    p-value (NaN: a test that could not be made) is not one of the ``m`` tests and stays NaN."""
    p = np.asarray(p_values, dtype=float)
    adjusted = np.full(len(p), np.nan)
    made = np.flatnonzero(~np.isnan(p))
    m = len(made)
    order = made[np.argsort(p[made], kind="stable")]
    scaled = np.minimum(1.0, (m - np.arange(m)) * p[order])
    adjusted[order] = np.maximum.accumulate(scaled)
    return adjusted


def paired_power(n: int, effect: float, sd: float, alpha: float = ALPHA) -> float:
    """Power of the two-sided paired t-test of ``n`` pairs at a true mean difference
    ``effect`` with differences' standard deviation ``sd`` (the noncentral t)."""
    df, nc = n - 1, effect / sd * math.sqrt(n)
    critical = sps.t.isf(alpha / 2, df)
    return float(sps.nct.sf(critical, df, nc) + sps.nct.cdf(-critical, df, nc))


def pairs_for_power(
    effect: float, sd: float, power: float = 0.8, alpha: float = ALPHA, cap: int = 100_000
) -> int:
    """The fewest pairs whose paired t-test reaches ``power`` (at least 2)."""
    z = (sps.norm.isf(alpha / 2) + sps.norm.isf(1 - power)) * sd / abs(effect)
    n = max(2, math.floor(z * z))  # the normal approximation: t needs at least as many
    while paired_power(n, effect, sd, alpha) < power:
        n += 1
        if n > cap:
            raise ValueError(f"more than {cap} pairs for power {power}")
    return n
