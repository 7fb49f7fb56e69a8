"""The results store's files hold what pandas would write (docs/results.md): ``results.store``
writes them with pyarrow's public writer and the csv module, and a second writer, pandas itself
(``DataFrame.astype`` to the documented column types, ``to_parquet``, ``to_csv``), gives the
same Parquet columns and types, the same values in the same order, the same frame read back,
and the same CSV bytes, for rows that exercise every type, null, and number formatting; a
store pandas wrote (as fpfm's earlier writer did, pandas' metadata included) still loads; and
each settings file is the text of PyYAML's own emitter."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml
from conftest import MINIMAL

from fpfm_cli.experiment.catalog import bundled
from fpfm_cli.experiment.loading import expanded, load_experiment, parse_experiment
from fpfm_cli.results import store
from fpfm_cli.results.folder import (
    COLUMNS,
    FORMAT,
    FORMAT_KEY,
    KEY,
    hashed_settings,
    load_store,
    settings_hash,
)
from fpfm_cli.results.statistics import robot_keys

ORIGIN = {
    "command": "test",
    "sweep": None,
    "source": '/data/a, "b"/exp.yaml',  # a comma and quotes: CSV quoting
    "written": "2026-12-15T12:00:00+00:00",
    "fpfm": "0.1.0",
    "code": "0123456789abcdef",
    "libm": "fedcba9876543210",
}
# numbers whose text differs between formatters: repr's shortest round trip, exponents, -0.0
NUMBERS = [0.0, -0.0, 1.0, 1 / 3, 1e-05, 1.5e-7, 1e16, 123456789.123, 2.0**-1074, math.pi]


def _entry(controller: str, run: int, offset: int) -> dict:
    """A runner entry of 3 robots whose statistics cycle through NUMBERS, nulls and booleans."""

    def stat(key: str, robot: int, k: int) -> object:
        if key == "robot":
            return robot
        if key == "collision_steps":
            return k * 7
        if key in store.BOOLEAN:
            return (True, False, None)[k % 3]
        return None if k % 5 == 4 else NUMBERS[k % len(NUMBERS)]

    robots = [
        {key: stat(key, robot, offset + 3 * robot + i) for i, key in enumerate(robot_keys())}
        for robot in (1, 2, 3)
    ]
    label = "FIS, ünïcode" if controller == "fis" else None  # None: the controller's name
    return {"controller": controller, "run": run, "label": label, "trace": None, "robots": robots}


def _pandas_store(path: Path, rows: list[dict]) -> tuple[Path, Path]:
    """The rows as pandas writes them: the column types of docs/results.md, the format as
    ``DataFrame.attrs``."""
    frame = pd.DataFrame(rows, columns=list(COLUMNS))
    types = {
        c: "boolean" if c in store.BOOLEAN else "int64" if c in store.INTEGER else "float64"
        for c in COLUMNS
        if c not in store.TEXT
    }
    frame = frame.astype(types | {c: "str" for c in store.TEXT})
    frame.attrs = {FORMAT_KEY: FORMAT}
    path.mkdir()
    frame.to_parquet(path / "results.parquet", engine="pyarrow", index=False)
    frame.to_csv(path / "results.csv", index=False)
    return path / "results.parquet", path / "results.csv"


def _expected_rows(exp, name: str, entries: list[dict]) -> list[dict]:
    """Store rows by hand: one per run × robot, the later entry of a key replacing the earlier
    (none has a trace), in KEY order."""
    rows = {}
    for entry in entries:
        for robot in entry["robots"]:
            row = {"experiment": exp.name, "controller": entry["controller"]}
            row |= {"settings": name, "seed": exp.seed, "run": entry["run"]}
            row |= {"robot": robot["robot"], "label": entry["label"] or entry["controller"]}
            row |= {k: v for k, v in robot.items() if k != "robot"} | ORIGIN | {"trace": None}
            rows[tuple(row[k] for k in KEY)] = row
    return [rows[key] for key in sorted(rows)]


@pytest.fixture
def written(tmp_path, monkeypatch) -> tuple[Path, Path, Path, Path]:
    """(results.parquet, results.csv) of results.store after two appends, and pandas' twins."""
    monkeypatch.setattr(store, "_origin", lambda *_args: dict(ORIGIN))
    exp = parse_experiment(MINIMAL, "mini.yaml")
    first = [_entry("fixed", 2, 0), _entry("fis", 1, 1), _entry("fis", 3, 2)]
    second = [_entry("fis", 1, 5), _entry("fis", 2, 6)]  # fis run 1 replaced, run 2 added
    folder = tmp_path / "mini"
    store.append_runs(folder, [(exp, first)], "test", "mini.yaml")
    store.append_runs(folder, [(exp, second)], "test", "mini.yaml")
    rows = _expected_rows(exp, settings_hash(expanded(exp)), first + second)
    assert len(rows) == 4 * 3
    ours = folder / "store"
    return (ours / "results.parquet", ours / "results.csv", *_pandas_store(tmp_path / "pd", rows))


def test_the_parquet_columns_and_format_are_recorded(written):
    ours, _, theirs, _ = written
    a, b = pq.read_schema(ours), pq.read_schema(theirs)
    assert a.names == b.names == list(COLUMNS)
    assert a.types == b.types
    assert a.metadata == {FORMAT_KEY.encode(): str(FORMAT).encode()}  # no pandas metadata


def test_the_values_are_those_pandas_writes_column_by_column(written):
    ours, _, theirs, _ = written
    a, b = pq.read_table(ours), pq.read_table(theirs)
    for column in COLUMNS:  # repr: bit for bit (-0.0 is not 0.0), nulls where pandas has them
        assert a[column].type == b[column].type, column
        assert list(map(repr, a[column].to_pylist())) == list(map(repr, b[column].to_pylist()))
    reference = pd.read_parquet(theirs)
    stored = load_store(ours.parent.parent)  # what fpfm report reads: pandas' frame, dtypes
    assert stored is not None
    pd.testing.assert_frame_equal(stored.rows, reference, check_exact=True)
    frame = pd.read_parquet(ours)  # pandas alone: booleans with nulls as objects, not boolean
    frame = frame.astype({c: "boolean" for c in store.BOOLEAN})
    pd.testing.assert_frame_equal(frame, reference, check_exact=True)


def test_a_store_pandas_wrote_still_loads(written, tmp_path):
    """The earlier writer's files (pandas' metadata, the format in ``DataFrame.attrs``)."""
    ours, _, theirs, csv = written
    old = tmp_path / "old" / "store"
    old.mkdir(parents=True)
    theirs.rename(old / "results.parquet")
    csv.rename(old / "results.csv")
    (ours.parent / "settings").rename(old / "settings")
    assert json.loads(pq.read_schema(old / "results.parquet").metadata[b"PANDAS_ATTRS"]) == {
        FORMAT_KEY: FORMAT
    }
    stored = load_store(old.parent)
    assert stored is not None
    pd.testing.assert_frame_equal(
        stored.rows, pd.read_parquet(old / "results.parquet"), check_exact=True
    )


def test_the_csv_is_byte_for_byte_the_one_pandas_writes(written):
    _, ours, _, theirs = written
    assert ours.read_bytes() == theirs.read_bytes()
    assert '"/data/a, ""b""/exp.yaml"' in ours.read_text(encoding="utf-8")  # quoted


def test_each_settings_file_is_the_text_yaml_safe_dump_writes(tmp_path):
    """settings/<hash>.yaml (written with libyaml's emitter where PyYAML has it) is the text of
    PyYAML's own emitter, for every bundled experiment."""
    experiments = [load_experiment(path) for path in bundled().values()]
    for k, exp in enumerate([*experiments, parse_experiment(MINIMAL, "mini.yaml")]):
        folder = tmp_path / f"e{k}"
        store.append_runs(folder, [(exp, [_entry("fis", 1, k)])], "test", "x.yaml")
        resolved = hashed_settings(expanded(exp))
        (written,) = (folder / "store" / "settings").glob("*.yaml")
        assert written.read_text(encoding="utf-8") == yaml.safe_dump(resolved, sort_keys=False)
