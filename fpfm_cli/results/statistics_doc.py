"""The docs' tables of the statistics, from their records (:mod:`fpfm_cli.results.statistics`):
docs/results.md's store columns and docs/sweeps.md's run values, each between two markers of
its hand-written page (``python tools/gen_statistics_doc.py`` rewrites them)."""

from __future__ import annotations

import re
from collections.abc import Callable

from fpfm_cli.results import statistics
from fpfm_cli.results.statistics import Statistic
from fpfm_cli.runtime.text import escape

BEGIN = "<!-- statistics table: written by tools/gen_statistics_doc.py -->"
END = "<!-- end of the statistics table -->"
_IN_WORDS = {
    "mean": "mean over robots",
    "max": "max over robots",
    "min": "min over robots",
    "sum": "sum over robots",
    "any": "1 if any robot",
    "last_arrival": "the last robot's arrival (undefined unless all arrived)",
}


def _robot_unit(s: Statistic) -> str:
    return {"boolean": "true/false", "integer": "steps"}.get(s.dtype, s.unit)


def columns_table() -> str:
    """docs/results.md's table: the store's statistic columns (one robot of one run)."""
    lines = ["| column | type | unit | meaning |", "|---|---|---|---|"]
    lines += [
        f"| `{s.name}` | {s.dtype} | {_robot_unit(s)} | {escape(s.description)} |"
        for s in statistics.per_robot()
    ]
    return "\n".join(lines)


def _run_rule(s: Statistic) -> str:
    if not isinstance(s.run, str):
        return s.description
    if s.dtype == "boolean" and s.run == "mean":
        return "fraction of the robots"
    return _IN_WORDS[s.run]


def run_value_table() -> str:
    """docs/sweeps.md's table: each statistic's run value, in the sweep's order."""
    lines = ["| statistic | a run's value | sweep.md's heading |", "|---|---|---|"]
    lines += [
        f"| `{s.name}` | {escape(_run_rule(s))} | {escape(s.heading)} |" for s in statistics.swept()
    ]
    return "\n".join(lines)


TABLES: dict[str, Callable[[], str]] = {
    "results.md": columns_table,
    "sweeps.md": run_value_table,
}


def spliced(text: str, table: str) -> str:
    """``text`` with what lies between :data:`BEGIN` and :data:`END` replaced by ``table``."""
    pattern = re.compile(re.escape(BEGIN) + r"\n.*?\n" + re.escape(END), re.DOTALL)
    if len(pattern.findall(text)) != 1:
        raise ValueError(f"expected one {BEGIN} … {END} block")
    return pattern.sub(lambda _: f"{BEGIN}\n{table}\n{END}", text)
