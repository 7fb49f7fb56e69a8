"""The FIS of Section 3.2 (rules of Figure 4): FastFis against scikit-fuzzy, closed forms,
properties, validation messages, and the ``fpfm fis`` commands."""

from __future__ import annotations

import copy
import json
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
import skfuzzy as fuzz
from hypothesis import HealthCheck, given, reject, settings
from hypothesis import strategies as st
from pydantic import ValidationError
from typer.testing import CliRunner

from fpfm_cli.cli.fis import fis_app
from fpfm_cli.config.fis import (
    INPUT_NAMES,
    OUTPUT_NAMES,
    RULE_GROUPS,
    FisSpec,
    MembershipFunction,
    default_fis,
    dropping,
    resolve_fis,
    spec_to_dict,
)
from fpfm_cli.control.fis import FastFis
from fpfm_cli.control.fis_skfuzzy import ReferenceFis

pytestmark = pytest.mark.filterwarnings(  # scikit-fuzzy 0.5.0 on numpy >= 2.4
    "ignore:Passing more than 2 positional arguments:DeprecationWarning"
)
R_FORM = 0.5
DEFAULT = default_fis(R_FORM)
FAST = FastFis(DEFAULT)


def gauss(mean: float, sigma: float) -> dict:
    return {"mf": "gaussmf", "params": [mean, sigma]}


def tri(a: float, b: float, c: float) -> dict:
    return {"mf": "trimf", "params": [a, b, c]}


def trap(a: float, b: float, c: float, d: float) -> dict:
    return {"mf": "trapmf", "params": [a, b, c, d]}


def rule(if_: dict, then: dict, weight: float = 1.0) -> dict:
    return {"if": if_, "then": then, "weight": weight}


def random_inputs(spec: FisSpec, n: int, seed: int) -> np.ndarray:
    """Inputs across and beyond the universes: uniform, breakpoints, ends, ±inf."""
    rng = np.random.default_rng(seed)
    columns = []
    for name in INPUT_NAMES:
        var = spec.inputs[name]
        lo, hi = var.universe
        span = hi - lo
        column = rng.uniform(lo - 0.2 * span, hi + 0.2 * span, n)
        special = [p for mf in var.sets.values() for p in mf.params]
        special += [lo, hi, lo - 0.05, hi + 1.0, np.inf, -np.inf]
        pick = rng.random(n) < 0.3
        column[pick] = rng.choice(special, pick.sum())
        columns.append(column)
    return np.column_stack(columns)


def _reference(spec_and_rows: tuple[dict, np.ndarray]) -> np.ndarray:
    spec, rows = spec_and_rows
    return ReferenceFis(FisSpec.model_validate(spec)).evaluate(rows)


def reference_parallel(spec: FisSpec, x: np.ndarray) -> np.ndarray:
    """ReferenceFis over ``x`` in worker processes: scikit-fuzzy takes ~5 ms per row."""
    workers = max(1, min(4, os.cpu_count() or 1))
    chunks = np.array_split(x, workers)
    with ProcessPoolExecutor(workers) as pool:
        parts = pool.map(_reference, [(spec_to_dict(spec), c) for c in chunks])
        return np.vstack(list(parts))


# -- FastFis agrees with scikit-fuzzy -------------------------------------------------------


def test_fast_matches_skfuzzy_on_5000_inputs_at_resolution_1001():
    """Default FIS, resolution 1001: every output of 5,000 rows within 1e-9 (asked: 1e-3)."""
    assert DEFAULT.resolution == 1001
    x = random_inputs(DEFAULT, 5000, seed=2020)
    assert np.isinf(x).any() and (x < 0).any()
    diff = np.abs(FAST.evaluate(x) - reference_parallel(DEFAULT, x))
    assert diff.max() < 1e-9, diff.max(axis=0)


MODIFIED = {
    "inputs": {
        "d_obs": {
            "universe": [0.1, 0.5],
            "sets": {
                "Danger": gauss(0.1, 0.06),
                "Caution": gauss(0.27, 0.05),
                "Safety": trap(0.3, 0.45, 0.5, 0.5),
            },
        },
    },
    "outputs": {
        "k_tar": {
            "universe": [0, 1],
            "sets": {
                "S": gauss(0.2, 0.08),
                "M": gauss(0.45, 0.1),
                "L": tri(0.5, 0.7, 0.9),
                "VL": trap(0.8, 0.95, 1, 1),
            },
        },
        "k_obs": {  # S2 is S moved by a fraction of a grid step: crossings share segments
            "universe": [0, 2],
            "sets": {
                "S": tri(0.2, 0.8, 1.4),
                "S2": tri(0.2003, 0.8, 1.4007),
                "M": tri(0.2, 0.8, 1.4),
                "L": gauss(1.5, 0.3),
            },
        },
    },
    "rules": [
        rule({"d_tar": "Target", "d_obs": "Safety"}, {"k_tar": "M", "k_obs": "S"}, 0.7),
        rule({"d_tar": "Nearby"}, {"k_tar": "L", "k_obs": "S2"}),
        rule({"d_tar": "Remote", "d_neb1": "Remote"}, {"k_tar": "VL", "k_obs": "M"}, 0.4),
        rule({"d_obs": "Danger"}, {"k_tar": "S", "k_obs": "L"}),
        rule({"d_obs": "Caution"}, {"k_obs": "M", "k_tar": "S"}, 0.9),
        rule(
            {"d_neb1": "Danger", "d_obs": "Caution", "d_tar": "Nearby"},
            {"k_obs": "S2", "k_form": "L"},
        ),
    ],
    "resolution": 201,
}


def test_fast_matches_skfuzzy_for_gaussians_weights_and_sparse_rules():
    """Gaussian sets, rule weights, AND of clauses, near-duplicate sets, an output that
    rarely fires (k_form: midpoint otherwise), another universe, resolution 201."""
    spec = resolve_fis(MODIFIED, R_FORM)
    x = random_inputs(spec, 400, seed=7)
    fast = FastFis(spec).evaluate(x)
    np.testing.assert_allclose(fast, ReferenceFis(spec).evaluate(x), rtol=0, atol=1e-9)
    assert (fast[:, 2] == 0.5).mean() > 0.5  # k_form: no rule fired in most rows


def test_fast_matches_skfuzzy_when_crossings_share_a_segment():
    """B is A moved by 0.4 grid steps, A2 is A: near d_obs = 0.2056, where Danger and
    Caution are equal, the cut lines cross A and B in one grid segment, and A and A2 at
    the very same point (scikit-fuzzy's union of points drops the duplicate)."""
    sets = {"A": tri(0.2, 0.5, 0.8), "B": tri(0.2004, 0.5, 0.8), "A2": tri(0.2, 0.5, 0.8)}
    rules = [
        rule({"d_obs": "Danger"}, {"k_obs": "A"}),
        rule({"d_obs": "Caution"}, {"k_obs": "B"}),
        rule({"d_obs": "Danger"}, {"k_obs": "A2"}),
    ]
    spec = resolve_fis(
        {"outputs": {"k_obs": {"universe": [0, 1], "sets": sets}}, "rules": rules}, R_FORM
    )
    d_obs = np.linspace(0.2, 0.21, 81)
    x = np.column_stack([np.full(81, 0.5), d_obs, np.full(81, 0.5), np.full(81, 0.5)])
    danger, caution = (0.25 - d_obs) / 0.1, (d_obs - 0.15) / 0.125
    same_segment = np.floor((0.2 + danger * 0.3) * 1000) == np.floor(
        (0.2004 + caution * 0.2996) * 1000
    )
    assert same_segment.sum() >= 3
    fast, ref = FastFis(spec).evaluate(x), ReferenceFis(spec).evaluate(x)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12)


def test_sampled_membership_functions_are_skfuzzys():
    """trimf/trapmf bit for bit; gaussmf to an ulp or two (libm's exp, not numpy's SIMD exp,
    so that the samples are the same on every CPU)."""
    x = np.linspace(-0.3, 1.3, 1601)
    rng = np.random.default_rng(3)
    for _ in range(50):
        a, b, c, d = np.sort(rng.uniform(-0.2, 1.2, 4))
        cases = [
            (MembershipFunction(mf="trimf", params=[a, b, c]), fuzz.trimf(x, [a, b, c])),
            (MembershipFunction(mf="trapmf", params=[a, b, c, d]), fuzz.trapmf(x, [a, b, c, d])),
            (MembershipFunction(mf="gaussmf", params=[a, d - a]), fuzz.gaussmf(x, a, d - a)),
        ]
        for mf, expected in cases[:2]:
            np.testing.assert_array_equal(mf.sample(x), expected)
        gauss, expected = cases[2]
        np.testing.assert_allclose(gauss.sample(x), expected, rtol=4e-16, atol=1e-300)


# -- closed forms, independent of both evaluators -------------------------------------------


def only(rules: list[dict], **outputs: dict) -> FastFis:
    return FastFis(resolve_fis({"rules": rules, "outputs": outputs}, R_FORM))


def test_one_clipped_trapezoid_has_the_hand_computed_centroid():
    """Only rule "If (d_tar is Target) then (k_tar is VL)" fires, at 0.37: the centroid of
    VL = trap(0.8, 0.95, 1, 1) clipped at 0.37; its crossing 0.8555 lies between samples."""
    fis = only([rule({"d_tar": "Target"}, {"k_tar": "VL"})])
    cut, (a, b) = 0.37, (0.8, 0.95)
    d_tar = 0.3 - cut * 0.15  # on Target's falling side, trap(0, 0, 0.15, 0.3)
    xc = a + cut * (b - a)
    ramp, flat = cut * (xc - a) / 2, cut * (1 - xc)
    centroid = (ramp * (a + 2 / 3 * (xc - a)) + flat * (1 + xc) / 2) / (ramp + flat)
    out = fis.evaluate_one(d_tar, 0.3, 0.5, 0.5)
    assert out["k_tar"] == pytest.approx(centroid, abs=1e-12)
    assert (out["k_obs"], out["k_form"]) == (0.5, 0.5)  # no rule: midpoint of [0, 1]


def test_no_rule_fired_gives_the_midpoint_of_the_universe():
    fis = only(
        [rule({"d_obs": "Danger"}, {"k_obs": "L"})],
        k_obs={"universe": [0, 2], "sets": {"L": trap(1.4, 1.8, 2, 2)}},
    )
    far = fis.evaluate(np.array([[0.5, np.inf, 0.5, 0.5]]))[0]
    near = fis.evaluate(np.array([[0.5, 0.1, 0.5, 0.5]]))[0]
    assert far.tolist() == [0.5, 1.0, 0.5]
    assert near[1] == pytest.approx((0.2 * (1.4 + 2 / 3 * 0.4) + 0.2 * 1.9) / 0.4, abs=1e-12)


def test_nothing_seen_is_safety_and_inputs_are_clipped():
    """d_obs = inf clips to 0.5 (Safety): with d_tar at the target and neighbours at r_form,
    k_obs is S = trap(0, 0, 0.1, 0.3) alone (rule 6), centroid 0.021667 / 0.2."""
    out = FAST.evaluate_one(0.0, np.inf, R_FORM, R_FORM)
    assert out["k_obs"] == pytest.approx((0.1 * 0.05 + 0.1 * (0.1 + 0.2 / 3)) / 0.2, abs=1e-12)
    assert out["k_tar"] == pytest.approx(0.45, abs=1e-12)  # rule 1 alone: M, symmetric
    clipped = FAST.evaluate(np.array([[-1.0, 0.0, -5.0, 9.0], [0.0, 0.1, 0.0, 1.0]]))
    assert clipped[0].tolist() == clipped[1].tolist()
    assert FAST.evaluate(np.array([[0.0, 0.5, 0.5, 0.5]]))[0].tolist() == list(out.values())


def test_nan_input_is_rejected():
    with pytest.raises(ValueError, match="NaN"):
        FAST.evaluate(np.array([[0.1, np.nan, 0.5, 0.5]]))
    with pytest.raises(ValueError, match="shape"):
        FAST.evaluate(np.zeros((2, 3)))


def test_reference_does_not_keep_a_dropped_output_from_an_earlier_row():
    """scikit-fuzzy's cache hit only overwrites the outputs it has (see fis_reference)."""
    spec = resolve_fis({"rules": [rule({"d_obs": "Danger"}, {"k_obs": "L"})]}, R_FORM)
    ref = ReferenceFis(spec)
    far, near = [0.5, np.inf, 0.5, 0.5], [0.5, 0.1, 0.5, 0.5]
    out = ref.evaluate(np.array([far, near, far]))
    assert out[0, 1] == out[2, 1] == 0.5 and out[1, 1] > 0.8


# -- properties -----------------------------------------------------------------------------

distance = st.floats(-1.0, 3.0) | st.sampled_from([np.inf, -np.inf, 0.0, 0.1, 0.5, 1.0])
rows = st.lists(st.tuples(distance, distance, distance, distance), min_size=1, max_size=12)


@given(rows)
def test_outputs_are_finite_and_inside_their_universe(batch):
    out = FAST.evaluate(np.array(batch))
    assert np.isfinite(out).all()
    assert ((out >= 0) & (out <= 1)).all()


@given(rows)
def test_a_batch_equals_row_by_row(batch):
    x = np.array(batch)
    one_by_one = np.vstack([FAST.evaluate(x[i : i + 1]) for i in range(len(x))])
    np.testing.assert_allclose(FAST.evaluate(x), one_by_one, rtol=0, atol=1e-12)


@st.composite
def specs(draw: st.DrawFn) -> FisSpec:
    """Random valid FIS specs: random set types and breakpoints, random weighted rules."""
    unit = st.floats(0.0, 1.0)

    def mf() -> dict:
        kind = draw(st.sampled_from(["trimf", "trapmf", "gaussmf"]))
        if kind == "gaussmf":
            return gauss(draw(unit), draw(st.floats(0.02, 0.5)))
        size = 3 if kind == "trimf" else 4
        points = sorted(draw(st.lists(unit, min_size=size, max_size=size, unique=True)))
        return {"mf": kind, "params": points}

    def variable() -> dict:
        return {
            "universe": [0.0, 1.0],
            "sets": {f"s{i}": mf() for i in range(draw(st.integers(1, 4)))},
        }

    variables = {n: variable() for n in INPUT_NAMES + OUTPUT_NAMES}

    def clauses(pool: tuple[str, ...]) -> dict:
        chosen = draw(st.lists(st.sampled_from(pool), min_size=1, max_size=3, unique=True))
        return {v: draw(st.sampled_from(sorted(variables[v]["sets"]))) for v in chosen}

    override = {
        "inputs": {n: variables[n] for n in INPUT_NAMES},
        "outputs": {n: variables[n] for n in OUTPUT_NAMES},
        "rules": [
            rule(clauses(INPUT_NAMES), clauses(OUTPUT_NAMES), draw(st.sampled_from([1.0, 0.6])))
            for _ in range(draw(st.integers(1, 6)))
        ],
        "resolution": draw(st.sampled_from([101, 257])),
    }
    try:
        return resolve_fis(override, R_FORM)
    except ValidationError:  # a narrow set that is 0 on every sample of its universe
        reject()


def strongest_rule(spec: FisSpec, x: np.ndarray) -> np.ndarray:
    """Per row and output, the largest weight × min-of-clauses of the rules concluding it."""
    grade = {
        (v, name): np.interp(
            x[:, i], var.grid(spec.resolution), mf.sample(var.grid(spec.resolution))
        )
        for i, v in enumerate(INPUT_NAMES)
        for var in [spec.inputs[v]]
        for name, mf in var.sets.items()
    }
    best = np.zeros((len(x), len(OUTPUT_NAMES)))
    for r in spec.rules:
        strength = r.weight * np.min([grade[c] for c in r.if_.items()], axis=0)
        for out in r.then:
            o = OUTPUT_NAMES.index(out)
            best[:, o] = np.maximum(best[:, o], strength)
    return best


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(specs(), st.integers(0, 2**16))
def test_fast_matches_skfuzzy_for_random_specs(spec, seed):
    """Within 1e-9 wherever some rule of the output fires at >= 1e-9. Below that, as with
    a Gaussian input set's far tail, scikit-fuzzy's crossing points lose their precision
    (the cut is ~ the rounding of 1 - p) and the two drift apart, by ~1e-18 / cut."""
    x = random_inputs(spec, 12, seed)
    fast, ref = FastFis(spec).evaluate(x), ReferenceFis(spec).evaluate(x)
    firm = strongest_rule(spec, x) >= 1e-9
    assert np.abs(fast - ref)[firm].max(initial=0) < 1e-9
    assert np.abs(fast - ref).max() < 1e-2


@settings(max_examples=30, suppress_health_check=[HealthCheck.too_slow])
@given(specs())
def test_spec_round_trips_through_json(spec):
    data = json.loads(json.dumps(spec_to_dict(spec)))
    assert all("if" in r and "then" in r for r in data["rules"])
    assert FisSpec.model_validate(data) == spec


def test_default_spec_round_trips_and_has_figure_4():
    assert FisSpec.model_validate(spec_to_dict(DEFAULT)) == DEFAULT
    assert len(DEFAULT.rules) == 12
    assert DEFAULT.rules[2].showrule(3) == (
        "3. If (d_tar is Remote) then (k_tar is VL)(k_obs is S)(k_form is S) (1)"
    )
    assert tuple(DEFAULT.inputs) == INPUT_NAMES and tuple(DEFAULT.outputs) == OUTPUT_NAMES
    assert DEFAULT.inputs["d_neb1"].sets["Swarm"].params == [0.3, 0.5, 0.7]
    assert default_fis(1.0).inputs["d_neb2"].universe == (0.0, 2.0)


# -- validation: which field, and a readable message ----------------------------------------

D_OBS = ("inputs", "d_obs")
BAD = [
    (
        {
            "inputs": {
                "d_obs": {
                    "universe": [0.1, 0.5],
                    "sets": {"Danger": {"mf": "trimf", "params": [0.1, 0.2]}},
                }
            }
        },
        (*D_OBS, "sets", "Danger", "params"),
        "3 parameters [a, b, c] for trimf",
    ),
    (
        {"inputs": {"d_obs": {"universe": [0.1, 0.5], "sets": {"Danger": tri(0.3, 0.2, 0.4)}}}},
        (*D_OBS, "sets", "Danger", "params"),
        "non-decreasing",
    ),
    (
        {"inputs": {"d_obs": {"universe": [0.1, 0.5], "sets": {"Danger": gauss(0.2, 0)}}}},
        (*D_OBS, "sets", "Danger", "params"),
        "sigma > 0",
    ),
    (
        {"inputs": {"d_obs": {"universe": [0.5, 0.1], "sets": {"Danger": gauss(0.2, 1)}}}},
        (*D_OBS, "universe"),
        "lo < hi",
    ),
    (
        {
            "inputs": {
                "d_obs": {
                    "universe": [0.1, 0.5],
                    "sets": {
                        "Danger": tri(0.1, 0.1, 0.2),
                        "Caution": tri(0.1, 0.2, 0.4),
                        "Safety": tri(0.7, 0.8, 0.9),
                    },
                }
            }
        },
        (*D_OBS, "sets", "Safety"),
        "not 0 on the whole universe",
    ),
    (
        {"rules": [rule({"d_obs": "Dangr"}, {"k_obs": "L"})]},
        ("rules", 0, "if", "d_obs"),
        "a set of d_obs (Danger, Caution, Safety)",
    ),
    (
        {"rules": [rule({"d_obs": "Danger"}, {"k_speed": "L"})]},
        ("rules", 0, "then", "k_speed"),
        "a variable of the outputs",
    ),
    (
        {"inputs": {"d_wall": {"universe": [0, 1], "sets": {"A": tri(0, 0.5, 1)}}}},
        ("inputs", "d_wall"),
        "one of the inputs d_tar, d_obs, d_neb1, d_neb2",
    ),
    ({"rules": []}, ("rules",), "at least 1"),
    ({"resolution": 50}, ("resolution",), "greater than or equal to 101"),
    ({"rule": []}, ("rule",), "Extra inputs"),
]


@pytest.mark.parametrize(("override", "loc", "message"), BAD)
def test_bad_fis_sections_name_the_field(override, loc, message):
    with pytest.raises(ValidationError) as info:
        resolve_fis(override, R_FORM)
    errors = info.value.errors()
    assert [e["loc"] for e in errors] == [loc], errors
    assert message in errors[0]["msg"]


def test_an_override_replaces_only_what_it_names():
    d_obs = {
        "universe": [0.12, 3.5],
        "sets": {
            "Danger": tri(0.12, 0.12, 0.3),
            "Caution": tri(0.2, 0.5, 1),
            "Safety": trap(0.8, 1.5, 3.5, 3.5),
        },
    }
    spec = resolve_fis({"inputs": {"d_obs": d_obs}, "resolution": 501}, R_FORM)
    assert spec.inputs["d_obs"].universe == (0.12, 3.5)
    assert spec.inputs["d_tar"] == DEFAULT.inputs["d_tar"] and spec.rules == DEFAULT.rules
    assert spec.resolution == 501
    assert resolve_fis(None, R_FORM) == DEFAULT


# -- rule ablation: a dropped group's inputs held at free space ------------------------------

GROUP_SETS = st.sets(st.sampled_from(sorted(RULE_GROUPS)), min_size=1)


def held_inputs(spec: FisSpec, x: np.ndarray) -> np.ndarray:
    """``x`` with the columns of ``spec``'s dropped groups at their free-space values."""
    out = x.copy()
    for name, value in spec.held.items():
        out[:, INPUT_NAMES.index(name)] = value
    return out


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(specs(), GROUP_SETS, st.integers(0, 2**16))
def test_dropped_groups_match_skfuzzy_with_constant_clauses(spec, groups, seed):
    """FastFis holds the dropped inputs; ReferenceFis instead tests each of their clauses
    against a constant set (its membership at free space). Random sets, rules mixing inputs,
    weights: within 1e-9 wherever a rule of the output fires at >= 1e-9 (as above)."""
    dropped = dropping(spec, *groups)
    x = random_inputs(spec, 12, seed)
    fast, ref = FastFis(dropped).evaluate(x), ReferenceFis(dropped).evaluate(x)
    firm = strongest_rule(spec, held_inputs(dropped, x)) >= 1e-9
    assert np.abs(fast - ref)[firm].max(initial=0) < 1e-9
    assert np.abs(fast - ref).max() < 1e-2


def test_default_fis_with_a_group_dropped_matches_skfuzzy():
    x = random_inputs(DEFAULT, 300, seed=23)
    for group in RULE_GROUPS:
        dropped = dropping(DEFAULT, group)
        diff = np.abs(FastFis(dropped).evaluate(x) - ReferenceFis(dropped).evaluate(x))
        assert diff.max() < 1e-9, (group, diff.max(axis=0))


def test_a_dropped_group_no_longer_tunes_and_free_space_is_unchanged():
    free = np.array([[DEFAULT.free_space[name] for name in INPUT_NAMES]])
    assert DEFAULT.free_space == {"d_tar": 0.0, "d_obs": 0.5, "d_neb1": R_FORM, "d_neb2": R_FORM}
    x = random_inputs(DEFAULT, 200, seed=5)
    for group, names in RULE_GROUPS.items():
        fis = FastFis(dropping(DEFAULT, group))
        moved = x.copy()
        for name in names:  # the dropped inputs' values do not matter
            moved[:, INPUT_NAMES.index(name)] = np.random.default_rng(1).uniform(0, 2, len(x))
        assert np.array_equal(fis.evaluate(moved), fis.evaluate(x))
        assert np.array_equal(fis.evaluate(free), FAST.evaluate(free))  # bit for bit
    every = FastFis(dropping(DEFAULT, *RULE_GROUPS))  # nothing tunes: the fixed baseline
    assert np.array_equal(every.evaluate(x), np.repeat(FAST.evaluate(free), len(x), axis=0))


@pytest.mark.parametrize(
    ("drop", "setting"),
    [
        ("none", "none"),
        ([], "none"),
        ("obstacle", "obstacle"),
        ("neighbour+target", "target+neighbour"),
        (["obstacle", "target", "obstacle"], "target+obstacle"),
    ],
)
def test_drop_is_spelled_with_plus_or_as_a_list(drop, setting):
    spec = resolve_fis({"drop": drop}, R_FORM)
    assert spec.drop == setting
    assert resolve_fis({"drop": setting}, R_FORM) == spec


@pytest.mark.parametrize("drop", ["obstacles", "obstacle,target", ["none"], 3, "none+target"])
def test_a_bad_drop_names_the_groups(drop):
    with pytest.raises(ValidationError) as info:
        resolve_fis({"drop": drop}, R_FORM)
    (error,) = info.value.errors()
    assert error["loc"] == ("drop",)
    assert "target, obstacle, neighbour joined by +" in error["msg"]


def test_free_space_follows_the_d_obs_universe_unless_given():
    d_obs = {"universe": [0.1, 1.5], "sets": {"Safety": trap(0.2, 0.4, 1.5, 1.5)}}
    rules = [rule({"d_obs": "Safety"}, {"k_obs": "S"})]
    spec = resolve_fis({"inputs": {"d_obs": d_obs}, "rules": rules}, R_FORM)
    assert spec.free_space is not None and spec.free_space["d_obs"] == 1.5
    given = {"d_tar": 0.1, "d_obs": 0.3, "d_neb1": 0.4, "d_neb2": 0.6}
    assert resolve_fis({"free_space": given}, R_FORM).free_space == given
    with pytest.raises(ValidationError, match="a value for each of d_tar"):
        resolve_fis({"free_space": {"d_tar": 0.0}}, R_FORM)
    bare = {k: v for k, v in spec_to_dict(DEFAULT).items() if k != "free_space"}
    with pytest.raises(ValidationError, match="free-space values to drop rules"):
        FisSpec.model_validate(bare | {"drop": "obstacle"})


# -- fpfm fis -------------------------------------------------------------------------------

runner = CliRunner()
POINT = ["--d-tar", "0.3", "--d-obs", "0.2", "--d-neb1", "0.45", "--d-neb2", "inf"]


def test_show_prints_the_default_fis_and_figure_4_rules():
    result = runner.invoke(fis_app, ["show"])
    assert result.exit_code == 0, result.output
    assert "default FIS" in result.stdout
    assert "1. If (d_tar is Target) then (k_tar is M) (1)" in result.stdout
    assert "12. If (d_neb2 is Remote) then (k_form is M) (1)" in result.stdout
    assert "Caution" in result.stdout and "trapmf" in result.stdout


def test_show_json_rebuilds_the_spec():
    result = runner.invoke(fis_app, ["show", "--json"])
    assert result.exit_code == 0, result.output
    assert FisSpec.model_validate(json.loads(result.stdout)) == DEFAULT


def test_eval_prints_the_gains_of_fastfis():
    result = runner.invoke(fis_app, ["eval", *POINT])
    assert result.exit_code == 0, result.output
    printed = dict(line.split(" = ") for line in result.stdout.splitlines())
    expected = FAST.evaluate_one(0.3, 0.2, 0.45, np.inf)
    assert {k: pytest.approx(float(v), abs=1e-9) for k, v in printed.items()} == expected


def test_eval_reference_agrees():
    fast = runner.invoke(fis_app, ["eval", *POINT]).stdout.split()
    ref = runner.invoke(fis_app, ["eval", *POINT, "--reference"]).stdout.split()
    assert [float(v) for v in fast[2::3]] == pytest.approx([float(v) for v in ref[2::3]])


def test_eval_says_which_evaluator_ran():
    fast = runner.invoke(fis_app, ["eval", *POINT])
    ref = runner.invoke(fis_app, ["eval", *POINT, "--reference"])
    assert fast.stderr.startswith("evaluated with fpfm's compiled evaluator (FastFis")
    assert ref.stderr.startswith("evaluated with scikit-fuzzy ")


@pytest.mark.parametrize("value", ["-1", "-1e-9", "nan", "-inf"])
def test_eval_refuses_a_negative_or_nan_distance(value):
    point = ["--d-tar", value, "--d-obs", "0.2", "--d-neb1", "0.45", "--d-neb2", "inf"]
    result = runner.invoke(fis_app, ["eval", *point])
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr.startswith("error: --d-tar: expected a distance >= 0 in m"), result.stderr


def test_eval_csv_writes_one_row_per_input(tmp_path):
    path = tmp_path / "in.csv"
    path.write_text("d_obs,d_tar,d_neb1,d_neb2\ninf,0.05,0.5,0.5\n0.2,0.3,0.45,1e9\n")
    result = runner.invoke(fis_app, ["eval", "--input", str(path)])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0] == "d_tar,d_obs,d_neb1,d_neb2,k_tar,k_obs,k_form"
    table = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert table[:, :4].tolist() == [[0.05, np.inf, 0.5, 0.5], [0.3, 0.2, 0.45, 1e9]]
    np.testing.assert_allclose(table[:, 4:], FAST.evaluate(table[:, :4]), atol=1e-15)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("d_tar,d_obs,d_neb1,wind\n1,2,3,4\n", "only the columns d_tar,d_obs,d_neb1,d_neb2"),
        ("d_tar,d_obs,d_neb1\n1,2,3\n", "expected the columns"),
        ("d_tar,d_obs,d_neb1,d_neb2\n1,2,,4\n", "line 2, d_neb1: expected a distance"),
        ("d_tar,d_obs,d_neb1,d_neb2\n1,nan,3,4\n", "line 2, d_obs"),
        ("d_tar,d_obs,d_neb1,d_neb2\n1,2,-3,4\n", "line 2, d_neb1: expected a distance >= 0"),
        ("d_tar,d_obs,d_neb1,d_neb2\n1,2,3\n", "line 2: expected 4 values"),
        ("", "an empty file"),
        (b"\xff\xfe\x00", "cannot read"),
    ],
)
def test_eval_bad_csv_is_one_error_line_and_exit_2(tmp_path, content, message):
    path = tmp_path / "in.csv"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    result = runner.invoke(fis_app, ["eval", "--input", str(path)])
    assert result.exit_code == 2
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines


def test_eval_needs_all_four_distances():
    result = runner.invoke(fis_app, ["eval", "--d-tar", "0.3"])
    assert result.exit_code == 2
    assert result.stderr.startswith("error: missing --d-obs, --d-neb1, --d-neb2")


def test_plot_writes_a_png(tmp_path):
    out = tmp_path / "figs" / "fis.png"
    result = runner.invoke(fis_app, ["plot", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == str(out)
    assert out.read_bytes().startswith(b"\x89PNG") and out.stat().st_size > 10_000


def test_file_argument_uses_the_experiments_fis(write_yaml):
    pytest.importorskip("fpfm_cli.config")
    from conftest import MINIMAL

    data = copy.deepcopy(MINIMAL)
    data["controller"] = {
        "fis": {"resolution": 301, "rules": [rule({"d_obs": "Danger"}, {"k_obs": "L"})]}
    }
    path = str(write_yaml(data))
    shown = runner.invoke(fis_app, ["show", path, "--json"])
    assert shown.exit_code == 0, shown.output
    spec = FisSpec.model_validate(json.loads(shown.stdout))
    assert spec.resolution == 301 and len(spec.rules) == 1
    result = runner.invoke(fis_app, ["eval", path, *POINT])
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines()[0] == "k_tar = 0.5"  # no rule: midpoint
    bad = copy.deepcopy(data)
    bad["controller"]["fis"]["resolution"] = 5
    result = runner.invoke(fis_app, ["show", str(write_yaml(bad, "bad.yaml"))])
    assert result.exit_code == 2 and "controller.fis.resolution" in result.stderr


def test_a_rows_gains_do_not_depend_on_the_batch():
    """Each row is evaluated on its own: alone, in a batch of 5,000 or shuffled, the same
    bits (no BLAS sums or batch-dependent keys)."""
    x = random_inputs(DEFAULT, 5000, seed=11)
    fis = FastFis(DEFAULT)
    batch = fis.evaluate(x)
    order = np.random.default_rng(1).permutation(len(x))
    assert np.array_equal(fis.evaluate(x[order]), batch[order])
    alone = np.concatenate([fis.evaluate(x[i : i + 1]) for i in range(0, len(x), 97)])
    assert np.array_equal(alone, batch[::97])


@pytest.mark.parametrize("r_tar", [0.1, 0.3, 0.5])
@pytest.mark.parametrize("r_obs", [0.15, 0.25, 0.4])
def test_target_and_safety_regions_follow_r_tar_and_r_obs(r_tar: float, r_obs: float) -> None:
    # "Target, where the robot is close to its target as determined by r^T": Target > 0 exactly
    # inside r_tar; "Safety, where the obstacle is ... not detected": Safety = 1 from r_obs on
    spec = default_fis(R_FORM, r_tar, r_obs, "scaled")  # the paper's universe ignores r_obs
    target, safety = spec.inputs["d_tar"].sets["Target"], spec.inputs["d_obs"].sets["Safety"]
    inside, outside = np.linspace(0, r_tar, 50, endpoint=False), np.linspace(r_tar, 3 * r_tar, 50)
    assert (target.sample(inside) > 0).all() and (target.sample(outside) == 0).all()
    lo, hi = spec.inputs["d_obs"].universe
    assert (safety.sample(np.linspace(r_obs, hi, 50)) == 1).all()
    assert (spec.inputs["d_obs"].sets["Caution"].sample(np.linspace(r_obs, hi, 50)) == 0).all()
    assert safety.sample(np.array([lo]))[0] == 0
