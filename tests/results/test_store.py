"""The results store of an experiment folder (docs/results.md): commands add rows keyed by
controller × settings hash × seed × run × robot, the same key replaces, nothing else is lost,
the Parquet file and its CSV twin agree, DuckDB reads it, and a failed append leaves the
previous store as it was."""

from __future__ import annotations

import errno
import hashlib
import json
from pathlib import Path

import pandas as pd
import pytest
from conftest import MINIMAL

from fpfm_cli.experiment.loading import expanded, load_experiment, parse_experiment
from fpfm_cli.results import store
from fpfm_cli.results.folder import KEY, load_store, settings_hash, summary_settings
from fpfm_cli.results.statistics import robot_keys
from fpfm_cli.results.trace import file_sha256

SHORT = MINIMAL | {"duration": 1.0, "runs": 2}


def _snapshot(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _rows(folder: Path) -> pd.DataFrame:
    found = load_store(folder)
    assert found is not None
    return found.rows


def _summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def _hash(summary: dict) -> str:
    return settings_hash(summary_settings(summary))


def _stats_of(summary: dict) -> dict[tuple, float]:
    """(controller, seed, run, robot) -> avg_E_t, as the command itself wrote it."""
    return {
        (run["controller"], run["seed"], run["run"], robot["robot"]): robot["avg_E_t"]
        for run in summary["runs"]
        for robot in run["robots"]
    }


def test_run_after_compare_keeps_both_controllers_in_the_store_and_the_report(
    cli, write_yaml, tmp_path
):
    exp, out = write_yaml(SHORT), tmp_path / "out"
    assert cli("compare", exp, "--runs", "3", "--jobs", "1", "--out", out).exit_code == 0
    folder = out / "mini"
    compared = _stats_of(_summary(folder))
    before = _rows(folder)
    assert cli("run", exp, "--runs", "1", "--jobs", "1", "--out", out).exit_code == 0
    assert not (folder / "compare.md").exists()  # derived from the old runs: not carried over
    after = _rows(folder)
    # fis run 1 replaced (the same key), every other row of compare kept byte for byte
    assert len(after) == len(before) == 2 * 3 * 3
    key = list(KEY)
    replaced = (after["controller"] == "fis") & (after["run"] == 1)
    assert set(after.loc[replaced, "command"]) == {"run"}
    kept = after[~replaced].set_index(key)
    pd.testing.assert_frame_equal(kept, before.set_index(key).loc[kept.index])
    # every row is the statistic the command printed into its summary.json
    stored = {
        (r.controller, r.seed, r.run, r.robot): r.avg_E_t for r in after.itertuples(index=False)
    }
    assert stored == compared  # same settings and seed: run 1 of fis is run 1 of compare's fis
    summary = _summary(folder)
    assert {(r["controller"], r["run"]) for r in summary["runs"]} == {
        (c, k) for c in ("fis", "fixed") for k in (1, 2, 3)
    }
    assert cli("report", folder).exit_code == 0
    report = (folder / "report.md").read_text()
    assert "| `fis` | `fixed` |" in report  # the verdict's columns
    for controller in ("fis", "fixed"):
        assert f"seed 0 `{controller}` | runs 1–3 | 3 (runs 1–3)" in report
    assert (folder / "compare.md").exists()  # rebuilt from the stored runs
    assert "Computed (`fis`, settings `" in report  # Table 1 names its settings


def test_compare_after_run_compares_with_the_kept_runs(cli, write_yaml, tmp_path):
    exp, out = write_yaml(SHORT), tmp_path / "out"
    folder = out / "mini"
    assert cli("run", exp, "--controller", "fixed", "--jobs", "1", "--out", out).exit_code == 0
    fixed = _stats_of(_summary(folder))
    result = cli("compare", exp, "--controllers", "fis", "--runs", "2", "--jobs", "1", "--out", out)
    assert result.exit_code == 0
    rows = _rows(folder)
    assert sorted(set(rows["controller"])) == ["fis", "fixed"] and len(rows) == 2 * 2 * 3
    assert {k: v for k, v in _stats_of(_summary(folder)).items() if k[0] == "fixed"} == fixed
    compared = pd.read_csv(folder / "compare.csv")
    assert {"fis", "fixed"} <= set(compared["controller"])  # fpfm compare used the kept runs


def test_a_second_settings_hash_is_kept_with_its_traces_and_reported_apart(
    cli, write_yaml, tmp_path
):
    out = tmp_path / "out"
    first = write_yaml(SHORT, "a.yaml")
    second = write_yaml(SHORT | {"controller": {"r_obs": 0.25}}, "b.yaml")
    assert cli("run", first, "--jobs", "1", "--out", out).exit_code == 0
    folder = out / "mini"
    earlier = _summary(folder)
    assert cli("run", second, "--jobs", "1", "--out", out).exit_code == 0
    rows = _rows(folder)
    hashes = {_hash(earlier), _hash(_summary(folder))}
    assert set(rows["settings"]) == hashes and len(hashes) == 2
    assert len(rows) == 2 * 2 * 3
    # the first setting's traces moved, unchanged, to earlier/<hash>-seed0/
    moved = {run["trace_check"]["sha256"] for run in earlier["runs"]}
    for path in rows["trace"]:
        assert (folder / path).is_file()
    old = rows[rows["settings"] == _hash(earlier)]
    assert {file_sha256(folder / path) for path in old["trace"]} == moved
    assert all(path.startswith("earlier/") for path in old["trace"])
    assert cli("report", folder).exit_code == 0
    report = (folder / "report.md").read_text()
    for name in hashes:
        assert f"`{name}` seed 0 `fis`" in report
    assert "controller.r_obs = 0.3 (0.25)" in report
    # back to the first settings: its runs return from earlier/, the second's go there
    assert cli("run", first, "--runs", "1", "--jobs", "1", "--out", out).exit_code == 0
    summary = _summary(folder)
    assert _hash(summary) == _hash(earlier)
    assert sorted(run["run"] for run in summary["runs"]) == [1, 2]
    assert len(list((folder / "earlier").iterdir())) == 1


def _entry(controller: str, run: int, seed: int, value: float) -> dict:
    """A runner entry whose statistics are all ``value`` (no contact, no success)."""

    def stat(key: str, robot: int) -> object:
        if key == "robot":
            return robot
        return False if key in store.BOOLEAN else 0 if key == "collision_steps" else value

    robots = [{key: stat(key, robot) for key in robot_keys()} for robot in (1, 2, 3)]
    return {"controller": controller, "run": run, "seed": seed, "trace": None, "robots": robots}


def _append(folder: Path, exp, *entries: dict) -> None:
    store.append_runs(folder, [(exp, list(entries))], "test", "mini.yaml")


def _experiment(**changes):
    return parse_experiment(SHORT | changes, "mini.yaml")


def test_the_same_key_replaces_and_every_other_row_is_kept(tmp_path):
    folder = tmp_path / "mini"
    exp = _experiment()
    _append(folder, exp, _entry("fis", 1, 0, 1.0), _entry("fis", 2, 0, 2.0))
    _append(folder, exp, _entry("fis", 1, 0, 5.0))
    _append(folder, _experiment(seed=7), _entry("fis", 1, 7, 9.0))
    rows = _rows(folder)
    got = {(r.seed, r.run, r.robot): r.avg_E_t for r in rows.itertuples()}
    assert got == {(0, 1, k): 5.0 for k in (1, 2, 3)} | {(0, 2, k): 2.0 for k in (1, 2, 3)} | {
        (7, 1, k): 9.0 for k in (1, 2, 3)
    }
    assert not rows.duplicated(list(KEY)).any()
    assert not [p for p in tmp_path.rglob(".*")]  # no staging debris


def test_the_store_has_every_statistic_and_the_settings_it_hashes(tmp_path):
    folder = tmp_path / "mini"
    exp = _experiment()
    _append(folder, exp, _entry("fis", 1, 0, 1.0))
    found = load_store(folder)
    assert found is not None
    assert set(robot_keys()) <= set(found.rows.columns)
    (name,) = set(found.rows["settings"])
    assert name == settings_hash(found.settings(name)) == settings_hash(expanded(exp))
    # the stored YAML is an experiment of its own, with the same hash
    stored = folder / "store" / "settings" / f"{name}.yaml"
    assert settings_hash(expanded(load_experiment(stored))) == name


def _worlds(folder: Path) -> pd.DataFrame:
    parquet = pd.read_parquet(folder / "store" / "worlds.parquet")
    csv = pd.read_csv(folder / "store" / "worlds.csv")
    pd.testing.assert_frame_equal(parquet, csv, check_dtype=False)  # the twins agree
    return parquet.set_index("settings")


def test_each_settings_hash_has_its_worlds_descriptors(tmp_path):
    duckdb = pytest.importorskip("duckdb")
    folder = tmp_path / "mini"
    on_path = _experiment()  # the post at (1.5, 0), r = 0.1, on the line y = 0
    beside = _experiment(
        world={"obstacles": [{"type": "circle", "center": [1.5, 0.5], "radius": 0.1}]}
    )
    other_gain = _experiment(controller={"r_obs": 0.2})  # another hash, the same world
    _append(folder, on_path, _entry("fis", 1, 0, 1.0))
    _append(folder, beside, _entry("fis", 1, 0, 1.0))
    _append(folder, other_gain, _entry("fis", 1, 0, 1.0))
    worlds = _worlds(folder)
    hashes = [settings_hash(expanded(e)) for e in (on_path, beside, other_gain)]
    assert sorted(worlds.index) == sorted(hashes)
    first, second, third = (worlds.loc[h] for h in hashes)
    # closed forms: the post covers the path by its radius, or stands 0.5 - 0.1 m beside it
    assert first.path_clearance == pytest.approx(-0.1, abs=0.002)
    assert (first.obstacles_on_path, first.obstacles) == (1.0, 1.0)
    assert second.path_clearance == pytest.approx(0.4, abs=0.002)
    assert second.obstacles_on_path == 0.0
    assert third.to_dict() == first.to_dict()
    query = (
        f"SELECT count(*) AS n, count(w.gap_ratio) AS described FROM "
        f"'{folder}/store/results.parquet' JOIN '{folder}/store/worlds.parquet' w USING (settings)"
    )
    ((n, found),) = duckdb.sql(query).fetchall()
    assert n == found == len(_rows(folder))  # every row joins its world


def test_a_damaged_worlds_table_is_rebuilt_for_the_settings_written_next(tmp_path):
    folder = tmp_path / "mini"
    exp, beside = _experiment(), _experiment(world={"obstacles": []})
    _append(folder, exp, _entry("fis", 1, 0, 1.0))
    rows = _rows(folder)
    (folder / "store" / "worlds.parquet").write_bytes(b"not parquet")
    _append(folder, beside, _entry("fis", 1, 0, 1.0))
    assert list(_worlds(folder).index) == [settings_hash(expanded(beside))]
    assert len(_rows(folder)) == 2 * len(rows)  # the results themselves are all kept
    _append(folder, exp, _entry("fis", 2, 0, 1.0))
    assert len(_worlds(folder)) == 2
    import pyarrow.parquet as pq

    path = folder / "store" / "worlds.parquet"
    old = pq.read_table(path)  # descriptors of another definition: computed again
    pq.write_table(old.replace_schema_metadata({"fpfm_difficulty": "0"}), path)
    _append(folder, beside, _entry("fis", 2, 0, 1.0))
    assert list(_worlds(folder).index) == [settings_hash(expanded(beside))]


def test_the_settings_hash_ignores_what_is_a_key_or_a_count():
    base = expanded(_experiment())
    same = expanded(
        _experiment(seed=3, runs=9, description="other words", controller={"kind": "fixed"})
    )
    assert settings_hash(same) == settings_hash(base)
    assert settings_hash(expanded(_experiment(controller={"r_obs": 0.2}))) != (settings_hash(base))


def test_parquet_and_csv_agree_and_duckdb_reads_the_store(cli, write_yaml, tmp_path):
    duckdb = pytest.importorskip("duckdb")
    exp, out = write_yaml(SHORT), tmp_path / "out"
    assert cli("compare", exp, "--runs", "2", "--jobs", "1", "--out", out).exit_code == 0
    folder = out / "mini" / "store"
    parquet = pd.read_parquet(folder / "results.parquet")
    csv = pd.read_csv(folder / "results.csv")
    assert list(csv.columns) == list(parquet.columns)
    for column in parquet.columns:
        ours, theirs = parquet[column], csv[column]
        if pd.api.types.is_float_dtype(ours):
            pd.testing.assert_series_equal(ours, theirs.astype(float), check_exact=True)
        else:
            assert ours.astype(str).tolist() == theirs.astype(str).tolist(), column
    query = (
        f"SELECT controller, count(*) AS n, avg(avg_E_t) AS e FROM '{folder}/results.parquet' "
        "GROUP BY controller ORDER BY controller"
    )
    sql = duckdb.sql(query).df()
    grouped = parquet.groupby("controller")["avg_E_t"].agg(["size", "mean"])
    assert sql["controller"].tolist() == grouped.index.tolist()
    assert sql["n"].tolist() == grouped["size"].tolist()
    assert sql["e"].to_numpy() == pytest.approx(grouped["mean"].to_numpy(), rel=1e-12)


def test_an_interrupted_append_leaves_the_previous_store_intact(tmp_path, monkeypatch):
    folder = tmp_path / "mini"
    exp = _experiment()
    _append(folder, exp, _entry("fis", 1, 0, 1.0))
    before = _snapshot(tmp_path)

    def cut(*_args, **_kwargs):  # the Parquet file is written, then Ctrl-C
        raise KeyboardInterrupt

    monkeypatch.setattr(store, "_write_csv", cut)
    with pytest.raises(KeyboardInterrupt):
        _append(folder, exp, _entry("fis", 2, 0, 2.0))
    assert _snapshot(tmp_path) == before  # the same files, the same bytes, no debris


def test_a_full_disk_while_writing_the_store_keeps_the_previous_result(
    cli, write_yaml, tmp_path, monkeypatch
):
    exp, out = write_yaml(SHORT), tmp_path / "out"
    assert cli("run", exp, "--jobs", "1", "--out", out).exit_code == 0
    before = _snapshot(out)

    def full(*_args, **_kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(store.pq, "write_table", full)
    result = cli("run", exp, "--seed", "4", "--jobs", "1", "--out", out)
    assert result.exit_code == 2
    assert "results.parquet: No space left on device" in result.output.replace("\n", "")
    assert _snapshot(out) == before


def test_a_folder_with_only_a_store_is_reported(cli, tmp_path):
    folder = tmp_path / "reports" / "mini"
    _append(folder, _experiment(), _entry("fis", 1, 0, 1.0), _entry("fis", 2, 0, 3.0))
    _append(folder, _experiment(controller={"r_obs": 0.2}), _entry("fixed", 1, 0, 2.0))
    result = cli("report", "--reports", tmp_path / "reports")
    assert result.exit_code == 0, result.output
    report = (folder / "report.md").read_text()
    assert "no Tables 1–2" in report
    # avg E_t of fis: the mean over its two runs of the robots' mean (1.0 and 3.0)
    assert "seed 0 `fis` | 2 (runs 1–2) | 2.0000 [" in report
    assert "controller.r_obs = 0.2 (0.3)" in report or "controller.r_obs = 0.3 (0.2)" in report
    assert "results store only" in (tmp_path / "reports" / "index.md").read_text()


def test_an_append_without_traces_leaves_a_run_with_a_trace_as_it_was(cli, write_yaml, tmp_path):
    exp, out = write_yaml(SHORT), tmp_path / "out"
    assert cli("run", exp, "--jobs", "1", "--out", out).exit_code == 0
    folder = out / "mini"
    before = _rows(folder)
    # as a sweep cell with the base's settings would: runs 1 (already traced) and 3 (new)
    _append(folder, _experiment(), _entry("fis", 1, 0, 7.0), _entry("fis", 3, 0, 7.0))
    rows = _rows(folder)
    traced = rows[rows["run"] <= 2].reset_index(drop=True)
    pd.testing.assert_frame_equal(traced, before)  # origin, statistics and trace as they were
    third = rows[rows["run"] == 3]
    assert set(third["avg_E_t"]) == {7.0} and set(third["command"]) == {"test"}
    assert third["trace"].isna().all()
    # a controller the sweep added is in the store, not in the tables (which are summary.json's)
    _append(folder, _experiment(), _entry("fixed", 1, 0, 7.0))
    assert cli("report", folder).exit_code == 0
    report = (folder / "report.md").read_text()
    assert "seed 0 `fis` | runs 1–2 |" in report and "seed 0 `fixed` |  |" in report


def _controllers(folder: Path) -> list[str]:
    return list(dict.fromkeys(run["controller"] for run in _summary(folder)["runs"]))


def test_compare_puts_its_controllers_first_and_run_keeps_the_order(cli, write_yaml, tmp_path):
    exp, out = write_yaml(SHORT), tmp_path / "out"
    folder = out / "mini"
    compare = ("compare", exp, "--jobs", "1", "--out", out, "--controllers")
    assert cli(*compare, "fixed,fis", "--runs", "2").exit_code == 0
    assert _controllers(folder) == ["fixed", "fis"]
    # the same design (design.json refuses another --runs on these seeds), the claim now
    # about fis as asked
    assert cli(*compare, "fis,fixed", "--runs", "2").exit_code == 0
    assert _controllers(folder) == ["fis", "fixed"]
    assert "against" in (folder / "compare.md").read_text()
    # fpfm run replacing every run of the first controller keeps it first
    assert cli("run", exp, "--runs", "2", "--jobs", "1", "--out", out).exit_code == 0
    assert _controllers(folder) == ["fis", "fixed"]
    # ... and a controller new to the folder comes last
    run = ("run", exp, "--runs", "1", "--jobs", "1", "--out", out)
    assert cli(*run, "--controller", "fixed").exit_code == 0
    assert _controllers(folder) == ["fis", "fixed"]
    # a controller of your own has settings of its own (docs/controllers.md): another group,
    # the earlier one kept in earlier/
    assert cli(*run, "--controller", "examples.my_controller:make").exit_code == 0
    assert _controllers(folder) == ["examples.my_controller:make"]
    (earlier,) = (folder / "earlier").iterdir()
    assert _controllers(earlier) == ["fis", "fixed"]


def test_rows_name_their_controllers_label_and_an_absolute_source(
    cli, write_yaml, tmp_path, monkeypatch
):
    exp, out = write_yaml(SHORT), tmp_path / "out"
    monkeypatch.chdir(tmp_path)
    assert cli("compare", "exp.yaml", "--runs", "1", "--jobs", "1", "--out", "out").exit_code == 0
    rows = _rows(out / "mini")
    labels = {run["controller"]: run["label"] for run in _summary(out / "mini")["runs"]}
    assert dict(zip(rows["controller"], rows["label"], strict=True)) == labels
    assert set(rows["source"]) == {str(exp.resolve())}


@pytest.fixture
def run_and_report(cli, write_yaml, tmp_path) -> tuple[Path, Path, Path]:
    """The experiment, the output folder and its experiment folder after a run and a report."""
    exp, out = write_yaml(SHORT), tmp_path / "out"
    folder = out / "mini"
    assert cli("run", exp, "--jobs", "1", "--out", out).exit_code == 0
    assert cli("report", folder).exit_code == 0
    return exp, out, folder


def test_a_sweep_keeps_traced_rows_folds_into_one_line_and_rebuilds_report_md(cli, run_and_report):
    exp, out, folder = run_and_report
    before = _rows(folder)
    sweep = ("sweep", exp, "--controllers", "fis", "--runs", "3", "--jobs", "1", "--out", out)
    result = cli(*sweep, "--vary", "comms.delay=0,0.2")
    assert result.exit_code == 0, result.output
    assert str(folder / "store") in result.output.replace("\n", "")  # the store is listed
    rows = _rows(folder)
    # the delay = 0 cell has the base's settings: runs 1-2 stay run's, with their traces
    pd.testing.assert_frame_equal(rows[rows["sweep"].isna()].reset_index(drop=True), before)
    swept = rows[rows["sweep"].notna()]
    assert set(swept["command"]) == {"sweep"} and swept["trace"].isna().all()
    assert len(swept.drop_duplicates(["settings", "run"])) == 3 + 1  # base run 3, other cell 1-3
    (name,) = set(swept["sweep"])
    assert (folder / name / "sweep.md").is_file()
    # report.md was rebuilt from the store: the tables' runs, and the sweep in one line
    report = (folder / "report.md").read_text()
    assert "seed 0 `fis` | runs 1–2 | 2 (runs 1–2) |" in report
    assert f"- [`{name}`]({name}/sweep.md): 4 runs of 2 settings hashes × `fis`" in report
    assert "comms.delay" not in report.split("## Results store")[1].split("Sweeps")[0]
    # the same sweep again runs nothing and re-stamps nothing
    assert cli(*sweep, "--vary", "comms.delay=0,0.2").exit_code == 0
    pd.testing.assert_frame_equal(_rows(folder), rows)


def test_a_sweep_whose_report_cannot_be_rebuilt_keeps_report_md_and_says_so(cli, run_and_report):
    exp, out, folder = run_and_report
    before = (folder / "report.md").read_bytes()
    (folder / "runs/fis-seed1.csv").unlink()  # report.md can no longer be rebuilt
    sweep = ("sweep", exp, "--controllers", "fis", "--runs", "2", "--jobs", "1", "--out", out)
    result = cli(*sweep, "--vary", "comms.delay=0.1,0.2")
    assert result.exit_code == 0, result.output
    assert "predates this sweep" in result.output and "fis-seed1.csv" in result.output
    assert (folder / "report.md").read_bytes() == before
    assert len(_rows(folder)) > 0 and "where the claim holds" in result.output


def test_a_folder_from_before_the_store_gets_every_run_of_its_summary(cli, write_yaml, tmp_path):
    exp, out = write_yaml(SHORT), tmp_path / "out"
    folder = out / "mini"
    assert cli("compare", exp, "--runs", "2", "--jobs", "1", "--out", out).exit_code == 0
    compared = _stats_of(_summary(folder))
    for path in sorted((folder / "store").rglob("*"), reverse=True):
        path.rmdir() if path.is_dir() else path.unlink()
    (folder / "store").rmdir()
    assert cli("run", exp, "--runs", "1", "--jobs", "1", "--out", out).exit_code == 0
    rows = _rows(folder)
    stored = {(r.controller, r.seed, r.run, r.robot): r.avg_E_t for r in rows.itertuples()}
    assert stored == compared
    recovered = rows[rows["command"] == store.RECOVERED]
    assert set(zip(recovered["controller"], recovered["run"], strict=True)) == {
        ("fis", 2),
        ("fixed", 1),
        ("fixed", 2),
    }
    assert recovered["trace"].notna().all() and recovered["written"].isna().all()


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (
            lambda f: f.drop(columns=["avg_E_f", "label"]),  # a statistic may be missing
            "columns: expected the columns of store format 1 (docs/results.md), found 'no label'",
        ),
        (
            lambda f: _format(f, 2),
            "fpfm_store_format: expected store format 1 (this fpfm's), found 2",
        ),
    ],
)
def test_a_store_of_another_format_is_refused_in_one_line(cli, tmp_path, damage, message):
    folder = tmp_path / "reports" / "mini"
    _append(folder, _experiment(), _entry("fis", 1, 0, 1.0))
    path = folder / "store" / "results.parquet"
    damage(pd.read_parquet(path)).to_parquet(path)
    result = cli("report", folder)
    assert result.exit_code == 2
    from fpfm_cli.results.folder import REBUILD

    assert result.output.strip().replace("\n", "") == f"error: {path}: {message}{REBUILD}"


def _format(frame: pd.DataFrame, version: int) -> pd.DataFrame:
    frame.attrs = {"fpfm_store_format": version}
    return frame


def test_a_missing_settings_file_is_named(cli, tmp_path):
    folder = tmp_path / "reports" / "mini"
    _append(folder, _experiment(), _entry("fis", 1, 0, 1.0))
    (yaml_file,) = (folder / "store" / "settings").glob("*.yaml")
    yaml_file.unlink()
    result = cli("report", folder)
    assert result.exit_code == 2
    assert result.output.replace("\n", "") == (
        f"error: {yaml_file}: expected the settings of a stored hash, found 'no such file'"
    )


def test_a_damaged_store_is_refused_before_any_run(cli, write_yaml, tmp_path, monkeypatch):
    exp, out = write_yaml(SHORT), tmp_path / "out"
    assert cli("run", exp, "--runs", "1", "--jobs", "1", "--out", out).exit_code == 0
    path = out / "mini" / "store" / "results.parquet"
    path.write_bytes(path.read_bytes()[:100])
    before = _snapshot(out)

    def no_runs(*_args, **_kwargs):
        raise AssertionError("the runs started")

    monkeypatch.setattr("fpfm_cli.runs.engines.Pool.map", no_runs)
    result = cli("run", exp, "--seed", "3", "--jobs", "1", "--out", out)
    assert result.exit_code == 2, result.output
    assert "a Parquet results store" in result.output
    assert _snapshot(out) == before


def test_written_out_derived_settings_share_the_hash_and_only_real_differences_are_listed(
    cli, tmp_path
):
    folder = tmp_path / "reports" / "mini"
    base = _experiment()
    # as a sweep cell writes them: the derived FIS and gains written out, one setting changed
    written = expanded(base) | {"name": "mini"}
    written["controller"]["perception"]["model"] = "grouped"
    cell = parse_experiment(written, "cell.yaml")
    same = expanded(base)
    _append(folder, base, _entry("fis", 1, 0, 1.0))
    _append(folder, parse_experiment(same, "same.yaml"), _entry("fis", 2, 0, 1.0))
    _append(folder, cell, _entry("fixed", 1, 0, 2.0))
    rows = _rows(folder)
    assert rows["settings"].nunique() == 2
    assert cli("report", folder).exit_code == 0
    report = (folder / "report.md").read_text()
    (line,) = [
        x for x in report.splitlines() if x.startswith(f"- `{settings_hash(expanded(cell))}`")
    ]
    assert line.endswith(": controller.perception.model = grouped (per_beam)")


def test_the_settings_a_yaml_changed_are_listed_before_those_derived_from_them():
    from fpfm_cli.report.store_report import differences

    base, moved = expanded(_experiment()), expanded(_experiment(controller={"r_tar": 0.25}))
    found = differences(moved, base)  # d_tar's sets derive from r_tar
    assert found[0] == "controller.r_tar = 0.25 (0.3)"
    assert len(found) > 1 and all(d.startswith("controller.fis.") for d in found[1:])


def test_run_numbers_are_written_as_ranges():
    from fpfm_cli.report.store_report import run_ranges, runs_text

    assert run_ranges([8, 1, 2, 3, 5, 7]) == "1–3, 5, 7–8"
    assert runs_text([4]) == "1 (run 4)"
    assert runs_text([1, 3]) == "2 (runs 1, 3)"
