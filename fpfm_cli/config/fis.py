"""The Mamdani FIS of Section 3.2 as data: its schema, the default sets and rules, overrides.

The FIS (Section 3.2, rules in Figure 4) maps the four distances ``d_tar``, ``d_obs``,
``d_neb1``, ``d_neb2`` to the potential-field gains ``k_tar``, ``k_obs``, ``k_form`` of
Eq. (4) with min AND, min implication, max aggregation and centroid defuzzification.

:class:`FastFis` computes exactly what scikit-fuzzy's ``ControlSystemSimulation``
computes (see :mod:`fpfm_cli.control.fis_skfuzzy`), batched over robots:

* every membership function is sampled on ``resolution`` points of its universe and an
  input's membership is the linear interpolation of those samples (``np.interp``);
* a rule fires with ``weight × min`` over its clauses; a term's cut is the max over the
  rules that conclude it;
* the aggregated output ``max_t min(cut_t, mf_t)`` is sampled on the universe plus the
  points where a cut line crosses its sampled term, and its centroid is that of the
  piecewise-linear curve through those points;
* an output none of whose rules fired (all its cuts 0) takes the midpoint of its universe,
  as MATLAB does (scikit-fuzzy drops such an output).

Where every rule of an output fires below ~1e-9 (a Gaussian input set's far tail),
scikit-fuzzy's own crossing points lose precision (the cut is close to the rounding of
``1 - p``) and the two drift apart, by roughly ``1e-18 / cut``; both then divide by
``max(area, eps)`` as scikit-fuzzy does.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from itertools import pairwise
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError
from pydantic_core.core_schema import ValidationInfo

from fpfm_cli.config.base import Finite

INPUT_NAMES = ("d_tar", "d_obs", "d_neb1", "d_neb2")
OUTPUT_NAMES = ("k_tar", "k_obs", "k_form")
# The rule groups, by the inputs their clauses read (Figure 2's panels: (a) d_tar, (b) d_obs,
# (c) d_neb1 and d_neb2; Figure 4's rules 1-3, 4-6 and 7-12).
RULE_GROUPS: dict[str, tuple[str, ...]] = {
    "target": ("d_tar",),
    "obstacle": ("d_obs",),
    "neighbour": ("d_neb1", "d_neb2"),
}
NO_DROP = "none"
MAX_OUTPUT_SETS = 8  # FastFis precomputes every overlapping subset of an output's sets


_PARAM_FORMS = {"trimf": "[a, b, c]", "trapmf": "[a, b, c, d]", "gaussmf": "[mean, sigma]"}


class MembershipFunction(BaseModel):
    """One fuzzy set: a scikit-fuzzy membership-function name and its parameters."""

    model_config = ConfigDict(extra="forbid")

    mf: Literal["trimf", "trapmf", "gaussmf"] = Field(description="scikit-fuzzy's generator")
    params: list[Finite] = Field(
        description="trimf [a, b, c], trapmf [a, b, c, d] (non-decreasing), gaussmf [mean, sigma]"
    )

    @field_validator("params")
    @classmethod
    def _check_params(cls, params: list[float], info: ValidationInfo) -> list[float]:
        mf = info.data.get("mf")
        if mf is None:
            return params
        form = _PARAM_FORMS[mf]
        if len(params) != len(form.split(",")):
            raise PydanticCustomError(
                "mf_params",
                "{n} parameters {form} for {mf}",
                {"mf": mf, "form": form, "n": len(form.split(","))},
            )
        if mf == "gaussmf":
            if params[1] <= 0:
                raise PydanticCustomError("mf_params", "gaussmf [mean, sigma] with sigma > 0")
        elif any(b < a for a, b in pairwise(params)):
            raise PydanticCustomError(
                "mf_params",
                "{mf} breakpoints {form} in non-decreasing order",
                {"mf": mf, "form": form},
            )
        elif params[0] == params[-1]:
            raise PydanticCustomError(
                "mf_params",
                "{mf} breakpoints with first < last (a set of non-zero width)",
                {"mf": mf},
            )
        return params

    def sample(self, x: np.ndarray) -> np.ndarray:
        """Membership on the points ``x``, computed as scikit-fuzzy's generator of that name."""
        if self.mf == "gaussmf":  # libm's exp, element by element: the same bits on any CPU
            mean, sigma = self.params
            z = (x - mean) ** 2.0 / (2 * sigma**2.0)
            return np.array([math.exp(-v) for v in z.tolist()])
        if self.mf == "trimf":
            return _trimf(x, *self.params)
        a, b, c, d = self.params
        y = np.ones(len(x))
        y[x <= b] = _trimf(x[x <= b], a, b, b)
        y[x >= c] = _trimf(x[x >= c], c, c, d)
        y[(x < a) | (x > d)] = 0.0
        return y


def _trimf(x: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    """``skfuzzy.trimf`` operation for operation (so the samples are bit-identical)."""
    y = np.zeros(len(x))
    if a != b:
        left = (a < x) & (x < b)
        y[left] = (x[left] - a) / float(b - a)
    if b != c:
        right = (b < x) & (x < c)
        y[right] = (c - x[right]) / float(c - b)
    y[x == b] = 1
    return y


class FuzzyVariable(BaseModel):
    """A universe of discourse ``(lo, hi)`` and its named fuzzy sets."""

    model_config = ConfigDict(extra="forbid")

    universe: tuple[Finite, Finite] = Field(
        description="lo, hi: the range (an input outside it is clipped to it; an output is a "
        "centroid within it)"
    )
    sets: dict[str, MembershipFunction] = Field(
        min_length=1, description="set name -> membership function"
    )

    @field_validator("universe")
    @classmethod
    def _check_universe(cls, universe: tuple[float, float]) -> tuple[float, float]:
        if not universe[0] < universe[1]:
            raise PydanticCustomError("universe", "a universe [lo, hi] with lo < hi")
        return universe

    def grid(self, resolution: int) -> np.ndarray:
        """The sampled universe, as scikit-fuzzy's Antecedent/Consequent hold it."""
        return np.linspace(*self.universe, resolution)


class Rule(BaseModel):
    """``If (var is set) and … then (out is set) … (weight)``: one line of Figure 4."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True, serialize_by_alias=True)

    if_: dict[str, str] = Field(
        alias="if", min_length=1, description="input -> set, joined by AND (min)"
    )
    then: dict[str, str] = Field(min_length=1, description="output -> set")
    weight: float = Field(1.0, gt=0, le=1, description="scales the rule's firing strength")

    def showrule(self, number: int) -> str:
        """MATLAB ``showrule`` style, as printed in Figure 4."""
        cond = " and ".join(f"({var} is {term})" for var, term in self.if_.items())
        then = "".join(f"({var} is {term})" for var, term in self.then.items())
        return f"{number}. If {cond} then {then} ({self.weight:g})"


def dropped_groups(drop: str) -> tuple[str, ...]:
    """The rule groups of a ``drop`` setting (``none``, or groups joined by ``+``)."""
    return () if drop == NO_DROP else tuple(drop.split("+"))


def drop_setting(groups: Iterable[str]) -> str:
    """The ``drop`` setting of ``groups``: in :data:`RULE_GROUPS` order, each once."""
    chosen = set(groups)
    return "+".join(g for g in RULE_GROUPS if g in chosen) or NO_DROP


class FisSpec(BaseModel):
    """The whole FIS: four inputs, three outputs, the rules and the sampling resolution, and
    the rule groups dropped (held at free space)."""

    model_config = ConfigDict(extra="forbid")

    inputs: dict[str, FuzzyVariable] = Field(description="d_tar, d_obs, d_neb1, d_neb2 (m)")
    outputs: dict[str, FuzzyVariable] = Field(description="k_tar, k_obs, k_form")
    rules: list[Rule] = Field(min_length=1, description="Figure 4's rules, in order")
    resolution: int = Field(1001, ge=101, le=100_001, description="samples of each universe")
    drop: str = Field(
        NO_DROP,
        description="rule groups that no longer tune (an ablation): none, or target (d_tar),"
        " obstacle (d_obs), neighbour (d_neb1, d_neb2) joined by + (obstacle+neighbour; a list"
        " also); their clauses read their inputs at free_space",
    )
    free_space: dict[str, Finite] | None = Field(
        None,
        description="the inputs in formation in free space, where a dropped group's inputs are"
        " held and the baseline's fis_free_space gains are read; derived: d_tar 0, d_obs the"
        " top of its universe, d_neb1 and d_neb2 r_form [m]",
    )

    @field_validator("drop", mode="before")
    @classmethod
    def _check_drop(cls, drop: Any) -> str:
        if isinstance(drop, str):
            groups: Any = list(dropped_groups(drop))
        else:
            groups = drop if isinstance(drop, list | tuple) else [drop]
        if not all(isinstance(g, str) and g in RULE_GROUPS for g in groups):
            raise PydanticCustomError(
                "drop",
                "none, or rule groups {groups} joined by + (or a list of them)",
                {"groups": ", ".join(RULE_GROUPS)},
            )
        return drop_setting(groups)

    @model_validator(mode="after")
    def _check_consistency(self) -> FisSpec:
        errors = [
            *_variable_errors("inputs", self.inputs, INPUT_NAMES),
            *_variable_errors("outputs", self.outputs, OUTPUT_NAMES),
            *_empty_set_errors(self),
            *_rule_errors(self),
            *_free_space_errors(self),
        ]
        if errors:
            raise ValidationError.from_exception_data("FisSpec", errors)
        return self

    @property
    def held(self) -> dict[str, float]:
        """The inputs the dropped groups hold, each at its free-space value."""
        assert self.free_space is not None or self.drop == NO_DROP  # checked when validated
        return {
            name: self.free_space[name]  # type: ignore[index]
            for group in dropped_groups(self.drop)
            for name in RULE_GROUPS[group]
        }


def _error(loc: tuple[str | int, ...], message: str, found: Any) -> InitErrorDetails:
    return InitErrorDetails(type=PydanticCustomError("fis", message), loc=loc, input=found)


def _variable_errors(
    section: str, variables: dict[str, FuzzyVariable], needed: tuple[str, ...]
) -> list[InitErrorDetails]:
    expected = ", ".join(needed)
    errors = [
        _error((section, name), f"one of the {section} {expected}", name)
        for name in variables
        if name not in needed
    ]
    errors += [
        _error((section,), f"the {section} {expected} (the controller needs all)", list(variables))
        for name in needed
        if name not in variables
    ][:1]
    if section == "outputs":
        errors += [
            _error((section, name, "sets"), f"at most {MAX_OUTPUT_SETS} sets per output", n)
            for name, var in variables.items()
            if (n := len(var.sets)) > MAX_OUTPUT_SETS
        ]
    return errors


def _empty_set_errors(spec: FisSpec) -> list[InitErrorDetails]:
    errors = []
    for section, variables in (("inputs", spec.inputs), ("outputs", spec.outputs)):
        for name, var in variables.items():
            x = var.grid(spec.resolution)
            errors += [
                _error(
                    (section, name, "sets", set_name),
                    f"a set that is not 0 on the whole universe {list(var.universe)}",
                    mf.params,
                )
                for set_name, mf in var.sets.items()
                if not mf.sample(x).any()
            ]
    return errors


def _free_space_errors(spec: FisSpec) -> list[InitErrorDetails]:
    if spec.free_space is None:
        if spec.drop == NO_DROP:
            return []
        return [_error(("free_space",), "the inputs' free-space values to drop rules", None)]
    names = ", ".join(INPUT_NAMES)
    if sorted(spec.free_space) != sorted(INPUT_NAMES):
        return [_error(("free_space",), f"a value for each of {names}", spec.free_space)]
    return []


def _rule_errors(spec: FisSpec) -> list[InitErrorDetails]:
    section = {"if": "inputs", "then": "outputs"}
    errors = []
    for i, rule in enumerate(spec.rules):
        for part, variables, clauses in (
            ("if", spec.inputs, rule.if_),
            ("then", spec.outputs, rule.then),
        ):
            for name, term in clauses.items():
                loc = ("rules", i, part, name)
                if name not in variables:
                    known = ", ".join(variables)
                    errors.append(_error(loc, f"a variable of the {section[part]} ({known})", name))
                elif term not in variables[name].sets:
                    known = ", ".join(variables[name].sets)
                    errors.append(_error(loc, f"a set of {name} ({known})", term))
    return errors


def _trap(a: float, b: float, c: float, d: float) -> MembershipFunction:
    return MembershipFunction(mf="trapmf", params=[a, b, c, d])


def _tri(a: float, b: float, c: float) -> MembershipFunction:
    return MembershipFunction(mf="trimf", params=[a, b, c])


def _variable(lo: float, hi: float, **sets: MembershipFunction) -> FuzzyVariable:
    return FuzzyVariable(universe=(lo, hi), sets=sets)


def _neighbour_distance(r: float) -> FuzzyVariable:
    return _variable(
        0.0,
        2 * r,
        Danger=_trap(0.0, 0.0, 0.4 * r, 0.8 * r),
        Swarm=_tri(0.6 * r, r, 1.4 * r),
        Remote=_trap(1.2 * r, 1.6 * r, 2 * r, 2 * r),
    )


def _small_medium_large() -> FuzzyVariable:
    return _variable(
        0.0, 1.0, S=_trap(0, 0, 0.1, 0.3), M=_tri(0.25, 0.5, 0.75), L=_trap(0.7, 0.9, 1, 1)
    )


def _rule(if_: dict[str, str], **then: str) -> Rule:
    return Rule(if_=if_, then=then)


def _target_distance(r_tar: float) -> FuzzyVariable:
    """d_tar: Target is where d_tar < r_tar (Eq. (1)'s proportional region), Nearby beyond it,
    Remote from 2 r_tar; universe [0, max(1, 3 r_tar)] m."""
    r = r_tar
    top = max(1.0, 3 * r)
    return _variable(
        0.0,
        top,
        Target=_trap(0.0, 0.0, 0.5 * r, r),
        Nearby=_trap(0.5 * r, r, 1.5 * r, 2 * r),
        Remote=_trap(1.5 * r, 2 * r, top, top),
    )


def _obstacle_distance(r_obs: float) -> FuzzyVariable:
    """d_obs: Safety from r_obs on (an obstacle beyond the detecting range r^O of Eq. (2) is not
    detected), Caution below it, Danger in the lower half of [lo, r_obs]; universe
    [min(0.1, r_obs / 2), max(0.5, r_obs)] m (the paper's 0.1-0.5, read as metres)."""
    lo, hi = min(0.1, 0.5 * r_obs), max(0.5, r_obs)
    w = r_obs - lo
    return _variable(
        lo,
        hi,
        Danger=_trap(lo, lo, lo + 0.25 * w, lo + 0.5 * w),
        Caution=_tri(lo + 0.25 * w, lo + 0.5 * w, r_obs),
        Safety=_trap(lo + 0.5 * w, r_obs, hi, hi),
    )


def _obstacle_distance_paper() -> FuzzyVariable:
    """d_obs on the paper's universe [0.1, 0.5] m whatever r_obs, in thirds: Danger full to
    0.2 m and gone at 0.3 m, Caution peaking at 0.3 m, Safety full from 0.4 m
    (docs/reconstruction.md, "Where d_obs falls")."""
    return _variable(
        0.1,
        0.5,
        Danger=_trap(0.1, 0.1, 0.2, 0.3),
        Caution=_tri(0.2, 0.3, 0.4),
        Safety=_trap(0.3, 0.4, 0.5, 0.5),
    )


D_OBS_SETS = {  # controller.fis.d_obs_sets: where d_obs's sets sit
    "paper_universe": lambda r_obs: _obstacle_distance_paper(),  # fixed on [0.1, 0.5] m
    "scaled": _obstacle_distance,  # scaled to r_obs
}
D_OBS_DEFAULT = "paper_universe"  # docs/reconstruction.md, "Where d_obs falls"


def default_fis(
    r_form: float, r_tar: float = 0.3, r_obs: float = 0.3, d_obs_sets: str = D_OBS_DEFAULT
) -> FisSpec:
    """fpfm's default FIS (docs/reconstruction.md, "FIS") with the 12 rules of Figure 4.

    The inputs' sets sit where the paper puts them: d_tar's from ``r_tar`` (r^T, "Target ... as
    determined by r^T"), d_obs's on the paper's universe, 0.1-0.5 m "according to the ... LiDAR
    sensor" whatever r_obs (``d_obs_sets``, a key of :data:`D_OBS_SETS`: ``"scaled"`` scales
    them to ``r_obs``, the detecting range r^O, instead), d_neb1/d_neb2's from ``r_form``
    (r^F, "Swarm ... within the required range r^F") on ``[0, 2 r_form]``.
    """
    for name, value in (("r_form", r_form), ("r_tar", r_tar), ("r_obs", r_obs)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive finite distance, got {value!r}")
    # The breakpoints' shapes are fpfm's choice: the paper's Figures 2-3 that drew them did not
    # survive. The set names, d_obs's extent and the rules are the paper's.
    inputs = {
        "d_tar": _target_distance(float(r_tar)),
        "d_obs": D_OBS_SETS[d_obs_sets](float(r_obs)),
        "d_neb1": _neighbour_distance(float(r_form)),
        "d_neb2": _neighbour_distance(float(r_form)),
    }
    outputs = {
        "k_tar": _variable(
            0.0,
            1.0,
            S=_tri(0, 0.15, 0.3),
            M=_tri(0.25, 0.45, 0.65),
            L=_tri(0.5, 0.7, 0.9),
            VL=_trap(0.8, 0.95, 1, 1),
        ),
        "k_obs": _small_medium_large(),
        "k_form": _small_medium_large(),
    }
    rules = [  # Figure 4, rules 1-12 (the paper's "V.L" is spelled "VL")
        _rule({"d_tar": "Target"}, k_tar="M"),
        _rule({"d_tar": "Nearby"}, k_tar="L"),
        _rule({"d_tar": "Remote"}, k_tar="VL", k_obs="S", k_form="S"),
        _rule({"d_obs": "Danger"}, k_tar="S", k_obs="L", k_form="S"),
        _rule({"d_obs": "Caution"}, k_obs="M"),
        _rule({"d_obs": "Safety"}, k_obs="S"),
        _rule({"d_neb1": "Danger"}, k_tar="S", k_obs="S", k_form="L"),
        _rule({"d_neb1": "Swarm"}, k_form="S"),
        _rule({"d_neb1": "Remote"}, k_form="M"),
        _rule({"d_neb2": "Danger"}, k_tar="S", k_obs="S", k_form="L"),
        _rule({"d_neb2": "Swarm"}, k_form="S"),
        _rule({"d_neb2": "Remote"}, k_form="M"),
    ]
    spec = FisSpec(inputs=inputs, outputs=outputs, rules=rules)
    return spec.model_copy(update={"free_space": free_space(spec, r_form)})


def free_space(spec: FisSpec, r_form: float) -> dict[str, float]:
    """The inputs in formation in free space: on target (d_tar = 0), no obstacle in range
    (d_obs at the top of its universe, where an unseen obstacle's ``inf`` is clipped to) and
    both neighbours at ``r_form``, the state the robots spend most of a run in."""
    top = float(spec.inputs["d_obs"].universe[1])
    return {"d_tar": 0.0, "d_obs": top, "d_neb1": float(r_form), "d_neb2": float(r_form)}


def dropping(spec: FisSpec, *groups: str) -> FisSpec:
    """``spec`` with the rule groups ``groups`` dropped as well."""
    drop = drop_setting([*dropped_groups(spec.drop), *groups])
    return FisSpec.model_validate({**spec_to_dict(spec), "drop": drop})


def spec_to_dict(spec: FisSpec) -> dict[str, Any]:
    """JSON-ready form (rules show ``if``/``then``); ``FisSpec.model_validate`` rebuilds it."""
    return spec.model_dump(mode="json", by_alias=True)


def resolve_fis(
    override: dict[str, Any] | None, r_form: float, r_tar: float = 0.3, r_obs: float = 0.3
) -> FisSpec:
    """The default FIS for ``r_form``, ``r_tar``, ``r_obs`` with a config's ``controller.fis``
    section applied.

    ``d_obs_sets`` picks the default d_obs sets (:data:`D_OBS_SETS`: ``paper_universe``, the
    default, or ``scaled``), ``inputs``/``outputs`` replace the variables they name (whole),
    ``rules`` replaces the rule list, ``resolution`` the resolution, ``drop`` the dropped
    rule groups; ``free_space`` is derived from the FIS in force unless given. Errors are a pydantic
    ``ValidationError`` with ``loc`` relative to the fis section.
    """
    if override is None:
        return FisSpec.model_validate(spec_to_dict(default_fis(r_form, r_tar, r_obs)))
    if not isinstance(override, dict):
        return FisSpec.model_validate(override)  # raises: not a mapping
    override = dict(override)
    placement = override.pop("d_obs_sets", D_OBS_DEFAULT)
    if not isinstance(placement, str) or placement not in D_OBS_SETS:
        expected = " or ".join(D_OBS_SETS)
        error = _error(("d_obs_sets",), f"one of {expected}", placement)
        raise ValidationError.from_exception_data("FisSpec", [error])
    merged = spec_to_dict(default_fis(r_form, r_tar, r_obs, placement))
    for key, value in override.items():
        if key in ("inputs", "outputs") and isinstance(value, dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    spec = FisSpec.model_validate(merged)
    if "free_space" in override:
        return spec
    return spec.model_copy(update={"free_space": free_space(spec, r_form)})  # of its d_obs
