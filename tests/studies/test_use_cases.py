"""The use-cases as functions (fpfm_cli.api): `fpfm compare` and `fpfm sweep` reproduced from
Python write the same files as the commands (provenance aside), the engines give the same
results, and the README's Python snippets run as written."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml
from conftest import MINIMAL

from fpfm_cli import api
from fpfm_cli.runs import engines
from fpfm_cli.runs.runner import RunJob
from fpfm_cli.runtime.errors import FpfmError

REPO = Path(__file__).resolve().parents[2]
PROVENANCE = ("written", "code")  # store columns: when and by which code digest


def _files(folder: Path) -> dict[str, Path]:
    return {str(p.relative_to(folder)): p for p in sorted(folder.rglob("*")) if p.is_file()}


def assert_same_folders(a: Path, b: Path) -> None:
    """Every file of ``a`` in ``b`` with the same bytes; the results store's rows equal but for
    the columns of :data:`PROVENANCE` (the command writes them at its own time)."""
    fa, fb = _files(a), _files(b)
    assert fa.keys() == fb.keys()
    for name, path in fa.items():
        if name.endswith("store/results.parquet"):
            left, right = pd.read_parquet(path), pd.read_parquet(fb[name])
            pd.testing.assert_frame_equal(
                left.drop(columns=list(PROVENANCE)), right.drop(columns=list(PROVENANCE))
            )
        elif name.endswith("store/results.csv"):
            left, right = pd.read_csv(path), pd.read_csv(fb[name])
            pd.testing.assert_frame_equal(
                left.drop(columns=list(PROVENANCE)), right.drop(columns=list(PROVENANCE))
            )
        else:
            assert path.read_bytes() == fb[name].read_bytes(), name


@pytest.fixture
def mini(tmp_path: Path) -> Path:
    path = tmp_path / "mini.yaml"
    path.write_text(yaml.safe_dump(MINIMAL))
    return path


def test_compare_from_python_writes_what_the_command_writes(cli, mini, tmp_path):
    result = cli("compare", mini, "--runs", "2", "--jobs", "1", "--out", tmp_path / "cli")
    assert result.exit_code == 0, result.output
    done = api.compare(mini, runs=2, out=tmp_path / "py", engine=api.Inline())
    assert_same_folders(tmp_path / "cli", tmp_path / "py")
    assert done.folder == tmp_path / "py" / "mini"
    assert list(done.table["controller"]) == ["fis", "fixed"]
    claims = pd.read_csv(done.folder / "compare_claims.csv")
    assert list(done.verdicts["verdict"]) == list(claims["verdict"])
    assert [e["run"] for e in done.published.entries] == [1, 2, 1, 2]


def test_sweep_from_python_writes_what_the_command_writes(cli, mini, tmp_path):
    vary = "comms.delay=0,0.2"
    result = cli("sweep", mini, "--vary", vary, "--controllers", "fis", "--runs", "1",
                 "--jobs", "1", "--out", tmp_path / "cli")  # fmt: skip
    assert result.exit_code == 0, result.output
    done = api.sweep(mini, [vary], controllers="fis", runs=1, out=tmp_path / "py")
    assert_same_folders(tmp_path / "cli", tmp_path / "py")
    assert done.ran == 2 and done.folder.parent == tmp_path / "py" / "mini"
    pd.testing.assert_frame_equal(
        done.table, pd.read_csv(done.folder / "sweep.csv"), check_dtype=False
    )
    again = api.sweep(mini, [vary], controllers=["fis"], runs=1, out=tmp_path / "py")
    assert again.ran == 0  # every cell kept: nothing runs


def test_run_from_an_experiment_object_and_its_progress(tmp_path):
    from fpfm_cli.experiment.loading import parse_experiment

    heard: list[tuple] = []

    class Heard(engines.Progress):
        def planned(self, plan):
            heard.append(("planned", plan.experiment.runs))

        def started(self, runs, workers, steps):
            heard.append(("started", runs, workers, steps))

        def finished(self, k, entry):
            heard.append(("finished", k))

    exp = parse_experiment(MINIMAL, "mini")
    done = api.run(exp, runs=2, out=tmp_path, engine=api.Inline(), progress=Heard())
    steps = 2 * (exp.steps + 1)
    assert heard == [("planned", 2), ("started", 2, 1, steps), ("finished", 0), ("finished", 1)]
    assert len(done.robots()) == 2 * exp.n_robots
    assert done.summary.is_file() and (done.store / "results.parquet").is_file()


def test_the_engines_give_the_same_results():
    from fpfm_cli.experiment.loading import parse_experiment

    exp = parse_experiment(MINIMAL | {"duration": 1.0}, "mini")
    jobs = [RunJob(exp, kind, k, None) for kind in ("fis", "fixed") for k in (1, 2)]
    inline = api.Inline().map(jobs)
    assert api.Pool(2).map(jobs) == inline
    assert engines.run(api.Pool(), jobs) == inline  # small work: the in-process rule


def test_the_pool_follows_jobs_and_the_in_process_rule():
    from fpfm_cli.experiment.loading import parse_experiment

    exp = parse_experiment(MINIMAL, "mini")
    small = [RunJob(exp, "fis", k, None) for k in (1, 2)]
    notes: list[str] = []
    assert api.Pool().workers(small) == 1  # at most IN_PROCESS_STEPS steps: no pool
    assert api.Pool(1).workers(small) == 1
    assert api.Pool(10**6, notes.append).workers(small) == min(2, engines.runner.cpu_count())
    assert notes and "capped at" in notes[0]


def test_the_engine_choice_of_jobs_and_scheduler():
    with engines.chosen(3) as engine:
        assert isinstance(engine, api.Pool) and engine.jobs == 3
    with pytest.raises(FpfmError, match="--scheduler: expected"), engines.chosen(None, "nowhere"):
        pass


def _readme_python() -> list[str]:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text[text.index("From Python, each command") : text.index("### Output layout")]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_readme_python_snippets_run(tmp_path, monkeypatch):
    snippets = _readme_python()
    assert len(snippets) == 2 and "api.compare" in snippets[0] and "api.sweep" in snippets[0]
    monkeypatch.chdir(tmp_path)
    spaces: list[dict] = [{} for _ in snippets]
    for code, space in zip(snippets, spaces, strict=True):
        exec(compile(code, "README.md", "exec"), space)  # the README's own examples
    assert (tmp_path / "scratch" / "narrow_passage" / "compare.md").is_file()
    assert list((tmp_path / "scratch" / "narrow_passage").glob("sweep-*/sweep.md"))
    # the seed from Python: api.run's seed= and RunJob's seed=
    assert [e["seed"] for e in spaces[0]["run"].entries] == [7, 7]
    assert spaces[1]["entry"]["seed"] == 7
    alone = (tmp_path / "scratch" / "runs" / "fis-seed1.csv").read_bytes()
    (kept,) = spaces[0]["run"].folder.glob("earlier/*-seed7/runs/fis-seed1.csv")  # compare's
    assert alone == kept.read_bytes()  # seed 2020 moved api.run's seed-7 runs aside


def test_the_controllers_doc_snippet_runs_as_a_script_from_the_repository_root(tmp_path):
    text = (REPO / "docs" / "controllers.md").read_text(encoding="utf-8")
    section = text[text.index("From Python, `RunJob` takes") :]
    code = re.search(r"```python\n(.*?)```", section, flags=re.S)
    assert code is not None
    root = tmp_path / "root"  # stands for the repository root: examples/ in it
    (root / "sub").mkdir(parents=True)
    (root / "examples").symlink_to(REPO / "examples")
    (root / "sub" / "script.py").write_text(code.group(1))
    done = subprocess.run(
        [sys.executable, "sub/script.py"], cwd=root, capture_output=True, text=True
    )  # python puts sub/, not the current folder, on sys.path
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("examples.my_controller:make go-to-target ")


def test_an_experiment_object_records_the_settings_of_the_controller_that_runs(
    tmp_path: Path, write_yaml
) -> None:
    """Loaded for a controller of your own, then run with fis from Python: summary.json and the
    settings hash hold the potential field's settings, as `fpfm run --controller fis` does."""
    from fpfm_cli.experiment.loading import load_experiment
    from fpfm_cli.results.folder import settings_hash, summary_settings

    path = write_yaml(MINIMAL | {"runs": 1, "controller": {"kind": "examples.my_controller:make"}})
    exp = load_experiment(path)
    done = api.run(exp, controller="fis", out=tmp_path / "py", engine=engines.Inline())
    summary = yaml.safe_load((done.folder / "summary.json").read_text())
    assert {"r_obs", "gains"} <= set(summary["settings"]["controller"]) and "fis" in summary
    cli = api.run(path, controller="fis", out=tmp_path / "cli", engine=engines.Inline())
    cli_summary = yaml.safe_load((cli.folder / "summary.json").read_text())
    assert settings_hash(summary_settings(summary)) == settings_hash(summary_settings(cli_summary))
