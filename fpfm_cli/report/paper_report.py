"""An experiment's report from its folder: Tables 1–2, figures and verdict beside the paper.

:func:`build_report` reads ``<exp>/summary.json``, the traces it lists and the folder's
results store (it never reruns a simulation) and writes ``table1.csv``, ``table2.csv``, four
figures and ``report.md`` (and, in a folder with a store, compare.md when the runs hold more
than one controller);
:func:`write_index` links every report from ``reports/index.md``. The tables and figures are
of the settings and seed of ``summary.json``; the "Results store" section lists everything
else the store holds, each table naming its settings hash. Every number in a report is
computed from the traces (directly, or by the runner into ``summary.json``) or is one of the
paper's labelled reference values (``fpfm_cli/data/paper.yaml``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from fpfm_cli.analysis import tables
from fpfm_cli.analysis.paper_values import load_paper_reference
from fpfm_cli.analysis.stats import MIN_PAIRS, PERCENT, RESAMPLES, SEED, mean_interval
from fpfm_cli.report import plots
from fpfm_cli.report.compare_report import write_compare
from fpfm_cli.report.inputs import Results, load_results
from fpfm_cli.report.markdown import (
    LABELS,
    cell,
    headline,
    markdown_table,
    model_text,
    runs_by_controller,
)
from fpfm_cli.report.rule_activity_table import activity_sections
from fpfm_cli.report.store_report import run_ranges, store_section
from fpfm_cli.report.verdict import verdict_section
from fpfm_cli.results import metrics
from fpfm_cli.results.folder import (
    SETTINGS,
    STORE,
    Store,
    load_store,
    load_summary,
)
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.runtime.files import atomic_savefig, atomic_write, atomic_write_text
from fpfm_cli.runtime.text import number

TABLE_RUNS = 5  # the paper's Tables 1-2 list five runs; reports lay out as many
FIGURES = {
    "trajectories.png": "Trajectories in the x–y plane (cf. the paper's Figures 7, 10, 13, 14)",
    "tracking_error.png": "Tracking error E_t(t) per robot (cf. Figure 8)",
    "pairwise_distance.png": "Distance between every two robots (cf. Figures 9, 11)",
    "gains.png": "Gains k_tar, k_obs, k_form of Eq. (4) over time (controllers that log them)",
}


# --- sections -------------------------------------------------------------------------------


def _settings_section(exp: Results) -> list[str]:
    g, summary = exp.geometry, exp.summary
    runs = tables.controller_runs(summary, exp.controller)
    many = len(tables.controllers(summary)) > 1
    why = " (the first controller of the runs)" if many else ""
    obstacles = ", ".join(f"{k}: {len(v)}" for k, v in g["obstacles"].items() if v)
    seeds = sorted({run["seed"] for run in runs})
    numbers = [run["run"] for run in runs]
    streams = (
        f" ({'runs' if len(numbers) > 1 else 'run'} {run_ranges(numbers)}, one random stream each)"
    )
    d_star = sorted({float(number(d)) for _, _, d in metrics.formation_pairs(g)})
    rows = {
        "analysed controller (tables, figures)": (
            f"{tables.label(summary, exp.controller)} (`{exp.controller}`){why}"
        ),
        "runs": runs_by_controller(summary),
        "seed(s)": ", ".join(map(str, seeds)) + (streams if len(seeds) == 1 else ""),
        "robots": g["n_robots"],
        "dt; duration": f"{number(g['dt'])} s; {number(g['duration'])} s",
        "r_tar / r_obs / r_form": " / ".join(number(g[k]) for k in ("r_tar", "r_obs", "r_form"))
        + " m",
        "formation pairs (d*)": f"{len(g['formation_pairs'])} ({', '.join(map(number, d_star))} m)",
        "reference path length L; end time": f"{number(g['path_length'])} m; "
        f"{number(g['reference_end_time'])} s",
        "obstacles": obstacles or "none",
        "perception; contact model": model_text(summary),
        "metric settings": ", ".join(
            f"{k} = {number(v)}" for k, v in exp.settings.model_dump().items()
        ),
    }
    frame = pd.DataFrame({"value": [str(v) for v in rows.values()]}, index=list(rows))
    return ["## Settings", "", markdown_table(frame)]


def _table_section(
    number: int, computed: pd.DataFrame, exp: Results, statistics: tuple[str, ...]
) -> list[str]:
    """Table 1 or 2: computed, and where the paper has it, the paper's and the difference."""
    shown = [s for s in statistics if not s.startswith("accuracy")]
    lines = [
        f"## Table {number}",
        "",
        f"Computed (`{exp.controller}`{_of(exp)}, {_tabled(computed)}; "
        f"{tables.window_note(exp.settings)}), m:",
        "",
        markdown_table(tables.wide(computed, shown)),
    ]
    if exp.paper is None:
        return [*lines, "The paper gives no values for this experiment.", ""]
    paper = exp.paper[f"table{number}"]
    lines += [
        f"Paper, Table {number} (Section {exp.paper['section']}), m:",
        "",
        markdown_table(tables.wide(paper)),
        "Per-robot mean over the runs (our run k and the paper's run k are unrelated "
        "draws, so only these means are compared), m:",
        "",
    ]
    means = {
        name: frame.drop(columns="run").groupby("robot").mean()
        for name, frame in (("computed", computed), ("paper", paper))
    }
    pair = tables.compare(means["computed"].reset_index(), means["paper"].reset_index())
    columns = {}
    for stat in [c for c in pair["computed"].columns if c in shown]:
        label = LABELS.get(stat, stat)
        columns[f"{label} computed"] = pair["computed"][stat].to_numpy()
        columns[f"{label} paper"] = pair["paper"][stat].to_numpy()
        columns[f"{label} difference"] = pair["difference"][stat].to_numpy()
    frame = pd.DataFrame(columns, index=pair["computed"]["robot"].to_numpy())
    return [*lines, markdown_table(frame)]


def _e_f_note(exp: Results, table2: pd.DataFrame) -> list[str]:
    """What the data say about min E_f (~0 whenever a distance crosses r_form;
    docs/reconstruction.md, "min E_f")."""
    if table2["min_E_f"].isna().all():
        return []
    r_form = float(exp.geometry["r_form"])
    crossings = [exp.timelines[exp.controller, run]["r_form_crossings"] for run in exp.traces]
    near_zero = int((table2["min_E_f"] < 0.01 * r_form).sum())
    text = f"Computed min E_f spans {table2['min_E_f'].min():.4f}–{table2['min_E_f'].max():.4f} m"
    if exp.paper is not None:
        paper_min = exp.paper["table2"]["min_E_f"]
        text += f" (paper: {paper_min.min():.4f}–{paper_min.max():.4f} m)"
    text += "."
    if near_zero and sum(crossings):
        text += (
            f" In {near_zero} of {len(table2)} robot-runs min E_f is below 1 % of r_form, "
            f"i.e. ~0: a formation distance crossed its desired distance "
            f"{sum(crossings)} times in {sum(c > 0 for c in crossings)} of "
            f"{len(crossings)} runs, and each crossing sends |d_ij − d*_ij| through 0. "
            "The paper's larger minima suggest it sampled or filtered E_f differently "
            '(docs/reconstruction.md, "min E_f").'
        )
    return ["**Note on min E_f.** " + text, ""]


def _with_overall(frame: pd.DataFrame, overall: dict[str, float] | None = None) -> pd.DataFrame:
    """Append a row "overall": the given values, or the mean over robots."""
    overall = overall or frame.drop(columns="robot").mean().to_dict()
    return pd.concat([frame, pd.DataFrame([{"robot": "overall", **overall}])], ignore_index=True)


def _accuracy_section(exp: Results, t1: pd.DataFrame, t2: pd.DataFrame) -> list[str]:
    length = float(exp.geometry["path_length"])
    ours = _with_overall(
        tables.accuracy_over_runs(t1, length).merge(tables.accuracy_over_runs(t2, length))
    )
    lines = [
        "## Accuracy over the runs",
        "",
        f"`{exp.controller}`{_of(exp)}: per robot, 100 · (1 − mean over runs of avg E / L), "
        f"L = {length} m; overall = "
        "mean over robots.",
        "",
    ]
    if exp.paper is None:
        return [*lines, markdown_table(ours.set_index("robot"), 2)]
    pair = tables.compare(ours, _with_overall(exp.paper["accuracy"], exp.paper["overall"]))
    frame = pd.concat({kind: part.set_index("robot") for kind, part in pair.items()}, axis=1)
    frame = frame.swaplevel(axis=1)[
        [(name, kind) for name in ("accuracy_t", "accuracy_f") for kind in pair]
    ]
    discussion = load_paper_reference()["discussion"]
    return [
        *lines,
        markdown_table(frame, 2),
        f"Paper values from Section {exp.paper['section']} (its overall values are "
        '"approximately"). Sections 6–7 state '
        f"{discussion['accuracy_t']:g} % tracking and {discussion['accuracy_f']:g} % "
        "formation accuracy over all experiments (inconsistent with Section 5.1's "
        f"{exp.paper['overall']['accuracy_f']:g} %, see paper.yaml).",
        "",
    ]


def _band_section(exp: Results, tabled: list[pd.DataFrame], every: list[pd.DataFrame]) -> list[str]:
    """The paper's bands on the tabled runs' per-robot means, and each mean over every run."""
    if exp.paper is None:
        return []
    check = tables.band_check(tabled, exp.paper["bands"], float(exp.geometry["path_length"]))
    more = len(every[0]) > len(tabled[0])
    rows = []
    for band in check.itertuples():
        decimals = 2 if band.statistic.startswith("accuracy") else 4
        rows.append(
            {
                "statistic": LABELS[band.statistic],
                "robot": band.robot,
                "computed": cell(band.computed, decimals),
                "band": f"[{band.low:.{decimals}f}, {band.high:.{decimals}f}]",
                "rule": f"{band.basis} {band.center:.{decimals}f} {band.rule}",
                "result": "pass" if band.passed else "**FAIL**",
            }
            | (
                {
                    f"all {_run_count(every[0])} runs [{PERCENT}]": _interval_cell(
                        every, band.statistic, band.robot, decimals
                    )
                }
                if more
                else {}
            )
        )
    return [
        "## Band check",
        "",
        "Claims about this simulation, written once from the paper (`paper.yaml` → bands, "
        f"each justified there), checked on the per-robot mean over {_tabled(tabled[0])}"
        + (", with the mean and its interval over every run beside" if more else "")
        + ".",
        "",
        markdown_table(pd.DataFrame(rows), index=False),
        f"{int(check['passed'].sum())} of {len(check)} bands pass.",
        "",
    ]


def _run_count(table: pd.DataFrame) -> int:
    return table["run"].nunique()


def _tabled(table: pd.DataFrame) -> str:
    """ "runs 1–5" (or "run 1", "runs 1–3, 5") of a long table."""
    runs = sorted(table["run"].unique())
    return f"runs {run_ranges(runs)}" if len(runs) > 1 else f"run {runs[0]}"


def _first_runs(table: pd.DataFrame) -> pd.DataFrame:
    """The rows of the first :data:`TABLE_RUNS` runs: the paper's layout."""
    return table[table["run"].isin(sorted(table["run"].unique())[:TABLE_RUNS])]


def _interval_cell(every: list[pd.DataFrame], statistic: str, robot: str, decimals: int) -> str:
    """ "mean [low, high]" over every run of one robot's statistic (from Table 1 or 2)."""
    table = next(t for t in every if statistic in t.columns)
    return mean_interval(table.loc[table["robot"] == robot, statistic].dropna()).text(decimals)


def _intervals_section(exp: Results, every: list[pd.DataFrame]) -> list[str]:
    """Each statistic of Tables 1-2 per robot: mean over every run with its 95 % interval."""
    robots = list(dict.fromkeys(every[0]["robot"]))  # R1, R2, ...: tables sort by robot
    rows = {
        LABELS[s] + ("" if s.startswith("accuracy") else " [m]"): {
            r: _interval_cell(every, s, r, 2 if s.startswith("accuracy") else 4) for r in robots
        }
        for s in (*tables.TABLE1, *tables.TABLE2)
    }
    n = _run_count(every[0])
    few = (
        (
            f" With {n} runs an interval covers the true mean less often than it says "
            f"(docs/statistics.md); `fpfm compare` runs 20."
        )
        if n < MIN_PAIRS
        else ""
    )
    return [
        f"## Every run: mean [{PERCENT} interval]",
        "",
        f"`{exp.controller}`{_of(exp)}, per robot, over all {n} runs (BCa bootstrap over runs, "
        f"{RESAMPLES:,} resamples, generator seed {SEED}); Tables 1–2 above lay out "
        f"{_tabled(_first_runs(every[0]))} as the paper does.{few}",
        "",
        markdown_table(pd.DataFrame.from_dict(rows, orient="index")),
    ]


def _figures_section(exp: Results) -> list[str]:
    run = min(exp.traces)
    lines = [
        "## Figures",
        "",
        f"Run {run} of `{exp.controller}`{_of(exp)}"
        + (" (other runs drawn thinly in the trajectories)." if len(exp.traces) > 1 else "."),
        "",
    ]
    for name, caption in FIGURES.items():
        if name != "gains.png" or plots.has_gains(exp.traces[run]):
            lines += [f"![{caption}]({name})", "", f"*{caption}.*", ""]
    return lines


def _of(exp: Results) -> str:
    """ ", settings `<hash>` seed S": which stored settings a table is from ("" without a
    store, whose settings/<hash>.yaml would name them)."""
    if exp.store is None:
        return ""
    name, seed = exp.current
    return f", settings `{name}` seed {seed}"


def _origin_note(exp: Results) -> list[str]:
    """Which settings the tables are from, and what else the store holds."""
    store = exp.store
    if store is None:
        return []
    name, seed = exp.current
    return [
        f"**Settings.** Tables, figures and verdicts are from settings `{name}` "
        f"(`{STORE}/{SETTINGS}/{name}.yaml`), base seed {seed}; the results store holds "
        f"{_holdings(store)}, all listed under [Results store](#results-store).",
        "",
    ]


def _holdings(store: Store) -> str:
    """ "18 rows (one per robot of a run) of 6 runs: 2 settings hashes, 1 seed, 1 controller;
    4 of the runs from 1 sweep" """
    rows = store.rows
    key = ["settings", "seed", "controller", "run"]
    runs, swept = len(rows.drop_duplicates(key)), rows[rows["sweep"].notna()]
    counts = [
        (rows["settings"].nunique(), "settings hash", "settings hashes"),
        (rows["seed"].nunique(), "seed", "seeds"),
        (rows["controller"].nunique(), "controller", "controllers"),
    ]
    text = f"{len(rows)} rows (one per robot of a run) of {runs} runs: " + ", ".join(
        f"{n} {one if n == 1 else many}" for n, one, many in counts
    )
    if len(swept):
        sweeps = swept["sweep"].nunique()
        text += f"; {len(swept.drop_duplicates(key))} of the runs from {sweeps} sweep"
        text += "s" if sweeps > 1 else ""
    return text


def _report_text(exp: Results, t1: pd.DataFrame, t2: pd.DataFrame) -> str:
    summary = exp.summary
    versions = ", ".join(f"{k} {v}" for k, v in summary.get("versions", {}).items())
    lines = [
        f"# {summary['experiment']}",
        "",
        summary.get("description", ""),
        "",
        f"Source `{summary.get('source', '?')}`, fpfm {summary.get('fpfm_version', '?')}"
        + (f" ({versions})" if versions else "")
        + ".",
        "",
        f"**Headline.** {headline(summary, exp.controller)}.",
        "",
        *_origin_note(exp),
    ]
    others = [c for c in tables.controllers(summary) if c != exp.controller]
    if others:
        lines += ["Other controllers: " + "; ".join(headline(summary, c) for c in others) + ".", ""]
    if exp.paper is not None:
        lines += [
            f"Compared with the paper's Section {exp.paper['section']} "
            f"({load_paper_reference()['citation']}), Figures "
            f"{', '.join(map(str, exp.paper['figures']))}.",
            "",
        ]
    s1, s2 = _first_runs(t1), _first_runs(t2)
    lines += _settings_section(exp)
    lines += _table_section(1, s1, exp, tables.TABLE1)
    lines += _table_section(2, s2, exp, tables.TABLE2)
    lines += _e_f_note(exp, t2)
    lines += _accuracy_section(exp, s1, s2)
    lines += _band_section(exp, [s1, s2], [t1, t2])
    lines += _intervals_section(exp, [t1, t2])
    lines += verdict_section(exp)
    labels = {c: tables.label(exp.summary, c) for c in tables.controllers(exp.summary)}
    lines += activity_sections(exp.folder, labels)
    lines += _figures_section(exp)
    if exp.store is not None:
        tabled = [(run["controller"], run["run"]) for run in summary["runs"]]
        lines += store_section(exp.store, exp.current, tabled)
    return "\n".join(lines).rstrip() + "\n"


def _figures(exp: Results) -> dict[str, Any]:
    run = min(exp.traces)
    primary, name = exp.traces[run], exp.summary["experiment"]
    label = f"{name}, {exp.controller} run {run}"
    overlay = {f"run {r}": exp.traces[r] for r in sorted(exp.traces, key=lambda r: r != run)}
    figures = {
        "trajectories.png": plots.plot_trajectories(overlay, exp.geometry, label),
        "tracking_error.png": plots.plot_tracking_error(primary, exp.geometry, label),
        "pairwise_distance.png": plots.plot_pairwise_distance(primary, exp.geometry, label),
    }
    if plots.has_gains(primary):
        figures["gains.png"] = plots.plot_gains(primary, label)
    return figures


def _write_csv(path: Path, frame: pd.DataFrame) -> Path:
    return atomic_write(path, lambda fh: frame.to_csv(fh, index=False))


def _store_only_text(store: Store) -> str:
    """report.md of a folder whose store holds runs but which keeps no traces (a sweep's)."""
    name = str(store.rows["experiment"].iloc[0])
    lines = [
        f"# {name}",
        "",
        "This folder keeps no traces (no summary.json: `fpfm sweep` keeps none), so there are "
        f"no Tables 1–2 or figures; `fpfm run` adds them. Its results store holds "
        f"{len(store.rows)} robot-run rows.",
        "",
        *store_section(store, None),
    ]
    return "\n".join(lines).rstrip() + "\n"


def build_report(exp_dir: Path) -> list[Path]:
    """Write the report of the experiment folder ``exp_dir``; return the files written."""
    folder = Path(exp_dir)
    if not (folder / "summary.json").exists() and (store := load_store(folder)) is not None:
        return [atomic_write_text(folder / "report.md", _store_only_text(store))]
    exp = load_results(folder)  # reads the store too
    t1 = tables.table1(exp.summary, exp.controller)
    t2 = tables.table2(exp.summary, exp.controller)
    written = [_write_csv(exp.folder / "table1.csv", t1), _write_csv(exp.folder / "table2.csv", t2)]
    for name, fig in _figures(exp).items():
        written.append(atomic_savefig(fig, exp.folder / name, dpi=130))
    if exp.store is not None and len(tables.controllers(exp.summary)) > 1:
        written += write_compare(exp.folder, exp.summary, exp.runs)  # a later run added some
    written.append(atomic_write_text(exp.folder / "report.md", _report_text(exp, t1, t2)))
    return written


def write_index(reports_root: Path) -> Path:
    """Write ``reports_root/index.md``: one line per ``*/report.md`` with its headline numbers."""
    root = Path(reports_root)
    lines = ["# fpfm reports", ""]
    for report in sorted(root.glob("*/report.md")):
        folder = report.parent.name
        if not (report.parent / "summary.json").exists():
            lines.append(f"- [{folder}]({folder}/report.md) — results store only (no traces).")
            continue
        try:
            summary = load_summary(report.parent / "summary.json")
        except FpfmError as exc:
            lines.append(f"- [{folder}]({folder}/report.md) — summary unreadable: {exc.lines[0]}")
            continue
        description = summary.get("description", "").rstrip(".")
        lines.append(
            f"- [{summary['experiment']}]({folder}/report.md) — "
            + (f"{description}. " if description else "")
            + f"Runs: {runs_by_controller(summary)}. {headline(summary)}."
        )
    if len(lines) == 2:
        lines.append("No reports yet.")
    return atomic_write_text(root / "index.md", "\n".join(lines) + "\n")
