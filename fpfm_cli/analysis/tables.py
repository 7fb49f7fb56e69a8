"""The paper's Tables 1–2 (Section 5.1) from ``summary.json``, laid out like the paper, compared.

Long tables have one row per run and robot (``run`` 1..K, ``robot`` "R1".."RN") and one column
per statistic; :func:`wide` lays them out like the paper (rows Run 1..K, columns statistic ×
robot). The numbers are those of ``summary.json``, never recomputed here.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import pandas as pd

from fpfm_cli.config.metrics import MetricSettings
from fpfm_cli.results.metrics import accuracy

TABLE1 = ("max_E_t", "avg_E_t", "accuracy_t")
TABLE2 = ("min_E_f", "max_E_f", "avg_E_f", "accuracy_f")
WINDOWS = {  # metrics.window: the steps Tables 1-2 summarise
    "whole_run": "over the whole run",
    "path_end": "up to the reference's arrival at the end of its path",
}


def window_note(settings: MetricSettings) -> str:
    """Which steps the tables' E_t and E_f are taken over, as their captions say it."""
    return f"E_t and E_f {WINDOWS[settings.window]}, `metrics.window: {settings.window}`"


_KEYS = ("run", "robot")
_ACCURACY_OF = {"avg_E_t": "accuracy_t", "avg_E_f": "accuracy_f"}


def robot_label(robot: int) -> str:
    """The paper's robot name: 1 → "R1"."""
    return f"R{robot}"


def _robot_number(label: str) -> int:
    return int(label.lstrip("R"))


def controllers(summary: dict[str, Any]) -> list[str]:
    """The controllers of the summary's runs, in order of first appearance."""
    return list(dict.fromkeys(run["controller"] for run in summary["runs"]))


def analysed_controller(summary: dict[str, Any]) -> str:
    """The controller the tables and figures show: the first of the summary's runs (the first
    of ``fpfm compare --controllers``)."""
    return controllers(summary)[0]


def label(summary: dict[str, Any], controller: str) -> str:
    """How reports name a controller: the label its registry entry gave its runs (its name in
    summaries written before runs carried labels)."""
    found = (run.get("label") for run in summary["runs"] if run["controller"] == controller)
    return next(found, None) or controller


def controller_runs(summary: dict[str, Any], controller: str) -> list[dict[str, Any]]:
    """The runs of one controller, by run number."""
    runs = [run for run in summary["runs"] if run["controller"] == controller]
    if not runs:
        raise ValueError(f"the summary has no runs of controller {controller!r}")
    return sorted(runs, key=lambda run: run["run"])


def _table(summary: dict[str, Any], controller: str, statistics: tuple[str, ...]) -> pd.DataFrame:
    rows = [
        {"run": int(run["run"]), "robot": robot_label(stats["robot"])}
        | {name: stats[name] for name in statistics}
        for run in controller_runs(summary, controller)
        for stats in sorted(run["robots"], key=lambda stats: stats["robot"])
    ]
    return pd.DataFrame(rows).astype(dict.fromkeys(statistics, float))


def table1(summary: dict[str, Any], controller: str | None = None) -> pd.DataFrame:
    """Table 1: ``run, robot, max_E_t, avg_E_t, accuracy_t`` of one controller (default: the
    analysed one)."""
    return _table(summary, controller or analysed_controller(summary), TABLE1)


def table2(summary: dict[str, Any], controller: str | None = None) -> pd.DataFrame:
    """Table 2: ``run, robot, min_E_f, max_E_f, avg_E_f, accuracy_f`` of one controller
    (default: the analysed one)."""
    return _table(summary, controller or analysed_controller(summary), TABLE2)


def _statistics(table: pd.DataFrame) -> list[str]:
    return [column for column in table.columns if column not in _KEYS]


def _robots(table: pd.DataFrame) -> list[str]:
    return sorted(table["robot"].unique(), key=_robot_number)


def wide(table: pd.DataFrame, statistics: Iterable[str] | None = None) -> pd.DataFrame:
    """The paper's layout: rows "Run 1".."Run K", columns (statistic, robot)."""
    statistics = _statistics(table) if statistics is None else list(statistics)
    columns = pd.MultiIndex.from_product([statistics, _robots(table)])
    out = table.pivot(index="run", columns="robot", values=statistics).reindex(columns=columns)
    out.index = [f"Run {run}" for run in out.index]
    return out


def compare(computed: pd.DataFrame, paper: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """``computed``, ``paper`` and ``difference`` (computed − paper) on the rows and statistics
    both have, each in the input's long format. Rows match on ``run``/``robot`` where present."""
    keys = [key for key in _KEYS if key in computed.columns and key in paper.columns]
    statistics = [name for name in _statistics(paper) if name in computed.columns]
    both = computed[keys + statistics].merge(
        paper[keys + statistics], on=keys, suffixes=("", " paper")
    )
    ours = both[keys + statistics]
    theirs = both[keys + [f"{name} paper" for name in statistics]].set_axis(ours.columns, axis=1)
    return {
        "computed": ours,
        "paper": theirs,
        "difference": ours.assign(**{name: ours[name] - theirs[name] for name in statistics}),
    }


def accuracy_over_runs(table: pd.DataFrame, path_length: float) -> pd.DataFrame:
    """Per robot ``100 · (1 − mean over runs of avg_E / L)`` (Section 5.1's percentages), one
    column ``accuracy_t``/``accuracy_f`` per ``avg_E_t``/``avg_E_f`` column of the table."""
    means = table.groupby("robot")[[name for name in _ACCURACY_OF if name in table.columns]].mean()
    out = accuracy(means, path_length)
    out = pd.DataFrame(out, index=means.index, columns=means.columns).rename(columns=_ACCURACY_OF)
    return out.loc[_robots(table)].reset_index()


def band_check(
    computed: Iterable[pd.DataFrame], bands: pd.DataFrame, path_length: float
) -> pd.DataFrame:
    """Each band of ``paper.yaml`` (``statistic, robot, center, low, high, rule``) with the
    ``computed`` per-robot mean over runs (accuracy: :func:`accuracy_over_runs`) and ``passed``."""
    per_robot = []
    for table in computed:
        means = table.drop(columns="run").groupby("robot").mean()
        accuracies = accuracy_over_runs(table, path_length).set_index("robot")
        per_robot.append(means.drop(columns=accuracies.columns, errors="ignore").join(accuracies))
    values = (
        pd.concat(per_robot, axis=1)
        .rename_axis("robot")
        .reset_index()
        .melt(id_vars="robot", var_name="statistic", value_name="computed")
    )
    out = bands.merge(values, on=["statistic", "robot"], how="left")
    return out.assign(passed=(out["computed"] >= out["low"]) & (out["computed"] <= out["high"]))
