"""The results store of an experiment folder: every run any command wrote, in one tidy table.

``<experiment>/store/results.parquet`` (and its twin ``results.csv``) has one row per
controller × settings hash × seed × run × robot (:data:`~fpfm_cli.analysis.results.KEY`)
with the controller's label, every statistic of
:func:`fpfm_cli.analysis.metrics.robot_statistics`, the trace that holds the run (when one was
kept) and where the row came from (:data:`~fpfm_cli.analysis.results.COLUMNS`);
``store/settings/<hash>.yaml`` is the resolved YAML each hash stands for. A command adds rows:
a row with the key of an earlier one replaces it, unless the new row has no trace and the
stored one has a trace or the same result (:func:`_merged`); every other row is kept, and a
run of a summary.json the store lacks gets a row (docs/results.md).

Traces stay per-run files. ``summary.json`` and ``runs/`` hold the runs of one group (a
settings hash and base seed, :func:`~fpfm_cli.analysis.results.group_name`): a command on
the same group adds its runs to them, a command on another group first moves them to
``earlier/<hash>-seed<S>/`` (a results folder of the same layout), and brings back that
group's earlier runs if there are any.

For ``fpfm run`` and ``fpfm compare``, inside :func:`fpfm_cli.outputs.transaction`::

    kept = carry_over(target, staging, exp)           # before the runs
    record(target, staging, exp, source, kept, new, "run")

For a command that keeps no traces (``fpfm sweep``), holding the folder's lock::

    append_runs(folder, [(cell_experiment, runs), ...], "sweep", str(yaml_path), sweep=name)

which publishes the new ``store/`` alone, by the same staged exchange. Either way a failed or
interrupted command leaves the previous store exactly as it was.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from fpfm_cli.analysis.results import (
    COLUMNS,
    CSV,
    EARLIER,
    FORMAT,
    FORMAT_KEY,
    KEY,
    ORIGIN,
    PARQUET,
    SETTINGS,
    STATISTICS,
    STORE,
    group_name,
    hashed_settings,
    load_store,
    load_summary,
    settings_hash,
    summary_settings,
)
from fpfm_cli.config import Experiment
from fpfm_cli.io import naming
from fpfm_cli.loading import expanded
from fpfm_cli.outputs import Staged, recover
from fpfm_cli.provenance import provenance
from fpfm_cli.runner import summary_record, write_summary

SUMMARY = "summary.json"
BOOLEAN = ("collided", "passed_gates", "success")  # null: undefined (passed_gates: no gates)
INTEGER = ("seed", "run", "robot", "collision_steps")
TEXT = ("experiment", "controller", "settings", "label", *ORIGIN)
RECOVERED = "summary"  # the command of a row added from a summary.json the store lacked


def _frame(
    experiment: str, settings: str, seed: int, runs: list[dict[str, Any]], origin: dict[str, Any]
) -> pd.DataFrame:
    """The store rows of runner entries (or summary.json runs) of one settings hash and seed."""
    key = {"experiment": experiment, "settings": settings, "seed": seed}
    frame = pd.DataFrame(
        [
            key
            | {"controller": run["controller"], "run": run["run"]}
            | {"robot": robot["robot"], "label": run.get("label") or run["controller"]}
            | {k: robot.get(k) for k in STATISTICS}
            | origin
            | {"trace": run.get("trace")}
            for run in runs
            for robot in run["robots"]
        ],
        columns=list(COLUMNS),
    )
    types = {
        c: "boolean" if c in BOOLEAN else "int64" if c in INTEGER else "float64"
        for c in frame.columns
        if c not in TEXT
    }
    return frame.astype(types | {c: "str" for c in TEXT})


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
) -> pd.DataFrame:
    """The store rows of runner entries (``fpfm_cli.runner.simulate``) of ``exp``; ``sweep``:
    the folder of the sweep that ran them, relative to the experiment folder; ``settings``:
    ``expanded(exp)`` if the caller has it (it evaluates the FIS)."""
    name = settings_hash(expanded(exp) if settings is None else settings)
    return _frame(exp.name, name, exp.seed, runs, _origin(command, source, sweep))


def _same_result(old: pd.DataFrame, new: pd.DataFrame) -> pd.Series:
    """Per row (aligned by index): every statistic equal (null where the other is null) and
    the same fpfm, code and libm."""
    same = pd.Series(True, index=old.index)
    for column in (*STATISTICS, "fpfm", "code", "libm"):
        a, b = old[column], new[column]
        equal = (a == b).astype("boolean").fillna(False) | (a.isna() & b.isna())
        same &= equal.astype(bool)
    return same


def _merged(previous: pd.DataFrame | None, new: pd.DataFrame) -> pd.DataFrame:
    """``previous`` with the rows of ``new``, sorted by key. A new row replaces the stored row
    of its key, except that a row without a trace (a sweep's) leaves a stored row with a
    trace, or with the same result, as it was (its origin and trace kept)."""
    if previous is None or not len(previous):
        return new.sort_values(list(KEY), kind="stable", ignore_index=True)
    old, fresh = previous.set_index(list(KEY)), new.set_index(list(KEY))
    common = old.index.intersection(fresh.index)
    stays = fresh.loc[common, "trace"].isna() & (
        old.loc[common, "trace"].notna() | _same_result(old.loc[common], fresh.loc[common])
    )
    frame = pd.concat([old.drop(common[~stays.to_numpy()]), fresh.drop(common[stays.to_numpy()])])
    return frame.reset_index().sort_values(list(KEY), kind="stable", ignore_index=True)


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
    load_store(target)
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


def _summaries(folder: Path) -> tuple[dict[tuple[str, str, int, int], str], pd.DataFrame, list]:
    """What the summary.json files of ``folder`` (``runs/`` and ``earlier/*/``) hold:
    (controller, settings hash, seed, run) -> its trace relative to ``folder``, the store rows
    of their runs (command :data:`RECOVERED`), and their settings."""
    traces, frames, settings = {}, [], []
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
        frames.append(_frame(summary["experiment"], name, seed, summary["runs"], origin))
        settings.append(resolved)
    recovered = pd.concat(frames, ignore_index=True) if frames else None
    return traces, recovered, settings


def _write_store(
    previous: Path, destination: Path, folder: Path, new: pd.DataFrame, settings: list[dict]
) -> None:
    """Write into ``destination`` the store ``previous`` plus the rows ``new`` and the hashed
    ``settings`` they come from, plus a row for every run of ``folder``'s summaries (as it will
    be published) that the store lacks (a folder written before it had a store); traces are
    looked up in ``folder``."""
    old = load_store(previous.parent)
    frame = _merged(None if old is None else old.rows, new)
    traces, recovered, summarised = _summaries(folder)
    if recovered is not None:
        index = frame.set_index(list(KEY)).index
        missing = recovered[~recovered.set_index(list(KEY)).index.isin(index)]
        frame = _merged(frame, missing)
    frame["trace"] = [
        traces.get((c, h, int(s), int(r)))
        for c, h, s, r in zip(
            frame["controller"], frame["settings"], frame["seed"], frame["run"], strict=True
        )
    ]
    frame = frame[list(COLUMNS)].astype({c: "str" for c in TEXT})  # null-only columns too
    frame.attrs = {FORMAT_KEY: FORMAT}
    (destination / SETTINGS).mkdir(parents=True, exist_ok=True)
    if (previous / SETTINGS).is_dir():
        for path in sorted((previous / SETTINGS).glob("*.yaml")):
            _link(path, destination / SETTINGS / path.name)
    for resolved in [*settings, *summarised]:
        path = destination / SETTINGS / f"{settings_hash(resolved)}.yaml"
        if not path.exists():
            text = yaml.safe_dump(hashed_settings(resolved), sort_keys=False)
            with naming(path):
                path.write_text(text, encoding="utf-8")
    with naming(destination / PARQUET):
        frame.to_parquet(destination / PARQUET, engine="pyarrow", index=False)
    with naming(destination / CSV):
        frame.to_csv(destination / CSV, index=False)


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
    _write_store(
        target / STORE,
        staging / STORE,
        staging,
        rows(exp, new, command, source),
        [expanded(exp)],
    )


def append_runs(
    folder: Path,
    batches: Iterable[tuple[Experiment, list[dict[str, Any]]]],
    command: str,
    source: str,
    sweep: str | None = None,
) -> Path:
    """Add the runs of each (experiment, runner entries) batch to ``folder``'s store and publish
    it by a staged exchange of ``folder/store`` alone; the caller holds ``folder``'s lock
    (:func:`fpfm_cli.outputs.locked`). ``sweep``: the sweep folder the runs belong to, relative
    to ``folder``. Returns the store's Parquet file."""
    folder = Path(folder)
    target = folder / STORE
    recover(target)
    batches = [(exp, runs) for exp, runs in batches if runs]
    if not batches:
        return target / PARQUET
    settings: dict[int, dict[str, Any]] = {}  # a cell's experiment recurs per controller
    for exp, _ in batches:
        if id(exp) not in settings:
            settings[id(exp)] = expanded(exp)
    new = pd.concat(
        [rows(exp, runs, command, source, sweep, settings[id(exp)]) for exp, runs in batches],
        ignore_index=True,
    )
    staged = Staged(target)
    try:
        staged.path.mkdir(parents=True)
        _write_store(target, staged.path, folder, new, list(settings.values()))
        staged.publish()
    finally:
        recover(target)
    return target / PARQUET
