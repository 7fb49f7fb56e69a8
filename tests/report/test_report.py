"""build_report and write_index on a small synthetic experiment folder (README: output layout)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fpfm_cli.analysis import tables
from fpfm_cli.config.metrics import MetricSettings
from fpfm_cli.report.paper_report import build_report, write_index
from fpfm_cli.results.statistics import robot_statistics
from fpfm_cli.results.trace import file_sha256
from fpfm_cli.runtime.errors import FpfmError
from tests.results.test_metrics import DT, geometry, make_trace

STEPS = 300
GEOMETRY = geometry(
    duration=(STEPS - 1) * DT,
    path_length=1.25,
    reference_end_time=25.0,
    reference_polyline=[[0.0, 0.0], [1.25, 0.0]],
    obstacles={
        "circles": [[0.6, 0.65, 0.2], [0.6, -0.65, 0.2]],
        "polygons": [[[1.0, 0.7], [1.3, 0.7], [1.3, 0.9], [1.0, 0.9]]],
        "segments": [[0.0, -1.0, 1.5, -1.0]],
    },
)
SLOT = np.array([[0.0, 0.0], [-0.433, 0.25], [-0.433, -0.25]])  # triangle of side r_form = 0.5


def synthetic_run(seed: int, collide: bool = False) -> pd.DataFrame:
    """Three robots starting 0.7 m behind their slots around a reference moving at 0.05 m/s."""
    rng = np.random.default_rng(seed)
    t = np.arange(STEPS) * DT
    centre = np.minimum(0.05 * t, 1.25)[:, None]
    target_x, target_y = centre + SLOT[:, 0], np.zeros_like(centre) + SLOT[:, 1]
    lag = 0.7 * np.exp(-t / (4.0 + seed))[:, None]
    x = target_x - lag + rng.normal(0, 0.005, target_x.shape)
    y = target_y + rng.normal(0, 0.005, target_y.shape)
    circles = np.array(GEOMETRY["obstacles"]["circles"])
    to_circle = np.hypot(x[..., None] - circles[:, 0], y[..., None] - circles[:, 1]) - circles[:, 2]
    d_obs = to_circle.min(axis=-1)
    collided = np.zeros(x.shape, dtype=int)
    if collide:
        collided[100:104, 1] = 1
    return make_trace(
        x,
        y,
        target_x=target_x,
        target_y=target_y,
        theta=np.arctan2(np.gradient(y, axis=0), np.gradient(x, axis=0)),
        v=np.hypot(np.gradient(x, DT, axis=0), np.gradient(y, DT, axis=0)),
        omega=rng.normal(0, 0.2, x.shape),
        d_obs=np.where(d_obs < 3.5, d_obs, np.inf),
        clearance=d_obs - GEOMETRY["robot_radius"],
        collided=collided,
        k_tar=0.45 + 0.05 * rng.random(x.shape),
        k_obs=0.11 + 0.3 * (d_obs < 0.3),
    )


def trace_check(path: Path, trace: pd.DataFrame) -> dict:
    """The ``trace_check`` fpfm records with a trace file: rows, time range, SHA-256."""
    t = trace["t"]
    return {
        "rows": len(trace),
        "t_first": t.iloc[0],
        "t_last": t.iloc[-1],
        "sha256": file_sha256(path),
    }


def make_experiment(
    folder: Path, name: str = "narrow_passage", controllers: tuple[str, ...] = ("fis", "fixed")
) -> Path:
    """summary.json + 2 runs per controller, laid out as the runner writes them."""
    runs = []
    for controller in controllers:
        for run, seed in enumerate((1, 2), start=1):
            trace = synthetic_run(
                seed + 10 * (controller != "fis"), collide=controller == "fixed" and run == 2
            )
            relative = f"runs/{controller}-seed{seed}.csv"
            (folder / "runs").mkdir(parents=True, exist_ok=True)
            trace.to_csv(folder / relative, index=False)
            runs.append(
                {
                    "controller": controller,
                    "run": run,
                    "seed": seed,
                    "trace": relative,
                    "trace_check": trace_check(folder / relative, trace),
                    "robots": robot_statistics(trace, GEOMETRY, MetricSettings()),
                }
            )
    summary = {
        "fpfm_version": "0.1.0",
        "versions": {"python": "3.11", "numpy": np.__version__},
        "experiment": name,
        "source": f"experiments/{name}.yaml",
        "description": "Synthetic formation through a gap.",
        "settings": {"metrics": MetricSettings().model_dump()},
        "geometry": GEOMETRY,
        "runs": runs,
    }
    (folder / "summary.json").write_text(json.dumps(summary, indent=2))
    return folder


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Path]]:
    folder = make_experiment(tmp_path_factory.mktemp("reports") / "narrow_passage")
    return folder, build_report(folder)


def test_report_files_exist(built: tuple[Path, list[Path]]) -> None:
    folder, written = built
    names = {
        "table1.csv",
        "table2.csv",
        "trajectories.png",
        "tracking_error.png",
        "pairwise_distance.png",
        "gains.png",
        "report.md",
    }
    assert {p.name for p in written} == names
    assert all(p.parent == folder and p.stat().st_size > 0 for p in written)
    assert not list(folder.glob(".*.tmp"))


@pytest.mark.parametrize(
    ("name", "columns"),
    [
        ("table1.csv", ["run", "robot", "max_E_t", "avg_E_t", "accuracy_t"]),
        ("table2.csv", ["run", "robot", "min_E_f", "max_E_f", "avg_E_f", "accuracy_f"]),
    ],
)
def test_tables_equal_the_summary(
    built: tuple[Path, list[Path]], name: str, columns: list[str]
) -> None:
    folder, _ = built
    table = pd.read_csv(folder / name)
    assert list(table.columns) == columns
    assert table[["run", "robot"]].values.tolist() == [
        [run, f"R{robot}"] for run in (1, 2) for robot in (1, 2, 3)
    ]
    summary = json.loads((folder / "summary.json").read_text())
    fis = [r for r in summary["runs"] if r["controller"] == "fis"]
    for row in table.itertuples(index=False):
        stats = fis[row.run - 1]["robots"][int(row.robot[1:]) - 1]
        assert [getattr(row, c) for c in columns[2:]] == [stats[c] for c in columns[2:]]


def test_report_has_tables_paper_values_and_verdict(built: tuple[Path, list[Path]]) -> None:
    folder, _ = built
    text = (folder / "report.md").read_text()
    for heading in (
        "## Settings",
        "## Table 1",
        "## Table 2",
        "## Accuracy over the runs",
        "## Band check",
        "## Scenario verdict",
        "## Figures",
    ):
        assert heading in text
    assert "Paper, Table 1" in text and "| Run 1 | 0.6837 | 0.6958 | 0.6836 |" in text
    assert "Paper, Table 2" in text and "0.0487" in text and "Per-robot mean over the runs" in text
    assert "| R1 | " in text and "Avg. E_t difference" in text
    assert "97.90" in text and "99.8 %" in text  # §5.1 per-robot accuracy, §6–7 claim
    assert "bands pass." in text
    assert "`fis`" in text and "`fixed`" in text and "1 of 2" in text  # fixed run 2 collided
    assert "(trajectories.png)" in text and "(gains.png)" in text
    computed = tables.table1(json.loads((folder / "summary.json").read_text()))
    assert f"{computed['avg_E_t'].iloc[0]:.4f}" in text


def test_index_links_every_report(built: tuple[Path, list[Path]]) -> None:
    root = built[0].parent
    broken = root / "broken"
    broken.mkdir(exist_ok=True)
    (broken / "report.md").write_text("# old\n")
    (broken / "summary.json").write_text("{not json")
    index = write_index(root).read_text()
    assert "[narrow_passage](narrow_passage/report.md)" in index
    assert "fis × 2, fixed × 2" in index and "tracking accuracy" in index  # no labels: names
    assert "[broken](broken/report.md) — summary unreadable" in index


def test_report_without_fis_or_paper_values(tmp_path: Path) -> None:
    folder = make_experiment(tmp_path / "lmp", name="local_minimum", controllers=("fixed",))
    build_report(folder)
    text = (folder / "report.md").read_text()
    assert "analysed controller (tables, figures) | fixed (`fixed`) |" in text
    assert "The paper gives no values" in text
    assert "## Band check" not in text


def test_missing_trace_names_the_file(built: tuple[Path, list[Path]], tmp_path: Path) -> None:
    folder = tmp_path / "copy"
    shutil.copytree(built[0], folder)
    (folder / "runs" / "fixed-seed2.csv").unlink()
    with pytest.raises(FpfmError) as caught:
        build_report(folder)
    assert len(caught.value.lines) == 1 and "fixed-seed2.csv" in caught.value.lines[0]


@pytest.mark.parametrize(
    ("break_it", "expected"),
    [
        (lambda s: s.pop("geometry"), "summary.json: geometry: Field required"),
        (lambda s: s["runs"][1].pop("trace"), "summary.json: runs[1].trace: Field required"),
        (lambda s: s["runs"][0]["robots"][0].pop("avg_E_t"), "robots[0].avg_E_t: Field required"),
        (lambda s: s["settings"]["metrics"].update(stuck_speed=-1), "stuck_speed"),
    ],
)
def test_malformed_summary_names_the_file(
    built: tuple[Path, list[Path]], tmp_path: Path, break_it, expected: str
) -> None:
    folder = tmp_path / "copy"
    shutil.copytree(built[0], folder)
    summary = json.loads((folder / "summary.json").read_text())
    break_it(summary)
    (folder / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(FpfmError) as caught:
        build_report(folder)
    assert len(caught.value.lines) == 1 and expected in caught.value.lines[0]


def test_malformed_trace_and_missing_summary(
    built: tuple[Path, list[Path]], tmp_path: Path
) -> None:
    with pytest.raises(FpfmError, match=r"summary\.json: no such file"):
        build_report(tmp_path)
    folder = tmp_path / "copy"
    shutil.copytree(built[0], folder)
    trace = folder / "runs" / "fis-seed1.csv"
    pd.read_csv(trace).drop(columns="clearance").to_csv(trace, index=False)
    with pytest.raises(FpfmError, match=r"fis-seed1\.csv: columns: .*clearance"):
        build_report(folder)
    pd.read_csv(folder / "runs" / "fis-seed2.csv").iloc[:-1].to_csv(trace, index=False)
    with pytest.raises(FpfmError, match=r"fis-seed1\.csv: .*one row per robot per step"):
        build_report(folder)
