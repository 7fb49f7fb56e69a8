"""A friendlier CLI: schema errors in fpfm's words with their line and column, "did you mean",
--version, shell completion, help that fits 80 columns, fpfm scene, paths printed whole."""

from __future__ import annotations

import copy
import importlib.metadata
import re
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import MINIMAL
from typer.main import get_command
from typer.testing import CliRunner

from fpfm_cli.cli.app import app
from fpfm_cli.config.fis import default_fis, spec_to_dict
from fpfm_cli.experiment import schema_doc
from fpfm_cli.experiment.loading import load_experiment
from fpfm_cli.runtime.errors import FpfmError

# pydantic's wording (its message templates for the types the schema uses), never shown
PYDANTIC_WORDS = (
    "Input should",
    "valid dictionary",
    "instance of",
    "after validation",
    "Value error",
    "Assertion failed",
    "Field required",
    "Extra inputs",
    "String should",
    "Unable to extract tag",
    "does not match any of the expected tags",
    "literal[",
    "function-",
    "List should",
    "Tuple should",
    "Dictionary should",
    "unable to parse",
    "unable to interpret",
)


def _error_lines(path: Path) -> list[str]:
    with pytest.raises(FpfmError) as info:
        load_experiment(path)
    return info.value.lines


def _position(text: str, needle: str) -> tuple[int, int]:
    """1-based line and column of the first ``needle`` in ``text``."""
    before = text[: text.index(needle)]
    return before.count("\n") + 1, len(before) - (before.rfind("\n") + 1) + 1


# --- schema errors --------------------------------------------------------------------------------


def test_unknown_key_gets_did_you_mean_and_its_position(write_yaml) -> None:
    text = yaml.safe_dump(MINIMAL, sort_keys=False) + "lidar:\n  sigmma: 0.02\n"
    path = write_yaml(text)
    (line,) = _error_lines(path)
    row, column = _position(text, "sigmma")
    assert line == (
        f"{path}: lidar.sigmma: unknown key, did you mean 'sigma'? (line {row}, column {column})"
    )


def test_unknown_key_without_a_close_match_lists_the_keys(write_yaml) -> None:
    path = write_yaml(yaml.safe_dump(MINIMAL) + "comms:\n  bandwidth: 3\n")
    (line,) = _error_lines(path)
    assert "comms.bandwidth: unknown key (expected one of delay, delay_steps, drop)" in line


def test_a_bad_value_names_its_line_and_column(write_yaml) -> None:
    text = yaml.safe_dump(MINIMAL, sort_keys=False).replace("radius: 0.1", "radius: -0.1")
    path = write_yaml(text)
    (line,) = _error_lines(path)
    row, column = _position(text, "-0.1")
    assert line == (
        f"{path}: world.obstacles[0].radius: expected a number > 0, found -0.1"
        f" (line {row}, column {column})"
    )


def test_a_scene_problem_names_its_line(write_yaml) -> None:
    starts = "robots:\n  starts:\n  - pose: [0, 0, 0]\n  - pose: [0.1, 0, 0]\n  - pose: [0, 1, 0]\n"
    text = yaml.safe_dump({k: v for k, v in MINIMAL.items() if k != "robots"}) + starts
    lines = _error_lines(write_yaml(text))
    row, column = _position(text, "[0.1")
    assert any(
        "robots.starts[1].pose: expected robots to start apart" in x
        and x.endswith(f"(line {row}, column {column})")
        for x in lines
    ), lines


def test_a_value_no_union_member_takes_is_one_line(write_yaml) -> None:
    data = copy.deepcopy(MINIMAL) | {"controller": {"gains": "strong"}}
    (line,) = _error_lines(write_yaml(data))
    assert "controller.gains: expected a mapping (k_tar, k_obs, k_form) or 'fis_free_space'" in line
    data["controller"]["gains"] = {
        "k_tar": 0.5,
        "k_obs": 0.1,
    }  # meant as gains: say what is missing
    (line,) = _error_lines(write_yaml(data))
    assert "controller.gains.k_form: required field is missing" in line


def _set(data: Any, parts: list[str | int], value: Any) -> None:
    for part in parts[:-1]:
        data = data[part] if isinstance(part, int) else data.setdefault(part, {})
    data[parts[-1]] = value


_OBSTACLES = {
    "circle": {"type": "circle", "center": [1.5, 0.0], "radius": 0.1},
    "wall": {"type": "wall", "start": [1.5, 0.5], "end": [2.5, 0.5]},
    "box": {"type": "box", "center": [1.5, 0.5], "size": [0.2, 0.2]},
    "polygon": {"type": "polygon", "points": [[1.5, 0.5], [1.7, 0.5], [1.6, 0.7]]},
}
_PATHS = {
    "line": {"type": "line", "start": [0, 0], "end": [2, 0]},
    "sine": {"type": "sine", "length": 2.0, "amplitude": 0.1, "wavelength": 1.0},
    "waypoints": {"type": "waypoints", "points": [[0, 0], [1, 0], [2, 0]]},
}
_NAMES = {"inputs": "d_tar", "outputs": "k_tar", "sets": None}  # the default FIS's first names


def _base_for(key: schema_doc.Key) -> tuple[dict[str, Any], list[str | int]]:
    """A valid experiment holding ``key``'s section, and the key's place in it."""
    data = copy.deepcopy(MINIMAL)
    if key.path.startswith("controller.fis."):
        data["controller"] = {"fis": spec_to_dict(default_fis(0.5))}
    if key.path.startswith("robots."):
        data["robots"] = {"count": 3}
    if key.path.startswith("robots.starts"):
        data["robots"] = {"starts": [{"pose": [-0.7, y, 0.0]} for y in (0.0, 0.5, -0.5)]}
    if key.path.startswith("world.obstacles[]"):
        data["world"]["obstacles"] = [copy.deepcopy(_OBSTACLES[key.variant])]
    if key.path.startswith("reference.path."):
        data["reference"]["path"] = copy.deepcopy(_PATHS[key.variant])
    place: list[str | int] = []
    node: Any = data
    for raw in key.path.split("."):
        name = raw.removesuffix("[]")
        if name == schema_doc.NAME:
            name = _NAMES.get(str(place[-1])) or next(iter(node))
        place.append(name)
        node = node.get(name, {}) if isinstance(node, dict) else {}
        if raw.endswith("[]"):
            place.append(0)
            node = node[0] if isinstance(node, list) and node else {}
    return data, place


WRONG_VALUES = ("x", [1, 2, 3, 4, 5], {"a": 1}, -1, None, 1.5, [])


@pytest.mark.parametrize("key", schema_doc.every_key(), ids=lambda k: f"{k.path}:{k.variant}")
def test_no_pydantic_wording_for_any_key(tmp_path: Path, key: schema_doc.Key) -> None:
    """Every key of the reference set to values of every wrong kind: each problem is one line
    of fpfm's own words naming the file and a field."""
    refused = 0
    for k, value in enumerate(WRONG_VALUES):
        data, place = _base_for(key)
        _set(data, place, value)
        path = tmp_path / f"bad{k}.yaml"
        path.write_text(yaml.safe_dump(data))
        try:
            load_experiment(path)
        except FpfmError as exc:
            refused += 1
            for line in exc.lines:
                assert line.startswith(f"{path}: "), line
                assert not [w for w in PYDANTIC_WORDS if w in line], (value, line)
                assert "\n" not in line
    assert refused, f"no wrong value of {key.path} was refused: the test checked nothing"


# --- the command line -----------------------------------------------------------------------------


def test_version(cli) -> None:
    result = cli("--version")
    assert result.exit_code == 0
    assert result.output == f"fpfm {importlib.metadata.version('fpfm')}\n"


def test_shell_completion_is_on(cli) -> None:
    assert "--install-completion" in cli("--help").output
    result = CliRunner().invoke(app, ["--show-completion", "bash"], prog_name="fpfm")
    assert result.exit_code == 0 and "_FPFM_COMPLETE" in result.output, result.output


def test_tab_completion_offers_experiments(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "local_mine.yaml").write_text("name: x\n")
    env = {"_FPFM_COMPLETE": "complete_bash", "COMP_WORDS": "fpfm run local_", "COMP_CWORD": "2"}
    result = CliRunner().invoke(app, [], env=env, prog_name="fpfm")
    assert result.output.split() == ["local_minimum_line", "local_minimum_sine", "local_mine.yaml"]


def _commands(group: Any, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], Any]]:
    out = [(path, group)]
    for name, command in getattr(group, "commands", {}).items():
        out += _commands(command, (*path, name))
    return out


COMMANDS = _commands(get_command(app))


@pytest.mark.parametrize(
    ("path", "command"), COMMANDS, ids=[" ".join(p) or "fpfm" for p, _ in COMMANDS]
)
def test_help_fits_80_columns_and_keeps_every_word_whole(path, command) -> None:
    result = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "80"})
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert max(map(len, lines)) <= 80, [x for x in lines if len(x) > 80]
    texts = [command.help or ""] + [getattr(p, "help", None) or "" for p in command.params]
    for word in {w for text in texts for w in text.split()}:
        assert any(word in line for line in lines), (
            f"{word!r} is cut in `fpfm {' '.join(path)} --help`"
        )


def test_scene_draws_before_anything_runs(tmp_path: Path, monkeypatch, write_yaml) -> None:
    monkeypatch.chdir(tmp_path)
    long_dir = tmp_path / ("a-folder-with-a-long-name-" * 3)
    long_dir.mkdir()
    out = long_dir / "scene.png"
    result = CliRunner().invoke(
        app, ["scene", str(write_yaml(MINIMAL)), "--out", str(out)], env={"COLUMNS": "40"}
    )
    assert result.exit_code == 0, result.output
    assert out.read_bytes().startswith(b"\x89PNG")
    assert str(out) in result.output.replace("\n", "") and str(out) in result.output  # not wrapped
    assert sorted(p.name for p in tmp_path.iterdir()) == [long_dir.name, "exp.yaml"]  # no runs


def test_scene_draws_each_start_pose(write_yaml) -> None:
    from matplotlib.patches import Circle

    from fpfm_cli.experiment.scene import build_scene, geometry_record
    from fpfm_cli.report.scene_plot import plot_scene

    exp = load_experiment(write_yaml(MINIMAL))
    built = build_scene(exp)
    first, last = built.targets(0.0), built.targets(built.reference_end_time)
    figure = plot_scene(geometry_record(exp, built), built.starts, first, last, "t")
    filled = [p.center for p in figure.axes[0].patches if isinstance(p, Circle) and p.fill]
    bodies = [
        c
        for c in filled
        if any(abs(c[0] - x) + abs(c[1] - y) < 1e-12 for x, y in built.starts[:, :2])
    ]
    assert len(bodies) == exp.n_robots
    hollow = [p.center for p in figure.axes[0].patches if isinstance(p, Circle) and not p.fill]
    assert len(hollow) == 2 * exp.n_robots  # the slots at the path's start and end


def test_scene_draws_the_gates(cli, tmp_path) -> None:
    from matplotlib.image import imread

    out = tmp_path / "scene.png"
    assert cli("scene", "close_obstacles", "--out", str(out)).exit_code == 0
    exp = load_experiment("close_obstacles")
    (gate,) = exp.metrics.gates
    from fpfm_cli.experiment.scene import build_scene, geometry_record
    from fpfm_cli.report.scene_plot import plot_scene

    built = build_scene(exp)
    first, last = built.targets(0.0), built.targets(built.reference_end_time)
    ax = plot_scene(geometry_record(exp, built), built.starts, first, last, "t", [gate]).axes[0]
    drawn = [list(zip(line.get_xdata(), line.get_ydata(), strict=True)) for line in ax.get_lines()]
    assert [tuple(gate[0]), tuple(gate[1])] in [[tuple(p) for p in d] for d in drawn]
    assert "gates (metrics.gates)" in [t.get_text() for t in ax.get_legend().get_texts()]
    assert imread(out).shape[0] > 100


def test_scene_of_a_bad_file_is_one_line(cli, write_yaml) -> None:
    path = write_yaml(copy.deepcopy(MINIMAL) | {"dt": "fast"})
    result = cli("scene", path)
    assert result.exit_code == 2
    expected = rf"{re.escape(str(path))}: dt: expected a number > 0, found 'fast'"
    assert re.fullmatch(rf"error: {expected} \(line \d+, column \d+\)\n", result.output)


# --- numbers in reports ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "text"),
    [(0.49999999999999994, "0.5"), (0.1 + 0.2, "0.3"), (120.0, "120"), (0.5000001, "0.5000001"),
     (1e-5, "1e-05"), (3, "3"), ("nearest", "nearest")],
)  # fmt: skip
def test_settings_read_as_written(value, text) -> None:
    from fpfm_cli.runtime.text import number

    assert number(value) == text


FIVE_PROBLEMS = """\
name: mini
duration: 5.0
robots: 3
lidar: {sigma: true}
controller: {kind: fiss, r_obs: -1}
world: {obstacles: [{type: circle, center: [1.5, 0.0], radius: -0.1}]}
reference: {path: {type: line, start: [0, 0], end: [2, 0]}, speed: 0.1, foo: 1}
"""


def test_validate_reports_every_problem_of_a_file_in_yamls_spelling(cli, write_yaml) -> None:
    result = cli("validate", write_yaml(FIVE_PROBLEMS))
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 5, lines
    fields = ["world.obstacles[0].radius", "reference.foo", "controller.kind",
              "controller.r_obs", "lidar.sigma"]  # fmt: skip
    assert all(any(f": {field}: " in line for line in lines) for field in fields), lines
    assert any("lidar.sigma: expected a number, found true (line 4" in line for line in lines)
    assert "True" not in result.stderr
