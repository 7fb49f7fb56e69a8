"""`fpfm compare`: same seeds for every controller, the table's numbers, verdicts, gains."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import typer
from conftest import MINIMAL
from typer.testing import CliRunner

from fpfm_cli.analysis import compare
from fpfm_cli.study_cli import compare as compare_command
from fpfm_cli.study_cli import sweep as sweep_command

COLUMNS = ["controller", "gains", "runs", "robot_runs", "successes", "success_rate",
           "collision_runs", "stall_runs", "holds"] + [
    f"{s}_{kind}" for s in compare.MEASURES for kind in ("mean", "worst")]  # fmt: skip


def study_app() -> typer.Typer:
    """A small app mounting `compare` and `sweep` as fpfm_cli.cli does."""
    app = typer.Typer(pretty_exceptions_enable=False)
    app.command()(compare_command)
    app.command()(sweep_command)
    return app


@pytest.fixture
def study():
    """Invoke `compare` / `sweep` in-process; returns the Result."""
    app, runner = study_app(), CliRunner()
    return lambda *args: runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def compared(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """MINIMAL compared with --jobs 1 and --jobs 2, and run alone with `fpfm run` per controller."""
    import yaml

    from fpfm_cli.cli import app

    root = tmp_path_factory.mktemp("compare")
    path = root / "mini.yaml"
    path.write_text(yaml.safe_dump(MINIMAL))
    mounted, runner = study_app(), CliRunner()
    for jobs in ("1", "2"):
        result = runner.invoke(mounted, ["compare", str(path), "--jobs", jobs,
                                         "--out", str(root / f"j{jobs}")])  # fmt: skip
        assert result.exit_code == 0, result.output
    for kind in ("fis", "fixed"):
        result = runner.invoke(app, ["run", str(path), "--controller", kind, "--jobs", "1",
                                     "--out", str(root / f"run-{kind}")])  # fmt: skip
        assert result.exit_code == 0, result.output
    return {"root": root, "j1": root / "j1/mini", "j2": root / "j2/mini"}


def test_writes_one_row_per_controller_with_the_expected_columns(compared):
    folder = compared["j1"]
    table = pd.read_csv(folder / "compare.csv")
    assert list(table.columns) == COLUMNS
    assert table["controller"].tolist() == ["fis", "fixed"]
    assert table["runs"].tolist() == [2, 2] and table["robot_runs"].tolist() == [6, 6]
    for name in ("compare.md", "compare_trajectories.png", "summary.json"):
        assert (folder / name).stat().st_size > 0
    assert (folder.parent / compare.OVERVIEW).read_text().count("mini — ") == 2


def test_numbers_equal_the_summary(compared):
    summary = json.loads((compared["j1"] / "summary.json").read_text())
    table = pd.read_csv(compared["j1"] / "compare.csv").set_index("controller")
    for kind in ("fis", "fixed"):
        runs = [r for r in summary["runs"] if r["controller"] == kind]
        robots = [s for r in runs for s in r["robots"]]
        row = table.loc[kind]
        assert row["success_rate"] == pytest.approx(sum(s["success"] for s in robots) / 6)
        worst_stuck = [max(s["stuck_time"] for s in r["robots"]) for r in runs]
        assert row["stuck_time_mean"] == pytest.approx(sum(worst_stuck) / 2)
        assert row["stuck_time_worst"] == pytest.approx(max(worst_stuck))
        closest = [min(s["min_clearance"] for s in r["robots"]) for r in runs]
        assert row["min_clearance_mean"] == pytest.approx(sum(closest) / 2)
        assert row["min_clearance_worst"] == pytest.approx(min(closest))
        assert row["collision_runs"] == sum(any(s["collided"] for s in r["robots"]) for r in runs)
    fixed = summary["fixed_gains"]
    assert table.loc["fixed", "gains"] == compare.gains_text("fixed", fixed)
    assert table.loc["fis", "gains"] == "FIS-tuned"


def test_markdown_states_gains_and_verdicts(compared):
    text = (compared["j1"] / "compare.md").read_text()
    assert "fixed gains are k_tar=" in text and "free space" in text
    assert f"the FIS lets the robots {compare.GENERIC.text}" in text  # "mini" has no paper claim
    assert "Verdict:" in text and "arrival (in time, no contact, through the gates): FIS " in text
    assert "](compare_trajectories.png)" in text


def test_jobs_do_not_change_results(compared):
    for name in ("compare.csv", "compare.md"):
        assert (compared["j1"] / name).read_bytes() == (compared["j2"] / name).read_bytes()
    one = json.loads((compared["j1"] / "summary.json").read_text())
    two = json.loads((compared["j2"] / "summary.json").read_text())
    assert one["runs"] == two["runs"]


def test_traces_are_byte_identical_to_fpfm_run(compared):
    for kind in ("fis", "fixed"):
        for k in (1, 2):
            ours = compared["j1"] / f"runs/{kind}-seed{k}.csv"
            alone = compared["root"] / f"run-{kind}/mini/runs/{kind}-seed{k}.csv"
            assert ours.read_bytes() == alone.read_bytes()


def test_fixed_gains_option(study, write_yaml, tmp_path):
    data = MINIMAL | {"runs": 1}
    result = study("compare", write_yaml(data), "--fixed-gains", "0.5, 0.2,0.1", "--jobs", "1",
                   "--controllers", "fixed", "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "mini/summary.json").read_text())
    assert summary["fixed_gains"] == {"k_tar": 0.5, "k_obs": 0.2, "k_form": 0.1}
    assert {r["controller"] for r in summary["runs"]} == {"fixed"}
    text = (tmp_path / "mini/compare.md").read_text()
    assert "k_tar=0.5, k_obs=0.2, k_form=0.1, set explicitly" in text
    assert "A verdict needs runs of both" in text


@pytest.mark.parametrize(("args", "message"), [
    (("--fixed-gains", "0.5,0.2"), "--fixed-gains: expected K_TAR,K_OBS,K_FORM"),
    (("--fixed-gains", "a,b,c"), "--fixed-gains: expected K_TAR,K_OBS,K_FORM"),
    (("--fixed-gains", "-1,0,0"), "--fixed-gains: expected K_TAR,K_OBS,K_FORM"),
    (("--fixed-gains", "nan,0,0"), "--fixed-gains: expected K_TAR,K_OBS,K_FORM"),
    (("--controllers", "fis,pid"), "--controllers: expected distinct names"),
    (("--controllers", "fis,fis"), "--controllers: expected distinct names"),
    (("--runs", "0"), "--runs: expected a whole number >= 1"),
])  # fmt: skip
def test_bad_options_are_one_line_and_exit_2(study, write_yaml, tmp_path, args, message):
    result = study("compare", write_yaml(MINIMAL), *args, "--out", tmp_path)
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {message}"), lines
    assert not (tmp_path / "mini").exists()


def _table(fis: dict, fixed: dict) -> pd.DataFrame:
    """A two-row compare table: every count and statistic neutral unless given."""
    base = {"gains": "", "runs": 5, "robot_runs": 15, "successes": 15, "success_rate": 1.0,
            "collision_runs": 0, "stall_runs": 0, "holds": True}
    base |= {f"{s}_{k}": 0.1 for s in compare.MEASURES for k in ("mean", "worst")}
    return pd.DataFrame([base | {"controller": "fis"} | fis,
                         base | {"controller": "fixed"} | fixed])


def test_verdict_says_worse_plainly_with_both_numbers():
    table = _table({"longest_stuck_mean": 19.0, "longest_stuck_worst": 21.0, "stall_runs": 5,
                    "successes": 10, "holds": False}, {"longest_stuck_mean": 0.0})
    v = compare.verdict(table, "local_minimum_line")
    assert v.claim == "escape local minima"
    assert v.overall == ("not supported: the fixed-gain baseline passes every run, the FIS "
                         "does not; the FIS is better on 0, the same on 1 and worse on 2 of 3 "
                         "measures")
    stuck = next(line for line in v.details if line.startswith("longest stuck"))
    assert "FIS 19.0 s (worst run 21.0 s, stalls > 5 s in 5/5 runs)" in stuck
    assert "fixed gains 0.0 s" in stuck and stuck.endswith("— FIS worse.")
    assert any("FIS fails the scenario: 5 of 15 robot-runs" in line for line in v.details)


def test_verdict_better_and_same():
    table = _table({}, {"omega_reversals_per_s_mean": 3.0, "successes": 12, "holds": False})
    v = compare.verdict(table, "narrow_passage")
    assert v.claim == "pass a narrow passage without oscillating"
    assert v.overall == ("supported against this baseline: the FIS is better on 2, the same "
                         "on 3 and worse on 0 of 5 measures")
    assert "FIS 15/15 robot-runs, fixed gains 12/15 robot-runs — FIS better." in v.details[0]


def test_verdict_within_tolerance_is_the_same_and_notes_a_passing_baseline():
    table = _table({"longest_stuck_mean": 1.0}, {"longest_stuck_mean": 1.3})
    v = compare.verdict(table, "close_obstacles")
    assert v.overall.startswith("not shown: the fixed-gain baseline passes every run too; the "
                                "FIS is better on 0, the same on 5")
    assert v.details[-1].startswith("The fixed-gain baseline passes every run")


def test_verdict_worse_when_the_baseline_fails_less():
    table = _table({"successes": 9, "holds": False, "collision_runs": 2},
                   {"successes": 12, "holds": False, "min_clearance_mean": 0.05})
    v = compare.verdict(table, "close_obstacles")
    assert v.overall == ("mixed: the FIS is better on 1, the same on 2 and worse on 2 of 5 "
                         "measures; and the FIS itself does not pass every run")
    assert "FIS 9/15 robot-runs, fixed gains 12/15 robot-runs — FIS worse." in v.details[0]


def test_run_value_is_the_worst_robot():
    run = {"robots": [{"stuck_time": 1.0, "min_clearance": 0.2, "dheading_near_obstacles": None},
                      {"stuck_time": 3.0, "min_clearance": 0.1, "dheading_near_obstacles": None}]}
    assert compare.run_value(run, "stuck_time") == 3.0
    assert compare.run_value(run, "min_clearance") == 0.1
    assert compare.run_value(run, "dheading_near_obstacles") is None
