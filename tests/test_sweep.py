"""`fpfm sweep`: --vary parsing (paths, indices, &, -, linspace), cells, and the written grid."""

from __future__ import annotations

import copy

import pandas as pd
import pytest
from conftest import MINIMAL
from test_compare import study_app
from typer.testing import CliRunner

from fpfm_cli import sweep
from fpfm_cli.analysis import sweep_report
from fpfm_cli.errors import FpfmError
from fpfm_cli.loading import parse_experiment, resolved_dict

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
    ("-1", (-1.0,)),
    ("0:1:5", (0.0, 0.25, 0.5, 0.75, 1.0)),
    ("0.15:0.35:5", (0.15, 0.2, 0.25, 0.3, 0.35)),  # exact decimals, not 0.15000000000000002
    ("0.6:0.5:3", (0.6, 0.55, 0.5)),
])  # fmt: skip
def test_parse_values(text, values):
    assert sweep.parse_values(text) == values


@pytest.mark.parametrize("text", ["", "a,b", "1,,2", "1:2", "1:2:1", "1:2:x", "1,1", "nan", "inf"])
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


RESOLVED = resolved_dict(parse_experiment(TWO_POSTS, "two"))


@pytest.mark.parametrize(("arguments", "message"), [
    (["lidar.sigmaa=1"], "lidar.sigmaa: not a setting (lidar has: beams, range_min"),
    (["world.obstacles[2].radius=1"], "world.obstacles[2]: world.obstacles has 2 entries"),
    (["lidar[0]=1"], "lidar[0]: lidar is not a list"),
    (["controller.kind=1"], "controller.kind: not a number ('fis')"),
    (["lidar=1"], "lidar: not a number"),
    (["runs=1,2"], "runs: set it with --runs"),
    (["lidar.sigma=1", "a:lidar.sigma=2"], "lidar.sigma: already varied"),
    (["a:lidar.sigma=1", "a:comms.delay=2"], "two axes are both named 'a'"),
    (["lidar.sigma=1", "comms.delay=1", "dt=1"], "at most 2 axes"),
])  # fmt: skip
def test_check_axes_rejects(arguments, message):
    with pytest.raises(FpfmError) as err:
        sweep.check_axes([sweep.parse_vary(a) for a in arguments], RESOLVED)
    (line,) = err.value.lines
    assert message in line, line


def test_cells_set_values_negated_and_create_missing_sections():
    axes = [sweep.parse_vary(f"{GAP}=0.3,0.5"), sweep.parse_vary("lidar.sigma=0,0.02")]
    sweep.check_axes(axes, RESOLVED)
    cells = sweep.build_cells(TWO_POSTS, axes, "two.yaml")
    assert [c.values for c in cells] == [(0.3, 0.0), (0.3, 0.02), (0.5, 0.0), (0.5, 0.02)]
    last = cells[-1].experiment
    assert [ob.center for ob in last.world.obstacles] == [(1.5, 0.5), (1.5, -0.5)]
    assert last.lidar.sigma == 0.02  # TWO_POSTS has no lidar section
    assert "lidar" not in TWO_POSTS and TWO_POSTS["world"]["obstacles"][0]["center"] == [1.5, 0.4]
    assert sweep_report.cell_text(axes, cells[0].values) == "gap = 0.3, lidar.sigma = 0"


def test_a_cell_that_fails_validation_is_one_line_naming_vary_and_cell():
    axes = [sweep.parse_vary("lidar.range_min=0.12,5")]
    sweep.check_axes(axes, RESOLVED)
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


def test_a_2x2_sweep_writes_table_report_and_heat_maps(study, write_yaml, tmp_path):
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
    folder = tmp_path / "mini/sweep-gap-controller.r_obs"
    table = pd.read_csv(folder / "sweep.csv")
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
    for name in ("sweep_success.png", "sweep_stuck.png"):
        assert (folder / name).stat().st_size > 0
    text = (folder / "sweep.md").read_text()
    assert "2 × 2 = 4 cells × 2 runs" in text and "- **FIS**: holds in" in text
    assert "Success rate per cell, fixed gains" in text
    assert not (tmp_path / "mini/runs").exists()  # sweeps keep traces in memory


def test_one_cell_is_reported_as_one_geometry(study, write_yaml, tmp_path):
    result = study("sweep", write_yaml(TWO_POSTS), "--vary", "lidar.sigma=0.01", "--runs", "1",
                   "--controllers", "fis", "--jobs", "1", "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 0, result.output
    text = (tmp_path / "mini/sweep-lidar.sigma/sweep.md").read_text()
    assert "in the only cell (lidar.sigma = 0.01): one geometry, no range." in text


def test_fis_settings_cannot_be_swept(study, write_yaml, tmp_path):
    result = study("sweep", write_yaml(TWO_POSTS), "--vary",
                   "controller.fis.resolution=101,201", "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 2
    assert "FIS settings cannot be swept" in result.output
