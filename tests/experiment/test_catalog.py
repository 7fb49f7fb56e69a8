"""Bundled experiments: run by name from any folder, `fpfm list`, `fpfm init`, the wheel."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fpfm_cli.experiment.catalog import bundled, paper_text, resolve_experiment
from fpfm_cli.runtime.errors import FpfmError

PAPER = {"narrow_passage", "close_obstacles", "local_minimum_line", "local_minimum_sine"}
REPO = Path(__file__).resolve().parents[2]


def fpfm(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """The installed command, run as a user would, from ``cwd``."""
    return subprocess.run([sys.executable, "-m", "fpfm_cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300)  # fmt: skip


def test_the_paper_experiments_are_bundled():
    assert set(bundled()) >= PAPER


def test_run_by_name_from_an_empty_folder(tmp_path):
    result = fpfm("run", "narrow_passage.yaml", "--runs", "1", "--jobs", "1", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "narrow_passage" in result.stdout
    assert (tmp_path / "reports/narrow_passage/runs/fis-seed1.csv").exists()
    assert (tmp_path / "reports/narrow_passage/summary.json").exists()


def test_local_experiments_folder_wins_over_the_bundle(tmp_path, monkeypatch):
    (tmp_path / "experiments").mkdir()
    mine = tmp_path / "experiments" / "narrow_passage.yaml"
    mine.write_text("name: mine\n")
    monkeypatch.chdir(tmp_path)
    assert resolve_experiment("narrow_passage") == Path("experiments/narrow_passage.yaml")
    assert resolve_experiment("close_obstacles") == bundled()["close_obstacles"]


def test_unknown_name_lists_the_bundle_and_suggests(tmp_path):
    result = fpfm("run", "narow_passage", cwd=tmp_path)
    assert result.returncode == 2
    assert "did you mean 'narrow_passage'" in result.stderr
    assert "local_minimum_sine" in result.stderr and "Traceback" not in result.stderr
    with pytest.raises(FpfmError, match="file not found"):
        resolve_experiment(str(tmp_path / "nowhere" / "x.yaml"))


def test_list_shows_sections(cli):
    result = cli("list")
    assert result.exit_code == 0
    assert "narrow_passage" in result.output and "5.1" in result.output
    assert "section 5.3, figure 13 " in result.output and "figures 13" not in result.output
    assert "section 5.1, figures 7-9," in result.output


@pytest.mark.parametrize(
    ("paper", "text"),
    [
        ({"section": "5.3", "figures": "13"}, "section 5.3, figure 13"),
        ({"figures": "7-9", "tables": "1-2"}, "figures 7-9, tables 1-2"),
        ({"figures": "7, 8", "tables": 2}, "figures 7, 8, table 2"),
    ],
)
def test_paper_reference_in_the_singular_before_one_item(paper, text):
    assert paper_text(paper) == text


def test_a_bare_unknown_name_is_no_bundled_experiment_and_a_path_is_a_missing_file(
    cli, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    result = cli("init", "narrow_pasage")
    assert result.exit_code == 2
    assert result.stderr.startswith(
        "error: narrow_pasage: no bundled experiment of that name (did you mean "
        "'narrow_passage'?); bundled: close_obstacles, "
    )
    assert "file not found" not in result.stderr and not list(tmp_path.iterdir())
    for path in ("narrow_pasage.yaml", "sub/narrow_passage.yaml"):
        assert f"error: {path}: file not found" in cli("init", path).stderr
    assert cli("init", "sub/narrow_passage").stderr == "error: sub/narrow_passage: file not found\n"


def test_init_copies_and_refuses_to_overwrite(cli, tmp_path):
    assert cli("init", "narrow_passage", tmp_path).exit_code == 0
    copy = tmp_path / "narrow_passage.yaml"
    assert copy.read_text() == bundled()["narrow_passage"].read_text()
    copy.write_text("edited")
    again = cli("init", "narrow_passage", tmp_path)
    assert again.exit_code == 2 and "already exists" in again.output
    assert copy.read_text() == "edited"
    assert cli("init", "narrow_passage", tmp_path, "--force").exit_code == 0
    assert copy.read_text() != "edited"


def test_the_wheel_carries_the_experiments(tmp_path):
    """One copy: the repository's experiments/ is the package data of the wheel."""
    if not (REPO / "pyproject.toml").exists():
        pytest.skip("not run from a source checkout")
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(REPO)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert built.returncode == 0, built.stderr
    (wheel,) = tmp_path.glob("fpfm-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for name in PAPER:
        assert f"fpfm_experiments/{name}.yaml" in names
    assert "fpfm_cli/data/paper.yaml" in names
