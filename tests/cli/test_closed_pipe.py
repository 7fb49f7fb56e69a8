"""A reader that closes the output early (``fpfm run … 2>&1 | head -1``) never discards the
work: the folder is published and the exit code is 141 (128 + SIGPIPE), with no traceback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from fpfm_cli.cli.common import PIPE_CLOSED
from tests.conftest import MINIMAL


@pytest.fixture(scope="module")
def experiment(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The small experiment, its kernels built (a first build's note would meet the pipe)."""
    from fpfm_cli.experiment.loading import parse_experiment
    from fpfm_cli.runs.runner import RunJob, simulate

    simulate(RunJob(parse_experiment({**MINIMAL, "duration": 0.2}, "mini"), "fis", 1, None))
    path = tmp_path_factory.mktemp("exp") / "mini.yaml"
    path.write_text(yaml.safe_dump({**MINIMAL, "duration": 2.0}))
    return path


def closed_pipe(
    *args: str | Path, cwd: Path, both: bool = False
) -> subprocess.CompletedProcess[str]:
    """``python -m fpfm_cli ARGS`` with stdout (and stderr if ``both``: ``2>&1``) on a pipe
    whose reader closed it before the command wrote anything; else stderr is captured."""
    read, write = os.pipe()
    os.close(read)
    try:
        return subprocess.run(
            [sys.executable, "-m", "fpfm_cli", *map(str, args)],
            stdout=write,
            stderr=write if both else subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            cwd=cwd,
            env=os.environ | {"PYTHONPATH": str(Path(__file__).parents[2])},
            text=True,
        )
    finally:
        os.close(write)


def published(done: subprocess.CompletedProcess[str]) -> bool:
    """The command finished its work and said the pipe closed, without a traceback."""
    return done.returncode == PIPE_CLOSED and "Traceback" not in (done.stderr or "")


def test_run_then_report_publish_their_folder_and_exit_141(experiment, tmp_path) -> None:
    done = closed_pipe("run", experiment, "--runs", 2, "--out", tmp_path, cwd=tmp_path, both=True)
    assert done.returncode == PIPE_CLOSED == 141
    summary = json.loads((tmp_path / "mini" / "summary.json").read_text())
    assert [run["run"] for run in summary["runs"]] == [1, 2]
    done = closed_pipe("report", tmp_path / "mini", cwd=tmp_path)
    assert published(done), done.stderr
    assert (tmp_path / "mini" / "report.md").exists()


def test_compare_publishes_its_files_and_exits_141(experiment, tmp_path) -> None:
    done = closed_pipe("compare", experiment, "--runs", 1, "--out", tmp_path, cwd=tmp_path)
    assert published(done), done.stderr
    assert (tmp_path / "mini" / "compare.md").exists()
    assert (tmp_path / "mini" / "compare_claims.csv").exists()


def test_sweep_publishes_its_files_and_exits_141(experiment, tmp_path) -> None:
    done = closed_pipe(
        "sweep", experiment, "--vary", "reference.speed=0.1,0.12", "--controllers", "fis",
        "--runs", 1, "--jobs", 1, "--out", tmp_path, cwd=tmp_path,
    )  # fmt: skip
    assert published(done), done.stderr
    assert len(list(tmp_path.glob("mini/sweep-*/sweep.md"))) == 1


def test_tune_publishes_its_files_and_exits_141(tmp_path) -> None:
    pytest.importorskip("optuna")
    done = closed_pipe(
        "tune", "--scenarios", "narrow_passage", "--duration", 2, "--trials", 2, "--runs", 1,
        "--heldout", 1, "--population", 2, "--jobs", 1, "--out", tmp_path / "tune",
        cwd=tmp_path,
    )  # fmt: skip
    assert published(done), done.stderr
    assert (tmp_path / "tune" / "tune.md").exists()
