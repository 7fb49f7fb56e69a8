"""`fpfm run`: determinism across worker counts, convergence, no NaN, decentralisation."""

from __future__ import annotations

import copy
import json

import numpy as np
import pandas as pd
from conftest import MINIMAL
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fpfm_cli.experiment import controllers
from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.interfaces import Observation
from fpfm_cli.results.trace import COLUMNS
from fpfm_cli.runs import runner


def test_jobs_1_and_2_write_byte_identical_traces(cli, write_yaml, tmp_path):
    path = write_yaml(MINIMAL)
    for jobs in ("1", "2"):
        result = cli("run", path, "--jobs", jobs, "--out", tmp_path / f"j{jobs}")
        assert result.exit_code == 0, result.output
    for k in (1, 2):
        a = (tmp_path / "j1/mini/runs" / f"fis-seed{k}.csv").read_bytes()
        b = (tmp_path / "j2/mini/runs" / f"fis-seed{k}.csv").read_bytes()
        assert a == b
    one = json.loads((tmp_path / "j1/mini/summary.json").read_text())
    two = json.loads((tmp_path / "j2/mini/summary.json").read_text())
    assert one["runs"] == two["runs"]


def test_trace_and_summary_layout(cli, write_yaml, tmp_path):
    result = cli("run", write_yaml(MINIMAL), "--runs", "1", "--controller", "fixed",
                 "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 0, result.output
    trace = pd.read_csv(tmp_path / "mini/runs/fixed-seed1.csv")
    assert tuple(trace.columns) == COLUMNS
    assert len(trace) == 3 * 51 and trace["robot"].tolist()[:3] == [1, 2, 3]
    summary = json.loads((tmp_path / "mini/summary.json").read_text())
    assert summary["experiment"] == "mini" and summary["versions"]["numpy"]
    stats = summary["runs"][0]["robots"][0]
    for key in ("max_E_t", "avg_E_t", "min_E_f", "max_E_f", "avg_E_f", "accuracy_t",
                "min_clearance", "min_robot_distance", "collided"):  # fmt: skip
        assert key in stats


def test_different_seeds_differ_same_seed_repeats(write_yaml, tmp_path):
    exp = parse_experiment(MINIMAL, "mini")
    traces = []
    for run, out in ((1, "a"), (1, "b"), (2, "c")):
        runner.simulate(runner.RunJob(exp, "fis", run, tmp_path / out))
        traces.append((tmp_path / out / f"runs/fis-seed{run}.csv").read_bytes())
    assert traces[0] == traces[1] != traces[2]


def test_a_lone_robot_converges_to_its_target(tmp_path):
    data = copy.deepcopy(MINIMAL)
    data.update(robots=1, formation={"shape": "line"}, duration=40.0, world={})
    exp = parse_experiment(data, "lone")
    runner.simulate(runner.RunJob(exp, "fis", 1, tmp_path))
    trace = pd.read_csv(tmp_path / "runs/fis-seed1.csv")
    last = trace.iloc[-1]
    assert np.hypot(last.x - last.target_x, last.y - last.target_y) < 0.02
    assert not trace["collided"].any()


scene_circles = st.lists(
    st.tuples(st.floats(0.5, 3.0), st.floats(-1.0, 1.0), st.floats(0.05, 0.3)), max_size=6
)


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(circles=scene_circles, kind=st.sampled_from(["fis", "fixed"]),
       model=st.sampled_from(["grouped", "per_beam"]))  # fmt: skip
def test_no_nan_in_any_trace(tmp_path, circles, kind, model):
    data = copy.deepcopy(MINIMAL)
    data["world"] = {"obstacles": [
        {"type": "circle", "center": [x, y], "radius": r} for x, y, r in circles
        if np.hypot(x + 0.7, y) > r + 0.6  # keep the start area free
    ]}  # fmt: skip
    data["reference"]["path"]["start"] = [-0.7, 0]
    data["controller"] = {"perception": {"model": model}}
    data["duration"] = 6.0
    exp = parse_experiment(data, "nan")
    runner.simulate(runner.RunJob(exp, kind, 1, tmp_path))
    trace = pd.read_csv(tmp_path / f"runs/{kind}-seed1.csv")
    assert not trace.isna().any().any()
    finite = trace.drop(columns=["d_obs", "clearance", "d_neb2"])
    assert np.isfinite(finite.to_numpy()).all()


def test_each_robot_uses_only_its_own_inputs():
    """Changing robot 2's scan and target leaves robots 0 and 1's commands unchanged."""
    exp = parse_experiment(MINIMAL, "mini")
    scene = build_scene(exp)
    ctrl = controllers.build(exp, scene, "fis")
    rng = np.random.default_rng(0)
    pose = scene.starts.copy()
    scan = rng.uniform(0.12, 0.6, size=(3, 360))
    view = np.broadcast_to(pose[:, :2], (3, 3, 2)).copy()
    angles = np.radians(np.arange(360.0))
    target = scene.targets(0.0)
    a = ctrl(Observation(0.0, pose, scan, pose, angles, 0.12, target, view))
    scan2, target2 = scan.copy(), target.copy()
    scan2[2] = 0.13
    target2[2] += 1.0
    b = ctrl(Observation(0.0, pose, scan2, pose, angles, 0.12, target2, view))
    assert np.array_equal(a.v[:2], b.v[:2]) and np.array_equal(a.omega[:2], b.omega[:2])
    for key in ("d_tar", "d_obs"):  # robot 2 itself did see the change
        assert a.diagnostics[key][2] != b.diagnostics[key][2]


def test_an_interrupted_trace_leaves_nothing_behind(tmp_path):
    import pytest

    from fpfm_cli.results.trace import TraceWriter

    path = tmp_path / "runs" / "fis-seed1.csv"
    with pytest.raises(KeyboardInterrupt), TraceWriter(path, 2) as sink:
        for k in range(300):  # past one flush to disk
            sink(k * 0.1, {"x": np.zeros(2), "collided": np.zeros(2)})
        raise KeyboardInterrupt
    assert list((tmp_path / "runs").iterdir()) == []


def test_one_run_is_counted_in_the_singular(cli, write_yaml, tmp_path):
    result = cli("run", write_yaml(MINIMAL), "--runs", 1, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    assert "3 robots, 1 run × 50 steps, controller fis" in result.stdout
    assert "1 run on 1 worker: 1 done" in result.stderr and "1 runs" not in result.output


def test_an_unwritable_output_folder_is_one_error_line(cli, write_yaml, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    result = cli("run", write_yaml(MINIMAL), "--runs", "1", "--jobs", "1", "--out", blocker)
    assert result.exit_code == 2
    assert "error:" in result.output and "Traceback" not in result.output


def test_progress_counts_every_step_in_and_out_of_process():
    exp = parse_experiment(MINIMAL, "mini")
    jobs = [runner.RunJob(exp, "fis", k, None) for k in (1, 2)]
    for workers in (1, 2):
        counted: list[int] = []
        results = runner.execute(jobs, workers, on_steps=counted.append)
        assert sum(counted) == 2 * (exp.steps + 1)
        assert [r["run"] for r in results] == [1, 2]


def test_targets_do_not_depend_on_how_many_steps_are_computed_at_once():
    from fpfm_cli.experiment.catalog import resolve_experiment
    from fpfm_cli.experiment.loading import load_experiment

    scene = build_scene(load_experiment(resolve_experiment("local_minimum_sine")))
    t = np.arange(0, 1600) * 0.1
    together = scene.targets(t)
    assert np.array_equal(np.stack([scene.targets(s) for s in t[::131]]), together[::131])
