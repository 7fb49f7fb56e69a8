"""Every bad input of issue 13 is one line naming what is wrong, exit 2, no traceback."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import yaml
from conftest import MINIMAL

from fpfm_cli.experiment import limits
from fpfm_cli.experiment.loading import MAX_YAML_NODES, load_experiment, read_yaml
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.runtime.files import atomic_write_json


def _with(**changes: object) -> dict:
    data = copy.deepcopy(MINIMAL)
    for dotted, value in changes.items():
        node = data
        *parents, last = dotted.split("__")
        for key in parents:
            node = node.setdefault(key, {})
        node[last] = value
    return data


BOMB = "a: &a [x,x,x,x,x,x,x,x,x]\n" + "".join(
    f"{c}: &{c} [*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p}]\n"
    for p, c in zip("abcdefgh", "bcdefghi", strict=True)
)
EIGHT_SETS = {
    "outputs": {
        "k_tar": {
            "universe": [0, 1],
            "sets": {  # the rules name S..VL
                name: {"mf": "trimf", "params": [i / 9, (i + 1) / 9, (i + 2) / 9]}
                for i, name in enumerate(["S", "M", "L", "VL", "e", "f", "g", "h"])
            },
        }
    }
}

BAD_FILES = [  # (YAML text or mapping, what the one line must say)
    (yaml.safe_dump(MINIMAL) + BOMB + "description: *i\n", "aliases are expanded"),
    ("name: x\nname: y\n", "duplicate key 'name'"),
    (yaml.safe_dump(MINIMAL) + "duration: 7.0\n", "duplicate key 'duration'"),
    ("a: &a [*a]\n", "recursive alias"),
    (_with(dt=True), "dt: expected a number, found true"),
    (_with(lidar__sigma=True), "lidar.sigma: expected a number"),
    (_with(dt=1.0e-320), "duration / dt: expected a finite number of steps"),
    (_with(duration=1.0e308), "duration / dt: expected a finite number of steps"),
    (_with(duration=1.0e30), "would need"),
    (_with(lidar__rate=1.0e-320), "lidar.rate: expected at least one scan per run"),
    (_with(comms__delay=1.0e308), "comms.delay: expected at most the duration"),
    (_with(metrics__stuck_window=float("inf")), "metrics.stuck_window: expected a number > 0"),
    (_with(lidar__beams=10**12), "lidar.beams): would need"),
    (_with(robots=20_000), "robot pairs"),
    (  # the path's length overflowed to inf, then NaN FIS inputs and a traceback
        _with(reference__path={"type": "line", "start": [-1e308, 0], "end": [1e308, 0]}),
        "reference.path.start[0]: expected a number >= -1e+07 and <= 1e+07",
    ),
    (
        _with(reference__path={"type": "sine", "length": 5, "amplitude": 1e308, "wavelength": 2}),
        "reference.path.amplitude: expected a number >= -1e+07 and <= 1e+07",
    ),
    (
        _with(
            reference={
                "path": {"type": "sine", "length": 1.0e7, "amplitude": 0.1, "wavelength": 1.0}
            }
        ),
        "reference.path: would need",
    ),
]


@pytest.mark.parametrize(("content", "expected"), BAD_FILES, ids=[b[1] for b in BAD_FILES])
def test_bad_file_is_one_line_exit_2(cli, write_yaml, content, expected: str) -> None:
    path = write_yaml(content)
    result = cli("validate", path)
    assert result.exit_code == 2, result.output
    assert expected in result.output and "Traceback" not in result.output
    assert result.output.startswith(f"error: {path}")


def _count(value: object) -> int:
    if isinstance(value, dict):
        return 1 + sum(_count(k) + _count(v) for k, v in value.items())
    if isinstance(value, list):
        return 1 + sum(_count(v) for v in value)
    return 1


def test_expanded_size_counts_what_expansion_would_build() -> None:
    from fpfm_cli.experiment.loading import _expanded_size, _Loader

    text = "a: &a [1, 2]\nb: &b [*a, *a, {k: *a}]\nc: [*b, *b, 3]\n"
    loader = _Loader(text)
    try:
        size = _expanded_size(loader.get_single_node())
    finally:
        loader.dispose()
    assert size == _count(yaml.safe_load(text))


def test_alias_bomb_is_refused_in_a_moment(write_yaml) -> None:
    with pytest.raises(FpfmError, match=f"at most {MAX_YAML_NODES:,}"):
        read_yaml(write_yaml(BOMB))


def test_fis_resolution_times_sets_is_bounded(write_yaml) -> None:
    data = _with(controller={"fis": EIGHT_SETS | {"resolution": 100_001}})
    with pytest.raises(FpfmError, match=r"controller\.fis: resolution 100,001") as info:
        load_experiment(write_yaml(data))
    # the estimate: (2^8 - 1 + 2^3 - 1 + 2^3 - 1) subsets × (R + 1) × bytes per table point
    need = (255 + 7 + 7) * 100_002 * limits.FIS_TABLE_BYTES
    assert f"FIS tables {limits.gib(need)}" in info.value.lines[0]


def test_polygon_written_closed_is_the_same_polygon(write_yaml) -> None:
    square = [[1, 1], [2, 1], [2, 2], [1, 2]]
    data = _with(world={"obstacles": [{"type": "polygon", "points": [*square, square[0]]}]})
    exp = load_experiment(write_yaml(data))
    assert [list(p) for p in exp.world.obstacles[0].points] == square


def test_vary_sets_an_integer_setting_as_an_integer(cli, write_yaml, tmp_path: Path) -> None:
    path = write_yaml(_with(duration=1.0, runs=1))
    result = cli(
        "sweep",
        path,
        "--vary",
        "lidar.beams=360,720",
        "--controllers",
        "fis",
        "--jobs",
        "1",
        "--out",
        tmp_path / "o",
    )
    assert result.exit_code == 0, result.output


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["sweep", "{file}", "--vary", "controller.r_obs=0.1:1:100000000"], "at most 1,000"),
        (["sweep", "{file}", "--vary", "dt=1e-320,0.1"], "expected a finite number of steps"),
        (["sweep", "{file}", "--vary", "duration=1e308,3"], "expected a finite number of steps"),
        (
            [
                "sweep",
                "{file}",
                "--vary",
                "controller.r_obs=0.1:0.2:1000",
                "--vary",
                "controller.r_tar=0.1:0.2:1000",
            ],
            "at most 10,000 cells",
        ),
        (["run", "{file}", "--runs", "1000000000"], "CPU hours"),
        (["scan", "{file}", "--pose", "1,0,0", "--seed", "-1"], "--seed: expected"),
        (["fis", "plot", "--out", "{dir}/fis.xyz"], "expected a figure file ending in"),
    ],
)
def test_bad_option_is_one_line_exit_2(cli, write_yaml, tmp_path: Path, args, expected) -> None:
    path = write_yaml(MINIMAL)
    result = cli(*(a.format(file=path, dir=tmp_path) for a in args))
    assert result.exit_code == 2, result.output
    assert expected in result.output and "Traceback" not in result.output


@pytest.mark.parametrize("name", ["o[/]", "o[/b]", "o[bold]x"])
def test_markup_in_paths_is_printed_literally(cli, write_yaml, tmp_path: Path, name) -> None:
    path = write_yaml(_with(duration=1.0, runs=1))
    result = cli("run", path, "--jobs", "1", "--out", tmp_path / name)
    assert result.exit_code == 0, result.output
    assert f"{tmp_path / name}/mini/summary.json" in result.output.replace("\n", "")


def test_jobs_are_capped_at_the_cpu_count(cli, write_yaml, tmp_path: Path) -> None:
    from fpfm_cli.runs.runner import cpu_count

    result = cli(
        "run", write_yaml(_with(duration=1.0, runs=2)), "--jobs", "1000", "--out", tmp_path
    )
    assert result.exit_code == 0
    assert f"--jobs 1000 capped at {cpu_count()}" in result.output


def test_strict_json_writes_null_and_a_note(tmp_path: Path) -> None:
    path = atomic_write_json(tmp_path / "s.json", {"a": [1.0, float("nan")], "b": float("inf")})
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    data = json.loads(text)
    assert data["a"] == [1.0, None] and data["b"] is None
    assert data["non_finite"] == ["a[1]: nan written as null", "b: inf written as null"]


@pytest.fixture(scope="module")
def report_folder(tmp_path_factory) -> Path:
    from typer.testing import CliRunner

    from fpfm_cli.cli.app import app

    root = tmp_path_factory.mktemp("reports")
    exp = root / "mini.yaml"
    exp.write_text(yaml.safe_dump(_with(duration=2.0)))
    result = CliRunner().invoke(app, ["run", str(exp), "--jobs", "1", "--out", str(root)])
    assert result.exit_code == 0, result.output
    return root / "mini"


def _edit_summary(folder: Path, edit) -> None:
    summary = json.loads((folder / "summary.json").read_text())
    edit(summary)
    (folder / "summary.json").write_text(json.dumps(summary))


def _drop_last_half_row(text: str) -> str:
    return text[: text.rstrip("\n").rfind("\n") + 20]


def _duplicate_rows(text: str) -> str:
    lines = text.splitlines(True)
    return "".join(lines + lines[1:4])


def _reverse_rows(text: str) -> str:
    lines = text.splitlines(True)
    return lines[0] + "".join(lines[:0:-1])


def _change_one_digit(text: str) -> str:
    lines = text.splitlines(True)
    head, rest = lines[5].split(",", 1)
    cells = rest.split(",")
    cells[1] = str(float(cells[1]) + 1e-6)  # x of one row: same shape, other content
    lines[5] = head + "," + ",".join(cells)
    return "".join(lines)


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (lambda s: s["runs"][0]["robots"][0].update(max_E_t="big"), "max_E_t: Input should be"),
        (lambda s: s["runs"][0]["robots"][0].update(avg_E_t=None), "avg_E_t: Input should be"),
        (lambda s: s["runs"][0]["robots"][0].update(success=1), "success: Input should be"),
        (lambda s: s["runs"].append(s["runs"][0]), "each (controller, run) once"),
        (lambda s: s["runs"][0].update(trace="../../etc/passwd"), "trace: String should match"),
        (lambda s: s.pop("settings"), "summary.json: settings: Field required"),
        (lambda s: s["settings"].update(seed="x"), "settings: seed: expected a whole number"),
    ],
)
def test_report_refuses_a_bad_summary(
    cli, report_folder: Path, tmp_path: Path, edit, expected
) -> None:
    folder = tmp_path / "mini"
    import shutil

    shutil.copytree(report_folder, folder)
    _edit_summary(folder, edit)
    result = cli("report", folder)
    assert result.exit_code == 2 and expected in result.output, result.output


def test_report_refuses_deep_or_non_strict_json(cli, report_folder: Path, tmp_path: Path) -> None:
    import shutil

    folder = tmp_path / "mini"
    shutil.copytree(report_folder, folder)
    (folder / "summary.json").write_text("[" * 100_000 + "]" * 100_000)
    assert "nesting too deep" in cli("report", folder).output
    text = (
        (report_folder / "summary.json")
        .read_text()
        .replace('"max_E_t": ', '"max_E_t": NaN,"x": ', 1)
    )
    (folder / "summary.json").write_text(text)
    result = cli("report", folder)
    assert result.exit_code == 2 and "NaN is not a number in strict JSON" in result.output


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (_drop_last_half_row, "a row cut short"),
        (_duplicate_rows, "one row per robot per step"),
        (_reverse_rows, "in order"),
        (_change_one_digit, "changed after it was written"),
    ],
)
def test_report_checks_traces_against_summary(
    cli, report_folder: Path, tmp_path: Path, change, expected
) -> None:
    import shutil

    folder = tmp_path / "mini"
    shutil.copytree(report_folder, folder)
    trace = folder / "runs" / "fis-seed1.csv"
    trace.write_text(change(trace.read_text()))
    result = cli("report", folder)
    assert result.exit_code == 2, result.output
    assert "fis-seed1.csv" in result.output and expected in result.output


def test_report_of_an_intact_folder_passes(cli, report_folder: Path) -> None:
    assert cli("report", report_folder).exit_code == 0
