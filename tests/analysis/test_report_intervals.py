"""report.md with more runs than the paper's five: Tables 1-2 lay out runs 1-5, every statistic
gets its mean and 95 % interval over all runs."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from fpfm_cli.config.metrics import MetricSettings
from fpfm_cli.report.paper_report import build_report
from fpfm_cli.results.statistics import robot_statistics
from tests.report.test_report import GEOMETRY, synthetic_run, trace_check


def experiment(folder: Path, runs: int) -> Path:
    """summary.json + ``runs`` synthetic FIS runs of the narrow passage (the paper's bands)."""
    (folder / "runs").mkdir(parents=True)
    entries = []
    for k in range(1, runs + 1):
        trace = synthetic_run(k)
        trace.to_csv(folder / f"runs/fis-seed{k}.csv", index=False)
        entries.append(
            {
                "controller": "fis",
                "run": k,
                "seed": 3,
                "trace": f"runs/fis-seed{k}.csv",
                "trace_check": trace_check(folder / f"runs/fis-seed{k}.csv", trace),
                "robots": robot_statistics(trace, GEOMETRY, MetricSettings()),
            }
        )
    (folder / "summary.json").write_text(json.dumps({
        "experiment": "narrow_passage", "geometry": GEOMETRY, "runs": entries,
        "settings": {"metrics": MetricSettings().model_dump()}}))  # fmt: skip
    build_report(folder)
    return folder


@pytest.fixture(scope="module")
def seven(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return experiment(tmp_path_factory.mktemp("seven") / "narrow_passage", 7)


def _section(text: str, heading: str) -> str:
    return text.split(heading, 1)[1].split("\n## ", 1)[0]


def test_tables_lay_out_the_first_five_runs_and_the_csv_keeps_all(seven: Path):
    text = (seven / "report.md").read_text()
    table1 = _section(text, "## Table 1")
    window = "E_t and E_f over the whole run, `metrics.window: whole_run`"
    assert f"Computed (`fis`, runs 1–5; {window}), m:" in table1
    assert "| Run 5 |" in table1 and "| Run 6 |" not in _section(text, "## Table 2")
    assert (seven / "table1.csv").read_text().count("\n") == 1 + 7 * 3


def test_every_statistic_has_its_mean_and_interval_over_all_runs(seven: Path):
    text = (seven / "report.md").read_text()
    section = _section(text, "## Every run: mean [95 % interval]")
    assert "per robot, over all 7 runs" in section and "runs 1–5 as the paper does" in section
    summary = json.loads((seven / "summary.json").read_text())
    values = np.array([run["robots"][0]["avg_E_t"] for run in summary["runs"]])
    row = next(line for line in section.splitlines() if line.startswith("| Avg. E_t [m] |"))
    mean, low, high = map(float, re.match(r"\| Avg. E_t \[m\] \| ([\d.]+) \[([\d.]+), ([\d.]+)\]",
                                          row).groups())  # fmt: skip
    assert mean == pytest.approx(values.mean(), abs=5e-5)
    assert values.min() - 5e-5 <= low <= mean <= high <= values.max() + 5e-5
    assert "covers the true mean less often" in section  # 7 < 10 runs: a warning
    band = _section(text, "## Band check")
    assert "over runs 1–5, with the mean and its interval over every run beside" in band
    assert "| all 7 runs [95 %] |" in band


def test_five_runs_have_no_extra_band_column(tmp_path: Path):
    text = (experiment(tmp_path / "narrow_passage", 5) / "report.md").read_text()
    assert "all 5 runs" not in _section(text, "## Band check")
    assert "over all 5 runs" in _section(text, "## Every run: mean [95 % interval]")
