"""``tune.md`` and the Pareto figure of ``fpfm tune``: the tuned FIS, the hand-made FIS and the
tuned fixed gains re-scored on held-out seeds, each measure's mean with its 95 % interval
(:mod:`fpfm_cli.analysis.stats`), and the paired difference tuned FIS − tuned fixed gains."""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from fpfm_cli.analysis import stats
from fpfm_cli.analysis.compare import ALL, per_run
from fpfm_cli.report.compare_report import p_text
from fpfm_cli.report.markdown import markdown_table
from fpfm_cli.runtime.files import atomic_savefig, atomic_write, atomic_write_text
from fpfm_cli.runtime.text import counted

MEASURES = ("avg_E_t", "avg_E_f", "stuck_time", "longest_stuck", "success", "collision")

Runs = dict[str, list[dict[str, Any]]]  # scenario → runs (each with its "run" number)


def _values(runs_by_scenario: Runs, measure: str) -> list[float]:
    """One value per run, scenario by scenario in order (pairs line up across controllers)."""
    values = [per_run(run, measure) for runs in runs_by_scenario.values() for run in runs]
    return cast(list[float], values)  # tune's measures are defined for every run


def interval(values: list[float], measure: str) -> stats.Interval:
    """Mean with its 95 % interval: Wilson for 0/1 counts, BCa bootstrap otherwise."""
    if measure == "collision":
        return stats.proportion_interval(round(sum(values)), len(values))
    return stats.mean_interval(values)


def heldout_table(results: dict[str, Runs]) -> pd.DataFrame:
    """Per scenario and, of several, over all of them (named), per controller: each measure as
    mean [low, high]."""
    rows = []
    scenarios = list(next(iter(results.values())))
    every = f"all: {', '.join(scenarios)}"
    for scope in scenarios + ([every] if len(scenarios) > 1 else []):
        for label, runs in results.items():
            chosen = runs if scope == every else {scope: runs[scope]}
            row = {"scenario": scope, "controller": label}
            for m in MEASURES:
                row[ALL[m].heading] = interval(_values(chosen, m), m).text(ALL[m].decimals)
            rows.append(row)
    return pd.DataFrame(rows)


def difference_table(a: Runs, b: Runs) -> pd.DataFrame:
    """Paired (same scenario, same seed) differences a − b over all runs: mean [interval],
    the Wilcoxon signed-rank p (written as compare.md writes its p-values)."""
    rows = []
    for m in MEASURES[:4]:
        pair = stats.paired(_values(a, m), _values(b, m))
        rows.append(
            {
                "measure": ALL[m].heading,
                "difference": pair.difference.text(ALL[m].decimals, sign=True),
                "Wilcoxon": p_text(pair.p_value),
            }
        )
    return pd.DataFrame(rows)


def _plain_log_axis(axis: Any) -> None:
    """Log-axis tick labels as plain numbers (0.2, 0.5, 1, 2), the minor ones unlabelled."""
    axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def plot_pareto(
    trials: dict[str, list[dict[str, float]]], fronts: dict[str, list[dict[str, float]]]
) -> Figure:
    """avg E_t against stuck time of every trial (colour: avg E_f), one marker per study; the
    feasible Pareto front (on avg E_t, avg E_f, stuck time) ringed. Both axes logarithmic; a
    stuck time of 0 s is drawn at the axis' floor (marked in the axis label)."""
    fig = Figure(figsize=(7.5, 5.0), layout="constrained")
    ax = fig.subplots()
    markers = dict(zip(trials, "o^sD", strict=False))
    values = [t["avg_E_f"] for ts in trials.values() for t in ts]
    stuck = [t["stuck_time"] for ts in trials.values() for t in ts]
    floor = min([s for s in stuck if s > 0] or [1.0]) / 2
    image = None
    handles = []
    for label, ts in trials.items():
        image = ax.scatter(
            [t["avg_E_t"] for t in ts],
            [max(t["stuck_time"], floor) for t in ts],
            c=[t["avg_E_f"] for t in ts],
            cmap="viridis",
            vmin=min(values),
            vmax=max(values),
            marker=markers[label],
            alpha=0.8,
        )
        front = fronts[label]
        ax.scatter(
            [t["avg_E_t"] for t in front],
            [max(t["stuck_time"], floor) for t in front],
            facecolors="none",
            edgecolors="red",
            s=120,
            marker=markers[label],
        )
        marker = markers[label]
        study = f"{label} ({counted(len(ts), 'trial')})"
        handles.append(Line2D([], [], color="grey", marker=marker, ls="none", label=study))
        handles.append(
            Line2D(
                [],
                [],
                marker=marker,
                ls="none",
                markerfacecolor="none",
                markeredgecolor="red",
                markersize=11,
                label=f"{label}: Pareto front",
            )
        )
    assert image is not None  # at least one controller's trials
    fig.colorbar(image, ax=ax, label="avg E_f objective [m]")
    ax.set(
        xlabel="avg E_t objective [m]",
        ylabel=f"stuck time objective [s] (0 s drawn at {floor:.2g} s)",
        title="fpfm tune: objectives ½ (mean over scenarios + worst scenario)",
    )
    ax.set_xscale("log")
    ax.set_yscale("log")
    _plain_log_axis(ax.xaxis)
    _plain_log_axis(ax.yaxis)
    ax.margins(0.08)
    ax.grid(alpha=0.3, which="both")
    ax.legend(handles=handles, frameon=False, fontsize="small")
    return fig


def heldout_sections(what: str, paired_by: str, results: dict[str, Runs]) -> list[str]:
    """tune.md's sections of one re-scoring (held-out ``what``: seeds, worlds): the table of
    each controller (labels of ``results``: tuned FIS, hand-made FIS, tuned fixed gains) and the
    paired differences tuned FIS − tuned fixed gains and tuned FIS − hand-made FIS."""
    tuned, hand, fixed = results.values()
    return [
        f"## Held-out {what}",
        "",
        "Each run's value is its worst robot's; mean [95 % interval] over the runs "
        "(BCa bootstrap; runs with a contact: Wilson).",
        "",
        markdown_table(heldout_table(results), index=False),
        f"## Tuned FIS − tuned fixed gains, held-out {what} (paired by {paired_by})",
        "",
        markdown_table(difference_table(tuned, fixed), index=False),
        f"## Tuned FIS − hand-made FIS, held-out {what} (paired by {paired_by})",
        "",
        markdown_table(difference_table(tuned, hand), index=False),
    ]


def tune_markdown(header: list[str], sections: list[str]) -> str:
    """The whole ``tune.md``: the header, the re-scorings' sections, the Pareto figure."""
    return "\n".join([*header, "", *sections, "## Trials", "", "![Pareto front](pareto.png)", ""])


def write_table(path: Path, table: pd.DataFrame) -> Path:
    """A held-out table as CSV (``heldout.csv``, ``heldout_worlds.csv``)."""
    return atomic_write(path, lambda fh: table.to_csv(fh, index=False))


def write_tune(out: Path, text: str, heldout: pd.DataFrame, figure: Figure) -> list[Path]:
    """Write tune.md, heldout.csv and pareto.png into ``out``."""
    return [
        write_table(out / "heldout.csv", heldout),
        atomic_savefig(figure, out / "pareto.png", dpi=130),
        atomic_write_text(out / "tune.md", text),
    ]
