"""Compiled evaluation of the Mamdani FIS of Section 3.2 for :class:`~fpfm_cli.control.fis.FastFis`.

One kernel, :func:`mamdani`, loops over rows (robots) with the tables ``FastFis``
precomputes; each row is evaluated on its own, in a fixed order of operations, so a robot's
gains depend only on its four distances (not on the batch, the row's place in it, or the
CPU: no BLAS, no SIMD transcendental functions, no fastmath). Per row:

1. fuzzification: ``np.interp`` of the sampled input sets, as scikit-fuzzy does;
2. rule strengths ``weight × min`` over the clauses, and each output term's cut (max over
   the rules that conclude it);
3. the grid integrals of the aggregated output by inclusion–exclusion: per overlapping
   subset ``S`` of an output's terms a prefix-sum lookup of ``min(c_S, m_S)``, summed with
   the subset's sign in subset order;
4. the points where a cut line crosses its sampled term, spliced into the grid as
   scikit-fuzzy's ``interp_universe`` does, and the centroid (scikit-fuzzy's
   ``max(area, eps)`` divisor; the universe's midpoint where no rule of an output fired).
"""

from __future__ import annotations

import numpy as np

from fpfm_cli.runtime.kernels import kernel

EPS = np.finfo(float).eps


@kernel()
def mamdani(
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
    sub_out: np.ndarray,
    sub_sign: np.ndarray,
    sub_m: np.ndarray,
    sub_tables: np.ndarray,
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
    """Gains ``(n, 3)`` for inputs ``(n, 4)``.

    Inputs: ``in_grid`` ``(4, R)``, ``in_mu``/``in_slope`` ``(4, R, T_in)`` the sampled input
    sets and their slopes to the next grid point. Rules: ``clauses`` ``(rules, width)``
    indices ``v * T_in + t`` (short rules repeat a clause); ``cut_rules`` ``(3 T, depth)``
    rule indices padded with ``rules`` (a rule of strength 0). Subsets: ``sub_members``
    ``(G, width)`` term indices ``o * T + t``, ``sub_out``/``sub_sign`` ``(G,)`` their output
    and inclusion–exclusion sign, ``sub_m`` ``(G, R)`` the subset's ``min_S m_t`` sorted and
    ``sub_tables`` ``(G, R + 1, 4)`` its prefix sums (area, slope-area, moment,
    slope-moment). Crossings: column ``j`` is one side of term ``cross_terms[j]``,
    ``cross_keys[cross_start[j]:cross_start[j + 1]]`` its samples up to the peak (rising) or
    from the end back to the peak (falling), in which the cut is searched; a crossing lies
    in segment ``seg_min[j] ≤ s ≤ seg_max[j]``. Outputs: ``out_grid`` ``(3, R)``,
    ``out_mf`` ``(3, T, R)`` (padding terms all 0), ``mid`` ``(3,)`` the midpoints.

    Splicing nodes ``p_i`` into a grid segment adds piecewise-linear "hats" of heights
    ``δ_i = f(p_i) - chord(p_i)``: area ``δ_i (r_i - l_i) / 2`` and moment
    ``area × (l_i + p_i + r_i) / 3``, ``l_i``, ``r_i`` being the neighbouring nodes.
    """
    n, n_in = x.shape
    n_terms_in = in_mu.shape[2]
    n_rules, width = clauses.shape
    n_cuts, depth = cut_rules.shape
    n_sub, sub_width = sub_members.shape
    n_out, n_terms, res = out_mf.shape
    n_cols = cross_terms.shape[0]
    if n_in != lo.shape[0] or n_cuts != n_out * n_terms or sub_m.shape[0] != n_sub:
        raise ValueError("mamdani: inconsistent FIS tables")
    out = np.empty((n, n_out))
    mu = np.empty(n_in * n_terms_in)
    strength = np.empty(n_rules + 1)
    strength[n_rules] = 0.0  # the padding rule
    cuts = np.empty(n_cuts)
    area_sum = np.empty(n_out)
    moment_sum = np.empty(n_out)
    c_out = np.empty(n_cols, dtype=np.int64)
    c_seg = np.empty(n_cols, dtype=np.int64)
    c_frac = np.empty(n_cols)
    c_p = np.empty(n_cols)
    order = np.empty(n_cols, dtype=np.int64)
    for r in range(n):
        # -- 1. fuzzification: clip to the universe, then np.interp's segment and formula
        for i in range(n_in):
            v = min(max(x[r, i], lo[i]), hi[i])
            j = np.searchsorted(in_grid[i], v, side="right") - 1
            dx = v - in_grid[i, j]
            for t in range(n_terms_in):
                mu[i * n_terms_in + t] = in_slope[i, j, t] * dx + in_mu[i, j, t]
        # -- 2. rule strengths and cuts
        for k in range(n_rules):
            s = mu[clauses[k, 0]]
            for w in range(1, width):
                s = min(s, mu[clauses[k, w]])
            strength[k] = s * weights[k]
        for q in range(n_cuts):
            c = strength[cut_rules[q, 0]]
            for d in range(1, depth):
                c = max(c, strength[cut_rules[q, d]])
            cuts[q] = c
        # -- 3. grid integrals: Σ_S ±(area, moment) of min(c_S, m_S), in subset order
        area_sum[:] = 0.0
        moment_sum[:] = 0.0
        for g in range(n_sub):
            c = cuts[sub_members[g, 0]]
            for w in range(1, sub_width):
                c = min(c, cuts[sub_members[g, w]])
            k = np.searchsorted(sub_m[g], c, side="left")  # #(m_S < c)
            o = sub_out[g]
            area_sum[o] += sub_sign[g] * (sub_tables[g, k, 0] + c * sub_tables[g, k, 1])
            moment_sum[o] += sub_sign[g] * (sub_tables[g, k, 2] + c * sub_tables[g, k, 3])
        # -- 4a. the crossing points, sorted along each output's universe
        k = 0
        for j in range(n_cols):
            q = cross_terms[j]
            cut = cuts[q]
            pos = np.searchsorted(cross_keys[cross_start[j] : cross_start[j + 1]], cut, side="left")
            seg = pos - 1 if cross_rising[j] else res - 1 - pos
            if seg < seg_min[j] or seg > seg_max[j]:
                continue
            o = q // n_terms
            m0 = out_mf[o, q - o * n_terms, seg]
            c_out[k] = o
            c_seg[k] = seg
            c_frac[k] = (cut - m0) / (out_mf[o, q - o * n_terms, seg + 1] - m0)
            x0 = out_grid[o, seg]
            c_p[k] = x0 + c_frac[k] * (out_grid[o, seg + 1] - x0)
            order[k] = k
            k += 1
        for i in range(1, k):  # stable insertion sort by (output, segment, fraction)
            item = order[i]
            h = i
            while h > 0 and _after(order[h - 1], item, c_out, c_seg, c_frac):
                order[h] = order[h - 1]
                h -= 1
            order[h] = item
        # -- 4b. their hats, added per output in that order
        for i in range(k):
            a = order[i]
            o, seg, frac, p = c_out[a], c_seg[a], c_frac[a], c_p[a]
            f0 = fp = f1 = 0.0
            for t in range(n_terms):
                cut = cuts[o * n_terms + t]
                m0 = out_mf[o, t, seg]
                m1 = out_mf[o, t, seg + 1]
                f0 = max(f0, min(m0, cut))
                fp = max(fp, min((m1 - m0) * frac + m0, cut))
                f1 = max(f1, min(m1, cut))
            delta = fp - f0 - frac * (f1 - f0)
            left = out_grid[o, seg]
            right = out_grid[o, seg + 1]
            if i > 0 and c_out[order[i - 1]] == o and c_seg[order[i - 1]] == seg:
                left = c_p[order[i - 1]]
            if i + 1 < k and c_out[order[i + 1]] == o and c_seg[order[i + 1]] == seg:
                right = c_p[order[i + 1]]
            area = delta * (right - left) / 2
            area_sum[o] += area
            moment_sum[o] += area * (left + p + right) / 3
        # -- 4c. the centroid
        for o in range(n_out):
            fired = cuts[o * n_terms]
            for t in range(1, n_terms):
                fired = max(fired, cuts[o * n_terms + t])
            out[r, o] = moment_sum[o] / max(area_sum[o], EPS) if fired > 0 else mid[o]
    return out


@kernel()
def _after(a: int, b: int, c_out: np.ndarray, c_seg: np.ndarray, c_frac: np.ndarray) -> bool:
    """Crossing point ``a`` lies after ``b`` along the universes (output, segment, fraction)."""
    if c_out[a] != c_out[b]:
        return c_out[a] > c_out[b]
    if c_seg[a] != c_seg[b]:
        return c_seg[a] > c_seg[b]
    return c_frac[a] > c_frac[b]
