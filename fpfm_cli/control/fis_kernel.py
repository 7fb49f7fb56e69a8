"""Compiled evaluation of the Mamdani FIS of Section 3.2 for :class:`~fpfm_cli.control.fis.FastFis`.

Two kernels, each looping over rows (robots), with the tables ``FastFis`` precomputes:

* :func:`rule_parts` – fuzzification (``np.interp`` of the sampled input sets, as
  scikit-fuzzy does), rule strengths (``weight × min``), the cut of every output term (max
  over its rules), and per overlapping subset ``S`` of an output's terms the area and moment
  lookups of ``min(c_S, m_S)`` on the grid;
* :func:`centroids` – the points where a cut line crosses its sampled term, spliced into
  the grid as scikit-fuzzy's ``interp_universe`` does, and the centroid (scikit-fuzzy's
  ``max(area, eps)`` divisor; the universe's midpoint where no rule of an output fired).

Between the two, ``FastFis`` sums the subsets with ``np.matmul`` (a BLAS call whose
summation order depends on the batch shape and the CPU), so that the sums stay those of
the numpy evaluator this replaces. Every other operation is written in the order and
association of that evaluator, so the outputs are bit-identical to it: the simulations
are chaotic and a one-ulp change grows into metres.
"""

from __future__ import annotations

import numpy as np
from numba import njit

EPS = np.finfo(float).eps


@njit(cache=True)
def rule_parts(
    x: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    in_grid: np.ndarray,
    in_mu: np.ndarray,
    in_slope: np.ndarray,
    clauses: np.ndarray,
    weights: np.ndarray,
    cut_rules: np.ndarray,
    sub_members: np.ndarray,
    sub_m: np.ndarray,
    sub_tables: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Cuts ``(n, 3 T)`` and subset parts ``(n, G, 2)`` [area, moment] for inputs ``(n, 4)``.

    ``in_grid`` ``(4, R)``, ``in_mu``/``in_slope`` ``(4, R, T_in)``: the sampled input
    sets and their slopes to the next grid point; ``clauses`` ``(rules, width)`` indices
    ``v * T_in + t`` (short rules repeat a clause); ``cut_rules`` ``(3 T, depth)`` rule
    indices, padded with ``rules`` (a rule of strength 0); ``sub_members`` ``(G, width)``
    term indices; ``sub_m`` ``(G, R)`` the subset's ``min_S m_t`` sorted and ``sub_tables``
    ``(G, R + 1, 4)`` its prefix sums (area, slope-area, moment, slope-moment).
    """
    n, n_in = x.shape
    n_terms_in = in_mu.shape[2]
    n_rules, width = clauses.shape
    n_cuts, depth = cut_rules.shape
    n_sub, sub_width = sub_members.shape
    cuts = np.empty((n, n_cuts))
    parts = np.empty((n, n_sub, 2))
    mu = np.empty(n_in * n_terms_in)
    strength = np.empty(n_rules + 1)
    strength[n_rules] = 0.0  # the padding rule
    for r in range(n):
        for i in range(n_in):
            # np.minimum(np.maximum(x, lo), hi), then np.interp's segment and formula
            v = max(x[r, i], lo[i])
            v = min(v, hi[i])
            j = np.searchsorted(in_grid[i], v, side="right") - 1
            dx = v - in_grid[i, j]
            for t in range(n_terms_in):
                mu[i * n_terms_in + t] = in_slope[i, j, t] * dx + in_mu[i, j, t]
        for k in range(n_rules):
            s = mu[clauses[k, 0]]
            for w in range(1, width):
                s = min(s, mu[clauses[k, w]])
            strength[k] = s * weights[k]
        for q in range(n_cuts):
            c = strength[cut_rules[q, 0]]
            for d in range(1, depth):
                c = max(c, strength[cut_rules[q, d]])
            cuts[r, q] = c
        for g in range(n_sub):
            c = cuts[r, sub_members[g, 0]]
            for w in range(1, sub_width):
                c = min(c, cuts[r, sub_members[g, w]])
            k = np.searchsorted(sub_m[g], c, side="left")  # #(m_S < c)
            parts[r, g, 0] = sub_tables[g, k, 0] + c * sub_tables[g, k, 1]
            parts[r, g, 1] = sub_tables[g, k, 2] + c * sub_tables[g, k, 3]
    return cuts, parts


@njit(cache=True)
def centroids(
    cuts: np.ndarray,
    grid_sums: np.ndarray,
    cross_terms: np.ndarray,
    cross_rising: np.ndarray,
    cross_start: np.ndarray,
    cross_keys: np.ndarray,
    seg_min: np.ndarray,
    seg_max: np.ndarray,
    out_grid: np.ndarray,
    out_mf: np.ndarray,
    mid: np.ndarray,
) -> np.ndarray:
    """Gains ``(n, 3)`` from the cuts ``(n, 3 T)`` and the grid integrals ``(2, n, 3)``.

    Column ``j`` of ``cross_*`` is one side of term ``cross_terms[j]`` (a flat ``o * T + t``):
    ``cross_keys[cross_start[j]:cross_start[j + 1]]`` its samples up to the peak (rising) or
    from the end back to the peak (falling), in which the cut is searched; a crossing lies
    in segment ``seg_min[j] ≤ s ≤ seg_max[j]``. ``out_grid`` ``(3, R)``, ``out_mf`` ``(3, T,
    R)`` the sampled outputs (padding terms all 0), ``mid`` ``(3,)`` the universes' midpoints.

    Splicing nodes ``p_i`` into a grid segment adds piecewise-linear "hats" of heights
    ``δ_i = f(p_i) - chord(p_i)``: area ``δ_i (r_i - l_i) / 2`` and moment
    ``area × (l_i + p_i + r_i) / 3``, ``l_i``, ``r_i`` being the neighbouring nodes.
    """
    n = cuts.shape[0]
    n_out, n_terms, res = out_mf.shape
    n_cols = cross_terms.shape[0]
    out = np.empty((n, n_out))
    key = np.empty(n_cols)
    c_out = np.empty(n_cols, dtype=np.int64)
    c_seg = np.empty(n_cols, dtype=np.int64)
    c_frac = np.empty(n_cols)
    c_p = np.empty(n_cols)
    order = np.empty(n_cols, dtype=np.int64)
    area_sum = np.empty(n_out)
    moment_sum = np.empty(n_out)
    for r in range(n):
        # -- the crossing points, in column order
        k = 0
        for j in range(n_cols):
            q = cross_terms[j]
            cut = cuts[r, q]
            pos = np.searchsorted(cross_keys[cross_start[j] : cross_start[j + 1]], cut, side="left")
            seg = pos - 1 if cross_rising[j] else res - 1 - pos
            if seg < seg_min[j] or seg > seg_max[j]:
                continue
            o = q // n_terms
            m0 = out_mf[o, q - o * n_terms, seg]
            frac = (cut - m0) / (out_mf[o, q - o * n_terms, seg + 1] - m0)
            c_out[k] = o
            c_seg[k] = seg
            c_frac[k] = frac
            # The sort key of the numpy evaluator: ``group * R + seg + frac``, group =
            # row * 3 + output with the row counted within its block of FastFis's _BLOCK
            # rows (FastFis passes one block). Its rounding depends on the row, so ties
            # (points closer than ~1e-9 of a segment) are broken as the numpy code broke them.
            key[k] = float((r * n_out + o) * res + seg) + frac
            order[k] = k
            k += 1
        # stable sort (insertion) of the points along the universe
        for i in range(1, k):
            item = order[i]
            h = i
            while h > 0 and key[order[h - 1]] > key[item]:
                order[h] = order[h - 1]
                h -= 1
            order[h] = item
        for i in range(k):
            a = order[i]
            o, seg = c_out[a], c_seg[a]
            x0 = out_grid[o, seg]
            c_p[a] = x0 + c_frac[a] * (out_grid[o, seg + 1] - x0)
        # -- their hats, summed per output in that order (np.bincount)
        area_sum[:] = 0.0
        moment_sum[:] = 0.0
        for i in range(k):
            a = order[i]
            o, seg, frac, p = c_out[a], c_seg[a], c_frac[a], c_p[a]
            f0 = fp = f1 = 0.0
            for t in range(n_terms):
                cut = cuts[r, o * n_terms + t]
                m0 = out_mf[o, t, seg]
                m1 = out_mf[o, t, seg + 1]
                v0 = min(m0, cut)
                vp = min((m1 - m0) * frac + m0, cut)
                v1 = min(m1, cut)
                if t == 0:
                    f0, fp, f1 = v0, vp, v1
                else:
                    f0, fp, f1 = max(f0, v0), max(fp, vp), max(f1, v1)
            delta = fp - f0 - frac * (f1 - f0)
            left = out_grid[o, seg]
            right = out_grid[o, seg + 1]
            if i > 0 and c_out[order[i - 1]] == o and c_seg[order[i - 1]] == seg:
                left = c_p[order[i - 1]]
            if i + 1 < k and c_out[order[i + 1]] == o and c_seg[order[i + 1]] == seg:
                right = c_p[order[i + 1]]
            area = delta * (right - left) / 2
            moment = area * (left + p + right) / 3
            area_sum[o] += area
            moment_sum[o] += moment
        # -- the centroid
        for o in range(n_out):
            area = grid_sums[0, r, o] + area_sum[o]
            moment = grid_sums[1, r, o] + moment_sum[o]
            fired = cuts[r, o * n_terms]
            for t in range(1, n_terms):
                fired = max(fired, cuts[r, o * n_terms + t])
            out[r, o] = moment / max(area, EPS) if fired > 0 else mid[o]
    return out
