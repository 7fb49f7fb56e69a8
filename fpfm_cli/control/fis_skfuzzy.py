"""The FIS of Section 3.2 built with scikit-fuzzy's control API: the slow, trusted reference.

``ReferenceFis`` follows the same conventions as :class:`~fpfm_cli.control.fis.FastFis`:
inputs clipped to their universes, NaN rejected, and an output that no rule fired (which
scikit-fuzzy silently leaves out of ``simulation.output``) set to its universe's midpoint.
Each instance owns its ``ControlSystemSimulation``: not thread-safe, milliseconds per row.

A dropped rule group (``spec.drop``) is built the other way round from FastFis, which holds
the group's inputs: each clause on a held input tests a constant set, the clause's
membership at the free-space value (scikit-fuzzy's ``interp_membership``) over the whole
universe, so the input's value no longer matters.
"""

from __future__ import annotations

from functools import reduce
from operator import and_

import numpy as np
import skfuzzy as fuzz
from skfuzzy import control as ctrl

from fpfm_cli.config.fis import INPUT_NAMES, OUTPUT_NAMES, FisSpec, FuzzyVariable

_MF = {"trimf": fuzz.trimf, "trapmf": fuzz.trapmf}


def _add_terms(variable: ctrl.Antecedent | ctrl.Consequent, spec: FuzzyVariable) -> None:
    for name, mf in spec.sets.items():
        if mf.mf == "gaussmf":
            variable[name] = fuzz.gaussmf(variable.universe, *mf.params)
        else:
            variable[name] = _MF[mf.mf](variable.universe, mf.params)


FREE = "@free_space"  # suffix of a held input's constant sets


def _add_free_space_terms(variable: ctrl.Antecedent, value: float) -> None:
    """Beside each set of ``variable``, one constant at its membership at ``value``."""
    for name in list(variable.terms):
        mf = variable[name].mf
        level = fuzz.interp_membership(variable.universe, mf, value)
        variable[f"{name}{FREE}"] = np.full_like(mf, level)


class ReferenceFis:
    """scikit-fuzzy Mamdani system (min AND, min implication, max aggregation, centroid)."""

    def __init__(self, spec: FisSpec):
        self.spec = spec
        res = spec.resolution
        inputs = {}
        for name in INPUT_NAMES:
            inputs[name] = ctrl.Antecedent(spec.inputs[name].grid(res), name)
            _add_terms(inputs[name], spec.inputs[name])
        outputs = {}
        for name in OUTPUT_NAMES:
            outputs[name] = ctrl.Consequent(
                spec.outputs[name].grid(res), name, defuzzify_method="centroid"
            )
            _add_terms(outputs[name], spec.outputs[name])
        held = spec.held
        for name, value in held.items():
            _add_free_space_terms(inputs[name], value)
        self._rules = rules = [
            ctrl.Rule(
                reduce(
                    and_,
                    [
                        inputs[var][f"{term}{FREE}" if var in held else term]
                        for var, term in rule.if_.items()
                    ],
                ),
                [outputs[var][term] % float(rule.weight) for var, term in rule.then.items()],
            )
            for rule in spec.rules
        ]
        # an input no rule mentions is not part of the system: skfuzzy refuses a value for it
        self._used = [
            (i, name)
            for i, name in enumerate(INPUT_NAMES)
            if any(name in rule.if_ for rule in spec.rules)
        ]
        self._lo = np.array([spec.inputs[n].universe[0] for n in INPUT_NAMES])
        self._hi = np.array([spec.inputs[n].universe[1] for n in INPUT_NAMES])
        self._mid = {n: sum(spec.outputs[n].universe) / 2 for n in OUTPUT_NAMES}
        self._system = ctrl.ControlSystem(rules)
        self._sim = ctrl.ControlSystemSimulation(self._system)

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        """Gains ``(n, 3)`` for distances ``(n, 4)``, one scikit-fuzzy computation per row."""
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != len(INPUT_NAMES):
            raise ValueError(f"expected inputs of shape (n, 4), got {x.shape}")
        if np.isnan(x).any():
            raise ValueError("FIS input is NaN")
        x = np.clip(x, self._lo, self._hi)
        return np.array([self._evaluate_row(row) for row in x]).reshape(len(x), 3)

    __call__ = evaluate

    def firing(self, x: np.ndarray) -> np.ndarray:
        """Rule strengths ``(n, rules)`` for distances ``(n, 4)``: scikit-fuzzy's
        ``aggregate_firing`` of each rule times its weight (what its consequents are cut at)."""
        x = np.clip(np.asarray(x, dtype=float), self._lo, self._hi)
        # a simulation of its own that never flushes its per-input state within these rows
        sim = ctrl.ControlSystemSimulation(self._system, flush_after_run=len(x) + 1)
        out = np.empty((len(x), len(self._rules)))
        for k, row in enumerate(x):
            self._compute(sim, row)
            out[k] = [r.aggregate_firing[sim] for r in self._rules]
        return out * np.array([rule.weight for rule in self.spec.rules])

    def _compute(self, sim: ctrl.ControlSystemSimulation, row: np.ndarray) -> None:
        for i, name in self._used:
            sim.input[name] = float(row[i])
        sim.compute()

    def _evaluate_row(self, row: np.ndarray) -> list[float]:
        sim = self._sim
        # on a cache hit skfuzzy only overwrites the outputs it has, so a dropped output
        # would keep the previous row's value: start from an empty dict
        sim.output.clear()
        self._compute(sim, row)
        return [float(sim.output.get(name, self._mid[name])) for name in OUTPUT_NAMES]
