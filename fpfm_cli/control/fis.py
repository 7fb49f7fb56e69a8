"""A fast (numba-compiled) evaluator of the Mamdani FIS of Section 3.2.

See :mod:`fpfm_cli.config.fis` for the FIS as data and how the evaluation is defined.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from fpfm_cli.config.fis import INPUT_NAMES, OUTPUT_NAMES, FisSpec
from fpfm_cli.control import fis_kernel


class FastFis:
    """Mamdani evaluator of a :class:`FisSpec`, batched over robots (compiled with numba).

    Agrees with scikit-fuzzy's ``ControlSystemSimulation`` to rounding error (~1e-14);
    the memberships are bit-identical to its ``np.interp``.
    The grid part of the centroid integrals uses inclusion–exclusion: with
    ``h_t = min(c_t, m_t)``, ``max_t h_t = Σ_S ±min(c_S, m_S)`` over the subsets ``S`` of
    overlapping terms, ``c_S = min_S c_t``, ``m_S = min_S m_t``, and ``Σ_k w_k min(c, m_k)``
    is a prefix-sum lookup in ``m_S`` sorted, so the cost per row does not grow with the
    resolution. The points where a cut line crosses its term are then spliced into the few
    grid segments that hold them, as scikit-fuzzy does. The evaluation is in
    :mod:`fpfm_cli.control.fis_kernel`; this class builds its tables.

    Input terms are indexed ``v * T_in + t`` and output terms ``o * T + t`` (``T`` the most
    sets of any output; missing ones are all-zero padding).

    A dropped rule group (``spec.drop``) reads its inputs at their free-space values
    (``spec.held``): they are set before the kernel runs, so its clauses fire as they do in
    formation in free space whatever the robot sees.
    """

    def __init__(self, spec: FisSpec):
        self.spec = spec
        self._res = spec.resolution
        self._n_out_terms = max(len(spec.outputs[o].sets) for o in OUTPUT_NAMES)
        grids = np.array([spec.outputs[o].grid(self._res) for o in OUTPUT_NAMES])
        mfs = np.zeros((len(OUTPUT_NAMES), self._n_out_terms, self._res))
        for o, name in enumerate(OUTPUT_NAMES):
            for t, mf in enumerate(spec.outputs[name].sets.values()):
                mfs[o, t] = mf.sample(grids[o])
        self._mid = grids[:, [0, -1]].mean(axis=1)
        self._out_grid, self._out_mf = grids, mfs
        self._build_inputs(spec)
        self._build_rules(spec)
        self._build_subsets(grids, mfs)
        self._build_crossings(grids, mfs)

    # -- precomputation ----------------------------------------------------------------
    def _build_inputs(self, spec: FisSpec) -> None:
        """Per input and grid point ``x_j``: each term's ``m(x_j)`` and slope to ``x_{j+1}``
        (0 at the last point), to interpolate exactly as ``np.interp`` does."""
        res, variables = self._res, [spec.inputs[name] for name in INPUT_NAMES]
        self._lo = np.array([v.universe[0] for v in variables])
        self._hi = np.array([v.universe[1] for v in variables])
        # a dropped group's inputs: the kernel's clip to [lo, hi] with lo = hi = the held value
        # (clipped to its universe) gives that value whatever the robot measured
        for i, name in enumerate(INPUT_NAMES):
            if name in spec.held:
                self._lo[i] = self._hi[i] = min(max(spec.held[name], self._lo[i]), self._hi[i])
        self._n_in_terms = n_terms = max(len(v.sets) for v in variables)
        self._in_grid = grids = np.array([v.grid(res) for v in variables])  # (4, R)
        mfs = np.zeros((len(variables), res, n_terms))
        for i, var in enumerate(variables):
            for j, mf in enumerate(var.sets.values()):
                mfs[i, :, j] = mf.sample(grids[i])
        slopes = np.zeros_like(mfs)
        slopes[:, :-1] = np.diff(mfs, axis=1) / np.diff(grids, axis=1)[..., None]
        self._in_mu, self._in_slope = mfs, slopes

    def _build_rules(self, spec: FisSpec) -> None:
        """Clause indices into the memberships, weights, and the rules concluding each term
        (padded with the index ``len(rules)``: a rule of strength 0)."""

        def index(var: str, term: str) -> int:
            position = list(spec.inputs[var].sets).index(term)
            return INPUT_NAMES.index(var) * self._n_in_terms + position

        clauses = [[index(v, t) for v, t in rule.if_.items()] for rule in spec.rules]
        width = max(len(c) for c in clauses)
        self._clauses = np.array([c + c[:1] * (width - len(c)) for c in clauses])
        self._weights = np.array([rule.weight for rule in spec.rules])
        n_terms = self._n_out_terms
        concluding: list[list[int]] = [[] for _ in range(len(OUTPUT_NAMES) * n_terms)]
        for r, rule in enumerate(spec.rules):
            for out, term in rule.then.items():
                t = list(spec.outputs[out].sets).index(term)
                concluding[OUTPUT_NAMES.index(out) * n_terms + t].append(r)
        depth = max(len(rs) for rs in concluding)
        padded = [rs + [len(spec.rules)] * (depth - len(rs)) for rs in concluding]
        self._cut_rules = np.array(padded)  # (terms, depth)

    def _build_subsets(self, grids: np.ndarray, mfs: np.ndarray) -> None:
        """Prefix sums giving ``Σ_k w_k min(c, m_S[k])`` (area and moment weights ``w``)."""
        n_out, n_terms, res = mfs.shape
        seg = np.diff(grids, axis=1)
        weights = np.zeros((n_out, 2, res))  # trapezoid rule for ∫ f and ∫ x f
        weights[:, 0, :-1] += seg / 2
        weights[:, 0, 1:] += seg / 2
        weights[:, 1, :-1] += seg * (2 * grids[:, :-1] + grids[:, 1:]) / 6
        weights[:, 1, 1:] += seg * (grids[:, :-1] + 2 * grids[:, 1:]) / 6
        members, signs, sorted_m, tables = [], [], [], []
        for o, name in enumerate(OUTPUT_NAMES):
            size = len(self.spec.outputs[name].sets)
            for subset in (s for k in range(1, size + 1) for s in combinations(range(size), k)):
                m = mfs[o, list(subset)].min(axis=0)
                if not m.any():
                    continue
                order = np.argsort(m, kind="stable")
                m, w = m[order], weights[o][:, order]
                table = np.zeros((res + 1, 4))
                table[1:, 0::2] = np.cumsum(w * m, axis=1).T  # Σ_{m_k < c} w_k m_k
                table[:, 1::2] = w.sum(axis=1) - np.cumsum(np.pad(w, ((0, 0), (1, 0))), axis=1).T
                sorted_m.append(m)
                members.append([o * n_terms + t for t in subset])
                signs.append((o, (-1.0) ** (len(subset) + 1)))
                tables.append(table)
        width = max(len(m) for m in members)
        self._sub_members = np.array([m + m[:1] * (width - len(m)) for m in members])
        self._sub_out = np.array([o for o, _ in signs], dtype=np.int64)
        self._sub_sign = np.array([sign for _, sign in signs])
        self._sub_m = np.array(sorted_m)  # (G, R)
        self._sub_tables = np.array(tables)  # (G, R + 1, 4)

    def _build_crossings(self, grids: np.ndarray, mfs: np.ndarray) -> None:
        """Search keys for where a cut line crosses the rising/falling side of a sampled term
        (every MF here is unimodal), and the segments such a crossing can lie in."""
        n_out, n_terms, res = mfs.shape
        flat = mfs.reshape(n_out * n_terms, res)
        peak = flat.argmax(axis=1)  # the first maximum
        top = flat.max(axis=1)
        # columns: the (term, side) pairs a cut line can cross
        terms, side = np.nonzero(np.stack([peak > 0, flat[:, -1] < top], axis=1))
        peak = peak[terms]
        # column j's keys, ascending: the rising side, or the falling side reversed
        keys = [
            flat[q, : k + 1] if s == 0 else flat[q, k:][::-1]
            for q, s, k in zip(terms, side, peak, strict=True)
        ]
        self._cross_terms = terms
        self._cross_rising = side == 0
        self._cross_start = np.cumsum([0] + [len(k) for k in keys])
        self._cross_keys = np.concatenate(keys)
        # rising: segment = (first index with m >= cut) - 1, valid in [0, peak - 1];
        # falling: segment = last index with m >= cut = R - 1 - #(m < cut), in [peak, R - 2]
        self._seg_min = np.where(side == 0, 0, peak)
        self._seg_max = np.where(side == 0, peak - 1, res - 2)

    # -- evaluation ------------------------------------------------------------------
    def evaluate(self, x: np.ndarray) -> np.ndarray:
        """Gains ``(n, 3)`` [k_tar, k_obs, k_form] for distances ``(n, 4)`` [d_tar, d_obs,
        d_neb1, d_neb2]; inputs are clipped to their universes (``inf`` → upper end), a
        dropped group's held at free space."""
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != len(INPUT_NAMES):
            raise ValueError(f"expected inputs of shape (n, 4), got {x.shape}")
        if x.size and np.isnan(x.min()):
            raise ValueError("FIS input is NaN")
        return fis_kernel.mamdani(
            np.ascontiguousarray(x),
            self._lo,
            self._hi,
            self._in_grid,
            self._in_mu,
            self._in_slope,
            self._clauses,
            self._weights,
            self._cut_rules,
            self._sub_members,
            self._sub_out,
            self._sub_sign,
            self._sub_m,
            self._sub_tables,
            self._cross_terms,
            self._cross_rising,
            self._cross_start,
            self._cross_keys,
            self._seg_min,
            self._seg_max,
            self._out_grid,
            self._out_mf,
            self._mid,
        )

    __call__ = evaluate

    def evaluate_one(
        self, d_tar: float, d_obs: float, d_neb1: float, d_neb2: float
    ) -> dict[str, float]:
        """One robot's gains by name."""
        out = self.evaluate(np.array([[d_tar, d_obs, d_neb1, d_neb2]]))[0]
        return dict(zip(OUTPUT_NAMES, out.tolist(), strict=True))
