"""The controller registry and controllers of your own (docs/controllers.md).

A controller from a file outside the package runs through ``fpfm compare`` against the FIS in
worker processes and appears in compare.md and report.md; bad ``module:attr`` strings, a
factory that raises and an undeclared diagnostic are one-line errors (exit 2).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import MINIMAL

from fpfm_cli.config import Experiment
from fpfm_cli.config.fis import INPUT_NAMES, OUTPUT_NAMES
from fpfm_cli.control.fis import FastFis
from fpfm_cli.experiment import controllers
from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.experiment.scene import Scene, build_scene
from fpfm_cli.interfaces import Command, Observation
from fpfm_cli.results.summary import summary_record
from fpfm_cli.results.trace import REQUIRED, trace_columns
from fpfm_cli.runs import runner
from fpfm_cli.runs.engines import Pool
from fpfm_cli.runtime.errors import FpfmError

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = "examples.my_controller:make"


@pytest.fixture
def in_repo(monkeypatch: pytest.MonkeyPatch) -> None:
    """Commands run from the repository root, where ``examples`` is importable."""
    monkeypatch.chdir(REPO)


def test_example_runs_through_compare_and_report(cli, write_yaml, tmp_path, in_repo):
    result = cli("compare", write_yaml(MINIMAL), "--controllers", f"fis,{EXAMPLE}",
                 "--runs", "3", "--jobs", "2", "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 0, result.output
    # the console table names every controller whole (the numbers wrap instead)
    cells = [line.split("│")[1].strip() for line in result.output.splitlines() if "│" in line]
    assert {"FIS", "go-to-target"} <= set(cells), result.output
    folder = tmp_path / "mini"
    summary = json.loads((folder / "summary.json").read_text())
    mine = [r for r in summary["runs"] if r["controller"] == EXAMPLE]
    assert [r["run"] for r in mine] == [1, 2, 3] and {r["label"] for r in mine} == {"go-to-target"}
    compare_md = (folder / "compare.md").read_text()
    assert "| FIS | go-to-target | FIS − go-to-target |" in compare_md
    assert "against go-to-target.** Verdict: **" in compare_md
    assert cli("report", folder).exit_code == 0
    report_md = (folder / "report.md").read_text()
    assert "FIS × 3, go-to-target × 3" in report_md and f"go-to-target (`{EXAMPLE}`)" in report_md
    # the trace holds the declared diagnostics, and they are the controller's own numbers
    trace = pd.read_csv(folder / mine[0]["trace"])
    assert list(trace.columns) == [*REQUIRED[:-2], "d_tar", "d_obs", *REQUIRED[-2:]]
    d_tar = np.hypot(trace["x"] - trace["target_x"], trace["y"] - trace["target_y"])
    assert np.allclose(trace["d_tar"], d_tar, rtol=0, atol=1e-9)


def test_compare_refuses_a_single_controller_with_nothing_to_compare_to(cli, write_yaml,
                                                                        tmp_path):  # fmt: skip
    exp, folder = write_yaml(MINIMAL), tmp_path / "mini"
    result = cli("compare", exp, "--controllers", "fis", "--runs", "1", "--out", tmp_path)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [
        "error: --controllers: expected at least 2 controllers to compare, found 'fis' and no "
        f"other controller's runs of these settings and seed in {folder} (one controller alone: "
        "fpfm run --controller fis)"
    ]
    assert not folder.exists()
    # runs of another controller in the folder are what one controller is compared with
    assert cli("run", exp, "--controller", "fixed", "--runs", "1", "--out", tmp_path).exit_code == 0
    again = cli("compare", exp, "--controllers", "fixed", "--runs", "1", "--out", tmp_path)
    assert again.exit_code == 2 and "found 'fixed' and no other" in again.stderr
    result = cli("compare", exp, "--controllers", "fis", "--runs", "1", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    (difference,) = pd.read_csv(folder / "compare_claims.csv")["difference"]  # one verdict
    assert set(difference.split("-")) == {"fis", "fixed"}


@pytest.mark.parametrize("width", [80, 50])
def test_the_compare_console_table_never_cuts_a_label(width):
    from rich.console import Console

    from fpfm_cli.cli.study import compare_console_table

    row = dict(successes=6, robot_runs=6, collision_runs=0, runs=2, longest_stuck_mean=12.25,
               longest_stuck_worst=20.0, reversals_near_per_m_mean=0.125,
               reversals_near_per_m_worst=0.5, min_clearance_mean=0.1,
               min_clearance_worst=0.05)  # fmt: skip
    labels = ["FIS", "go-to-target [v2] with a long name"]
    rows = pd.DataFrame([row | {"label": label} for label in labels])  # fmt: skip
    console = Console(width=width, record=True)
    console.print(compare_console_table("mini", rows, width))
    text = console.export_text()
    cells = [line.split("│")[1].strip() for line in text.splitlines() if "│" in line]
    assert set(labels) <= set(cells), text
    if width == 80:  # the headers' units are text, not rich markup
        assert all(unit in text for unit in ("[s]", "[1/m]", "[m]")), text


def test_run_takes_a_custom_controller_and_draws_no_gains(cli, write_yaml, tmp_path, in_repo):
    result = cli("run", write_yaml(MINIMAL), "--controller", EXAMPLE, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    assert cli("report", tmp_path / "mini").exit_code == 0
    assert "(gains.png)" not in (tmp_path / "mini/report.md").read_text()  # it logs no k_tar


BAD_MODULE = "def make(experiment, scene):\n    raise RuntimeError('no wheels')\n"
FAILING = "def make(experiment, scene):\n    return lambda obs: 1 / 0\n"
UNDECLARED = (
    "import numpy as np\n"
    "from fpfm_cli.interfaces import Command\n"
    "def make(experiment, scene):\n"
    "    return lambda obs: Command(np.zeros(len(obs.pose)), np.zeros(len(obs.pose)),\n"
    "                               {'k_tar': np.zeros(len(obs.pose))})\n"
)


@pytest.mark.parametrize(("spec", "module", "message"), [
    ("nosuchmodule_xyz:make", None, "--controllers: no module 'nosuchmodule_xyz'"),
    ("examples.my_controller:nope", None, "--controllers: examples.my_controller has no "
                                          "attribute 'nope'"),
    ("pid", None, f"--controllers: expected {controllers.CHOICES}, found 'pid'"),
    ("raising_ctl:make", BAD_MODULE, "controller raising_ctl:make: its factory raised "
                                     "RuntimeError: no wheels (raising_ctl.py:2)"),
    ("failing_ctl:make", FAILING, "controller failing_ctl:make raised at t = 0 s: "
                                  "ZeroDivisionError: division by zero (failing_ctl.py:2)"),
    ("undeclared_ctl:make", UNDECLARED, "controller undeclared_ctl:make: Command.diagnostics "
                                        "has ['k_tar'], not among the diagnostics it declares"),
])  # fmt: skip
def test_bad_controllers_are_one_line(cli, write_yaml, tmp_path, monkeypatch, spec, module,
                                      message):  # fmt: skip
    monkeypatch.chdir(REPO if module is None else tmp_path)
    if module is not None:
        (tmp_path / f"{spec.partition(':')[0]}.py").write_text(module)
    result = cli("compare", write_yaml(MINIMAL), "--controllers", f"fis,{spec}", "--runs", "2",
                 "--jobs", "2", "--out", tmp_path / "out")  # fmt: skip
    assert result.exit_code == 2
    errors = [line for line in result.stderr.splitlines() if "error" in line]  # no progress bar
    assert len(errors) == 1 and errors[0].startswith(f"error: {message}"), result.stderr


def _value_place(path: Path, key: str) -> str:
    """``(line L, column C)`` of the value of the only ``key:`` in a YAML file, 1-based."""
    (line,) = [(n, text) for n, text in enumerate(path.read_text().splitlines(), 1)
               if text.lstrip().startswith(f"{key}:")]  # fmt: skip
    return f"(line {line[0]}, column {line[1].index(key) + len(key) + 3})"


def test_yaml_kind_is_checked_against_the_registry_with_its_place(write_yaml, cli):
    bad = write_yaml(MINIMAL | {"controller": {"kind": "nosuchmodule_xyz:make"}})
    result = cli("validate", bad)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [
        f"error: {bad}: controller.kind: no module 'nosuchmodule_xyz' in {Path.cwd()} or the "
        f"installed packages (for nosuchmodule_xyz:make) {_value_place(bad, 'kind')}"
    ]
    garbled = write_yaml(MINIMAL | {"controller": {"kind": "a b"}})
    assert (
        "controller.kind: expected a controller name or package.module:attr"
        in cli("validate", garbled).stderr
    )
    unknown = write_yaml(MINIMAL | {"controller": {"kind": "pid"}})
    (line,) = cli("validate", unknown).stderr.splitlines()
    assert line.endswith(f"controller.kind: expected {controllers.CHOICES}, found "
                         f"'pid' {_value_place(unknown, 'kind')}")  # fmt: skip


class Still:
    """Every robot stands still and logs its own x."""

    def __call__(self, obs: Observation) -> Command:
        n = len(obs.pose)
        return Command(np.zeros(n), np.zeros(n), {"own_x": obs.pose[:, 0].copy()})


def still(experiment: Experiment, scene: Scene) -> Still:
    return Still()


def test_runjob_takes_a_factory_from_python_in_worker_processes(tmp_path):
    exp = parse_experiment(MINIMAL, "mini")
    entry = controllers.ControllerEntry(still, label="still", diagnostics=("own_x",))
    jobs = [runner.RunJob(exp, entry, k, tmp_path) for k in (1, 2)]
    results = Pool(2).map(jobs)
    assert [r["controller"] for r in results] == [f"{__name__}:still"] * 2
    trace = pd.read_csv(tmp_path / results[0]["trace"])
    start = trace[trace["t"] == 0].set_index("robot")
    final = trace[trace["t"] == trace["t"].max()].set_index("robot")
    assert np.array_equal(start[["x", "y"]], final[["x", "y"]])  # v = ω = 0: nobody moves
    assert np.array_equal(trace["own_x"], trace["x"])


def test_one_controller_has_one_name_from_python_and_the_cli(cli, write_yaml, tmp_path, in_repo):
    import pickle

    from examples import my_controller

    kinds = [EXAMPLE, my_controller.make, pickle.loads(pickle.dumps(my_controller.make))]
    assert {controllers.name_of(kind) for kind in kinds} == {EXAMPLE}
    # every name, however the controller was given, imports that controller again (replays)
    for kind in [*kinds, my_controller._build, "fis", controllers.CONTROLLERS["fixed"]]:
        again = controllers.resolve(controllers.name_of(kind))
        assert again == controllers.resolve(kind), kind
    assert cli("run", write_yaml(MINIMAL), "--controller", EXAMPLE, "--runs", "1",
               "--out", tmp_path).exit_code == 0  # fmt: skip
    (from_cli,) = json.loads((tmp_path / "mini/summary.json").read_text())["runs"]
    exp = parse_experiment(MINIMAL, "mini")
    jobs = [runner.RunJob(exp, my_controller.make, k, tmp_path / "py") for k in (1, 2)]
    for from_python in Pool(2).map(jobs):  # named in the worker processes too
        assert from_python["controller"] == from_cli["controller"] == EXAMPLE
    assert (tmp_path / "py" / from_cli["trace"]).is_file()  # the same trace file name


NAMED = (
    "from fpfm_cli.experiment.controllers import ControllerEntry, CONTROLLERS\n"
    "make = ControllerEntry(CONTROLLERS['fis'].factory, label='mine', name='named_ctl:make')\n"
)


def test_an_entry_s_own_name_is_its_name_wherever_it_is_imported_from(tmp_path, monkeypatch):
    (tmp_path / "named_ctl.py").write_text(NAMED)
    (tmp_path / "reexport_ctl.py").write_text("from named_ctl import make as renamed\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    import reexport_ctl

    kinds = ["reexport_ctl:renamed", "named_ctl:make", reexport_ctl.renamed]
    assert {controllers.name_of(kind) for kind in kinds} == {"named_ctl:make"}
    with pytest.raises(ValueError, match=r"name: expected package\.module:attr, found 'mine'"):
        controllers.ControllerEntry(reexport_ctl.renamed.factory, name="mine")


def test_controllers_options_name_each_controller_as_its_runs_are_stored(tmp_path, monkeypatch):
    from fpfm_cli.studies.compare import names

    (tmp_path / "named_ctl.py").write_text(NAMED)
    (tmp_path / "reexport_ctl.py").write_text("from named_ctl import make as renamed\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert names("fis, reexport_ctl:renamed") == ["fis", "named_ctl:make"]
    with pytest.raises(FpfmError, match="expected distinct controllers"):
        names("named_ctl:make,reexport_ctl:renamed")  # one controller, twice


def test_builtin_controllers_log_exactly_what_they_declare():
    exp = parse_experiment(MINIMAL, "mini")
    scene = build_scene(exp)
    n = exp.n_robots
    pose = scene.starts.copy()
    scan, angles = np.full((n, 360), np.inf), np.radians(np.arange(360.0))
    view = np.broadcast_to(pose[:, :2], (n, n, 2)).copy()
    obs = Observation(0.0, pose, scan, pose, angles, 0.12, scene.targets(0.0), view)
    for name, entry in controllers.CONTROLLERS.items():
        cmd = controllers.build(exp, scene, name)(obs)
        assert tuple(cmd.diagnostics) == entry.diagnostics, name


def test_formation_pairs_are_robot_numbers_in_python_and_summary(tmp_path):
    exp = parse_experiment(MINIMAL, "mini")
    entry = runner.simulate(runner.RunJob(exp, "fis", 1, None))
    record = summary_record(exp, "mini", [entry])
    pairs = build_scene(exp).pairs
    stored = record["geometry"]["formation_pairs"]
    assert [p[:2] for p in stored] == pairs[:, :2].tolist() == [[1, 2], [1, 3], [2, 3]]
    assert [p[2] for p in stored] == pytest.approx([0.5] * 3)  # the triangle's side r_form


def test_every_rule_group_dropped_is_the_fixed_baseline_and_one_group_is_not(tmp_path):
    # nothing tunes: the FIS gives its free-space output, the baseline's gains, at every step,
    # so the runs are the same bit for bit; with the obstacle rules alone dropped, k_obs is
    # the free-space value throughout while the full FIS raises it near the post
    exp = parse_experiment(MINIMAL | {"duration": 20.0}, "mini")
    every = parse_experiment(
        MINIMAL | {"duration": 20.0, "controller": {"fis": {"drop": "target+obstacle+neighbour"}}},
        "mini",
    )
    runs = {"every": (every, "fis"), "fixed": (exp, "fixed"), "fis": (exp, "fis"),
            "no_obstacle": (exp, "fis_no_obstacle")}  # fmt: skip
    read = {}
    for name, (e, kind) in runs.items():
        runner.simulate(runner.RunJob(e, kind, 1, tmp_path / name))
        (path,) = (tmp_path / name / "runs").glob("*.csv")
        read[name] = path.read_bytes(), trace_columns(path)
    assert read["every"][0] == read["fixed"][0]
    trace = read["no_obstacle"][1]
    assert (trace["d_obs"] < 0.3).any()  # the post was seen, yet its rules did not tune:
    seen = np.column_stack([trace[name] for name in INPUT_NAMES])
    held = seen.copy()
    held[:, 1] = exp.fis.free_space["d_obs"]
    gains = np.column_stack([trace[name] for name in OUTPUT_NAMES])
    np.testing.assert_allclose(gains, FastFis(exp.fis).evaluate(held), atol=1e-9)
    free = controllers.free_space_gains(exp).k_obs
    assert trace["k_obs"].max() == pytest.approx(free)
    assert read["fis"][1]["k_obs"].max() > 2 * free


def test_a_lambda_factory_is_refused_for_worker_processes_but_runs_in_one(tmp_path):
    exp = parse_experiment(MINIMAL, "mini")
    entry = controllers.ControllerEntry(lambda e, s: Still(), diagnostics=("own_x",))
    jobs = [runner.RunJob(exp, entry, k, None) for k in (1, 2)]
    with pytest.raises(FpfmError, match="need a factory pickle can import by name"):
        Pool(2).map(jobs)
    assert len(Pool(1).map(jobs)) == 2


def test_the_docs_list_the_example_as_it_is():
    doc = (REPO / "docs/controllers.md").read_text()
    example = (REPO / "examples/my_controller.py").read_text()
    assert f"```python\n{example}```" in doc


def test_the_schema_default_is_a_registry_entry():
    from fpfm_cli.config import ControllerSpec

    assert ControllerSpec().kind in controllers.CONTROLLERS


def _stats(stuck: float) -> dict:
    from fpfm_cli.results.statistics import robot_keys

    return dict.fromkeys(robot_keys(), 0.0) | {
        "robot": 1, "collided": False, "success": True, "stuck_time": stuck,
        "dheading_near_obstacles": None, "passed_gates": None, "arrival_time": 1.0,
    }  # fmt: skip


def test_three_controllers_pair_the_first_with_each_other():
    from fpfm_cli.analysis import compare
    from fpfm_cli.report import compare_report

    rng = np.random.default_rng(3)
    stuck = {"a": rng.uniform(0, 5, 12), "b": rng.uniform(0, 5, 12), "c": rng.uniform(0, 5, 12)}
    runs = [{"controller": c, "label": c.upper(), "run": k + 1, "seed": 7,
             "robots": [_stats(float(values[k]))]}
            for c, values in stuck.items() for k in range(12)]  # fmt: skip
    frame = compare.compare_frame({"experiment": "x", "runs": runs})
    for baseline in ("b", "c"):
        row = frame.set_index(["controller", "measure"]).loc[(f"a-{baseline}", "stuck_time")]
        assert row["mean"] == pytest.approx((stuck["a"] - stuck[baseline]).mean())
        assert row["label"] == f"A − {baseline.upper()}"
    assert compare.claims_frame(frame)["difference"].tolist() == ["a-b", "a-c"]
    text = "\n".join(compare_report.verdict_lines(frame, "x"))
    assert "against B.** Verdict" in text and "against C.** Verdict" in text
    table = compare_report.measures_table(frame)
    assert {"A", "B", "C", "A − B", "A − C", "A is (B)", "A is (C)"} <= set(table.columns)
