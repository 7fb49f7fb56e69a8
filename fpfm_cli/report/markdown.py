"""Markdown pieces shared by report.md, compare.md and sweep.md: pipe tables, headlines."""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from fpfm_cli.analysis import tables
from fpfm_cli.runtime.text import escape

LABELS = {
    "max_E_t": "Max. E_t",
    "avg_E_t": "Avg. E_t",
    "min_E_f": "Min. E_f",
    "max_E_f": "Max. E_f",
    "avg_E_f": "Avg. E_f",
    "accuracy_t": "tracking accuracy [%]",
    "accuracy_f": "formation accuracy [%]",
}


def cell(value: Any, decimals: int) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if isinstance(value, float):
        return f"{value:.{decimals}f}"
    return escape(str(value))


def _header(column: Any) -> str:
    if isinstance(column, tuple):
        return " ".join(_header(part) for part in column)
    return escape(LABELS.get(str(column), str(column)))


def markdown_table(frame: pd.DataFrame, decimals: int = 4, index: bool = True) -> str:
    """A pipe table of ``frame`` (MultiIndex columns joined, floats to ``decimals``)."""
    head = ([""] if index else []) + [_header(c) for c in frame.columns]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, row in zip(frame.index, frame.itertuples(index=False), strict=True):
        cells = ([escape(str(label))] if index else []) + [cell(v, decimals) for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def percent(value: float) -> str:
    return cell(value, 2) + " %"


def runs_by_controller(summary: dict[str, Any]) -> str:
    return ", ".join(
        f"{tables.label(summary, c)} × {len(tables.controller_runs(summary, c))}"
        for c in tables.controllers(summary)
    )


def model_text(summary: dict[str, Any]) -> str:
    """Which perception model and contact model ran (docs/reconstruction.md)."""
    settings = summary.get("settings", {})
    model = settings.get("controller", {}).get("perception", {}).get("model", "?")
    what = {"per_beam": "one obstacle per LiDAR reading", "grouped": "one per beam group"}
    contact = settings.get("robot", {}).get("contact", False)
    return f"`{model}` ({what.get(model, model)}); bodies " + (
        "stop at contact" if contact else "pass through each other (contacts recorded)"
    )


def headline(summary: dict[str, Any], controller: str | None = None) -> str:
    """One line: accuracies, collisions and arrivals of a controller (default: the analysed)."""
    controller = controller or tables.analysed_controller(summary)
    length = float(summary["geometry"]["path_length"])
    acc_t = tables.accuracy_over_runs(tables.table1(summary, controller), length)
    acc_f = tables.accuracy_over_runs(tables.table2(summary, controller), length)
    runs = tables.controller_runs(summary, controller)
    robots = [stats for run in runs for stats in run["robots"]]
    collided = sum(any(stats["collided"] for stats in run["robots"]) for run in runs)
    return (
        f"{tables.label(summary, controller)} (`{controller}`): "
        f"tracking accuracy {percent(acc_t['accuracy_t'].mean())}, "
        f"formation accuracy {percent(acc_f['accuracy_f'].mean())}, "
        f"contacts in {collided} of {len(runs)} runs, "
        f"{sum(stats['success'] for stats in robots)} of {len(robots)} robot-runs arrived"
    )


def frame_label(frame: pd.DataFrame, controller: str) -> str:
    """A controller's label in a results table (its name in files written before labels)."""
    if "label" not in frame.columns:
        return controller
    return str(frame.loc[frame["controller"] == controller, "label"].iloc[0])
