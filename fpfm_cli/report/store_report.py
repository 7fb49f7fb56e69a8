"""report.md's "Results store" section: every settings hash × seed × controller that `fpfm
run` and `fpfm compare` added to an experiment folder's store (docs/results.md), each with its
runs' statistics and what its settings change against those the report's tables are from, and
one line per sweep that added runs (its cells are in its own sweep.md)."""

from __future__ import annotations

from collections.abc import Collection, Iterable
from typing import Any

import pandas as pd

from fpfm_cli.analysis.stats import PERCENT, mean_interval
from fpfm_cli.report.markdown import markdown_table
from fpfm_cli.results import statistics
from fpfm_cli.results.folder import SETTINGS, STORE, Store
from fpfm_cli.runtime.text import escape

GROUP = ["settings", "seed", "controller"]
DIFFERENCES_SHOWN = 6
DERIVED = ("controller.fis.", "controller.gains.")  # written out in every stored settings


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
    """``path = value (reference value)`` for every setting where the two differ; those of the
    sections a YAML may leave derived (:data:`DERIVED`: a change of r_obs moves the FIS's sets)
    last."""
    ours, theirs = flat(settings), flat(reference)
    paths = sorted(set(ours) | set(theirs), key=lambda path: (path.startswith(DERIVED), path))
    return [
        f"{path} = {ours.get(path, '—')} ({theirs.get(path, '—')})"
        for path in paths
        if ours.get(path) != theirs.get(path)
    ]


def _per_run(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per run: each measure over the run's robots, contact and arrivals."""
    how = {s.name: s.run for s in statistics.reported()}  # as in sweeps
    runs = rows.groupby("run")
    out = runs.agg(how)
    out["contact"] = runs["collided"].agg(lambda c: bool(c.astype(bool).any()))
    out["arrived"] = runs["success"].agg(lambda s: int(s.astype(bool).sum()))
    out["robots"] = runs.size()
    return out


def run_ranges(runs: Iterable[int]) -> str:
    """``1–3, 5, 7–8``: run numbers as ranges of consecutive runs."""
    spans: list[list[int]] = []
    for run in sorted(set(runs)):
        if spans and run == spans[-1][1] + 1:
            spans[-1][1] = run
        else:
            spans.append([run, run])
    return ", ".join(f"{a}" if a == b else f"{a}–{b}" for a, b in spans)


def runs_text(runs: Collection[int]) -> str:
    """``3 (runs 1–3)``, ``1 (run 4)``, ``3 (runs 1, 3, 5)``."""
    return f"{len(runs)} (run{'s' if len(runs) != 1 else ''} {run_ranges(runs)})"


def _origin(rows: pd.DataFrame) -> str:
    """Which commands wrote a group, when last, with which fpfm and code digest."""
    pairs = zip(rows["fpfm"], rows["code"], strict=True)
    code = ", ".join(f"{version} ({digest})" for version, digest in dict.fromkeys(pairs))
    commands = ", ".join(sorted(set(rows["command"])))
    written = rows["written"].dropna()
    return f"{commands}, {written.max() if len(written) else 'time unknown'}, fpfm {code}"


def _commands(store: Store) -> pd.DataFrame:
    """The rows no sweep wrote (``fpfm run``, ``fpfm compare``, Python's appends)."""
    return store.rows[store.rows["sweep"].isna()]


def group_table(
    store: Store, current: tuple[str, int] | None, tabled: Collection[tuple[str, int]] = ()
) -> pd.DataFrame:
    """One row per settings × seed × controller of the rows no sweep wrote: runs, measures
    (mean [95 % CI] over runs), arrivals and contacts, origin; "tables above" names the runs of
    the ``current`` settings and seed that are in ``tabled``, summary.json's (controller, run)
    pairs: those the report's tables are from."""
    table = {}
    for (name, seed, controller), rows in _commands(store).groupby(GROUP, sort=True):
        runs = _per_run(rows)
        row = {}
        if current is not None:
            above = [r for c, r in tabled if c == controller] if (name, seed) == current else []
            row["tables above"] = f"runs {run_ranges(above)}" if above else ""
        row["runs"] = runs_text(runs.index)
        for s in statistics.reported():
            row[s.heading] = mean_interval(runs[s.name].dropna()).text(s.decimals)
        row["arrived (robot-runs)"] = f"{runs['arrived'].sum()}/{runs['robots'].sum()}"
        row["contact (runs)"] = f"{int(runs['contact'].sum())}/{len(runs)}"
        row["written by"] = _origin(rows)
        table[f"`{name}` seed {seed} `{controller}`"] = row
    return pd.DataFrame.from_dict(table, orient="index")


def sweep_lines(store: Store) -> list[str]:
    """One line per sweep that added rows: its folder's sweep.md, what the store holds of it."""
    lines = []
    for name, rows in store.rows[store.rows["sweep"].notna()].groupby("sweep", sort=True):
        runs = rows.drop_duplicates(["settings", "seed", "controller", "run"])
        hashes, seeds = rows["settings"].nunique(), ", ".join(map(str, sorted(set(rows["seed"]))))
        controllers = ", ".join(f"`{c}`" for c in dict.fromkeys(rows["controller"]))
        lines.append(
            f"- [`{name}`]({name}/sweep.md): {len(runs)} runs of {hashes} settings "
            f"hash{'es' if hashes != 1 else ''} × {controllers}, base seed {seeds}; "
            f"{_origin(rows)}"
        )
    return lines


def store_section(
    store: Store, current: tuple[str, int] | None, tabled: Collection[tuple[str, int]] = ()
) -> list[str]:
    """The section: the table of every group no sweep wrote (:func:`group_table`), each of its
    other hashes' differing settings (against ``current``'s, the report's tables', else the
    first hash), then a line per sweep (:func:`sweep_lines`)."""
    table = group_table(store, current, tabled)
    marked = (
        ""
        if current is None
        else f' "tables above": the runs the tables, figures and verdicts above are from '
        f"(settings `{current[0]}`, seed {current[1]}, with traces in `runs/`)."
    )
    lines = [
        "## Results store",
        "",
        f"Every run this folder's store (`{STORE}/results.parquet`, docs/results.md) holds, "
        f"by settings hash (`{STORE}/{SETTINGS}/<hash>.yaml`), base seed and controller; "
        f"mean over runs [{PERCENT} interval] of each run's robot mean (clearance: the run's "
        "minimum)." + marked,
        "",
    ]
    if len(table):
        lines += [markdown_table(table)]
    hashes = sorted(set(_commands(store)["settings"]))
    name = current[0] if current is not None and current[0] in hashes else min(hashes, default="")
    others = [h for h in hashes if h != name]
    if others:
        lines += [f"Settings of the other hashes where they differ from `{name}` (its value):", ""]
        reference = store.settings(name)
        for other in others:
            found = differences(store.settings(other), reference)
            listed = "; ".join(escape(d) for d in found[:DIFFERENCES_SHOWN])
            more = len(found) - DIFFERENCES_SHOWN
            tail = f"; and {more} more" if more > 0 else ""
            lines.append(f"- `{other}`: {listed or 'none'}{tail}")
        lines.append("")
    sweeps = sweep_lines(store)
    if sweeps:
        lines += [
            "Sweeps: the runs each added to the store (a run that the table above already "
            "held stays there), by settings hash; each cell's statistics are in its sweep.md.",
            "",
            *sweeps,
            "",
        ]
    return lines
