"""Rule activity (analysis.rule_activity) against scikit-fuzzy's rule firing and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from fpfm_cli.analysis.rule_activity import (
    ACTIVE,
    firing_strengths,
    folder_activity,
    pooled,
    spec_in_force,
    trace_activity,
)
from fpfm_cli.config.fis import INPUT_NAMES, FisSpec, Rule, default_fis, resolve_fis
from fpfm_cli.control.fis_skfuzzy import ReferenceFis
from fpfm_cli.report.rule_activity_table import rule_activity_table
from fpfm_cli.results.folder import load_summary
from fpfm_cli.results.trace import trace_columns
from fpfm_cli.runtime.errors import FpfmError

radius = st.floats(0.05, 2.0)
distance = st.one_of(st.floats(-0.5, 5.0), st.just(math.inf))


@st.composite
def specs(draw: st.DrawFn) -> FisSpec:
    """The default FIS at drawn radii, with Figure 4's rules or drawn rules of 1-4 clauses
    (min over inputs) and weights."""
    spec = default_fis(draw(radius), draw(radius), draw(radius))
    if draw(st.booleans()):
        return spec
    terms = [(v, t) for v in INPUT_NAMES for t in spec.inputs[v].sets]
    rules = []
    for _ in range(draw(st.integers(1, 8))):
        clauses = draw(
            st.lists(st.sampled_from(terms), min_size=1, max_size=4, unique_by=lambda c: c[0])
        )
        weight = draw(st.floats(0.05, 1.0))
        rules.append(Rule(if_=dict(clauses), then={"k_obs": "M"}, weight=weight))
    return spec.model_copy(update={"rules": rules})


@settings(max_examples=40)
@given(specs(), st.lists(st.tuples(distance, distance, distance, distance), min_size=1, max_size=6))
def test_strengths_are_scikit_fuzzys_rule_firing(spec: FisSpec, rows: list) -> None:
    x = np.array(rows, dtype=float)
    expected = ReferenceFis(spec).firing(x)
    np.testing.assert_allclose(firing_strengths(spec, x), expected, rtol=0, atol=1e-12)


def test_strengths_at_hand_picked_points_have_their_closed_forms() -> None:
    # r_obs = 0.3: d_obs on [0.1, 0.5], Danger trap(0.1, 0.1, 0.15, 0.2), Caution tri(0.15, 0.2,
    # 0.3), Safety trap(0.2, 0.3, 0.5, 0.5); r_tar = 0.3: Target trap(0, 0, 0.15, 0.3), Nearby
    # trap(0.15, 0.3, 0.45, 0.6); r_form = 0.5: Danger trap(0, 0, 0.2, 0.4), Swarm tri(0.3,
    # 0.5, 0.7), Remote trap(0.6, 0.8, 1, 1). Every breakpoint is a grid point.
    spec = default_fis(0.5, 0.3, 0.3, "scaled")
    x = np.array(
        [
            [0.225, 0.175, 0.35, 0.5],  # halfway between sets
            [2.0, math.inf, 3.0, 3.0],  # far from everything: Remote, Safety, Remote
            [0.0, 0.19, 0.1, 0.65],
        ]
    )
    expected = np.array(
        [
            [0.5, 0.5, 0, 0.5, 0.5, 0, 0.25, 0.25, 0, 0, 1, 0],
            [0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1],
            [1, 0, 0, 0.2, 0.8, 0, 1, 0, 0, 0, 0.25, 0.25],
        ]
    )
    np.testing.assert_allclose(firing_strengths(spec, x), expected, atol=1e-12)
    # a weighted rule of two clauses: weight × min
    two = spec.model_copy(
        update={
            "rules": [
                Rule(if_={"d_obs": "Danger", "d_tar": "Target"}, then={"k_obs": "L"}, weight=0.5)
            ]
        }
    )
    np.testing.assert_allclose(firing_strengths(two, x)[:, 0], [0.25, 0.0, 0.1], atol=1e-12)


def test_bad_inputs_are_refused() -> None:
    spec = default_fis(0.5)
    with pytest.raises(ValueError, match="NaN"):
        firing_strengths(spec, np.array([[0.1, math.nan, 0.5, 0.5]]))
    with pytest.raises(ValueError, match="shape"):
        firing_strengths(spec, np.zeros((2, 3)))


def test_activity_counts_steps_near_obstacles_and_pools() -> None:
    spec = default_fis(0.5, 0.3, 0.3, "scaled")
    # robot 1: two steps, the first near an obstacle (d_obs 0.175 < r_obs); robot 2: far
    trace = {
        "robot": np.array([1, 2, 1, 2]),
        "d_tar": np.array([0.225, 2.0, 2.0, 2.0]),
        "d_obs": np.array([0.175, math.inf, 0.6, math.inf]),
        "d_neb1": np.array([0.35, 3.0, 3.0, 3.0]),
        "d_neb2": np.array([0.5, 3.0, 3.0, 3.0]),
    }
    robots = trace_activity(spec, trace, r_obs=0.3)
    one, two = robots[1], robots[2]
    assert (one.steps, one.near_steps, two.steps, two.near_steps) == (2, 1, 2, 0)
    danger = 3  # rule 4: d_obs is Danger
    assert one.mean[danger] == pytest.approx(0.25)
    assert one.share[danger] == 0.5 and one.near_share[danger] == 1.0
    assert one.near_mean[danger] == pytest.approx(0.5)
    assert np.isnan(two.near_mean).all() and np.isnan(two.near_share).all()
    both = pooled(robots.values())
    assert (both.steps, both.near_steps) == (4, 1)
    assert both.share[5] == 0.75  # rule 6, Safety: every step but the near one
    np.testing.assert_allclose(both.mean, (one.strength + two.strength) / 4)


def test_the_table_lists_every_rule_with_its_antecedent() -> None:
    spec = default_fis(0.5, 0.3, 0.3, "scaled")
    trace = {
        "robot": np.array([1]),
        **{n: np.array([v]) for n, v in zip(INPUT_NAMES, [0.225, 0.175, 0.35, 0.5], strict=True)},
    }
    table = rule_activity_table(spec, trace_activity(spec, trace, 0.3)[1])
    lines = table.splitlines()
    assert len(lines) == 2 + 12
    assert lines[0].startswith("| rule | if | mean strength | share > 0.1 |")
    assert lines[2 + 3] == "| 4 | d_obs is Danger | 0.500 | 1.000 | 0.500 | 1.000 |"
    assert f"share > {ACTIVE:g} near obstacles" in lines[0]


def test_a_run_folder_has_the_activity_of_its_logged_inputs(write_yaml, cli, tmp_path) -> None:
    from tests.conftest import MINIMAL

    out = tmp_path / "out"
    result = cli("run", write_yaml(MINIMAL), "--runs", "1", "-j", "1", "--out", out)
    assert result.exit_code == 0, result.output
    found = folder_activity(out / "mini")
    assert {key[:2] for key in found.robots} == {("fis", 1)}
    assert found.r_obs == 0.3
    columns = trace_columns(out / "mini" / "runs" / "fis-seed1.csv")
    x = np.column_stack([columns[n] for n in INPUT_NAMES])
    assert found.of().steps == len(x)
    # independent: scikit-fuzzy on every 25th row of robot 1
    rows = (columns["robot"] == 1).nonzero()[0][::25]
    expected = ReferenceFis(found.spec).firing(x[rows]).mean(axis=0)
    again = trace_activity(found.spec, {k: v[rows] for k, v in columns.items()}, found.r_obs)
    np.testing.assert_allclose(again[1].mean, expected, atol=1e-12)


def test_an_ablations_runs_are_read_with_its_dropped_inputs_held(write_yaml, cli, tmp_path):
    from tests.conftest import MINIMAL

    out = tmp_path / "out"
    result = cli("compare", write_yaml(MINIMAL), "--runs", "2", "-j", "1", "--out", out,
                 "--controllers", "fis,fis_no_obstacle")  # fmt: skip
    assert result.exit_code == 0, result.output
    found = folder_activity(out / "mini")
    held = found.of("fis_no_obstacle")
    # d_obs held at the top of its universe: the Danger and Caution rules never fire (a
    # closed form: both sets are 0 at 0.5 m), whatever the robots saw
    top = found.spec.inputs["d_obs"].universe[1]
    for k, rule in enumerate(found.spec.rules):
        if rule.if_.get("d_obs") in ("Danger", "Caution"):
            assert held.mean[k] == 0.0 and held.share[k] == 0.0, rule
    # independent: scikit-fuzzy on the trace's rows with d_obs replaced by the held value
    run = next(r for r in load_summary(out / "mini" / "summary.json")["runs"]
           if r["controller"] == "fis_no_obstacle")  # fmt: skip
    columns = trace_columns(out / "mini" / run["trace"])
    rows = (columns["robot"] == 1).nonzero()[0][::25]
    x = np.column_stack([columns[n][rows] for n in INPUT_NAMES])
    x[:, INPUT_NAMES.index("d_obs")] = top
    expected = ReferenceFis(found.spec).firing(x).mean(axis=0)
    got = trace_activity(
        spec_in_force(found.spec, "fis_no_obstacle"),
        {k: v[rows] for k, v in columns.items()},
        found.r_obs,
    )
    np.testing.assert_allclose(got[1].mean, expected, atol=1e-12)


def test_a_folder_without_fis_inputs_is_one_error(write_yaml, cli, tmp_path) -> None:
    import json

    from tests.conftest import MINIMAL

    with pytest.raises(FpfmError, match=r"summary\.json"):
        folder_activity(tmp_path)
    out = tmp_path / "out"
    assert cli("run", write_yaml(MINIMAL), "--runs", "1", "-j", "1", "--out", out).exit_code == 0
    path = out / "mini" / "summary.json"
    summary = json.loads(path.read_text())
    for change, message in [
        (lambda s: s.pop("fis"), "fis: expected the FIS in force"),
        (lambda s: s["settings"]["controller"].pop("r_obs"), "r_obs: expected a distance > 0"),
        (lambda s: [r.update(diagnostics=[]) for r in s["runs"]], "runs: expected runs whose"),
    ]:
        broken = json.loads(json.dumps(summary))
        change(broken)
        path.write_text(json.dumps(broken))
        with pytest.raises(FpfmError, match=message):
            folder_activity(out / "mini")
    # a run whose trace has the FIS columns but nothing in them (a ROS 2 controller's run in
    # fpfm ros2 sim) has no activity, and its NaN steps are not read as FIS inputs
    path.write_text(json.dumps(summary))
    trace = out / "mini" / summary["runs"][0]["trace"]
    frame = pd.read_csv(trace)
    frame.loc[:, list(INPUT_NAMES)] = np.nan
    frame.to_csv(trace, index=False, na_rep="nan")
    with pytest.raises(FpfmError, match="runs: expected runs whose"):
        folder_activity(out / "mini")
    frame = pd.read_csv(trace)  # some steps only: a damaged trace, named in one line
    frame.loc[:, list(INPUT_NAMES)] = 0.3
    frame.loc[:4, "d_obs"] = np.nan
    frame.to_csv(trace, index=False, na_rep="nan")
    with pytest.raises(FpfmError, match=r"fis-seed1\.csv: expected the FIS inputs at every step, "
                                        r"found NaN in 5 of"):  # fmt: skip
        folder_activity(out / "mini")


# -- the d_obs sets' placement (controller.fis.d_obs_sets) ---------------------------------


@pytest.mark.parametrize("r_obs", [0.14, 0.25, 0.3, 0.6])
def test_paper_universe_sets_do_not_depend_on_r_obs(r_obs: float) -> None:
    spec = resolve_fis({"d_obs_sets": "paper_universe"}, 0.5, 0.3, r_obs)
    d_obs = spec.inputs["d_obs"]
    assert d_obs.universe == (0.1, 0.5)
    assert {k: v.params for k, v in d_obs.sets.items()} == {
        "Danger": [0.1, 0.1, 0.2, 0.3],
        "Caution": [0.2, 0.3, 0.4],
        "Safety": [0.3, 0.4, 0.5, 0.5],
    }
    # everything else is the "scaled" FIS (free space at the top of each d_obs universe);
    # "paper_universe" is the default itself
    scaled = resolve_fis({"d_obs_sets": "scaled"}, 0.5, 0.3, r_obs)
    others = {"inputs": {}, "free_space": None}
    assert spec.model_copy(update=others) == scaled.model_copy(update=others)
    assert spec.free_space is not None and spec.free_space["d_obs"] == 0.5
    assert spec == resolve_fis(None, 0.5, 0.3, r_obs)
    assert scaled.inputs["d_obs"].sets["Safety"].params[1] == pytest.approx(r_obs)
    # Danger is reached where robots pass the narrow passage (d_obs >= 0.21 m): 0.9 at 0.21 m
    x = np.array([[1.0, 0.21, 0.5, 0.5]])
    assert firing_strengths(spec, x)[0, 3] == pytest.approx(0.9, abs=1e-12)


@pytest.mark.parametrize("value", ["paper", 3, ["scaled"]])
def test_a_bad_d_obs_placement_names_the_field(value: object) -> None:
    with pytest.raises(ValidationError) as err:
        resolve_fis({"d_obs_sets": value}, 0.5)
    [error] = err.value.errors()
    assert error["loc"] == ("d_obs_sets",)
    assert error["msg"] == "one of paper_universe or scaled"


def test_the_placement_is_read_from_the_yaml(write_yaml, cli) -> None:
    from tests.conftest import MINIMAL

    good = {**MINIMAL, "controller": {"fis": {"d_obs_sets": "scaled"}}}
    result = cli("validate", "--resolved", write_yaml(good))
    assert result.exit_code == 0, result.output
    paper = yaml.safe_load(cli("validate", "--resolved", write_yaml(MINIMAL, "s.yaml")).output)
    d_obs = yaml.safe_load(result.output)["controller"]["fis"]["inputs"]["d_obs"]
    assert d_obs != paper["controller"]["fis"]["inputs"]["d_obs"]  # the placement in force
    bad = {**MINIMAL, "controller": {"fis": {"d_obs_sets": "nowhere"}}}
    result = cli("validate", write_yaml(bad, "bad.yaml"))
    assert result.exit_code == 2
    [line] = result.output.strip().splitlines()
    assert "controller.fis.d_obs_sets" in line and "paper_universe" in line


def test_fpfm_fis_rules_prints_each_controllers_table_as_folder_activity_computes_it(
    cli, tmp_path
) -> None:
    from fpfm_cli.analysis.rule_activity import folder_activity
    from tests.conftest import MINIMAL

    (tmp_path / "mini.yaml").write_text(yaml.safe_dump(MINIMAL))
    assert cli("compare", tmp_path / "mini.yaml", "--runs", "2", "--out", tmp_path).exit_code == 0
    folder = tmp_path / "mini"
    result = cli("fis", "rules", folder)
    assert result.exit_code == 0, result.output
    found = folder_activity(folder)
    for name in ("fis", "fixed"):
        item = found.of(name)
        assert f"{name}: 2 runs, {item.steps:,} robot-steps" in result.stdout
    rows = [line for line in result.stdout.splitlines() if line.startswith("| 4 |")]
    assert len(rows) == 2 and all("d_obs is Danger" in row for row in rows)
    mean = float(rows[0].split("|")[3])
    assert mean == pytest.approx(found.of("fis").mean[3], abs=5e-4)
    missing = cli("fis", "rules", folder, "--controller", "mine")
    assert missing.exit_code == 2 and "--controller: expected one of fis, fixed" in missing.output
