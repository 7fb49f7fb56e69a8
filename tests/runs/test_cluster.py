"""The Dask engine: a sweep on a two-worker LocalCluster equals the process pool's byte for
byte, an interrupted study resumes without redoing finished tasks, bad schedulers and
mismatched workers are refused in one line."""

from __future__ import annotations

import copy
import math
import sys

import pytest
from conftest import MINIMAL
from typer.testing import CliRunner

from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.runs import dask_engine as cluster
from fpfm_cli.runs.runner import RunJob
from fpfm_cli.runtime.errors import FpfmError, Interrupted
from fpfm_cli.studies import sweep
from tests.analysis.test_compare import study_app

pytest.importorskip("distributed")

VARY = ("--vary", "lidar.sigma=0,0.02", "--vary", "controller.r_obs=0.2,0.3")


@pytest.fixture(scope="module")
def client():
    """A two-worker LocalCluster over loopback (processes, one thread each), warmed up."""
    exp = parse_experiment(copy.deepcopy(MINIMAL), "mini")
    with cluster.connect("local:2", warm=RunJob(exp, "fis", 1, None)) as c:
        yield c


def test_local_cluster_sweep_is_byte_identical_to_the_process_pool(write_yaml, tmp_path):
    path = write_yaml(MINIMAL)
    app, runner = study_app(), CliRunner()
    outputs = {}
    for name, engine in (("pool", ("--jobs", "2")), ("dask", ("--scheduler", "local:2"))):
        out = tmp_path / name
        result = runner.invoke(app, ["sweep", str(path), *VARY, *engine, "--out", str(out)])
        assert result.exit_code == 0, result.output
        said = "Dask: scheduler tcp://127.0.0.1:"
        assert (said in result.stderr) == (name == "dask")
        if name == "dask":
            assert "2 workers (checked and warmed up)" in result.stderr
            assert "16 runs on 2 workers: 16 done" in result.stderr  # the bar
        (folder,) = (out / "mini").glob("sweep-lidar.sigma-controller.r_obs-*")
        outputs[name] = {
            p.relative_to(folder): p.read_bytes()
            for p in folder.rglob("*")
            if p.suffix in (".csv", ".json", ".md")
        }
    assert len(outputs["pool"]) == 3 + 4 * 2  # sweep(_runs).csv, sweep.md, 4 cells x 2 controllers
    assert outputs["dask"] == outputs["pool"]


def _store(folder, raw):
    axes = [sweep.parse_vary(VARY[1]), sweep.parse_vary(VARY[3])]
    cells = sweep.build_cells(raw, axes, "mini")
    return sweep.CellStore(folder, cells, ["fis", "fixed"])


def test_an_interrupted_study_resumes_without_redoing_finished_tasks(client, tmp_path):
    raw = copy.deepcopy(MINIMAL)
    store = _store(tmp_path / "cells", raw)
    jobs = store.pending_jobs()
    tasks = cluster.batches(jobs, 2)
    assert len(tasks) > 1
    finished: list[int] = []

    def stop_after_first_task(k, result):
        store.on_done(k, result)
        finished.append(k)
        if any(set(finished) == set(task) for task in tasks):  # the first task to arrive
            raise Interrupted(2)

    with pytest.raises(Interrupted):
        cluster.execute(client, jobs, on_done=stop_after_first_task)
    resumed = _store(tmp_path / "cells", raw)
    assert 0 < resumed.kept < len(resumed.groups)  # whole tasks are whole cells, kept
    left = resumed.pending_jobs()
    assert len(left) == len(jobs) - len(finished)  # nothing that finished runs again
    assert {(id(j.experiment), j.run) for j in left}.isdisjoint(
        {(id(jobs[k].experiment), jobs[k].run) for k in finished}
    )
    cluster.execute(client, left, on_done=resumed.on_done)
    fresh = _store(tmp_path / "fresh", raw)
    cluster.execute(client, fresh.pending_jobs(), on_done=fresh.on_done)
    assert resumed.runs() == fresh.runs()


def test_batches_keep_cells_whole_split_large_ones_and_cover_every_job():
    raw = copy.deepcopy(MINIMAL) | {"runs": 3}
    jobs = _store_jobs(raw)
    for workers in (1, 2, 5):
        tasks = cluster.batches(jobs, workers)
        assert sorted(k for t in tasks for k in t) == list(range(len(jobs)))
        size = len(max(tasks, key=len))
        for task in tasks:  # whole cells x controllers, or a part of one larger than a task
            groups = {(id(jobs[k].experiment), jobs[k].controller) for k in task}
            whole = sum(1 for j in jobs if (id(j.experiment), j.controller) in groups)
            assert whole == len(task) or (len(groups) == 1 and whole > size)
    assert len({cluster.task_key([j]) for j in jobs}) == len(jobs)
    big = _store_jobs(copy.deepcopy(MINIMAL) | {"runs": 200})  # cells larger than a task
    tasks = cluster.batches(big, 16)
    assert max(map(len, tasks)) == math.ceil(len(big) / (cluster.TASKS_PER_WORKER * 16))


def _store_jobs(raw):
    axes = [sweep.parse_vary(VARY[1]), sweep.parse_vary(VARY[3])]
    return sweep.CellStore(
        "unused", sweep.build_cells(raw, axes, "mini"), ["fis", "fixed"]
    ).pending_jobs()


@pytest.mark.parametrize("text", ["local:0", "local", "tcp://host", "http://h:1", "h:8786"])
def test_a_bad_scheduler_is_one_line(text):
    with pytest.raises(FpfmError, match="--scheduler: expected tcp://HOST:PORT"):
        cluster.parse_scheduler(text)


def test_a_worker_with_other_versions_is_refused():
    mine = cluster.stack_versions()
    cluster.check_workers({"tcp://a:1": mine}, "tcp://s:8786")
    with pytest.raises(FpfmError, match=r"worker tcp://b:2 has fpfm 0\.0\.0.*same versions"):
        cluster.check_workers(
            {"tcp://a:1": mine, "tcp://b:2": mine | {"fpfm": "0.0.0"}}, "tcp://s:8786"
        )


def test_a_closed_port_fails_at_once_in_one_line(monkeypatch):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 0.5)  # distributed's own timeout, public
    with pytest.raises(FpfmError) as caught, cluster.connect("tcp://127.0.0.1:9"):
        pass
    (line,) = caught.value.lines
    assert line.startswith("--scheduler tcp://127.0.0.1:9: cannot connect within 0.5 s (")


def test_without_distributed_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with (
        pytest.raises(FpfmError, match=r"pip install 'fpfm\[cluster\]'"),
        cluster.connect("local:1"),
    ):
        pass
