"""`fpfm tune`: the search space keeps sets ordered and inside their universes (equal
increments are the hand-made FIS), the objectives and Pareto front against hand-computed
values, an end-to-end study at a tiny budget whose YAML validates and runs, and resume."""

from __future__ import annotations

import copy
import sys

import pandas as pd
import pytest
import typer
import yaml
from conftest import MINIMAL
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from fpfm_cli.cli.tune import tune as tune_command
from fpfm_cli.experiment.loading import load_experiment, parse_experiment
from fpfm_cli.runs.runner import RunJob, simulate
from fpfm_cli.runtime.text import counted
from fpfm_cli.studies import tune

optuna = pytest.importorskip("optuna")

EXP = parse_experiment(copy.deepcopy(MINIMAL) | {"controller": {"r_obs": 0.14}}, "mini")


def test_equal_increments_are_the_hand_made_fis():
    for name in tune.TUNED_INPUTS:
        var = EXP.fis.inputs[name]
        assert tune.placed(var, [3.0] * (len(tune.interior(var)) + 1)) == var


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_any_increments_keep_sets_ordered_inside_the_universe_and_valid(data):
    params = {k: data.draw(st.floats(*r)) for k, r in tune.space(EXP, "fis").items()}
    override = tune.fis_override(EXP, params)
    for var in override["inputs"].values():
        lo, hi = var["universe"]
        points = [p for s in var["sets"].values() for p in s["params"]]
        assert all(lo <= p <= hi for p in points)
        for s in var["sets"].values():
            assert s["params"] == sorted(s["params"])
    raw = copy.deepcopy(MINIMAL) | {"controller": {"r_obs": 0.14, "fis": override}}
    assert (
        parse_experiment(raw, "mini").fis.inputs["d_neb2"]
        == parse_experiment(raw, "mini").fis.inputs["d_neb1"]
    )


def _run(robots):
    keys = ("avg_E_t", "avg_E_f", "stuck_time", "longest_stuck", "collided")
    return {"run": 1, "robots": [dict(zip(keys, r, strict=True)) for r in robots]}


def test_objectives_are_half_mean_plus_worst_scenario_of_worst_robots():
    by_scenario = {  # worst robots: E_t 0.2 and 0.4 (mean 0.3); then 0.1
        "a": [
            _run([(0.2, 0.01, 1.0, 1.0, False), (0.1, 0.03, 0.0, 0.0, False)]),
            _run([(0.4, 0.02, 3.0, 2.0, True)]),
        ],
        "b": [_run([(0.1, 0.05, 0.0, 0.0, False)])],
    }
    out = tune.objectives(by_scenario)
    assert out["avg_E_t"] == pytest.approx(0.5 * ((0.3 + 0.1) / 2 + 0.3))
    assert out["avg_E_f"] == pytest.approx(0.5 * ((0.025 + 0.05) / 2 + 0.05))
    assert out["stuck_time"] == pytest.approx(0.5 * ((2.0 + 0.0) / 2 + 2.0))
    assert out["collision_runs"] == 1
    assert out["score"] == pytest.approx(
        out["avg_E_t"] / 0.1
        + out["avg_E_f"] / 0.05
        + out["stuck_time"] / 10
        + tune.COLLISION_PENALTY
    )


class _Trial:
    def __init__(self, e_t, e_f, stuck, collisions=0.0):
        self.user_attrs = {
            "avg_E_t": e_t,
            "avg_E_f": e_f,
            "stuck_time": stuck,
            "collision_runs": collisions,
        }


def test_pareto_front_drops_dominated_and_infeasible_trials():
    a, b, c, d = _Trial(1, 1, 1), _Trial(2, 0.5, 1), _Trial(2, 1, 1), _Trial(0, 0, 0, 1)
    assert tune.pareto([a, b, c, d]) == [a, b]


@pytest.fixture
def tune_cli(tmp_path):
    app = typer.Typer(pretty_exceptions_enable=False)
    app.command()(tune_command)
    app.command("unused")(lambda: None)
    runner = CliRunner()
    args = [
        "tune",
        "--scenarios",
        "narrow_passage,close_obstacles",
        "--duration",
        "3",
        "--runs",
        "1",
        "--heldout",
        "2",
        "--population",
        "2",
        "--jobs",
        "1",
        "--out",
        str(tmp_path / "tune"),
    ]
    return lambda *more: runner.invoke(app, [*args, *map(str, more)])


@pytest.mark.parametrize("sampler", tune.SAMPLERS)
def test_tune_end_to_end_writes_a_yaml_that_validates_and_runs(tune_cli, tmp_path, sampler):
    result = tune_cli("--trials", 3, "--sampler", sampler)
    assert result.exit_code == 0, result.output
    out = tmp_path / "tune"
    assert "## Held-out seeds" in (out / "tune.md").read_text()
    assert (out / "pareto.png").stat().st_size > 0
    for kind in tune.KINDS:
        path = out / f"tuned_{kind}" / "close_obstacles.yaml"
        assert yaml.safe_load(path.read_text())["controller"]["kind"] == kind
        exp = load_experiment(path)
        assert exp.duration == 120  # the study's --duration is not written out
        short = exp.model_copy(update={"duration": 1.0})
        entry = simulate(RunJob(short, kind, 1, None))
        assert len(entry["robots"]) == exp.n_robots
    written = yaml.safe_load((out / "tuned_fis" / "close_obstacles.yaml").read_text())
    assert set(written["controller"]["fis"]["inputs"]) == {"d_tar", "d_obs", "d_neb1", "d_neb2"}


def journal_trials(folder) -> dict[str, list]:
    """The finished trials of each controller's study in ``folder``'s journal."""
    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(folder / "study.journal"))
    )
    return {
        kind: optuna.load_study(study_name=s.study_name, storage=storage).get_trials(
            states=(optuna.trial.TrialState.COMPLETE,)
        )
        for s in optuna.get_all_study_summaries(storage)
        for kind in tune.KINDS
        if f"-{kind}-" in s.study_name
    }


def test_console_explains_the_score_and_prints_the_winners(tune_cli, tmp_path):
    result = tune_cli("--trials", 3)
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0].startswith(
        "tuning on narrow_passage, close_obstacles: 3 trials × 2 scenarios × 1 seed per "
        "controller (nsga2); held out: 2 seeds"
    )
    assert lines[1].startswith("score = avg E_t / 0.1 m + avg E_f / 0.05 m + stuck time / 10 s")
    assert "(lower is better" in lines[1]
    for kind, trials in journal_trials(tmp_path / "tune").items():
        feasible = [t for t in trials if t.user_attrs["collision_runs"] == 0] or trials
        best = min(feasible, key=lambda t: sum(t.values[i] / scale for i, scale in
                                               enumerate(tune.SCALES.values())))  # fmt: skip
        (line,) = [x for x in lines if x.startswith(f"winner, {tune.LABELS[kind]}: ")]
        assert f"avg E_t {best.values[0]:.4f} m, avg E_f {best.values[1]:.4f} m" in line
        contacts = counted(round(best.user_attrs["collision_runs"]), "run")
        assert f"stuck time {best.values[2]:.1f} s; {contacts} with a contact)" in line
    assert not any("resuming" in x for x in lines)


def test_tune_md_names_its_scenarios_and_writes_p_as_compare_does(tune_cli, tmp_path):
    assert tune_cli("--trials", 2).exit_code == 0
    text = (tmp_path / "tune" / "tune.md").read_text()
    assert "all four" not in text and "| all: narrow_passage, close_obstacles | tuned FIS |" in text
    assert "nan" not in text and "| measure | difference | Wilcoxon |" in text
    assert "× 2 scenarios × 1 seed (base seed" in text
    cells = [row.split("|")[3].strip() for row in text.splitlines() if row.startswith("| avg E")]
    cells = [c for c in cells if c.startswith("p")]
    assert cells and all(c == "p —" or c.startswith(("p = ", "p < ")) for c in cells)


def test_resume_continues_the_same_study(tune_cli, tmp_path):
    assert tune_cli("--trials", 2).exit_code == 0
    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(tmp_path / "tune" / "study.journal"))
    )
    name = next(
        s.study_name for s in optuna.get_all_study_summaries(storage) if "-fis-" in s.study_name
    )
    before = [t.params for t in optuna.load_study(study_name=name, storage=storage).trials]
    resumed = tune_cli("--trials", 4)
    assert resumed.exit_code == 0
    assert f"fis: resuming study {name} (" in resumed.stdout
    assert "study.journal) with 2 finished trials" in resumed.stdout
    after = optuna.load_study(study_name=name, storage=storage).trials
    assert len(after) == 4
    assert [t.params for t in after[:2]] == before  # the first two kept, two new ones added


def test_bad_sampler_is_one_line(tune_cli):
    result = tune_cli("--sampler", "random")
    assert result.exit_code == 2
    assert "--sampler: expected nsga2 or cmaes" in result.output


def test_a_study_past_the_cpu_budget_is_one_line_before_any_trial(tune_cli, tmp_path):
    result = tune_cli("--trials", 10**8)
    assert result.exit_code == 2
    line = " ".join(result.output.split())
    assert f"--trials {10**8} × 2 controllers" in line and "at most 24 CPU hours" in line, line
    assert not list(tmp_path.rglob("study.journal"))


def test_without_optuna_the_error_names_the_extra(tune_cli, monkeypatch):
    monkeypatch.setitem(sys.modules, "optuna", None)
    result = tune_cli("--trials", 1)
    assert result.exit_code == 2
    assert "pip install 'fpfm[tune]'" in result.output


def test_pareto_figure_names_each_study_once_with_units_and_zero_stuck_time_on_the_axis():
    from fpfm_cli.report.tune_report import plot_pareto

    def trial(e_t: float, stuck: float) -> dict[str, float]:
        return {"avg_E_t": e_t, "stuck_time": stuck, "avg_E_f": e_t / 10}

    trials = {"tuned FIS": [trial(0.2, 4.0), trial(0.3, 0.0)], "tuned fixed": [trial(1.0, 90.0)]}
    fronts = {"tuned FIS": trials["tuned FIS"][:1], "tuned fixed": trials["tuned fixed"]}
    ax = plot_pareto(trials, fronts).axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == [
        "tuned FIS (2 trials)",
        "tuned FIS: Pareto front",
        "tuned fixed (1 trial)",
        "tuned fixed: Pareto front",
    ]
    assert "[m]" in ax.get_xlabel() and "[s]" in ax.get_ylabel()
    low, high = ax.get_ylim()
    assert low < 2.0 and high > 90.0  # the 0 s trial (drawn at 2 s) and the top one inside


def test_a_tune_of_other_settings_into_the_same_folder_is_refused(tune_cli, tmp_path):
    assert tune_cli("--trials", 2).exit_code == 0
    journal = (tmp_path / "tune" / "study.journal").read_bytes()
    for change in (("--seed", "7"), ("--duration", "4"), ("--population", "4")):
        result = tune_cli("--trials", 2, *change)
        assert result.exit_code == 2, (change, result.output)
        [line] = [x for x in result.output.splitlines() if x.startswith("error:")]
        assert "study.journal: holds the fis study fpfm-fis-" in line and "another --out" in line
        assert "Traceback" not in result.output
    assert (tmp_path / "tune" / "study.journal").read_bytes() == journal  # nothing added


def test_a_second_tune_on_the_folder_at_once_is_one_line(tune_cli, tmp_path):
    from fpfm_cli.results.transaction import FolderLock

    (tmp_path / "tune").mkdir()
    held = FolderLock(tmp_path / "tune", "--out")
    held.acquire(0)
    try:
        result = tune_cli("--trials", 2)
    finally:
        held.release()
    assert result.exit_code == 2
    assert "in use by another fpfm process" in result.output
    assert not (tmp_path / "tune" / "study.journal").exists()


def test_the_winners_are_re_scored_on_worlds_no_trial_saw(tune_cli, tmp_path):
    result = tune_cli("--trials", 2, "--heldout-worlds", 2)
    assert result.exit_code == 0, result.output
    out = tmp_path / "tune"
    text = (out / "tune.md").read_text()
    assert "and worlds 1–2 of each scenario's family (`fpfm worlds`), one seed each" in text
    assert "## Held-out worlds" in text and "(paired by world (one seed each))" in text
    table = pd.read_csv(out / "heldout_worlds.csv")
    assert list(table["scenario"].unique())[:2] == ["narrow_passage", "close_obstacles"]
    assert set(table["controller"]) == set(tune.LABELS.values())
    # the held-out seeds' table is unchanged by it
    assert "## Held-out seeds" in text and (out / "heldout.csv").exists()


def test_held_out_worlds_need_a_family_of_each_scenario(tune_cli):
    result = tune_cli("--trials", 2, "--heldout-worlds", 1, "--scenarios", "lab_room")
    assert result.exit_code == 2
    assert "--heldout-worlds: no family of worlds named 'lab_room'" in result.output


def test_an_interrupted_tune_says_its_finished_trials_are_kept(tune_cli, tmp_path, monkeypatch):
    import signal

    from fpfm_cli.runtime.errors import Interrupted

    def interrupted(*_args, **_kwargs):
        raise Interrupted(signal.SIGINT, 3, 8, "runs")

    monkeypatch.setattr(tune, "run_study", interrupted)
    result = tune_cli("--trials", 2)
    assert result.exit_code == 130, result.output
    line = "interrupted: 3 of 8 runs finished; the finished trials are kept in "
    assert line in result.output and "study.journal; the same tune resumes them" in result.output


TUNE_ARGS = ["--scenarios", "narrow_passage,close_obstacles", "--duration", "3", "--runs", "1",
             "--heldout", "2", "--population", "2", "--trials", "4", "--jobs", "1"]  # fmt: skip


def _states(journal) -> dict[str, list[str]]:
    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(journal))
    )
    return {
        name.split("-")[1]: [t.state.name for t in optuna.load_study(study_name=name,
                                                                     storage=storage).trials]
        for name in optuna.get_all_study_names(storage)
    }  # fmt: skip


def test_a_tune_killed_mid_study_resumes_to_the_uninterrupted_result(tmp_path):
    """kill -9 during a batch leaves its trials RUNNING (and, with fpfm before this, Optuna's lock
    dangling for a relative --out); the rerun runs those trials again and ends as a tune that
    was never killed: the same held-out table, no trial left RUNNING."""
    import subprocess
    import time

    def fpfm_tune(out: str) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-m", "fpfm_cli", "tune", *TUNE_ARGS, "--out",
                                 out], cwd=tmp_path, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)  # fmt: skip

    whole = fpfm_tune("whole")
    killed = fpfm_tune("killed")
    journal = tmp_path / "killed" / "study.journal"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (
        not journal.exists() or journal.read_text().count('"op_code":4') < 4
    ):
        time.sleep(0.01)  # the second batch's trials created (asked)...
    time.sleep(0.2)  # ...and their parameters written: killed while they run
    killed.kill()
    killed.wait()
    assert whole.wait(timeout=300) == 0, whole.stdout.read()
    lock = tmp_path / "killed" / "study.journal.lock"
    lock.unlink(missing_ok=True)  # the kill may have left Optuna's own link, or none
    lock.symlink_to("killed/study.journal")  # dangles, as a relative --out's did
    with journal.open("a") as fh:
        fh.write('{"op_code":5,"worker_id":"cut')  # an append cut short
    resumed = subprocess.run([sys.executable, "-m", "fpfm_cli", "tune", *TUNE_ARGS, "--out",
                              "killed"], cwd=tmp_path, capture_output=True, text=True,
                             timeout=120)  # fmt: skip
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert "resuming study" in resumed.stdout and "Traceback" not in resumed.stderr
    assert (tmp_path / "killed" / "heldout.csv").read_text() == (
        tmp_path / "whole" / "heldout.csv"
    ).read_text()
    states = _states(journal)
    assert all(s.count("COMPLETE") == 4 and "RUNNING" not in s for s in states.values()), states
    assert not (tmp_path / "killed" / "study.journal.lock").is_symlink()


def test_a_full_disk_in_the_journal_names_it_and_keeps_it_whole(tune_cli, tmp_path, monkeypatch):
    import errno

    from optuna.storages.journal import JournalFileBackend

    appended = JournalFileBackend.append_logs
    calls = {"n": 0}

    def full(self, logs):
        calls["n"] += 1
        if calls["n"] < 80:  # some trials finished first
            return appended(self, logs)
        with open(tmp_path / "tune" / "study.journal", "ab") as fh:
            fh.write(b'{"op_code":5,"work')  # some bytes fit, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(JournalFileBackend, "append_logs", full)
    result = tune_cli("--trials", 4)
    assert result.exit_code == 2, result.output
    [line] = [x for x in result.output.splitlines() if x.startswith("error")]
    assert f"{tmp_path / 'tune' / 'study.journal'}: No space left on device" in line
    assert (tmp_path / "tune" / "study.journal").read_bytes().endswith(b"\n")
    monkeypatch.setattr(JournalFileBackend, "append_logs", appended)
    resumed = tune_cli("--trials", 4)
    assert resumed.exit_code == 0 and "resuming study" in resumed.stdout, resumed.output


def test_a_suite_tunes_on_its_worlds_and_re_scores_on_the_worlds_after_them(tmp_path):
    from fpfm_cli.experiment.worlds import generate, load_family
    from fpfm_cli.runs import engines
    from fpfm_cli.runs.runner import RunJob

    done = tune.tune(suite="narrow_passage:2,close_obstacles:1", trials=2, runs=1, heldout=1,
                     population=2, duration=3.0, out=tmp_path / "t", engine=engines.Inline(),
                     heldout_worlds=1)  # fmt: skip
    plan = done.plan
    assert {f: [w.name for w in made] for f, made in (plan.families or {}).items()} == {
        "narrow_passage": ["narrow_passage-001", "narrow_passage-002"],
        "close_obstacles": ["close_obstacles-001"],
    }
    assert len(plan.scenarios) == 3  # every world tuned on
    # the objectives and the held-out seeds are over the families
    assert list(done.heldout[tune.LABELS["hand"]]) == ["narrow_passage", "close_obstacles"]
    assert len(done.heldout[tune.LABELS["hand"]]["narrow_passage"]) == 2  # 2 worlds × 1 seed
    # held out: world 3 of narrow_passage and world 2 of close_obstacles, which no trial saw
    assert done.worlds is not None
    for family, index in (("narrow_passage", 3), ("close_obstacles", 2)):
        world = generate(load_family(family), index)[index - 1]
        exp = world.parsed().model_copy(update={"duration": 3.0, "seed": 2021})
        alone = engines.run(engines.Inline(), [RunJob(exp, "fis", 1, None)])[0]
        (run,) = done.worlds[tune.LABELS["hand"]][family]
        assert run["robots"] == alone["robots"]
    names = sorted(p.name for p in (tmp_path / "t" / "tuned_fis").iterdir())
    assert names == ["close_obstacles.yaml", "narrow_passage.yaml"]
    text = (tmp_path / "t" / "tune.md").read_text()
    assert (
        "the generated worlds of narrow_passage (worlds 1–2), close_obstacles (worlds 1–1)" in text
    )
    assert "the 1 world of each family after those tuned on" in text


def test_a_suite_and_scenarios_together_are_one_line(tmp_path):
    from typer.testing import CliRunner

    from fpfm_cli.cli.app import app

    result = CliRunner().invoke(
        app, ["tune", "--suite", "narrow_passage:2", "--scenarios", "narrow_passage",
              "--out", str(tmp_path)],
    )  # fmt: skip
    assert result.exit_code == 2 and "drop --scenarios" in result.output, result.output
