"""report.md's "Results store" section: every settings hash × seed × controller an experiment
folder's store holds (docs/results.md), each with its runs' statistics and what its settings
change against those the report's tables are from."""

from __future__ import annotations

from collections.abc import Collection
from typing import Any

import pandas as pd

from fpfm_cli.analysis.markdown import escape, markdown_table
from fpfm_cli.analysis.metrics import RUN_VALUE
from fpfm_cli.analysis.results import SETTINGS, STORE, Store
from fpfm_cli.analysis.stats import PERCENT, mean_interval

# (column, heading, decimals, how a run's robots combine: metrics.RUN_VALUE, as in sweeps):
# per run, then over runs
MEASURES = tuple(
    (column, heading, decimals, RUN_VALUE[column])
    for column, heading, decimals in (
        ("avg_E_t", "avg E_t [m]", 4),
        ("avg_E_f", "avg E_f [m]", 4),
        ("accuracy_t", "tracking accuracy [%]", 2),
        ("accuracy_f", "formation accuracy [%]", 2),
        ("min_clearance", "min clearance [m]", 3),
        ("stuck_time", "stuck time [s]", 1),
    )
)
GROUP = ["settings", "seed", "controller"]
DIFFERENCES_SHOWN = 6


def flat(settings: Any, prefix: str = "") -> dict[str, Any]:
    """Nested settings as {dotted YAML path: value}; lists of numbers stay one value."""
    if isinstance(settings, dict):
        items = [(f"{prefix}.{k}" if prefix else str(k), v) for k, v in settings.items()]
    elif isinstance(settings, list) and any(isinstance(v, dict | list) for v in settings):
        items = [(f"{prefix}[{i}]", v) for i, v in enumerate(settings)]
    else:
        return {prefix: settings}
    return {path: value for key, v in items for path, value in flat(v, key).items()}


def differences(settings: dict[str, Any], reference: dict[str, Any]) -> list[str]:
    """``path = value (reference value)`` for every setting where the two differ."""
    ours, theirs = flat(settings), flat(reference)
    return [
        f"{path} = {ours.get(path, '—')} ({theirs.get(path, '—')})"
        for path in sorted(set(ours) | set(theirs))
        if ours.get(path) != theirs.get(path)
    ]


def _per_run(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per run: each measure over the run's robots, contact and arrivals."""
    how = {column: combine for column, _, _, combine in MEASURES}
    runs = rows.groupby("run")
    out = runs.agg(how)
    out["contact"] = runs["collided"].agg(lambda c: bool(c.astype(bool).any()))
    out["arrived"] = runs["success"].agg(lambda s: int(s.astype(bool).sum()))
    out["robots"] = runs.size()
    return out


def _origin(rows: pd.DataFrame) -> str:
    """Which commands wrote a group, when last, with which fpfm and code digest."""
    pairs = zip(rows["fpfm"], rows["code"], strict=True)
    code = ", ".join(f"{version} ({digest})" for version, digest in dict.fromkeys(pairs))
    commands = ", ".join(sorted(set(rows["command"])))
    return f"{commands}, {rows['written'].max()}, fpfm {code}"


def group_table(
    store: Store, current: tuple[str, int] | None, shown: Collection[str] = ()
) -> pd.DataFrame:
    """One row per settings × seed × controller: runs, measures (mean [95 % CI] over runs),
    arrivals and contacts, origin; "tables above" marks the runs of the ``current`` settings and
    seed whose controller is one of ``shown`` (those of summary.json: the report's tables)."""
    table = {}
    for (name, seed, controller), rows in store.rows.groupby(GROUP, sort=True):
        runs = _per_run(rows)
        row = {}
        if current is not None:
            above = (name, int(seed)) == current and controller in shown
            row["tables above"] = "yes" if above else ""
        row["runs"] = f"{len(runs)} (runs {runs.index.min()}–{runs.index.max()})"
        for column, heading, decimals, _ in MEASURES:
            row[heading] = mean_interval(runs[column].dropna()).text(decimals)
        row["arrived (robot-runs)"] = f"{runs['arrived'].sum()}/{runs['robots'].sum()}"
        row["contact (runs)"] = f"{int(runs['contact'].sum())}/{len(runs)}"
        row["written by"] = _origin(rows)
        table[f"`{name}` seed {seed} `{controller}`"] = row
    return pd.DataFrame.from_dict(table, orient="index")


def store_section(
    store: Store, current: tuple[str, int] | None, shown: Collection[str] = ()
) -> list[str]:
    """The section: the table of every group (:func:`group_table`), then each other hash's
    differing settings (against ``current``'s, the report's tables', else the first hash)."""
    name = current[0] if current is not None else min(store.settings)
    marked = (
        ""
        if current is None
        else f' "tables above": the runs the tables, figures and verdicts above are from '
        f"(settings `{name}`, seed {current[1]}, with traces in `runs/`)."
    )
    lines = [
        "## Results store",
        "",
        f"Every run this folder's store (`{STORE}/results.parquet`, docs/results.md) holds, "
        f"by settings hash (`{STORE}/{SETTINGS}/<hash>.yaml`), base seed and controller; "
        f"mean over runs [{PERCENT} interval] of each run's robot mean (clearance: the run's "
        "minimum)." + marked,
        "",
        markdown_table(group_table(store, current, shown)),
    ]
    reference = store.settings.get(name)
    others = [h for h in store.settings if h != name]
    if reference is None or not others:
        return lines
    lines += [f"Settings of the other hashes where they differ from `{name}` (its value):", ""]
    for other in others:
        found = differences(store.settings[other], reference)
        shown = "; ".join(escape(d) for d in found[:DIFFERENCES_SHOWN])
        more = len(found) - DIFFERENCES_SHOWN
        lines.append(f"- `{other}`: {shown or 'none'}" + (f"; and {more} more" if more > 0 else ""))
    return [*lines, ""]
