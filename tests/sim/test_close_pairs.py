"""Why no run reaches Figure 11's 0.2 m (docs/reconstruction.md, "Close obstacles").

A robot following a neighbour at distance d is pushed back by k_form · f3(d) (Eq. (3), clipped
at 50) and pulled forward by at most k_tar · 1 (Eq. (1) is a unit vector beyond r_tar, shorter
inside) plus k_form · 1 (the unit attraction of its other neighbour, Eq. (3) beyond r_form).
Over every FIS state in free space the pull cannot balance the push below ~0.38 m: holding two
robots 0.2 m apart would need an obstacle force of ~24 along the pair axis.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fpfm_cli.config.fis import default_fis
from fpfm_cli.control.fis import FastFis
from fpfm_cli.control.forces import formation_force

R_FORM, CLIP = 0.5, 50.0


def push(d: float, clip: float = CLIP) -> float:
    """|Eq. (3)| between two robots d apart, clipped as the controller clips it."""
    pos = np.array([[0.0, 0.0], [d, 0.0]])
    force = formation_force(pos, np.broadcast_to(pos, (2, 2, 2)), np.array([[0, 1, R_FORM]]),
                            1e-3, clip, 0.0)  # fmt: skip
    return float(np.hypot(*force[0]))


def largest_pull_over_push(fis: FastFis, d: float) -> float:
    """max over d_tar and d_neb2 of (k_tar + k_form) / (k_form · push(d)) at d_neb1 = d."""
    d_tar, d_neb2 = np.meshgrid(np.linspace(0, 1, 21), np.linspace(d, 2 * R_FORM, 21))
    n = d_tar.size
    gains = fis.evaluate(np.column_stack(
        [d_tar.ravel(), np.full(n, math.inf), np.full(n, d), d_neb2.ravel()]))  # fmt: skip
    k_tar, k_form = gains[:, 0], gains[:, 2]
    return float(((k_tar + k_form) / (k_form * push(d))).max())


@pytest.mark.parametrize("r_obs", [0.14, 0.25])
def test_free_space_pull_never_balances_the_push_below_a_third_of_a_metre(r_obs: float) -> None:
    fis = FastFis(default_fis(R_FORM, 0.3, r_obs))
    for d in np.arange(0.21, 0.33, 0.01):
        assert largest_pull_over_push(fis, d) < 1.0


def test_at_the_papers_0_2_m_the_push_is_twenty_times_the_pull() -> None:
    assert push(0.2) == CLIP  # Eq. (3): (1/0.04)(5 - 2) + 0.3 = 75.3, clipped
    closed_form = (1 / 0.2**2) * (1 / 0.2 - 1 / R_FORM) - (0.2 - R_FORM)  # 75.3
    assert push(0.2, clip=1e9) == pytest.approx(closed_form)  # the unclipped force
    fis = FastFis(default_fis(R_FORM, 0.3, 0.14))
    assert largest_pull_over_push(fis, 0.2) < 1 / 20
