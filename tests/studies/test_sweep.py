"""`fpfm sweep`: --vary parsing (paths, indices, &, -, linspace), typed and derived settings
(categorical values, FIS paths, defaults not in the YAML), cells, per-run rows, the per-cell
summary and the written grid of any number of axes."""

from __future__ import annotations

import copy
import itertools
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import MINIMAL
from typer.testing import CliRunner

from fpfm_cli.analysis import compare, stats
from fpfm_cli.config.fis import default_fis
from fpfm_cli.experiment import controllers
from fpfm_cli.experiment.loading import expanded, parse_experiment
from fpfm_cli.report import store_report, sweep_report
from fpfm_cli.results.statistics import robot_keys, run_statistics, swept
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.runtime.text import number
from fpfm_cli.studies import sweep
from tests.analysis.test_compare import study_app

TWO_POSTS = copy.deepcopy(MINIMAL) | {"world": {"obstacles": [
    {"type": "circle", "center": [1.5, 0.4], "radius": 0.1},
    {"type": "circle", "center": [1.5, -0.4], "radius": 0.1},
]}}  # fmt: skip
GAP = "gap:world.obstacles[0].center[1]&-world.obstacles[1].center[1]"


@pytest.fixture
def study():
    """Invoke `compare` / `sweep` in-process; returns the Result."""
    app, runner = study_app(), CliRunner()
    return lambda *args: runner.invoke(app, [str(a) for a in args])


@pytest.mark.parametrize(("text", "path"), [
    ("lidar.sigma", ("lidar", "sigma")),
    ("comms.delay", ("comms", "delay")),
    ("world.obstacles[0].center[1]", ("world", "obstacles", 0, "center", 1)),
    ("robots.starts[12].pose[2]", ("robots", "starts", 12, "pose", 2)),
])  # fmt: skip
def test_parse_path(text, path):
    assert sweep.parse_path(text) == path


@pytest.mark.parametrize("text", ["", "lidar..sigma", "lidar.", "1x.y", "a[-1]", "a[x]", "a b"])
def test_parse_path_rejects(text):
    with pytest.raises(ValueError, match="dotted YAML path"):
        sweep.parse_path(text)


@pytest.mark.parametrize(("text", "values"), [
    ("0.1,0.2,0.3", (0.1, 0.2, 0.3)),
    ("line,wedge", ("line", "wedge")),
    ("fis, fixed,pkg.mod:factory", ("fis", "fixed", "pkg.mod:factory")),
    ("-1", (-1.0,)),
    ("0:1:5", (0.0, 0.25, 0.5, 0.75, 1.0)),
    ("0.15:0.35:5", (0.15, 0.2, 0.25, 0.3, 0.35)),  # exact decimals, not 0.15000000000000002
    ("0.6:0.5:3", (0.6, 0.55, 0.5)),
])  # fmt: skip
def test_parse_values(text, values):
    assert sweep.parse_values(text) == values


@pytest.mark.parametrize("text", ["", "1,,2", "1:2", "1:2:1", "1:2:x", "1,1", "a,a", "nan", "inf"])
def test_parse_values_rejects(text):
    with pytest.raises(ValueError, match="values: expected"):
        sweep.parse_values(text)


def test_parse_vary_label_ties_and_negation():
    axis = sweep.parse_vary(f"{GAP}=0.3,0.5")
    assert axis.label == "gap" and axis.values == (0.3, 0.5)
    assert [(t.path, t.negate) for t in axis.targets] == [
        (("world", "obstacles", 0, "center", 1), False),
        (("world", "obstacles", 1, "center", 1), True),
    ]
    assert axis.describe() == (
        "`gap` = world.obstacles[0].center[1] = −world.obstacles[1].center[1] ∈ {0.3, 0.5}"
    )
    plain = sweep.parse_vary("lidar.sigma=0:0.02:3")
    assert plain.label == "lidar.sigma" and plain.values == (0.0, 0.01, 0.02)
    assert plain.describe() == "`lidar.sigma` ∈ {0, 0.01, 0.02}"


@pytest.mark.parametrize(("argument", "message"), [
    ("lidar.sigma", "expected KEY=VALUES"),
    ("lidar.sigma=", "values: expected"),
    ("2gap:lidar.sigma=1", "label: expected letters"),
    ("lidar.sigma&lidar.sigma=1", "a path is tied to itself"),
    ("lidar.sigma&=1", "dotted YAML path"),
])  # fmt: skip
def test_parse_vary_rejects_with_the_argument(argument, message):
    with pytest.raises(FpfmError) as err:
        sweep.parse_vary(argument)
    (line,) = err.value.lines
    assert line.startswith(f"--vary {argument!r}: ") and message in line


VIEW = expanded(parse_experiment(TWO_POSTS, "two"))
DANGER = "controller.fis.inputs.d_obs.sets.Danger.params[3]"


@pytest.mark.parametrize(("arguments", "message"), [
    (["lidar.sigmaa=1"], "lidar.sigmaa: not a setting (lidar has: beams, range_min"),
    (["world.obstacles[2].radius=1"], "world.obstacles[2]: world.obstacles has 2 entries"),
    (["lidar[0]=1"], "lidar[0]: lidar is not a list"),
    (["lidar=1"], "lidar: a mapping; vary one of its keys (beams, range_min"),
    (["world.obstacles=1"], "world.obstacles: a list; vary one of its entries"),
    (["lidar.sigma=0.1,abc"], "expected numbers (the setting is a number), found 'abc'"),
    (["robot.contact=true,maybe"], "expected true or false, found 'maybe'"),
    (["s:formation.shape&lidar.sigma=1"], "tied paths hold different types"),
    (["-formation.shape=line"], "only numbers can be negated"),
    (["controller.fis.inputs.d_ob.sets.Danger.params[3]=0.2"],
     "controller.fis.inputs.d_ob: not a setting (controller.fis.inputs has: d_tar, d_obs, "
     "d_neb1, d_neb2)"),
    (["controller.fis.inputs.d_obs.sets.Danger.params[4]=0.2"],
     "controller.fis.inputs.d_obs.sets.Danger.params has 4 entries"),
    (["controller.gains.k_tarr=0.2"],
     "controller.gains.k_tarr: not a setting (controller.gains has: k_tar, k_obs, k_form)"),
    (["runs=1,2"], "runs: set it with --runs"),
    (["lidar.sigma=1", "a:lidar.sigma=2"], "lidar.sigma: already varied"),
    (["a:lidar.sigma=1", "a:comms.delay=2"], "two axes are both named 'a'"),
])  # fmt: skip
def test_check_axes_rejects_in_one_line_naming_the_axis(arguments, message):
    with pytest.raises(FpfmError) as err:
        sweep.check_axes([sweep.parse_vary(a) for a in arguments], VIEW)
    (line,) = err.value.lines
    assert message in line, line
    if "two axes" not in line:
        assert line.startswith(f"--vary {arguments[-1]!r}: "), line


def test_values_take_the_type_of_their_setting():
    arguments = ["formation.shape=line,wedge", "robot.contact=true,False",
                 "lidar.beams=360,720", "controller.perception.model=per_beam,grouped"]  # fmt: skip
    axes = sweep.check_axes([sweep.parse_vary(a) for a in arguments], VIEW)
    assert [a.values for a in axes] == [
        ("line", "wedge"), (True, False), (360.0, 720.0), ("per_beam", "grouped"),
    ]  # fmt: skip
    cells = sweep.build_cells(TWO_POSTS, axes, "two.yaml")
    assert len(cells) == 2**4
    last = cells[-1].experiment
    assert (last.formation.shape, last.robot.contact, controllers.pfm(last).perception.model) == (
        "wedge", False, "grouped",
    )  # fmt: skip
    assert type(last.lidar.beams) is int and last.lidar.beams == 720
    assert len({c.settings for c in cells}) == len(cells)  # every cell its own settings


def test_rule_groups_are_dropped_by_an_axis():
    axes = sweep.check_axes(
        [sweep.parse_vary("controller.fis.drop=none,obstacle,target+neighbour")], VIEW
    )
    cells = sweep.build_cells(TWO_POSTS, axes, "two.yaml")
    assert [c.experiment.fis.drop for c in cells] == ["none", "obstacle", "target+neighbour"]
    assert cells[0].settings == sweep.settings_hash(parse_experiment(TWO_POSTS, "two.yaml"))
    assert len({c.settings for c in cells}) == 3


def test_cells_set_values_negated_and_create_missing_sections():
    axes = [sweep.parse_vary(f"{GAP}=0.3,0.5"), sweep.parse_vary("lidar.sigma=0,0.02")]
    axes = sweep.check_axes(axes, VIEW)
    cells = sweep.build_cells(TWO_POSTS, axes, "two.yaml")
    assert [c.values for c in cells] == [(0.3, 0.0), (0.3, 0.02), (0.5, 0.0), (0.5, 0.02)]
    last = cells[-1].experiment
    assert [ob.center for ob in last.world.obstacles] == [(1.5, 0.5), (1.5, -0.5)]
    assert last.lidar.sigma == 0.02  # TWO_POSTS has no lidar section
    assert "lidar" not in TWO_POSTS and TWO_POSTS["world"]["obstacles"][0]["center"] == [1.5, 0.4]
    assert sweep_report.cell_text(axes, cells[0].values) == "gap = 0.3, lidar.sigma = 0"


def test_a_cell_that_fails_validation_is_one_line_naming_vary_and_cell():
    axes = sweep.check_axes([sweep.parse_vary("lidar.range_min=0.12,5")], VIEW)
    with pytest.raises(FpfmError) as err:
        sweep.build_cells(TWO_POSTS, axes, "two.yaml")
    (line,) = err.value.lines
    assert line.startswith("--vary 'lidar.range_min=0.12,5': cell lidar.range_min = 5: lidar")
    assert "range_min (5.0) must be smaller than range_max" in line and "two.yaml" not in line


def test_set_value_refuses_a_shorthand_in_the_way():
    data = {"robots": 3}
    with pytest.raises(FpfmError, match="robots: the YAML gives 3 here"):
        sweep.set_value(data, ("robots", "start_behind"), 0.5)


def test_spans():
    assert sweep_report._spans([0.1, 0.2, 0.3, 0.4, 0.5], {0.1, 0.2, 0.4}) == "0.1–0.2, 0.4"
    assert sweep_report._spans([1.0, 2.0], set()) == "none"
    assert sweep_report._spans(["line", "wedge", "grid"], {"line", "wedge"}) == "line, wedge"


def test_bad_key_exits_2_with_one_line(study, write_yaml, tmp_path):
    result = study("sweep", write_yaml(TWO_POSTS), "--vary", "controller.r_obss=0.2,0.3",
                   "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert lines == [
        "error: --vary 'controller.r_obss=0.2,0.3': controller.r_obss: not a "
        "setting (controller has: kind, r_tar, r_obs, k_v, k_omega, epsilon, "
        "force_clip, blend, gains, perception, fis)"
    ]
    assert not (tmp_path / "mini").exists()


def test_a_cell_that_fails_names_the_axis_whose_setting_it_concerns():
    axes = sweep.check_axes(
        [sweep.parse_vary("lidar.sigma=0,0.01"), sweep.parse_vary("formation.shape=line,lin")],
        VIEW,
    )
    with pytest.raises(FpfmError) as err:
        sweep.build_cells(TWO_POSTS, axes, "two.yaml")
    (line,) = err.value.lines
    assert line.startswith(
        "--vary 'formation.shape=line,lin': cell lidar.sigma = 0, formation.shape = lin: "
        "formation.shape: expected "
    ), line


# --- derived settings: the FIS by path, defaults the YAML does not write -------------------


def test_a_fis_path_sets_one_breakpoint_of_the_variable_each_cell_derives():
    axes = sweep.check_axes(
        [sweep.parse_vary(f"{DANGER}=0.21,0.24"), sweep.parse_vary("controller.r_obs=0.3,0.4")],
        VIEW,
    )
    cells = sweep.build_cells(TWO_POSTS, axes, "two.yaml")
    for cell in cells:
        danger, r_obs = cell.values
        exp = cell.experiment
        fis = default_fis(exp.formation.r_form, controllers.pfm(exp).r_tar, r_obs)  # as derived
        derived = fis.inputs["d_obs"].sets
        got = exp.fis.inputs["d_obs"].sets
        assert got["Danger"].params == [*derived["Danger"].params[:3], danger]
        assert got["Caution"] == derived["Caution"] and got["Safety"] == derived["Safety"]
        assert exp.fis.inputs["d_tar"] == fis.inputs["d_tar"]  # other variables untouched
        assert exp.fis.rules == fis.rules
        assert cell.notes == (
            "controller.fis.inputs.d_obs: not in the YAML, written out as derived in this cell",
        )
    assert "fis" not in TWO_POSTS.get("controller", {})


def test_a_fis_path_in_the_yamls_own_override_is_set_there():
    fis = default_fis(0.5).inputs["d_obs"].model_dump()
    fis["sets"]["Danger"]["params"] = [0.1, 0.1, 0.12, 0.14]
    raw = TWO_POSTS | {"controller": {"fis": {"inputs": {"d_obs": fis}}}}
    view = expanded(parse_experiment(copy.deepcopy(raw), "two"))
    axes = sweep.check_axes([sweep.parse_vary(f"{DANGER}=0.16")], view)
    (cell,) = sweep.build_cells(raw, axes, "two.yaml")
    assert cell.experiment.fis.inputs["d_obs"].sets["Danger"].params == [0.1, 0.1, 0.12, 0.16]
    assert cell.notes == ()


def test_a_fis_value_that_breaks_the_set_is_one_line_naming_the_axis():
    axes = sweep.check_axes([sweep.parse_vary(f"{DANGER}=0.2,0.12")], VIEW)
    with pytest.raises(FpfmError) as err:
        sweep.build_cells(TWO_POSTS, axes, "two.yaml")
    (line,) = err.value.lines
    assert line.startswith(f"--vary '{DANGER}=0.2,0.12': cell {DANGER} = 0.12: ")
    assert "non-decreasing order" in line


def test_gains_left_to_the_fis_are_written_out_before_one_is_varied():
    axes = sweep.check_axes([sweep.parse_vary("controller.gains.k_tar=0.2,0.6")], VIEW)
    cells = sweep.build_cells(TWO_POSTS, axes, "two.yaml")
    assert "gains" not in TWO_POSTS.get("controller", {})
    # The default FIS on target, in free space, neighbours at r_form: rules 1, 6, 8, 11 fire
    # fully, k_obs and k_form are S = trapmf(0, 0, .1, .3) whose centroid is 13/120.
    for cell, k_tar in zip(cells, (0.2, 0.6), strict=True):
        gains = controllers.pfm(cell.experiment).gains
        assert gains.k_tar == k_tar
        assert gains.k_obs == pytest.approx(13 / 120, abs=1e-6)
        assert gains.k_form == pytest.approx(13 / 120, abs=1e-6)
        assert controllers.fixed_gains(cell.experiment).k_tar == k_tar  # what fixed runs use
        (note,) = cell.notes
        assert note.startswith("controller.gains: fis_free_space, written out as the FIS's")
        assert "k_tar=0.45, k_obs=0.108333333333" in note


def test_a_derived_value_swept_to_itself_keeps_the_settings_of_the_base():
    base = parse_experiment(copy.deepcopy(TWO_POSTS), "two")
    derived = sweep._lookup(VIEW, sweep.parse_path(DANGER))
    k_tar = VIEW["controller"]["gains"]["k_tar"]  # the FIS's output in free space
    axes = [sweep.parse_vary(f"{DANGER}=0.25,{derived}"),
            sweep.parse_vary(f"controller.gains.k_tar=0.3,{number(k_tar)}")]  # fmt: skip
    cells = sweep.build_cells(TWO_POSTS, sweep.check_axes(axes, VIEW), "two.yaml")
    same = cells[-1]  # both values as the cell derives them
    assert same.settings == sweep.settings_hash(base) and same.notes == ()
    assert same.experiment.fis == base.fis and same.experiment._fis_override is None
    assert controllers.pfm(same.experiment).gains == controllers.pfm(base).gains
    assert len({c.settings for c in cells}) == 4  # the other three each their own settings
    assert len(cells[0].notes) == 2 and len(cells[1].notes) == 1 and len(cells[2].notes) == 1


def test_a_cells_yaml_loads_as_the_same_settings():
    axes = sweep.check_axes(
        [sweep.parse_vary(f"{DANGER}=0.25"), sweep.parse_vary("controller.gains.k_obs=0.3")],
        VIEW,
    )
    (cell,) = sweep.build_cells(TWO_POSTS, axes, "two.yaml")
    text = sweep.cell_yaml(cell)
    assert text.startswith(f"# sweep cell {DANGER} = 0.25, controller.gains.k_obs = 0.3")
    assert "# controller.gains: fis_free_space, written out" in text
    again = parse_experiment(yaml.safe_load(text), "cell.yaml")
    assert sweep.settings_hash(again) == cell.settings
    assert again.fis == cell.experiment.fis


# --- per-run values and the per-cell summary -------------------------------------------------


def _robot(**stats):
    return dict.fromkeys(robot_keys()) | stats


def test_a_runs_value_combines_its_robots_by_what_the_statistic_is():
    robots = [
        _robot(avg_E_f=0.01, max_E_t=0.7, min_clearance=0.2, collision_steps=2, collided=True,
               success=True, longest_stuck=6.0, arrival_time=50.0, stuck_time=1.0),
        _robot(avg_E_f=0.03, max_E_t=0.9, min_clearance=0.1, collision_steps=1, collided=False,
               success=False, longest_stuck=1.0, arrival_time=None, stuck_time=3.0),
        _robot(avg_E_f=None, max_E_t=0.8, min_clearance=0.3, collision_steps=0, collided=False,
               success=True, longest_stuck=None, arrival_time=40.0, stuck_time=2.0),
    ]  # fmt: skip
    value = run_statistics({"robots": robots})
    assert value["avg_E_f"] == pytest.approx(0.02)  # mean of the robots that define it
    assert value["max_E_t"] == 0.9 and value["min_clearance"] == 0.1
    assert value["collision_steps"] == 3 and value["collided"] == 1.0
    assert value["success"] == pytest.approx(2 / 3) and value["stuck_time"] == 2.0
    assert value["longest_stuck"] == 6.0 and value["stall"] == 1.0  # over 5 s
    assert math.isnan(value["arrival_time"])  # one robot never arrived
    assert math.isnan(value["dheading_near_obstacles"])  # no robot defines it
    both = [r | {"arrival_time": 45.0} for r in robots]
    assert run_statistics({"robots": both})["arrival_time"] == 45.0


def test_the_store_table_and_the_sweep_combine_a_runs_robots_the_same_way():
    robots = [_robot(robot=k + 1, avg_E_t=0.1 * (k + 1), avg_E_f=0.02, accuracy_t=99.0,
                     accuracy_f=99.5, min_clearance=0.3 - 0.1 * k, stuck_time=2.0 * k + 1,
                     collided=False, success=True) for k in range(3)]  # fmt: skip
    store_run = store_report._per_run(pd.DataFrame([r | {"run": 1} for r in robots]))
    sweep_run = run_statistics({"robots": robots})
    assert store_run.loc[1, "stuck_time"] == sweep_run["stuck_time"] == 3.0  # (1 + 3 + 5) / 3
    assert store_run.loc[1, "min_clearance"] == sweep_run["min_clearance"] == pytest.approx(0.1)
    assert store_run.loc[1, "avg_E_t"] == pytest.approx(sweep_run["avg_E_t"]) == 0.2
    # compare.md's view of the same run: its worst robot
    assert compare.worst_run_value({"robots": robots}, "stuck_time") == 5.0


def test_a_runs_interval_skips_undefined_runs_and_counts_zero_one_values():
    values = [1.0, math.nan, 0.0, 1.0]
    assert stats.run_interval(values, zero_one=True) == stats.proportion_interval(2, 3)
    assert stats.run_interval([0.2, math.nan, 0.4, 0.3]) == stats.mean_interval([0.2, 0.4, 0.3])


# --- the command ----------------------------------------------------------------------------


def _folder(out, labels):
    """The one sweep folder of experiment mini in ``out`` whose labels are ``labels``."""
    (folder,) = (out / "mini").glob(f"sweep-{labels}-*")
    return folder


THREE = ("--vary", "formation.shape=line,wedge", "--vary", f"{DANGER}=0.25,0.3",
         "--vary", "k:controller.gains.k_tar=0.3,0.6")  # fmt: skip


def test_a_three_axis_sweep_with_a_categorical_and_a_fis_axis_maps_the_metric(
    study, write_yaml, tmp_path
):
    path = write_yaml(TWO_POSTS)
    result = study("sweep", path, *THREE, "--runs", "2", "--metric", "avg_E_f",
                   "--jobs", "2", "--out", tmp_path / "a")  # fmt: skip
    assert result.exit_code == 0, result.output
    folder = _folder(tmp_path / "a", "formation.shape-controller.fis.inputs.d_obs.sets.Danger*")
    runs = pd.read_csv(folder / "sweep_runs.csv")
    labels = ["formation.shape", DANGER, "k"]
    assert list(runs.columns[:5]) == [*labels, "controller", "run"]
    assert len(runs) == 8 * 2 * 2  # cells × controllers × runs
    assert runs[labels].drop_duplicates().values.tolist() == [
        [s, d, k] for s in ("line", "wedge") for d in (0.25, 0.3) for k in (0.3, 0.6)
    ]
    # The FIS does not read controller.gains: its runs are the same for both values of k.
    fis = runs[runs["controller"] == "fis"]
    low, high = (fis[fis["k"] == k].drop(columns=["k", "settings"]) for k in (0.3, 0.6))
    assert low.reset_index(drop=True).equals(high.reset_index(drop=True))
    fixed = runs[runs["controller"] == "fixed"]
    assert not fixed[fixed["k"] == 0.3]["avg_E_t"].equals(fixed[fixed["k"] == 0.6]["avg_E_t"])
    summary = pd.read_csv(folder / "sweep.csv")
    assert len(summary) == 8 * 2 * len(swept())
    # The summary's mean is the mean of the per-run rows; its interval is stats'.
    mine = sweep_report.of_measure(summary, "avg_E_f")
    again = runs.groupby([*labels, "controller"], sort=False)["avg_E_f"]
    assert np.allclose(mine["mean"], again.mean().to_numpy(), rtol=0, atol=1e-15)
    first = runs[(runs[[*labels, "controller"]] == [*runs.iloc[0][labels], "fis"]).all(axis=1)]
    interval = stats.mean_interval(first["avg_E_f"])
    assert (mine.loc[0, "ci_low"], mine.loc[0, "ci_high"]) == pytest.approx(
        (interval.low, interval.high)
    )
    assert (folder / "sweep_avg_E_f.png").stat().st_size > 0
    assert not (folder / "sweep_success.png").exists()  # --metric chose what is drawn
    text = (folder / "sweep.md").read_text()
    assert "2 × 2 × 2 = 8 cells × 2 runs" in text and "## avg E_f [m] (`avg_E_f`)" in text
    assert "FIS, k = 0.6:" in text and "fixed gains, k = 0.3:" in text
    assert "controller.gains: fis_free_space, written out" in text
    yamls = sorted((folder / "cells").glob("*.yaml"))
    assert {p.stem for p in yamls} == set(runs["settings"])
    # Resumed with one cell gone and another number of workers: the same bytes.
    before = {p.name: p.read_bytes() for p in folder.rglob("*.*") if p.suffix != ".png"}
    gone = sorted((folder / "cells").glob("*.json"))[0]
    gone.unlink()
    again_result = study("sweep", path, *THREE, "--runs", "2", "--metric", "avg_E_f",
                         "--jobs", "1", "--out", tmp_path / "a")  # fmt: skip
    assert "15 of 16 cells × controllers kept" in again_result.output
    after = {p.name: p.read_bytes() for p in folder.rglob("*.*") if p.suffix != ".png"}
    assert after == before and gone.name in after


def test_an_axis_over_controller_kind_runs_each_cells_own_controller(study, write_yaml, tmp_path):
    args = ("sweep", write_yaml(TWO_POSTS), "--vary", "controller.kind=fis,fixed",
            "--vary", "controller.r_obs=0.2,0.3", "--runs", "1", "--jobs", "1")  # fmt: skip
    result = study(*args, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    runs = pd.read_csv(_folder(tmp_path, "controller.kind-controller.r_obs") / "sweep_runs.csv")
    assert runs["controller"].tolist() == runs["controller.kind"].tolist() == [
        "fis", "fis", "fixed", "fixed",
    ]  # fmt: skip
    both = study(*args, "--controllers", "fis", "--out", tmp_path)
    assert both.exit_code == 2 and "--controllers: not with --vary controller.kind" in both.output


def test_an_unknown_controller_kind_is_left_to_the_schema_and_names_the_axis(
    study, write_yaml, tmp_path
):
    result = study("sweep", write_yaml(TWO_POSTS), "--vary", "controller.kind=fis,nosuch",
                   "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 2
    (line,) = result.stderr.splitlines()
    assert line.startswith(
        "error: --vary 'controller.kind=fis,nosuch': cell controller.kind = nosuch: "
        "controller.kind: expected "
    ), line


def test_an_unknown_metric_lists_the_valid_ones_before_any_run(study, write_yaml, tmp_path):
    result = study("sweep", write_yaml(TWO_POSTS), "--vary", "lidar.sigma=0,0.01",
                   "--metric", "avg_Ef", "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [
        "error: --metric 'avg_Ef': expected a per-run statistic, one of "
        + ", ".join(s.name for s in swept())
    ]
    assert not (tmp_path / "mini").exists()


def test_three_axes_over_the_cell_limit_are_refused_in_one_line(study, write_yaml, tmp_path):
    result = study("sweep", write_yaml(TWO_POSTS), "--vary", "lidar.sigma=0:0.1:30",
                   "--vary", "controller.r_obs=0.2:0.4:30", "--vary", "formation.r_form=0.4:0.6:30",
                   "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 2
    (line,) = result.stderr.splitlines()
    assert "27,000 cells" in line and "at most 10,000 cells" in line


def test_a_2x2_sweep_writes_rows_summary_report_and_heat_maps(study, write_yaml, tmp_path):
    result = study(
        "sweep",
        write_yaml(TWO_POSTS),
        "--vary",
        f"{GAP}=0.35,0.45",
        "--vary",
        "controller.r_obs=0.2:0.3:2",
        "--jobs",
        "2",
        "--out",
        tmp_path,
    )
    assert result.exit_code == 0, result.output
    folder = _folder(tmp_path, "gap-controller.r_obs")
    table = sweep_report.of_measure(pd.read_csv(folder / "sweep.csv"), "success")
    assert len(table) == 4 * 2
    assert list(table.columns[:4]) == ["gap", "controller.r_obs", "controller", "gains"]
    assert table[["gap", "controller.r_obs"]].drop_duplicates().values.tolist() == [
        [0.35, 0.2],
        [0.35, 0.3],
        [0.45, 0.2],
        [0.45, 0.3],
    ]
    assert table["controller"].tolist() == ["fis", "fixed"] * 4
    assert (table["runs"] == 2).all()
    for name in ("sweep_success.png", "sweep_stuck_time.png"):
        assert (folder / name).stat().st_size > 0
    text = (folder / "sweep.md").read_text()
    assert "2 × 2 = 4 cells × 2 runs" in text and "- **FIS**: holds in" in text
    assert "Success rate per cell (✓ holds):\n\nFIS:" in text and "\nfixed gains:\n" in text
    assert not (tmp_path / "mini/runs").exists()  # sweeps keep traces in memory


def test_one_cell_is_reported_as_one_geometry(study, write_yaml, tmp_path):
    result = study("sweep", write_yaml(TWO_POSTS), "--vary", "lidar.sigma=0.01", "--runs", "1",
                   "--controllers", "fis", "--jobs", "1", "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 0, result.output
    text = (_folder(tmp_path, "lidar.sigma") / "sweep.md").read_text()
    assert "in the only cell (lidar.sigma = 0.01): one geometry, no range." in text
    assert (
        "= 1 cell × 1 run (base seed 0, run 1, " in text and "× 1 controller (fis) = 1 run." in text
    )
    assert "1 cell × 1 run × 1 controller = 1 run of 50 steps" in " ".join(result.output.split())


def test_the_fis_resolution_is_swept_as_a_whole_number():
    axes = sweep.check_axes([sweep.parse_vary("controller.fis.resolution=101,201")], VIEW)
    cells = sweep.build_cells(TWO_POSTS, axes, "two.yaml")
    assert [c.experiment.fis.resolution for c in cells] == [101, 201]
    assert all(type(c.experiment.fis.resolution) is int for c in cells)


def _summary(axes, controllers, name="avg_E_f"):
    """A synthetic sweep.csv: the mean of each cell a distinct number from its position."""
    rows = []
    for k, values in enumerate(itertools.product(*(a.values for a in axes), controllers)):
        rows.append(
            dict(zip([a.label for a in axes] + ["controller"], values, strict=True))
            | {"measure": name, "n": 2, "mean": float(k), "ci_low": k - 0.5, "ci_high": k + 0.5}
            | {"label": {"fis": "FIS", "fixed": "fixed gains"}[values[-1]]}  # the registry's
        )
    return pd.DataFrame(rows)


def test_each_facet_of_a_four_axis_grid_shows_its_own_cells():
    axes = [sweep.parse_vary(a) for a in ("a=1,2", "b=x,y", "c=3,4,5", "d=6,7")]
    summary = _summary(axes, ["fis", "fixed"])
    fig = sweep_report.plot_metric(summary, axes, "avg_E_f")
    panels = [ax for ax in fig.axes if ax.images and ax.get_title()]
    assert len(panels) == 2 * 3 * 2  # controllers × c × d
    for ax in panels:
        name, c, d = ax.get_title().split(", ")
        controller = {"FIS": "fis", "fixed gains": "fixed"}[name]
        rows = summary[
            (summary["controller"] == controller)
            & (summary["c"] == float(c.removeprefix("c = ")))
            & (summary["d"] == float(d.removeprefix("d = ")))
        ]
        expected = [[rows[(rows["a"] == a) & (rows["b"] == b)]["mean"].item() for a in (1, 2)]
                    for b in ("x", "y")]  # fmt: skip
        assert ax.images[0].get_array().tolist() == expected


def test_more_facets_than_a_figure_holds_leave_the_figure_out():
    axes = [sweep.parse_vary(a) for a in ("a=1,2", "b=3,4", "c=1:5:5", "d=1,2,3")]
    assert sweep_report.MAX_PANELS < 2 * 5 * 3  # controllers × c × d
    assert sweep_report.plot_metric(_summary(axes, ["fis", "fixed"]), axes, "avg_E_f") is None
    one_axis = [sweep.parse_vary("formation.shape=line,wedge,circle")]
    fig = sweep_report.plot_metric(_summary(one_axis, ["fis"]), one_axis, "avg_E_f")
    (bars,) = fig.axes[0].containers  # one line with its intervals, categorical x
    assert bars.lines[0].get_ydata().tolist() == [0.0, 1.0, 2.0]
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["line", "wedge", "circle"]


# --- one folder per sweep -------------------------------------------------------------------


def test_a_sweep_over_the_same_axes_with_other_values_keeps_the_first(study, write_yaml, tmp_path):
    path = write_yaml(TWO_POSTS)
    common = ("--controllers", "fis", "--runs", "1", "--jobs", "1", "--out", tmp_path)
    first = study("sweep", path, "--vary", "comms.delay=0,0.2", *common)
    assert first.exit_code == 0, first.output
    (folder,) = (tmp_path / "mini").glob("sweep-comms.delay-*")
    before = (folder / "sweep.md").read_bytes()
    second = study("sweep", path, "--vary", "comms.delay=0.4,0.6", *common)
    assert second.exit_code == 0, second.output
    folders = sorted((tmp_path / "mini").glob("sweep-comms.delay-*"))
    assert len(folders) == 2 and (folder / "sweep.md").read_bytes() == before
    delays = {f: set(pd.read_csv(f / "sweep_runs.csv")["comms.delay"]) for f in folders}
    assert sorted(map(sorted, delays.values())) == [[0.0, 0.2], [0.4, 0.6]]
    again = study("sweep", path, "--vary", "comms.delay=0,0.2", *common, "--metric", "avg_E_f")
    assert "2 of 2 cells × controllers kept" in again.output  # the same sweep finds its folder
    assert len(list((tmp_path / "mini").glob("sweep-comms.delay-*"))) == 2


def test_the_folder_name_tells_apart_everything_a_sweeps_results_depend_on():
    base = parse_experiment(copy.deepcopy(TWO_POSTS), "two")
    axes = sweep.check_axes([sweep.parse_vary(f"{GAP}=0.35,0.45")], VIEW)
    name = sweep.folder_name(base, axes, ["fis", "fixed"])
    assert name.startswith("sweep-gap-") and name == sweep.folder_name(base, axes, ["fis", "fixed"])
    others = [
        sweep.folder_name(base, sweep.check_axes([sweep.parse_vary(f"{GAP}=0.35,0.5")], VIEW),
                          ["fis", "fixed"]),
        sweep.folder_name(base, sweep.check_axes([sweep.parse_vary("gap:lidar.sigma=0,0.1")],
                                                 VIEW), ["fis", "fixed"]),
        sweep.folder_name(base, axes, ["fis"]),
        sweep.folder_name(base, axes, ["fixed", "fis"]),
        sweep.folder_name(base.model_copy(update={"runs": 3}), axes, ["fis", "fixed"]),
        sweep.folder_name(base.model_copy(update={"seed": 7}), axes, ["fis", "fixed"]),
        sweep.folder_name(parse_experiment(TWO_POSTS | {"duration": 6.0}, "two"), axes,
                          ["fis", "fixed"]),
    ]  # fmt: skip
    assert len({name, *others}) == 1 + len(others)
    # The label names the folder; it is not part of what the results depend on.
    renamed = sweep.check_axes([sweep.parse_vary(f"{GAP.replace('gap', 'w')}=0.35,0.45")], VIEW)
    assert sweep.folder_name(base, renamed, ["fis", "fixed"]) == "sweep-w-" + name.split("-")[-1]


SIX = [f"controller.fis.inputs.d_obs.sets.{s}.params[{i}]={v}"
       for s, i, v in (("Danger", 0, 0.1), ("Danger", 1, 0.1), ("Danger", 2, 0.15),
                       ("Danger", 3, 0.2), ("Caution", 0, 0.15), ("Caution", 1, 0.2))]  # fmt: skip


def test_six_long_axes_get_a_folder_name_that_fits_and_run(study, write_yaml, tmp_path):
    base = parse_experiment(copy.deepcopy(TWO_POSTS), "two")
    axes = sweep.check_axes([sweep.parse_vary(a) for a in SIX], VIEW)
    assert sum(len(a.label) for a in axes) > 255  # labels alone: longer than a file name
    name = sweep.folder_name(base, axes, ["fis"])
    assert len(name) <= len("sweep-") + sweep.MAX_LABELS + len("-12345678")
    assert name.startswith("sweep-controller.fis.inputs.d_obs.sets.Danger.params_0_-contr")
    args = [a for vary in SIX for a in ("--vary", vary)]
    result = study("sweep", write_yaml(TWO_POSTS), *args, "--controllers", "fis", "--runs", "1",
                   "--jobs", "1", "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 0, result.output
    (folder,) = (tmp_path / "mini").glob("sweep-*")
    assert (folder / "sweep.md").exists() and list((folder / "cells").glob("*.yaml"))


def test_a_sweep_folder_that_cannot_be_made_fails_before_any_run(
    study, write_yaml, tmp_path, monkeypatch
):
    from fpfm_cli.runs import runner

    ran = []
    monkeypatch.setattr(runner, "simulate_batch", lambda jobs, *args: ran.extend(jobs) or [])
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "mini").write_text("a file where the experiment's folder goes")
    result = study("sweep", write_yaml(TWO_POSTS), "--vary", "comms.delay=0,0.2", "--runs", "1",
                   "--jobs", "1", "--out", tmp_path / "o")  # fmt: skip
    assert result.exit_code == 2 and not ran
    (line,) = result.stderr.splitlines()
    assert line.startswith("error: ") and "cannot create the sweep's folder" in line


def test_a_sweep_with_every_cell_kept_starts_no_runs(study, write_yaml, tmp_path, monkeypatch):
    from fpfm_cli.runs import engines

    args = ("sweep", write_yaml(TWO_POSTS), "--vary", "comms.delay=0,0.2", "--controllers",
            "fis", "--runs", "1", "--jobs", "1", "--out", tmp_path)  # fmt: skip
    assert study(*args).exit_code == 0
    started = []
    monkeypatch.setattr(engines.Pool, "map", lambda *a, **k: started.append(a) or [])
    again = study(*args)
    assert again.exit_code == 0, again.output
    assert started == [] and "starting" not in again.output
    assert "2 of 2 cells × controllers kept" in again.output
    assert "nothing left to run;" in again.output


# --- wording --------------------------------------------------------------------------------


def test_with_a_kind_axis_the_words_are_about_the_other_axes():
    axes = [sweep.parse_vary(a) for a in ("controller.kind=fis,fixed", "k=0.3,0.6,0.9")]
    table = pd.DataFrame(
        [{"controller.kind": c, "k": k, "controller": c, "holds": c == "fis" and k < 0.8,
          "label": {"fis": "FIS", "fixed": "fixed gains"}[c]}
         for c in ("fis", "fixed") for k in (0.3, 0.6, 0.9)]
    )  # fmt: skip
    assert (
        sweep_report.holds_summary(table, axes, "fis")
        == "**FIS**: holds in 2 of 3 cells: k = 0.3–0.6."
    )
    assert (
        sweep_report.holds_summary(table, axes, "fixed")
        == "**fixed gains**: holds in 0 of 3 cells."
    )
    alone = [axes[0]]
    one = table[table["k"] == 0.3].drop(columns="k")
    assert sweep_report.holds_summary(one, alone, "fis") == (
        "**FIS**: holds in the only cell: one geometry, no range."
    )


def test_one_axis_is_one_table_with_a_row_per_controller():
    axes = [sweep.parse_vary("comms.delay=0,0.2")]
    summary = _summary(axes, ["fis", "fixed"]).assign(text=["a", "b", "c", "d"])
    assert sweep_report._tables(summary, axes, "text", "avg_E_f") == [
        "|  | comms.delay = 0 | comms.delay = 0.2 |\n|---|---|---|\n"
        "| FIS | a | c |\n| fixed gains | b | d |\n"
    ]


def test_an_undefined_metric_is_a_dash_in_the_console(study, write_yaml, tmp_path):
    result = study("sweep", write_yaml(TWO_POSTS), "--vary", "comms.delay=0,0.2", "--runs", "1",
                   "--controllers", "fis", "--jobs", "1", "--metric", "dheading_near_obstacles",
                   "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 0, result.output
    (row,) = [line for line in result.output.splitlines() if "FIS" in line]
    assert row.split("│")[-2].strip() == "—" and "nan" not in result.output


def test_the_error_example_of_the_docs_is_what_fpfm_prints(study, tmp_path):
    text = (Path(__file__).parents[2] / "docs/sweeps.md").read_text()
    command, printed = text.split("### Errors")[1].split("```")[1].strip().splitlines()
    result = study(*command.removeprefix("$ fpfm ").split(), "--out", tmp_path)
    assert result.exit_code == 2 and result.stderr.splitlines() == [printed]
