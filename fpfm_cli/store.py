"""The results store of an experiment folder: every run any command wrote, in one tidy table.

``<experiment>/store/results.parquet`` (and its twin ``results.csv``) has one row per
controller × settings hash × seed × run × robot (:data:`~fpfm_cli.analysis.results.KEY`)
with every statistic of :func:`fpfm_cli.analysis.metrics.robot_statistics`, the trace that
holds the run (when one was kept) and where the row came from; ``store/settings/<hash>.yaml``
is the resolved YAML each hash stands for. A command adds rows: a row with the key of an
earlier one replaces it, every other row is kept (docs/results.md).

Traces stay per-run files. ``summary.json`` and ``runs/`` hold the runs of one group (a
settings hash and base seed, :func:`~fpfm_cli.analysis.results.group_name`): a command on
the same group adds its runs to them, a command on another group first moves them to
``earlier/<hash>-seed<S>/`` (a results folder of the same layout), and brings back that
group's earlier runs if there are any.

For ``fpfm run`` and ``fpfm compare``, inside :func:`fpfm_cli.outputs.transaction`::

    kept = carry_over(target, staging, exp)           # before the runs
    record(target, staging, exp, source, kept, new, "run")

For a command that keeps no traces (``fpfm sweep``), holding the folder's lock::

    append_runs(folder, [(cell_experiment, runs), ...], "sweep", str(yaml_path))

which publishes the new ``store/`` alone, by the same staged exchange. Either way a failed or
interrupted command leaves the previous store exactly as it was.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from fpfm_cli.analysis.results import (
    CSV,
    EARLIER,
    KEY,
    PARQUET,
    SETTINGS,
    STORE,
    group_name,
    hashed_settings,
    load_store,
    load_summary,
    settings_hash,
)
from fpfm_cli.config import Experiment
from fpfm_cli.io import naming
from fpfm_cli.loading import resolved_dict
from fpfm_cli.outputs import Staged, recover
from fpfm_cli.provenance import provenance
from fpfm_cli.runner import summary_record, write_summary

SUMMARY = "summary.json"
SOURCE = ("trace", "command", "source", "written", "fpfm", "code", "libm")  # after the stats
BOOLEAN = ("collided", "passed_gates", "success")  # null: undefined (passed_gates: no gates)
INTEGER = ("seed", "run", "robot", "collision_steps")


def rows(exp: Experiment, runs: list[dict[str, Any]], command: str, source: str) -> pd.DataFrame:
    """The store rows of runner entries (``fpfm_cli.runner.simulate``) of ``exp``."""
    settings = resolved_dict(exp)
    where = provenance()
    origin = {
        "command": command,
        "source": source,
        "written": datetime.now(UTC).isoformat(timespec="seconds"),
        "fpfm": where["fpfm"],
        "code": where["code"],
        "libm": where["libm"],
    }
    key = {"experiment": exp.name, "settings": settings_hash(settings), "seed": exp.seed}
    frame = pd.DataFrame(
        [
            key | {"controller": run["controller"], "run": run["run"]} | robot | origin
            for run in runs
            for robot in run["robots"]
        ]
    )
    types = {
        c: "boolean" if c in BOOLEAN else "int64" if c in INTEGER else "float64"
        for c in frame.columns
        if c not in ("experiment", "controller", "settings", *SOURCE)
    }
    return frame.astype(types)


def _merged(previous: pd.DataFrame | None, new: pd.DataFrame) -> pd.DataFrame:
    """``previous`` without the rows whose key ``new`` has, then ``new``; sorted by key."""
    if previous is not None and len(previous):
        replaced = previous.set_index(list(KEY)).index.isin(new.set_index(list(KEY)).index)
        new = pd.concat([previous[~replaced], new], ignore_index=True)
    return new.sort_values(list(KEY), kind="stable", ignore_index=True)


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
    settings and seed) already stored, their traces now in ``staging/runs``, for :func:`record`."""
    group = group_name(resolved_dict(exp))
    if (target / EARLIER).is_dir():
        for path in sorted((target / EARLIER).rglob("*")):
            if path.is_file():
                _link(path, staging / path.relative_to(target))
    kept: list[dict[str, Any]] = []
    if (target / SUMMARY).is_file():
        summary = load_summary(target / SUMMARY)
        previous = group_name(summary["settings"])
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


def _trace_paths(folder: Path) -> dict[tuple[str, str, int, int], str]:
    """(controller, settings hash, seed, run) -> its trace, relative to ``folder``, for every
    trace the folder keeps (``runs/`` and ``earlier/*/runs/``)."""
    found = {}
    for summary_path in [folder / SUMMARY, *sorted((folder / EARLIER).glob(f"*/{SUMMARY}"))]:
        if not summary_path.is_file():
            continue
        summary = load_summary(summary_path)
        name = settings_hash(summary["settings"])
        base = summary_path.parent.relative_to(folder)
        for run in summary["runs"]:
            if run.get("trace") and (summary_path.parent / run["trace"]).is_file():
                path = (base / run["trace"]).as_posix()
                found[run["controller"], name, int(run["seed"]), int(run["run"])] = path
    return found


def _write_store(
    previous: Path, destination: Path, folder: Path, new: pd.DataFrame, settings: list[dict]
) -> None:
    """Write into ``destination`` the store ``previous`` plus the rows ``new`` and the hashed
    ``settings`` they come from; traces are looked up in ``folder`` (as it will be published)."""
    old = load_store(previous.parent) if (previous / PARQUET).exists() else None
    frame = _merged(None if old is None else old.rows, new)
    traces = _trace_paths(folder)
    frame["trace"] = [
        traces.get((c, h, int(s), int(r)))
        for c, h, s, r in zip(
            frame["controller"], frame["settings"], frame["seed"], frame["run"], strict=True
        )
    ]
    stats = [c for c in frame.columns if c not in ("experiment", *KEY, *SOURCE)]
    frame = frame[["experiment", *KEY, *stats, *SOURCE]]
    (destination / SETTINGS).mkdir(parents=True, exist_ok=True)
    if (previous / SETTINGS).is_dir():
        for path in sorted((previous / SETTINGS).glob("*.yaml")):
            _link(path, destination / SETTINGS / path.name)
    for resolved in settings:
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
) -> None:
    """Write ``staging``'s summary.json (the ``kept`` runs of the group, those with the key of a
    ``new`` one replaced, then ``new``) and its store (``target``'s plus the new rows)."""
    fresh = {(run["controller"], run["run"]) for run in new}
    runs = [run for run in kept if (run["controller"], run["run"]) not in fresh] + new
    order = list(dict.fromkeys(run["controller"] for run in runs))
    runs.sort(key=lambda run: (order.index(run["controller"]), run["run"]))
    write_summary(staging, summary_record(exp, source, runs))
    (staging / STORE).mkdir()
    _write_store(
        target / STORE,
        staging / STORE,
        staging,
        rows(exp, new, command, source),
        [resolved_dict(exp)],
    )


def append_runs(
    folder: Path,
    batches: Iterable[tuple[Experiment, list[dict[str, Any]]]],
    command: str,
    source: str,
) -> Path:
    """Add the runs of each (experiment, runner entries) batch to ``folder``'s store and publish
    it by a staged exchange of ``folder/store`` alone; the caller holds ``folder``'s lock
    (:func:`fpfm_cli.outputs.locked`). Returns the store's Parquet file."""
    folder = Path(folder)
    target = folder / STORE
    recover(target)
    batches = [(exp, runs) for exp, runs in batches if runs]
    if not batches:
        return target / PARQUET
    new = pd.concat([rows(exp, runs, command, source) for exp, runs in batches], ignore_index=True)
    staged = Staged(target)
    try:
        staged.path.mkdir(parents=True)
        _write_store(target, staged.path, folder, new, [resolved_dict(exp) for exp, _ in batches])
        staged.publish()
    finally:
        recover(target)
    return target / PARQUET
