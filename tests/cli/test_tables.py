"""The console tables of run, compare and sweep fit 80 columns and cut no number: a column is
as wide as its widest cell, headings wrap, abbreviations are explained under the table."""

from __future__ import annotations

import re

import pandas as pd
from rich.console import Console

from fpfm_cli.cli import common
from fpfm_cli.cli.common import fitted_widths
from fpfm_cli.cli.study import compare_console_table, sweep_console_table
from fpfm_cli.results.statistics import console_columns

WIDE = dict(max_E_t=12.68531, avg_E_t=0.06012, avg_E_f=0.01344, accuracy_t=-98.81234,
            min_clearance=-0.12345, stuck_time=100.94, collision_steps=3603)  # fmt: skip


def _cells(text: str) -> list[str]:
    """Every cell of a rich table's body rows (between │ borders)."""
    return [c.strip() for line in text.splitlines() if "│" in line for c in line.split("│")[1:-1]]


def _check(text: str, width: int, numbers: set[str], labels: set[str]) -> None:
    assert "…" not in text, text
    assert max(map(len, text.splitlines())) <= width, text
    cells = _cells(text)
    assert numbers <= {word for cell in cells for word in cell.split()}, text  # each whole
    assert labels <= set(cells), text


def test_the_run_table_keeps_every_number_whole(monkeypatch):
    width = 80
    shown = Console(width=width, record=True, soft_wrap=True)  # as fpfm's console
    monkeypatch.setattr(common, "console", shown)
    robots = [{"robot": k, **WIDE} for k in (1, 2, 12)]
    common.print_results([{"run": 100, "controller": "fis", "robots": robots}])
    text = shown.export_text()
    digits = {key: d for _, key, d in console_columns()}
    numbers = {f"{v:.{digits[k]}f}" if isinstance(v, float) else str(v) for k, v in WIDE.items()}
    _check(text, width, numbers | {"100"}, {"R12"})
    # each abbreviated heading is explained under the table, with its unit
    legend = " ".join(text.split())
    assert "clr: min clearance [m]" in legend and "max E_t [m];" in legend


def test_the_compare_table_keeps_every_number_whole():
    row = dict(successes=60, robot_runs=60, collision_runs=10, runs=20,
               longest_stuck_mean=112.25, longest_stuck_worst=200.0,
               reversals_near_per_m_mean=10.125, reversals_near_per_m_worst=20.5,
               min_clearance_mean=-0.1, min_clearance_worst=-0.05)  # fmt: skip
    rows = pd.DataFrame([row | {"label": label} for label in ("FIS", "fixed gains")])
    shown = Console(width=80, record=True)
    shown.print(compare_console_table("mini", rows, 80))
    text = shown.export_text()
    numbers = {"60/60", "10/20", "112.2", "200.0", "10.1", "20.5", "-0.100", "-0.050"}
    _check(text, 80, numbers, {"FIS", "fixed gains"})


def test_the_sweep_table_keeps_every_number_whole():
    rows = [
        {"controller": c, "label": label, "measure": m, "holds": h, "mean": v}
        for c, label in (("fis", "FIS"), ("my.module:make", "my.module:make"))
        for m, h, v in (("success", True, 0.875), ("stuck_time", False, 123.45))
    ]
    shown = Console(width=80, record=True)
    shown.print(sweep_console_table("mini", pd.DataFrame(rows), "stuck_time", 80))
    text = shown.export_text()
    _check(text, 80, {"1/1", "87.5", "123.5"}, {"FIS", "my.module:make"})
    assert re.search(r"mean\s+success", text.replace("┃", " ").replace("\n", " "))


def test_fitted_widths_take_from_the_column_with_most_to_spare():
    assert fitted_widths([10, 4], [3, 4], 10) == [6, 4]
    first, *others = fitted_widths([5, 5, 5], [5, 5, 5], 8)
    assert first == 5 and sum(others) == 3  # the first column stays whole
