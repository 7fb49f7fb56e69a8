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
- :func:`holm`: Holm's (1979) step-down adjusted p-values; :func:`holm_levels`: the
  step-down's levels at a look of a sequential design (each step's boundary spent at
  ``α / r``, r hypotheses left: Maurer & Bretz 2013).
- :class:`Design`: blocks of pairs up to a cap (one look: the fixed-n design), its
  boundaries, levels and α spent.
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
class Design:
    """A group-sequential design fixed before any result: looks after every ``block`` pairs up
    to ``max_pairs``, each spending the Lan–DeMets O'Brien–Fleming-type α up to its
    information fraction ``k / K`` (:func:`spending_boundaries`). One look
    (``block == max_pairs``) is the fixed-n design: boundary ``z_{1−α/2}``."""

    block: int
    max_pairs: int
    alpha: float = ALPHA

    def __post_init__(self) -> None:
        if not (self.block >= 1 and self.max_pairs >= self.block):
            raise ValueError(f"block >= 1 and max_pairs >= block, got {self}")
        if self.max_pairs % self.block:
            raise ValueError(f"max_pairs a multiple of block, got {self}")
        if not 0 < self.alpha < 1:
            raise ValueError(f"alpha in (0, 1), got {self.alpha!r}")

    @classmethod
    def fixed(cls, pairs: int, alpha: float = ALPHA) -> Design:
        """The fixed-n design: one look at ``pairs`` pairs."""
        return cls(pairs, pairs, alpha)

    @property
    def looks(self) -> int:
        return self.max_pairs // self.block

    @property
    def is_fixed(self) -> bool:
        return self.looks == 1

    def pairs(self, k: int) -> int:
        """The pairs of look ``k`` (1-based)."""
        return k * self.block

    def boundaries(self, share: float = 1.0) -> np.ndarray:
        """``c_1 … c_K`` on |Z| of the design at level ``share × alpha``."""
        return spending_boundaries(self.looks, share * self.alpha)

    def level(self, k: int, share: float = 1.0) -> float:
        """The two-sided nominal level ``2 Φ(−c_k)`` of look ``k`` at ``share × alpha``."""
        return float(2 * sps.norm.sf(self.boundaries(share)[k - 1]))

    def spent(self) -> np.ndarray:
        """The α spent by each look, cumulative (:func:`spent`)."""
        return spent((np.arange(1, self.looks + 1) / self.looks).tolist(), self.alpha)

    def record(self) -> dict[str, object]:
        """The design as stored beside its runs (``design.json``) and printed."""
        return {
            "block": self.block,
            "max_pairs": self.max_pairs,
            "alpha": self.alpha,
            "spending": "Lan-DeMets O'Brien-Fleming",
            "boundaries": [round(float(c), 6) for c in self.boundaries()],
            "alpha_spent": [round(float(a), 6) for a in self.spent()],
        }


@dataclass(frozen=True)
class Look:
    """One look of a group-sequential design at paired differences."""

    pairs: int
    mean: float
    t_better: float  # t statistic of mean > 0 (the first of the pair better)
    t_within: tuple[float, float]  # of mean > −margin and mean < +margin (equivalence)
    critical: float  # the t quantile the look's boundary converts to
    decision: str  # supported / not supported / inconclusive

    @property
    def p_value(self) -> float:
        """Two-sided paired t-test p of mean = 0 (1 when every difference is 0)."""
        return float(2 * sps.t.sf(abs(self.t_better), self.pairs - 1))

    @property
    def equivalent(self) -> bool:
        """Both one-sided tests of the margin reject at the look's level (TOST)."""
        return min(self.t_within) >= self.critical

    @property
    def non_inferior(self) -> bool:
        """The mean is significantly above −margin (the favourable side of −δ)."""
        return self.t_within[0] >= self.critical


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


def holm_levels(p_values: Sequence[float], design: Design, k: int) -> np.ndarray:
    """The level each p-value (in the given order) is held to at look ``k`` by Holm's step-down
    over a sequential design: the j-th smallest of the ``m`` made tests (NaN: not made, level
    NaN) at the look's nominal level of the design spent at ``α / (m − j + 1)``; it rejects
    while ``p ≤`` its level, stepping down in order of p (Maurer & Bretz 2013, the
    group-sequential Holm procedure: each hypothesis a Bonferroni-weighted sequential test,
    its level passed on when it is rejected)."""
    p = np.asarray(p_values, dtype=float)
    levels = np.full(len(p), np.nan)
    made = np.flatnonzero(~np.isnan(p))
    order = made[np.argsort(p[made], kind="stable")]
    for j, i in enumerate(order):
        levels[i] = design.level(k, 1.0 / (len(made) - j))
    return levels


def holm_rejected(p_values: Sequence[float], levels: Sequence[float]) -> np.ndarray:
    """Which tests Holm's step-down rejects: in order of p, each while ``p ≤`` its level."""
    p = np.asarray(p_values, dtype=float)
    rejected = np.zeros(len(p), dtype=bool)
    made = np.flatnonzero(~np.isnan(p))
    for i in made[np.argsort(p[made], kind="stable")]:
        if not p[i] <= levels[i]:
            break
        rejected[i] = True
    return rejected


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
