"""``fpfm worlds``: generate writes worlds that fpfm run accepts; bad input is one line, exit 2."""

from __future__ import annotations

import csv
from pathlib import Path

from typer.testing import CliRunner

from fpfm_cli.cli.app import app
from fpfm_cli.experiment.loading import load_experiment

runner = CliRunner()


def test_generate_writes_valid_worlds_and_csv(tmp_path: Path) -> None:
    out = tmp_path / "w"
    result = runner.invoke(
        app, ["worlds", "generate", "narrow_passage", "--n", "3", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    files = sorted(p.name for p in out.glob("world-*.yaml"))
    assert files == ["world-001.yaml", "world-002.yaml", "world-003.yaml"]
    rows = list(csv.DictReader((out / "worlds.csv").open()))
    assert [r["file"] for r in rows] == files
    for name, row in zip(files, rows, strict=True):
        exp = load_experiment(out / name)
        assert exp.name == row["name"]
        assert float(row["gap_ratio"]) >= (2 * 0.105 + 0.05) / 0.21
    again = tmp_path / "again"
    runner.invoke(app, ["worlds", "generate", "narrow_passage", "--n", "3", "--out", str(again)])
    assert (again / "world-002.yaml").read_bytes() == (out / "world-002.yaml").read_bytes()


def test_generated_world_runs(tmp_path: Path) -> None:
    out = tmp_path / "w"
    runner.invoke(app, ["worlds", "generate", "local_minimum_line", "--n", "1", "--out", str(out)])
    result = runner.invoke(
        app, ["run", str(out / "world-001.yaml"), "--runs", "1", "--out", str(tmp_path / "r")]
    )
    assert result.exit_code == 0, result.output
    assert (tmp_path / "r" / "local_minimum_line-001" / "summary.json").exists()


def test_show_writes_a_sheet(tmp_path: Path) -> None:
    png = tmp_path / "sheet.png"
    result = runner.invoke(
        app, ["worlds", "show", "close_obstacles", "--n", "2", "--out", str(png)]
    )
    assert result.exit_code == 0, result.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_input_is_one_line_exit_2(tmp_path: Path) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text(
        "name: bad\nbase: narrow_passage\npassage: {at: 2, width: 0.6, length: 1, walll: 2}\n"
    )
    for args in (
        ["worlds", "generate", str(spec)],
        ["worlds", "show", "no_such_family"],
        ["worlds", "compare", "narrow_passage:0"],
        ["worlds", "compare", "narrow_passage", "--by", "colour"],
    ):
        result = runner.invoke(app, args)
        assert result.exit_code == 2, (args, result.output)
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in result.output, (args, result.output)
    result = runner.invoke(app, ["worlds", "generate", str(spec)])
    assert "passage.walll: unknown key, did you mean 'wall'?" in result.output


def test_compare_suite_is_fpfm_worlds_compare(tmp_path: Path) -> None:
    suite = ["--suite", "local_minimum_line:2", "--jobs", "1"]
    result = runner.invoke(app, ["compare", *suite, "--out", str(tmp_path / "c")])
    assert result.exit_code == 0, result.output
    alone = runner.invoke(app, ["worlds", "compare", "local_minimum_line:2", "--jobs", "1",
                                "--out", str(tmp_path / "w")])  # fmt: skip
    assert alone.exit_code == 0, alone.output
    for name in ("suite.csv", "suite_compare.csv", "suite_claims.csv"):
        got = (tmp_path / "c" / "worlds" / "local_minimum_line" / name).read_bytes()
        assert got == (tmp_path / "w" / name).read_bytes(), name
    for args, expected in (
        (["compare"], "error: compare: give an experiment FILE, or --suite SPEC[:N]"),
        (["compare", "narrow_passage", *suite], "drop FILE"),
        (["compare", *suite, "--max-pairs", "40"], "drop --max-pairs"),
    ):
        result = runner.invoke(app, args)
        assert result.exit_code == 2 and len(result.output.strip().splitlines()) == 1, args
        assert expected in result.output, (args, result.output)
