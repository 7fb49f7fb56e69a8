"""Smaller rough edges of issue 27, each one line naming what is wrong (real processes where
a command's exit matters)."""

from __future__ import annotations

import json
import shutil

import pytest
import yaml
from conftest import MINIMAL

from fpfm_cli.results import transaction
from fpfm_cli.results.folder import load_summary
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.studies.sweep import parse_values
from tests.results.test_hardening import fpfm, published, refused  # noqa: F401 (a fixture)


def test_run_out_naming_a_file_says_so(tmp_path) -> None:
    (tmp_path / "mini.yaml").write_text(yaml.safe_dump(MINIMAL))
    (tmp_path / "taken.yaml").write_text("mine\n")
    done = fpfm("run", tmp_path / "mini.yaml", "--out", tmp_path / "taken.yaml")
    refused(done, "taken.yaml: expected a folder for --out, found a file")
    assert (tmp_path / "taken.yaml").read_text() == "mine\n"


@pytest.mark.parametrize(("text", "expected"), [
    ("", "values: expected comma-separated values or START:STOP:COUNT"),
    ("0.1,,0.2", "values: expected a value between every two commas, found '0.1,,0.2'"),
])  # fmt: skip
def test_a_vary_without_values_says_what_is_expected(text, expected) -> None:
    with pytest.raises(ValueError) as err:
        parse_values(text)
    assert str(err.value).startswith(expected) and "an empty value" not in str(err.value)


def test_a_yaml_1_1_base_60_number_is_not_read_as_seconds(cli, write_yaml) -> None:
    text = yaml.safe_dump(MINIMAL).replace("duration: 5.0", "duration: 1:30")
    result = cli("validate", write_yaml(text))
    assert result.exit_code == 2
    assert "duration: expected a number > 0, found '1:30'" in result.stderr


def test_a_summary_with_a_negative_desired_distance_is_refused(published, tmp_path) -> None:  # noqa: F811
    _, out = published
    folder = tmp_path / "mini"
    shutil.copytree(out / "mini", folder)
    summary = json.loads((folder / "summary.json").read_text())
    summary["geometry"]["formation_pairs"] = [[1, 2, -5.0]]
    (folder / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(FpfmError, match="formation_pairs"):
        load_summary(folder / "summary.json")
    refused(fpfm("report", folder), "formation_pairs")


def test_a_folder_report_cannot_write_names_reports(monkeypatch, tmp_path) -> None:
    def read_only(path):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(transaction, "_open_lock", read_only)
    with pytest.raises(FpfmError) as err, transaction.locked(tmp_path / "x", option="--reports"):
        pass
    assert "choose another --reports" in str(err.value)


def test_a_scored_run_labelled_fis_is_not_taken_for_a_simulated_one(published, tmp_path) -> None:  # noqa: F811
    pytest.importorskip("rosbags")
    experiment, out = published
    assert fpfm("export", out / "mini", "--out", tmp_path / "bags").returncode == 0
    (bag,) = (tmp_path / "bags").iterdir()
    done = fpfm("score", bag, "--experiment", experiment, "--label", "fis",
                "--out", tmp_path / "scored")  # fmt: skip
    assert done.returncode == 0, done.stderr
    (folder,) = (tmp_path / "scored").iterdir()
    for args in (["export", folder, "--out", tmp_path / "again"],
                 ["animate", folder, "--show", "beams", "--out", tmp_path / "x.gif"]):  # fmt: skip
        refused(fpfm(*args), "is a recording scored from", "not a simulated run")


def test_disk_full_in_export_names_the_bag(published, cli, monkeypatch, tmp_path) -> None:  # noqa: F811
    import errno

    pytest.importorskip("rosbags")
    from fpfm_cli.ros import export

    def full(*_args, **_kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")  # as the writer raises it

    monkeypatch.setattr(export._Bag, "step", full)
    _, out = published
    result = cli("export", out / "mini", "--out", tmp_path / "bags")
    assert result.exit_code == 2, result.stderr
    (line,) = [x for x in result.stderr.splitlines() if x.startswith("error")]  # beside the bar
    assert line.startswith(f"error: {tmp_path / 'bags'}/mini-fis-seed1: No space left on device")
    assert "?" not in line and not list((tmp_path / "bags").iterdir())


def test_a_report_too_big_to_draw_is_refused_before_drawing(published, tmp_path) -> None:  # noqa: F811
    _, out = published
    folder = tmp_path / "mini"
    shutil.copytree(out / "mini", folder)
    summary = json.loads((folder / "summary.json").read_text())
    summary["geometry"]["duration"] = 1e6  # 1e7 steps of 0.1 s: ~450 s of drawing, 18 GB
    (folder / "summary.json").write_text(json.dumps(summary))
    before = sorted(p.name for p in folder.iterdir())
    refused(fpfm("report", folder), "a report of 3 robots × 10000001 steps", "at most 300 s")
    assert sorted(p.name for p in folder.iterdir()) == before  # nothing drawn or written


def test_a_400_robot_report_is_over_the_budget_and_a_100_robot_one_within() -> None:
    from fpfm_cli.experiment.limits import check_report

    check_report("s.json", 100, 1200)  # 86 s measured (issue 27)
    with pytest.raises(FpfmError, match="400 robots × 1201 steps: would need ~1,438 s"):
        check_report("s.json", 400, 1200)


def test_a_controller_without_gains_exports_no_gains_and_its_score_draws_none(
    cli, write_yaml, tmp_path, monkeypatch
) -> None:
    pytest.importorskip("rosbags")
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    monkeypatch.chdir(Path(__file__).resolve().parents[2])  # examples/ importable
    experiment = write_yaml(MINIMAL)
    own = "examples.my_controller:make"
    ran = cli("run", experiment, "--controller", own, "--runs", "1", "--out", tmp_path / "out")
    assert ran.exit_code == 0, ran.output
    exported = cli("export", tmp_path / "out/mini", "--controller", own, "--out", tmp_path / "b")
    assert exported.exit_code == 0, exported.output
    (bag,) = (tmp_path / "b").iterdir()
    with AnyReader([bag]) as reader:
        topics = {c.topic for c in reader.connections}
    assert "/tb3_0/odom" in topics and not [t for t in topics if t.endswith("/gains")]
    scored = cli("score", bag, "--experiment", experiment, "--out", tmp_path / "s")
    assert scored.exit_code == 0, scored.output
    (folder,) = (tmp_path / "s").iterdir()
    assert cli("report", folder).exit_code == 0
    assert not (folder / "gains.png").exists()
