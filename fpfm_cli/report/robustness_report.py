"""robustness.md, robustness.csv and the specification curve of ``fpfm robustness``, from the
verdict of each universe (:mod:`fpfm_cli.studies.robustness`).

Definitions:

- ``robustness.csv``: one row per universe × measure: the universe's number, how it was chosen
  (``defaults``, ``one at a time``, ``joint``), its choices (one column per free choice: the
  alternative, empty at the default), then ``fpfm compare``'s paired-difference row of that
  measure (compare.csv's columns: the mean of the per-seed differences with its 95 %
  interval, the margin, the paired t-test's p, the outcome, whether it decides the claim, and the
  claim's verdict in that universe).
- ``robustness.png``, the specification curve (Simonsohn, Simmons & Nelson 2020): above, each
  universe's mean difference of one measure (:attr:`Study.measure`) with its 95 % interval,
  sorted, coloured by the universe's verdict, the measure's equivalence margin shaded; below,
  a dot matrix of the alternatives each universe sets (a column per universe, a row per
  alternative).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from fpfm_cli.analysis.compare import ALL, claim_of
from fpfm_cli.analysis.stats import VERDICTS, Interval
from fpfm_cli.report.markdown import markdown_table
from fpfm_cli.report.sweep_report import Worlds
from fpfm_cli.runtime.files import atomic_savefig, atomic_write, atomic_write_text
from fpfm_cli.runtime.text import counted, escape

FIGURE = "robustness.png"
COLOURS = {"supported": "tab:green", "not supported": "tab:red", "inconclusive": "tab:gray"}
KINDS = ("defaults", "one at a time", "joint")


@dataclass(frozen=True)
class ChoiceRow:
    """A free choice as the report lists it."""

    name: str
    paths: tuple[str, ...]
    default: str
    alternatives: tuple[str, ...]
    reason: str


@dataclass(frozen=True)
class Study:
    """What the report says besides the verdicts: the experiment and where it came from, the
    seeds (``runs`` pairs from base ``seed``), the joint sample's seed, the choices, the
    measure of the figure and the file the choices came from."""

    experiment: str
    source: str
    runs: int
    seed: int
    joint_seed: int
    choices: tuple[ChoiceRow, ...]
    measure: str
    choices_file: str
    worlds: Worlds | None = None  # a study over a family's worlds: runs are (world, seed) pairs


def universe_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per universe of ``robustness.csv``'s frame: number, kind, text and verdict."""
    columns = ["universe", "kind", "universe_text", "verdict"]
    return frame.drop_duplicates("universe")[columns].reset_index(drop=True)


def stability(frame: pd.DataFrame, kinds: Sequence[str] = KINDS) -> dict[str, int]:
    """How many universes of ``kinds`` end in each verdict (every verdict, 0 if none)."""
    found = universe_rows(frame)
    found = found[found["kind"].isin(kinds)]
    return {v: int((found["verdict"] == v).sum()) for v in VERDICTS}


def stability_text(frame: pd.DataFrame, kinds: Sequence[str] = KINDS) -> str:
    """``supported in 12 of 26 universes (not supported in 3, inconclusive in 11)``."""
    counts = stability(frame, kinds)
    total = sum(counts.values())
    rest = ", ".join(f"{v} in {counts[v]}" for v in VERDICTS[1:])
    return f"supported in {counts['supported']} of {counted(total, 'universe')} ({rest})"


def _heading(measure: str) -> str:
    """``stuck time [s]``; a rate's unit is a fraction."""
    m = ALL[measure]
    return f"{m.label} [{m.unit or 'fraction'}]"


def _of(frame: pd.DataFrame, measure: str) -> pd.DataFrame:
    return frame[frame["measure"] == measure]


def _sorted(frame: pd.DataFrame, measure: str) -> pd.DataFrame:
    """The figure's universes: ``measure``'s rows sorted by the mean difference."""
    return _of(frame, measure).sort_values(["mean", "universe"], kind="stable")


def plot_curve(study: Study, frame: pd.DataFrame) -> Figure:
    """The specification curve of :attr:`Study.measure` (module docstring)."""
    rows = _sorted(frame, study.measure).reset_index(drop=True)
    alternatives = [(c.name, a) for c in study.choices for a in c.alternatives]
    n = len(rows)
    fig = Figure(figsize=(max(7.0, 2.5 + 0.28 * n), 4.2 + 0.22 * len(alternatives)))
    fig.set_layout_engine("constrained")
    top, bottom = fig.subplots(
        2, 1, sharex=True, height_ratios=[3.0, max(1.0, 0.22 * len(alternatives))]
    )
    measure = ALL[study.measure]
    margin = float(rows["margin"].iloc[0])
    top.axhspan(
        -margin, margin, color="tab:blue", alpha=0.12, label=f"equivalence margin ±{margin:g}"
    )
    top.axhline(0.0, color="black", lw=0.8)
    for verdict in VERDICTS:
        part = rows[rows["verdict"] == verdict]
        if part.empty:
            continue
        top.errorbar(
            part.index,
            part["mean"],
            yerr=[part["mean"] - part["ci_low"], part["ci_high"] - part["mean"]],
            fmt="o",
            ms=5,
            capsize=2,
            color=COLOURS[verdict],
            label=f"claim {verdict}",
        )
    default = rows.index[rows["kind"] == "defaults"]
    if len(default):
        top.plot(
            default, rows.loc[default, "mean"], "o", ms=11, mfc="none", mec="black",
            label="the defaults",
        )  # fmt: skip
    better = "higher" if measure.higher_is_better else "lower"
    label = str(rows["label"].iloc[0])
    subject = label.split(" − ")[0]
    top.set_ylabel(f"{label}:\n{_heading(study.measure)}\n({better}: {subject} better)")
    top.set_title(
        f"{study.experiment}: {label} across the reconstruction's free choices\n"
        f"{counted(study.runs, 'pair')} per universe (base seed {study.seed}), "
        f"{counted(n, 'universe')} sorted by the difference; 95 % intervals",
        fontsize=10,
    )
    top.legend(loc="best", fontsize=8)
    top.grid(axis="y", alpha=0.3)
    for y, (choice, alternative) in enumerate(alternatives):
        used = [
            k for k, r in rows.iterrows() if r.get(choice, "") == alternative
        ]  # the universes setting this alternative
        bottom.plot(range(n), [y] * n, "o", ms=3, color="0.85")
        bottom.plot(used, [y] * len(used), "o", ms=5, color="black")
    bottom.set_yticks(range(len(alternatives)), [f"{c} = {a}" for c, a in alternatives], fontsize=8)
    bottom.set_ylim(len(alternatives) - 0.5, -0.5)
    bottom.set_xlabel("universe (number below), sorted by the mean difference")
    bottom.set_xticks(range(n), [str(u) for u in rows["universe"]], fontsize=7)
    return fig


def _universe_table(study: Study, frame: pd.DataFrame) -> str:
    """A row per universe in the figure's order: kind, choices, verdict, the figure's measure
    and the outcome of each deciding measure."""
    main = _sorted(frame, study.measure)
    out = []
    for _, row in main.iterrows():
        deciding = frame[(frame["universe"] == row["universe"]) & frame["decides"].astype(bool)]
        ci = Interval(int(row["n"]), row["mean"], row["ci_low"], row["ci_high"])
        out.append(
            {
                "universe": int(row["universe"]),
                "kind": row["kind"],
                "choices": row["universe_text"],
                "verdict": f"**{row['verdict']}**",
                f"Δ {_heading(study.measure)}": ci.text(ALL[study.measure].decimals, sign=True),
                "decided by": "; ".join(
                    f"{m} {o}"
                    for m, o in zip(deciding["measure"], deciding["outcome"], strict=True)
                ),
            }
        )
    return markdown_table(pd.DataFrame(out), index=False)


def _choices_table(study: Study) -> str:
    rows = [
        {
            "choice": c.name,
            "paths": ", ".join(f"`{p}`" for p in c.paths),
            "default": c.default,
            "alternatives": ", ".join(c.alternatives) or "— (the default)",
            "why": c.reason,
        }
        for c in study.choices
    ]
    return markdown_table(pd.DataFrame(rows), index=False)


def robustness_markdown(study: Study, frame: pd.DataFrame) -> str:
    """robustness.md: the claim, its stability over the universes, the figure and the tables."""
    label = str(frame["label"].iloc[0])
    defaults = universe_rows(frame)
    default = defaults.loc[defaults["kind"] == "defaults", "verdict"]
    worlds = study.worlds
    seeds = f"{counted(study.runs, 'seed')} (runs 1–{study.runs}, base seed {study.seed})"
    if worlds is not None:
        seeds = (
            f"{counted(study.runs, 'pair')} (the family's first {counted(worlds.count, 'world')} "
            f"× {counted(study.runs // worlds.count, 'seed')} each, base seed {study.seed}, "
            "paired by world and seed)"
        )
    claim = claim_of(study.experiment if worlds is None else worlds.claim)
    lines = [
        f"# Robustness: {escape(study.experiment)}",
        "",
        f"Claim: *{claim.text}*, {label} on the same {seeds} in each "
        f"universe of the reconstruction's free choices, decided in each as `fpfm compare` "
        f"decides it (docs/statistics.md). Source: `{escape(study.source)}`.",
        "",
        f"**The claim is {stability_text(frame)}.**",
        "",
        f"- the defaults: {default.iloc[0] if len(default) else '—'}",
        f"- one choice at a time: {stability_text(frame, ['one at a time'])}",
        f"- joint (sampled with seed {study.joint_seed}): {stability_text(frame, ['joint'])}",
        "",
        f"![specification curve]({FIGURE})",
        "",
        f"## Universes, sorted by the difference of {_heading(study.measure)}",
        "",
        "Differences are the first controller minus the baseline, mean of the per-seed "
        "differences [95 % interval]; *decided by* gives the outcome of each measure that "
        "decides the claim.",
        "",
        _universe_table(study, frame),
        "## The free choices",
        "",
        "Each alternative alone, and jointly in the sampled universes "
        f"(`{escape(study.choices_file)}`; docs/robustness.md).",
        "",
        _choices_table(study),
    ]
    return "\n".join(lines)


def write_robustness(folder: Path, study: Study, frame: pd.DataFrame) -> list[Path]:
    """Write robustness.csv, robustness.png and robustness.md into ``folder``; return them."""
    folder = Path(folder)
    return [
        atomic_write(folder / "robustness.csv", lambda fh: frame.to_csv(fh, index=False)),
        atomic_savefig(plot_curve(study, frame), folder / FIGURE, dpi=130),
        atomic_write_text(folder / "robustness.md", robustness_markdown(study, frame)),
    ]
