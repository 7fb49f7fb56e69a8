"""What a report is made of: a results folder's summary.json, every trace it lists with its
formation timeline, the paper's values for the experiment and the folder's store, read and
checked (the format itself is :mod:`fpfm_cli.results.folder`'s)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fpfm_cli.analysis import tables
from fpfm_cli.analysis.paper_values import load_paper_reference
from fpfm_cli.config.metrics import MetricSettings
from fpfm_cli.results import metrics
from fpfm_cli.results.folder import (
    Store,
    load_store,
    load_summary,
    load_trace,
    metric_settings,
    settings_hash,
    summary_settings,
)
from fpfm_cli.runtime.errors import FpfmError, problem

if TYPE_CHECKING:
    import pandas as pd


@dataclass(frozen=True)
class Results:
    """Everything a report is made of, read from the folder."""

    folder: Path
    summary: dict[str, Any]
    settings: MetricSettings
    controller: str  # the one analysed in the tables and figures
    runs: dict[str, dict[int, pd.DataFrame]]  # controller → run → trace
    timelines: dict[tuple[str, int], dict[str, Any]]  # (controller, run) → formation_timeline
    paper: dict[str, Any] | None  # paper.yaml's entry for this experiment
    store: Store | None  # the folder's results store (None in a folder written without one)

    @property
    def geometry(self) -> dict[str, Any]:
        return self.summary["geometry"]

    @property
    def traces(self) -> dict[int, pd.DataFrame]:
        """run → trace of the analysed controller."""
        return self.runs[self.controller]

    @cached_property
    def current(self) -> tuple[str, int]:
        """The settings hash and base seed of summary.json's runs (those the tables are of)."""
        return settings_hash(summary_settings(self.summary)), int(self.summary["settings"]["seed"])


def load_results(folder: Path) -> Results:
    """summary.json, every trace it lists and their formation timelines, checked; the store."""
    source = folder / "summary.json"
    summary = load_summary(source)
    settings = metric_settings(summary, source)
    controller = tables.analysed_controller(summary)
    traces: dict[str, dict[int, pd.DataFrame]] = {}
    timelines = {}
    for run in summary["runs"]:
        path = folder / run["trace"]
        trace = load_trace(path, run, summary["geometry"])
        try:
            timelines[run["controller"], run["run"]] = metrics.formation_timeline(
                trace, summary["geometry"], settings
            )
        except ValueError as exc:
            expected = "a trace matching summary.json"
            raise FpfmError(problem(str(path), "", expected, str(exc))) from None
        traces.setdefault(run["controller"], {})[run["run"]] = trace
    paper = load_paper_reference()["experiments"].get(summary["experiment"])
    store = load_store(folder)
    return Results(folder, summary, settings, controller, traces, timelines, paper, store)
