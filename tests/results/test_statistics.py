"""The statistics' registry (fpfm_cli/results/statistics.py): a statistic added as one record
appears in fpfm run (summary.json and its table), compare, sweep, report and the store; a store
written before it still loads; the docs' tables are written from the records."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import MINIMAL

from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.results import folder, statistics, statistics_doc, store
from fpfm_cli.results.folder import REBUILD, load_store

SHORT = MINIMAL | {"duration": 1.0, "runs": 1}
DOCS = Path(__file__).parents[2] / "docs"

# fpfm's CLI with one statistic more: its record added to the registry before any other module
# of fpfm reads it, as a record in statistics.py would be. Its function is independent of
# metrics.py (the mean |v| of each robot's trace), and it is shown everywhere.
WITH_A_TOY_STATISTIC = """
import sys

import numpy as np

from fpfm_cli.results import statistics
from fpfm_cli.results.statistics import Console, Statistic


def mean_speed(run):
    return np.abs(run.panel["v"]).mean(axis=0)


statistics.STATISTICS += (
    Statistic("mean_speed", mean_speed, "mean", "mean speed", "m/s", 3, "float", "mean |v|",
              console=Console(7, "speed", 3), report_at=6),
)
from fpfm_cli.cli.app import app

app(sys.argv[1:], prog_name="fpfm")
"""


def _with_toy(cwd: Path, *args: object) -> subprocess.CompletedProcess:
    env = os.environ | {"COLUMNS": "200"}
    result = subprocess.run(
        [sys.executable, "-c", WITH_A_TOY_STATISTIC, *map(str, args)],
        cwd=cwd, env=env, capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr
    return result


def _mean_speed(folder_: Path, run: dict) -> list[float]:
    """Each robot's mean |v| from its trace: what the toy statistic should hold."""
    trace = pd.read_csv(folder_ / run["trace"])
    return list(trace.assign(v=trace["v"].abs()).groupby("robot")["v"].mean())


def test_a_statistic_added_in_one_place_appears_everywhere_and_old_stores_load(
    cli, write_yaml, tmp_path
):
    exp, out = write_yaml(SHORT), tmp_path / "out"
    mini = out / "mini"
    assert cli("run", exp, "--jobs", "1", "--out", out).exit_code == 0  # before the statistic
    # a store and a summary.json written before it: they load, the new column reads empty
    _with_toy(tmp_path, "report", mini)
    assert "mean speed [m/s]" in (mini / "report.md").read_text()
    run = _with_toy(tmp_path, "run", exp, "--seed", "7", "--jobs", "1", "--out", out)
    header = [line for line in run.stdout.splitlines() if line.startswith("┃")]  # may wrap
    assert " ".join(line.split("┃")[-2].strip() for line in header).strip() == "speed"
    assert "speed: mean speed [m/s]" in " ".join(run.stdout.split())  # the legend
    summary = json.loads((mini / "summary.json").read_text())
    (entry,) = summary["runs"]
    found = [robot["mean_speed"] for robot in entry["robots"]]
    assert found == pytest.approx(_mean_speed(mini, entry), rel=1e-12)
    assert f"{found[0]:.3f}" in run.stdout
    rows = pd.read_parquet(mini / "store" / "results.parquet")
    assert list(rows.columns).index("mean_speed") == list(rows.columns).index("libm") - 8
    assert rows.loc[rows["seed"] == 0, "mean_speed"].isna().all()  # written before it
    assert list(rows.loc[rows["seed"] == 7, "mean_speed"]) == found
    assert pd.read_csv(mini / "store" / "results.csv")["mean_speed"].notna().sum() == 3

    _with_toy(tmp_path, "compare", exp, "--runs", "1", "--jobs", "1", "--out", tmp_path / "c")
    compared = json.loads((tmp_path / "c" / "mini" / "summary.json").read_text())
    for entry in compared["runs"]:
        speeds = [robot["mean_speed"] for robot in entry["robots"]]
        assert speeds == pytest.approx(_mean_speed(tmp_path / "c" / "mini", entry), rel=1e-12)
    stored = pd.read_parquet(tmp_path / "c" / "mini" / "store" / "results.parquet")
    assert stored["mean_speed"].notna().all()

    _with_toy(tmp_path, "sweep", exp, "--vary", "lidar.sigma=0,0.01", "--metric", "mean_speed",
              "--jobs", "1", "--out", out)  # fmt: skip
    (sweep,) = mini.glob("sweep-*")
    runs = pd.read_csv(sweep / "sweep_runs.csv")
    assert runs["mean_speed"].notna().all() and list(runs.columns)[-1] == "mean_speed"
    cells = pd.read_csv(sweep / "sweep.csv")
    assert (cells["measure"] == "mean_speed").sum() == 2 * 2  # cells × controllers
    assert "## mean speed [m/s] (`mean_speed`)" in (sweep / "sweep.md").read_text()

    _with_toy(tmp_path, "report", mini)
    table = (mini / "report.md").read_text().split("## Results store")[1]
    assert "mean speed [m/s]" in table and f"{np.mean(found):.3f}" in table

    # without the statistic, its column is one this fpfm does not know: refused in one line
    result = cli("report", mini)
    assert result.exit_code == 2
    path = mini / "store" / "results.parquet"
    expected = f"the columns of store format {folder.FORMAT} (docs/results.md)"
    assert result.output.strip().replace("\n", "") == (
        f"error: {path}: columns: expected {expected}, found 'unknown mean_speed'{REBUILD}"
    )


def _entry(run: int) -> dict:
    robots = [
        dict.fromkeys(statistics.robot_keys(), 0.5) | {"robot": r, "collision_steps": 0}
        | {"collided": False, "passed_gates": None, "success": True}
        for r in (1, 2, 3)
    ]  # fmt: skip
    return {"controller": "fis", "run": run, "seed": 0, "trace": None, "robots": robots}


def test_a_store_without_a_statistic_reads_it_as_empty_and_writes_it_back(tmp_path):
    mini, exp = tmp_path / "mini", parse_experiment(SHORT, "mini.yaml")
    store.append_runs(mini, [(exp, [_entry(1)])], "test", "mini.yaml")
    path = mini / "store" / "results.parquet"
    pd.read_parquet(path).drop(columns=["arrival_time", "success"]).to_parquet(path)
    rows = load_store(mini).rows
    assert list(rows.columns) == list(folder.COLUMNS)
    assert rows["arrival_time"].isna().all() and rows["success"].isna().all()
    assert str(rows["success"].dtype) == "boolean"
    store.append_runs(mini, [(exp, [_entry(2)])], "test", "mini.yaml")
    rows = load_store(mini).rows
    assert rows.loc[rows["run"] == 1, "success"].isna().all()
    assert rows.loc[rows["run"] == 2, "success"].all()
    assert list(rows.loc[rows["run"] == 2, "arrival_time"]) == [0.5] * 3


@pytest.mark.parametrize(
    ("damage", "found"),
    [
        (lambda f: f.drop(columns=["label", "seed"]), "no seed, label"),
        (lambda f: f.assign(avg_E_t=f["avg_E_t"].astype(str)), "avg_E_t of type "),
        (lambda f: f.assign(extra=1.0), "unknown extra"),
    ],
)
def test_a_store_missing_a_key_or_with_a_mistyped_or_unknown_column_is_refused(
    cli, tmp_path, damage, found
):
    mini = tmp_path / "reports" / "mini"
    store.append_runs(mini, [(parse_experiment(SHORT, "mini.yaml"), [_entry(1)])], "test", "x")
    path = mini / "store" / "results.parquet"
    damage(pd.read_parquet(path)).to_parquet(path)
    result = cli("report", mini)
    assert result.exit_code == 2
    (line,) = result.output.strip().replace("\n", "").splitlines()
    assert line.startswith(f"error: {path}: columns: expected the columns of store format 1")
    assert f"found '{found}" in line and line.endswith(REBUILD)


def test_every_record_is_consistent():
    names = [s.name for s in statistics.STATISTICS]
    assert len(set(names)) == len(names)
    assert set(statistics.robot_keys()) == {"robot", *folder.STATISTICS}
    for s in statistics.STATISTICS:
        assert (s.robots is None) != isinstance(s.run, str), s.name
    shown = [
        c.at for c, _ in sorted((s.console, s.name) for s in statistics.STATISTICS if s.console)
    ]
    assert len(set(shown)) == len(shown)


def test_a_runs_value_of_a_statistic_a_summary_lacks_is_undefined():
    robots = [{"robot": 1, "avg_E_t": 0.1}]  # an older summary's robot: no stuck_time
    value = statistics.run_statistics({"robots": robots})
    assert value["avg_E_t"] == 0.1 and math.isnan(value["stuck_time"])


@pytest.mark.parametrize("name", list(statistics_doc.TABLES))
def test_the_docs_tables_are_written_from_the_records(name):
    text = (DOCS / name).read_text(encoding="utf-8")
    assert statistics_doc.spliced(text, statistics_doc.TABLES[name]()) == text, (
        f"docs/{name}'s statistics table is out of date: run `python tools/gen_statistics_doc.py`"
    )
