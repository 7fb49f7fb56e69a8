"""The results store of an experiment folder: every run any command wrote, in one tidy table.

``<experiment>/store/results.parquet`` (and its twin ``results.csv``) has one row per
controller × settings hash × seed × run × robot (:data:`~fpfm_cli.results.folder.KEY`)
with the controller's label, every statistic of
:func:`fpfm_cli.results.statistics.robot_statistics`, the trace that holds the run (when one was
kept) and where the row came from (:data:`~fpfm_cli.results.folder.COLUMNS`);
``store/settings/<hash>.yaml`` is the resolved YAML each hash stands for, and
``store/worlds.parquet`` (twin ``worlds.csv``) the difficulty descriptors of its world
(:func:`fpfm_cli.experiment.difficulty.descriptors`), one row per hash. A command adds rows:
a row with the key of an earlier one replaces it, unless the new row has no trace and the
stored one has a trace or the same result (:func:`_merged`); every other row is kept, and a
run of a summary.json the store lacks gets a row (docs/results.md).

Traces stay per-run files. ``summary.json`` and ``runs/`` hold the runs of one group (a
settings hash and base seed, :func:`~fpfm_cli.results.folder.group_name`): a command on
the same group adds its runs to them, a command on another group first moves them to
``earlier/<hash>-seed<S>/`` (a results folder of the same layout), and brings back that
group's earlier runs if there are any.

For ``fpfm run`` and ``fpfm compare``, inside :func:`fpfm_cli.results.transaction.transaction`::

    kept = carry_over(target, staging, exp)           # before the runs
    record(target, staging, exp, source, kept, new, "run")

For a command that keeps no traces (``fpfm sweep``), holding the folder's lock::

    append_runs(folder, [(cell_experiment, runs), ...], "sweep", str(yaml_path), sweep=name)

which publishes the new ``store/`` alone, by the same staged exchange. Either way a failed or
interrupted command leaves the previous store exactly as it was.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
from collections.abc import Iterable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from fpfm_cli.config import Experiment
from fpfm_cli.experiment import difficulty
from fpfm_cli.experiment.loading import expanded
from fpfm_cli.results.folder import (
    COLUMNS,
    CSV,
    EARLIER,
    FORMAT,
    FORMAT_KEY,
    HASH,
    KEY,
    KINDS,
    PARQUET,
    SETTINGS,
    STATISTICS,
    STORE,
    WORLDS,
    WORLDS_CSV,
    group_name,
    hashed_settings,
    load_summary,
    settings_hash,
    store_table,
    summary_settings,
)
from fpfm_cli.results.summary import summary_record, write_summary
from fpfm_cli.results.transaction import Staged, recover
from fpfm_cli.runtime.files import naming
from fpfm_cli.runtime.provenance import provenance

SUMMARY = "summary.json"
BOOLEAN, INTEGER, TEXT = (  # null: undefined (passed_gates: no gates)
    tuple(c for c in COLUMNS if KINDS[c] == kind) for kind in ("boolean", "integer", "text")
)
RECOVERED = "summary"  # the command of a row added from a summary.json the store lacked
# libyaml's emitter where PyYAML has it: yaml.safe_dump's text, 0.03 s faster for one setting
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
Key = tuple[str, str, int, int, int]  # the values of KEY


def _kind(column: str) -> pa.DataType:
    """A column's Arrow type."""
    if column in TEXT:
        return pa.large_string()
    if column in INTEGER:
        return pa.int64()
    if column in BOOLEAN:
        return pa.bool_()
    return pa.float64()


# results.parquet's, in COLUMNS order, its format version in the file's schema metadata
SCHEMA = pa.schema([(c, _kind(c)) for c in COLUMNS], metadata={FORMAT_KEY: str(FORMAT)})
Row = tuple[Any, ...]  # one store row: the values of COLUMNS (None: null)
_KEY_AT = tuple(COLUMNS.index(c) for c in KEY)
_COMPARED = tuple(COLUMNS.index(c) for c in (*STATISTICS, "fpfm", "code", "libm"))
_TRACE = COLUMNS.index("trace")


def _column(values: Sequence[Any], kind: pa.DataType) -> pa.Array:
    """An Arrow array of a column's Python values (None: null) from its buffers in the Arrow
    columnar format. ``pa.array`` would do, but imports pandas on its first call (pyarrow's
    pandas shim): 0.2-0.3 s that ``fpfm run`` does not otherwise spend."""
    n = len(values)
    valid = np.fromiter((v is not None for v in values), bool, n)
    if kind == pa.large_string():
        text = [b"" if v is None else str(v).encode() for v in values]
        offsets = np.zeros(n + 1, np.int64)
        np.cumsum([len(t) for t in text], out=offsets[1:])
        data = [pa.py_buffer(offsets), pa.py_buffer(b"".join(text))]
    elif kind == pa.bool_():
        bits = np.fromiter((v is True for v in values), bool, n)
        data = [pa.py_buffer(np.packbits(bits, bitorder="little"))]
    else:
        dtype = np.float64 if kind == pa.float64() else np.int64
        data = [pa.py_buffer(np.array([0 if v is None else v for v in values], dtype))]
    nulls = None if valid.all() else pa.py_buffer(np.packbits(valid, bitorder="little"))
    return pa.Array.from_buffers(kind, n, [nulls, *data], null_count=n - int(valid.sum()))


def _value(value: Any, column: str) -> Any:
    """A value as its column holds it: str, int, bool or float; None for null (and for NaN,
    as ``DataFrame.to_parquet`` writes it)."""
    if value is None:
        return None
    if column in TEXT:
        return str(value)
    if column in INTEGER:
        return int(value)
    if column in BOOLEAN:
        return bool(value)
    number = float(value)
    return None if math.isnan(number) else number


def _frame(
    experiment: str, settings: str, seed: int, runs: list[dict[str, Any]], origin: dict[str, Any]
) -> list[Row]:
    """The store rows of runner entries (or summary.json runs) of one settings hash and seed."""
    key = {"experiment": experiment, "settings": settings, "seed": seed}
    rows = [
        key
        | {"controller": run["controller"], "run": run["run"]}
        | {"robot": robot["robot"], "label": run.get("label") or run["controller"]}
        | {k: robot.get(k) for k in STATISTICS}
        | origin
        | {"trace": run.get("trace")}
        for run in runs
        for robot in run["robots"]
    ]
    return [tuple(_value(row[c], c) for c in COLUMNS) for row in rows]


def _origin(command: str, source: str, sweep: str | None) -> dict[str, Any]:
    """The origin columns of rows a command writes now (``source`` made absolute)."""
    return {
        "command": command,
        "sweep": sweep,
        "source": str(Path(source).resolve()),
        "written": datetime.now(UTC).isoformat(timespec="seconds"),
    } | provenance()


def rows(
    exp: Experiment,
    runs: list[dict[str, Any]],
    command: str,
    source: str,
    sweep: str | None = None,
    settings: dict[str, Any] | None = None,
) -> list[Row]:
    """The store rows of runner entries (``fpfm_cli.runs.runner.simulate``) of ``exp``; ``sweep``:
    the folder of the sweep that ran them, relative to the experiment folder; ``settings``:
    ``expanded(exp)`` if the caller has it (it evaluates the FIS)."""
    name = settings_hash(expanded(exp) if settings is None else settings)
    return _frame(exp.name, name, exp.seed, runs, _origin(command, source, sweep))


def _key(row: Row) -> Key:
    return tuple(row[i] for i in _KEY_AT)


def _same_result(old: Row, new: Row) -> bool:
    """Every statistic equal (null where the other is null) and the same fpfm, code and libm."""
    return all(old[i] == new[i] for i in _COMPARED)


def _merged(previous: list[Row], new: list[Row]) -> list[Row]:
    """``previous`` with the rows of ``new``, sorted by key. A new row replaces the stored row
    of its key, except that a row without a trace (a sweep's) leaves a stored row with a
    trace, or with the same result, as it was (its origin and trace kept)."""
    rows = {_key(row): row for row in previous}
    for row in new:
        old = rows.get(_key(row))
        stays = (
            old is not None
            and row[_TRACE] is None
            and (old[_TRACE] is not None or _same_result(old, row))
        )
        if not stays:
            rows[_key(row)] = row
    return sorted(rows.values(), key=_key)


def _table(rows: list[Row]) -> pa.Table:
    """The rows as results.parquet's table."""
    columns = list(zip(*rows, strict=True)) if rows else [()] * len(COLUMNS)
    arrays = [_column(values, field.type) for values, field in zip(columns, SCHEMA, strict=True)]
    return pa.Table.from_arrays(arrays, schema=SCHEMA)


# worlds.parquet's columns: the settings hash, then the descriptors
WORLD_SCHEMA = pa.schema(
    [("settings", pa.large_string()), *((name, pa.float64()) for name in difficulty.NAMES)],
    metadata={"fpfm_difficulty": str(difficulty.VERSION)},
)
World = dict[str, float]  # a world's descriptors by name


def described(
    batches: Iterable[tuple[Experiment, dict[str, Any]]], known: dict[str, World]
) -> dict[str, World]:
    """``known`` plus the descriptors of each (experiment, ``expanded`` settings) whose
    settings hash it lacks, computed once per world: cells of a sweep that change no geometry
    share it."""
    seen: dict[str, World] = {}
    out = dict(known)
    for exp, settings in batches:
        name = settings_hash(settings)
        if name in out:
            continue
        geometry = [settings[k] for k in ("world", "reference", "formation", "robot", "robots")]
        key = json.dumps([*geometry, settings["metrics"]["gates"]], sort_keys=True, default=str)
        if key not in seen:
            seen[key] = difficulty.descriptors(exp)
        out[name] = seen[key]
    return out


def _stored_worlds(previous: Path) -> dict[str, World]:
    """``previous/worlds.parquet``'s descriptors by hash. The table is derived from the
    settings: one this fpfm cannot read as it writes it, or of another
    :data:`.difficulty.VERSION`, is dropped, and each hash gets its row again when a command
    next writes runs of it (docs/results.md)."""
    path = previous / WORLDS
    try:
        with pq.ParquetFile(path) as parquet:
            table = parquet.read()
    except (OSError, ValueError):  # none yet, or damaged
        return {}
    if not table.schema.equals(WORLD_SCHEMA, check_metadata=False):
        return {}
    if (table.schema.metadata or {}).get(b"fpfm_difficulty") != str(difficulty.VERSION).encode():
        return {}  # descriptors defined otherwise
    values = zip(*(table[name].to_pylist() for name in difficulty.NAMES), strict=True)
    worlds = {}
    for name, row in zip(table["settings"].to_pylist(), values, strict=True):
        a_hash = isinstance(name, str) and HASH.match(name)  # a value, never a path
        if a_hash and None not in row and (previous / SETTINGS / f"{name}.yaml").is_file():
            worlds[name] = dict(zip(difficulty.NAMES, row, strict=True))
    return worlds


def _write_worlds(destination: Path, worlds: dict[str, World]) -> None:
    """worlds.parquet and worlds.csv: a row per hash, sorted."""
    rows = [(name, *(worlds[name][k] for k in difficulty.NAMES)) for name in sorted(worlds)]
    columns = list(zip(*rows, strict=True)) if rows else [()] * len(WORLD_SCHEMA)
    arrays = [_column(v, f.type) for v, f in zip(columns, WORLD_SCHEMA, strict=True)]
    with naming(destination / WORLDS):
        table = pa.Table.from_arrays(arrays, schema=WORLD_SCHEMA)
        pq.write_table(table, destination / WORLDS, compression="snappy")
    with naming(destination / WORLDS_CSV):
        _write_csv(rows, destination / WORLDS_CSV, WORLD_SCHEMA.names)


def _link(source: Path, destination: Path) -> None:
    """A hard link (a copy where the file system has none): published files never change."""
    destination.parent.mkdir(parents=True, exist_ok=True)
    with naming(destination):
        try:
            os.link(source, destination)
        except OSError:
            shutil.copy2(source, destination)


def _link_group(folder: Path, summary: dict[str, Any], destination: Path) -> list[dict[str, Any]]:
    """Link ``folder``'s summary.json and the traces it lists into ``destination``; return the
    runs whose trace is there."""
    _link(folder / SUMMARY, destination / SUMMARY)
    present = []
    for run in summary["runs"]:
        if run.get("trace") and (folder / run["trace"]).is_file():
            _link(folder / run["trace"], destination / run["trace"])
            present.append(run)
    return present


def carry_over(target: Path, staging: Path, exp: Experiment) -> list[dict[str, Any]]:
    """Fill ``staging`` with what ``target`` keeps; return the runs of ``exp``'s group (its
    settings and seed) already stored, their traces now in ``staging/runs``, for :func:`record`.
    Reads ``target``'s store first, so a damaged one is refused before any run starts."""
    store_table(target)
    group = group_name(expanded(exp))
    if (target / EARLIER).is_dir():
        for path in sorted((target / EARLIER).rglob("*")):
            if path.is_file():
                _link(path, staging / path.relative_to(target))
    kept: list[dict[str, Any]] = []
    if (target / SUMMARY).is_file():
        summary = load_summary(target / SUMMARY)
        previous = group_name(summary_settings(summary))
        if previous == group:
            kept = _link_group(target, summary, staging)
            (staging / SUMMARY).unlink()  # record writes the merged one
        else:
            _link_group(target, summary, staging / EARLIER / previous)
    back = staging / EARLIER / group
    if not kept and (back / SUMMARY).is_file():  # this group ran before another one
        runs = load_summary(back / SUMMARY)["runs"]
        if (back / "runs").is_dir():
            os.rename(back / "runs", staging / "runs")
        shutil.rmtree(back)
        kept = [run for run in runs if run.get("trace") and (staging / run["trace"]).is_file()]
    return kept


def _summaries(folder: Path) -> tuple[dict[tuple[str, str, int, int], str], list[Row], list]:
    """What the summary.json files of ``folder`` (``runs/`` and ``earlier/*/``) hold:
    (controller, settings hash, seed, run) -> its trace relative to ``folder``, the store rows
    of their runs (command :data:`RECOVERED`), and their settings."""
    traces, recovered, settings = {}, [], []
    for summary_path in [folder / SUMMARY, *sorted((folder / EARLIER).glob(f"*/{SUMMARY}"))]:
        if not summary_path.is_file():
            continue
        summary = load_summary(summary_path)
        resolved = summary_settings(summary)
        name, base = settings_hash(resolved), summary_path.parent.relative_to(folder)
        present = [
            run
            for run in summary["runs"]
            if run.get("trace") and (summary_path.parent / run["trace"]).is_file()
        ]
        for run in present:
            path = (base / run["trace"]).as_posix()
            traces[run["controller"], name, int(run["seed"]), int(run["run"])] = path
        where = summary.get("versions", {})
        origin = {
            "command": RECOVERED,
            "sweep": None,
            "source": summary.get("source"),
            "written": None,
            "fpfm": summary.get("fpfm_version"),
            "code": where.get("code"),
            "libm": where.get("libm"),
        }
        seed = int(summary["settings"]["seed"])
        recovered += _frame(summary["experiment"], name, seed, summary["runs"], origin)
        settings.append(resolved)
    return traces, recovered, settings


def _write_store(
    previous: Path,
    destination: Path,
    folder: Path,
    new: list[Row],
    experiments: list[tuple[Experiment, dict[str, Any]]],
) -> None:
    """Write into ``destination`` the store ``previous`` plus the rows ``new``, the hashed
    settings of the (experiment, ``expanded`` settings) they come from and the descriptors of
    their worlds that ``previous`` lacks, plus a row for every run of
    ``folder``'s summaries (as it will be published) that the store lacks (a folder written
    before it had a store); traces are looked up in ``folder``."""
    old = store_table(previous.parent)
    stored = [] if old is None else list(zip(*(old[c].to_pylist() for c in COLUMNS), strict=True))
    rows = _merged(stored, new)
    traces, recovered, summarised = _summaries(folder)
    keys = {_key(row) for row in rows}
    rows = _merged(rows, [row for row in recovered if _key(row) not in keys])
    rows = [(*row[:_TRACE], traces.get(_key(row)[:4]), *row[_TRACE + 1 :]) for row in rows]
    (destination / SETTINGS).mkdir(parents=True, exist_ok=True)
    if (previous / SETTINGS).is_dir():
        for path in sorted((previous / SETTINGS).glob("*.yaml")):
            _link(path, destination / SETTINGS / path.name)
    for resolved in [*(settings for _, settings in experiments), *summarised]:
        path = destination / SETTINGS / f"{settings_hash(resolved)}.yaml"
        if not path.exists():
            text = yaml.dump(hashed_settings(resolved), Dumper=_DUMPER, sort_keys=False)
            with naming(path):
                path.write_text(text, encoding="utf-8")
    with naming(destination / PARQUET):
        pq.write_table(_table(rows), destination / PARQUET, compression="snappy")
    with naming(destination / CSV):
        _write_csv(rows, destination / CSV)
    _write_worlds(destination, described(experiments, _stored_worlds(previous)))


def _write_csv(rows: list[Row], path: Path, header: Sequence[str] = COLUMNS) -> None:
    """The rows as CSV in ``DataFrame.to_csv``'s text: a header, floats as ``repr`` (the
    shortest text that reads back the same number), True/False, nulls empty, text quoted where
    it must be. (``pyarrow.csv`` writes 0.0 as 0 and true/false.)"""
    with path.open("w", encoding="utf-8", newline="") as out:
        writer = csv.writer(out, lineterminator=os.linesep)
        writer.writerow(header)
        writer.writerows(rows)


def record(
    target: Path,
    staging: Path,
    exp: Experiment,
    source: str,
    kept: list[dict[str, Any]],
    new: list[dict[str, Any]],
    command: str,
    first: Sequence[str] = (),
) -> None:
    """Write ``staging``'s summary.json (the ``kept`` runs of the group, those with the key of a
    ``new`` one replaced, then ``new``) and its store (``target``'s plus the new rows).

    Controllers come in the order ``first`` (``fpfm compare --controllers``: the first is the
    one its claim is about), then that of the kept runs, then the new ones'."""
    fresh = {(run["controller"], run["run"]) for run in new}
    runs = [run for run in kept if (run["controller"], run["run"]) not in fresh] + new
    order = list(dict.fromkeys([*first, *(run["controller"] for run in [*kept, *new])]))
    runs.sort(key=lambda run: (order.index(run["controller"]), run["run"]))
    write_summary(staging, summary_record(exp, source, runs))
    (staging / STORE).mkdir()
    settings = expanded(exp)  # it evaluates the FIS: once
    new_rows = rows(exp, new, command, source, settings=settings)
    _write_store(target / STORE, staging / STORE, staging, new_rows, [(exp, settings)])


def append_runs(
    folder: Path,
    batches: Iterable[tuple[Experiment, list[dict[str, Any]]]],
    command: str,
    source: str,
    sweep: str | None = None,
) -> Path:
    """Add the runs of each (experiment, runner entries) batch to ``folder``'s store and publish
    it by a staged exchange of ``folder/store`` alone; the caller holds ``folder``'s lock
    (:func:`.transaction.locked`). ``sweep``: the sweep folder the runs belong to, relative
    to ``folder``. Returns the store's Parquet file."""
    folder = Path(folder)
    target = folder / STORE
    recover(target)
    batches = [(exp, runs) for exp, runs in batches if runs]
    if not batches:
        return target / PARQUET
    settings: dict[int, tuple[Experiment, dict[str, Any]]] = {}  # one per cell, not controller
    for exp, _ in batches:
        if id(exp) not in settings:
            settings[id(exp)] = exp, expanded(exp)
    new = [
        row
        for exp, runs in batches
        for row in rows(exp, runs, command, source, sweep, settings[id(exp)][1])
    ]
    staged = Staged(target)
    try:
        staged.make()
        try:
            _write_store(target, staged.path, folder, new, list(settings.values()))
        except OSError as exc:  # a full disk: named where the file would be
            raise (staged.renamed(exc) or exc) from None
        staged.publish()
    finally:
        recover(target)
    return target / PARQUET
