"""The narrow passage starts where Tables 1-2 say (docs/reconstruction.md, "Start")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fpfm_cli.analysis.paper_values import load_paper_reference
from fpfm_cli.experiment.loading import load_experiment
from fpfm_cli.experiment.scene import build_scene, geometry_record
from fpfm_cli.results.metrics import error_series
from fpfm_cli.results.trace import read_trace
from fpfm_cli.runs import runner

SEEDS = range(1, 6)


@pytest.fixture(scope="module")
def paper() -> dict:
    return load_paper_reference()["experiments"]["narrow_passage"]


@pytest.fixture(scope="module")
def experiment():
    return load_experiment("narrow_passage")


@pytest.fixture(scope="module")
def errors(experiment, tmp_path_factory) -> list:
    """E_t, E_f series of the fis runs 1..5."""
    geometry = geometry_record(experiment, build_scene(experiment))
    folder = tmp_path_factory.mktemp("narrow_passage")
    out = []
    for k in SEEDS:
        job = runner.RunJob(experiment, "fis", k, folder)
        runner.simulate(job)
        trace = read_trace(folder / job.trace_name)
        out.append(error_series(trace, geometry, experiment.metrics.formation_error))
    return out


def test_nominal_start_matches_the_tables_at_t0(experiment, paper) -> None:
    scene = build_scene(experiment)
    start, target = scene.starts[:, :2], scene.targets(0.0)
    e_t = np.hypot(*(start - target).T)
    table1 = paper["table1"].groupby("robot", sort=False)["max_E_t"].mean().to_numpy()
    assert e_t == pytest.approx(table1, abs=2e-4)  # the poses are printed to 0.1 mm
    d = {(i, j): math.dist(start[i], start[j]) for i in range(3) for j in range(3) if i != j}
    assert d[0, 1] < min(d[0, 2], d[1, 2])  # R1 and R2 are each other's nearest
    r3 = paper["table2"].query("robot == 'R3'")["max_E_f"].mean()
    assert min(d[2, 0], d[2, 1]) - experiment.formation.r_form == pytest.approx(r3, abs=2e-4)


def _r3_peaks_at_start(series) -> bool:
    r3 = series[series["robot"] == 3]
    return bool(r3["E_f"].idxmax() == r3.index[0])


def test_r3s_max_formation_error_is_its_start_in_most_runs(errors) -> None:
    assert sum(_r3_peaks_at_start(series) for series in errors) >= len(errors) - 1


@pytest.mark.xfail(
    strict=True,
    reason="in run 5 R3's E_f peaks at t = 64.8 s (0.467 m, after the passage), above its start's"
    " 0.4025 m; 19 of runs 1-20 peak at the start (docs/reconstruction.md, 'Start')",
)
def test_r3s_max_formation_error_is_its_start_in_every_run(errors) -> None:
    assert all(_r3_peaks_at_start(series) for series in errors)


def test_r1s_max_tracking_error_is_its_start(errors) -> None:
    for series in errors:
        r1 = series[series["robot"] == 1]
        assert r1["E_t"].idxmax() == r1.index[0]


@pytest.mark.xfail(
    strict=True,
    reason="a rear robot falls more than its start offset behind at the passage in 10 of 60 "
    "robot-runs over seeds 1-20 (t = 52-58 s; docs/reconstruction.md, 'Start')",
)
def test_every_max_tracking_error_is_the_start(errors) -> None:
    for series in errors:
        for _, robot in series.groupby("robot"):
            assert robot["E_t"].idxmax() == robot.index[0]
