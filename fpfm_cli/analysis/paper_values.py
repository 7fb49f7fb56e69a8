"""The paper's reference values (``fpfm_cli/data/paper.yaml``) as tables shaped like ours.

Tables 1–2 of Section 5.1 come back in the long format of :func:`fpfm_cli.analysis.tables.table1`
and ``table2`` (``run, robot, statistic…``) so that computed and published numbers line up.
"""

from __future__ import annotations

from importlib import resources
from typing import Any

import numpy as np
import pandas as pd
import yaml


def _long(columns: dict[str, list[list[float]]], robots: list[str]) -> pd.DataFrame:
    """``{statistic: rows of runs × robots}`` → long table ``run, robot, statistic…``."""
    grids = {name: np.asarray(rows, dtype=float) for name, rows in columns.items()}
    runs = len(next(iter(grids.values())))
    return pd.DataFrame(
        {
            "run": np.repeat(np.arange(1, runs + 1), len(robots)),
            "robot": robots * runs,
            **{name: grid.ravel() for name, grid in grids.items()},
        }
    )


def _bands(spec: dict[str, dict[str, float]], centres: dict[str, pd.Series]) -> pd.DataFrame:
    """Resolve each band to ``statistic, robot, basis, center, low, high, rule`` rows, ``basis``
    "paper" (the paper's per-robot value) or "given" (the band's own ``center``)."""
    rows = []
    for statistic, band in spec.items():
        centre, basis = centres[statistic], "given" if "center" in band else "paper"
        if "center" in band:
            centre = pd.Series(float(band["center"]), index=centre.index)
        if "factor" in band:
            factor = band["factor"]
            low, high, rule = centre / factor, centre * factor, f"×/÷ {factor}"
        else:
            tol = band["tolerance"]
            low, high, rule = centre - tol, centre + tol, f"± {tol}"
        rows.append(
            pd.DataFrame(
                {
                    "statistic": statistic,
                    "robot": centre.index,
                    "basis": basis,
                    "center": centre.to_numpy(),
                    "low": low.to_numpy(),
                    "high": high.to_numpy(),
                    "rule": rule,
                }
            )
        )
    return pd.concat(rows, ignore_index=True)


def _experiment(spec: dict[str, Any]) -> dict[str, Any]:
    robots = list(spec["robots"])
    table1, table2 = _long(spec["table1"], robots), _long(spec["table2"], robots)
    accuracy = pd.DataFrame({"robot": robots, **spec["accuracy"]})
    centres = {
        **{
            name: table.groupby("robot", sort=False)[name].mean()
            for table in (table1, table2)
            for name in table.columns[2:]
        },
        **{name: accuracy.set_index("robot")[name] for name in spec["accuracy"]},
    }
    return {
        "section": str(spec["section"]),
        "figures": list(spec["figures"]),
        "path_length": float(spec["path_length"]),
        "table1": table1,
        "table2": table2,
        "accuracy": accuracy,
        "overall": {k: float(v) for k, v in spec["overall"].items()},
        "bands": _bands(spec["bands"], centres),
    }


def load_paper_reference() -> dict[str, Any]:
    """The paper's numbers: ``citation``, ``doi``, ``discussion`` (Sections 6–7 accuracies) and
    ``experiments[name]`` with ``table1``, ``table2`` (long DataFrames), ``accuracy`` (per robot,
    Section 5.1), ``overall``, ``path_length`` (inferred L), ``bands`` (resolved per robot), and
    ``figure_values[name]``: numbers the text states about a lost figure."""
    text = resources.files("fpfm_cli.data").joinpath("paper.yaml").read_text(encoding="utf-8")
    data = yaml.safe_load(text)
    return {
        "citation": data["paper"]["citation"],
        "doi": data["paper"]["doi"],
        "discussion": {k: float(v) for k, v in data["discussion"].items()},
        "experiments": {name: _experiment(spec) for name, spec in data["experiments"].items()},
        "figure_values": data.get("figure_values", {}),
    }
