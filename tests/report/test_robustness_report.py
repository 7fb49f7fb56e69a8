"""robustness.md and the specification curve from a made-up verdict frame: units on the axes,
one legend entry per meaning, the dot matrix marking exactly the alternatives of each
universe, the universes in the order of their differences, and the stability counts."""

from __future__ import annotations

import pandas as pd

from fpfm_cli.report import robustness_report as rr

CHOICES = (
    rr.ChoiceRow("r_tar", ("controller.r_tar",), "0.3", ("0.2", "0.4"), "why r_tar"),
    rr.ChoiceRow("perception", ("controller.perception.model",), "per_beam", ("grouped",), "why"),
)
UNIVERSES = [  # number, kind, r_tar, perception, mean difference, verdict
    (0, "defaults", "", "", -1.0, "supported"),
    (1, "one at a time", "0.2", "", 0.5, "inconclusive"),
    (2, "one at a time", "0.4", "", -3.0, "supported"),
    (3, "one at a time", "", "grouped", 2.0, "not supported"),
    (4, "joint", "0.4", "grouped", -0.2, "inconclusive"),
]


def _frame(measure: str = "stuck_time") -> pd.DataFrame:
    rows = []
    for number, kind, r_tar, perception, mean, verdict in UNIVERSES:
        text = "; ".join(
            f"{c} = {v}" for c, v in (("r_tar", r_tar), ("perception", perception)) if v
        )
        for name, decides in ((measure, True), ("avg_E_t", False)):
            rows.append(
                {
                    "universe": number,
                    "kind": kind,
                    "universe_text": text or "defaults",
                    "r_tar": r_tar,
                    "perception": perception,
                    "label": "FIS − fixed gains",
                    "measure": name,
                    "n": 20,
                    "mean": mean,
                    "ci_low": mean - 0.5,
                    "ci_high": mean + 0.5,
                    "margin": 1.0,
                    "outcome": "better" if mean < 0 else "worse",
                    "decides": decides,
                    "verdict": verdict,
                }
            )
    return pd.DataFrame(rows)


def _study(measure: str = "stuck_time") -> rr.Study:
    return rr.Study("mini", "mini.yaml", 20, 2020, 0, CHOICES, measure, "choices.yaml")


def test_the_curve_has_units_one_legend_entry_each_and_the_choices_beneath():
    fig = rr.plot_curve(_study(), _frame())
    top, bottom = fig.axes
    assert "stuck time [s]" in top.get_ylabel() and "FIS − fixed gains" in top.get_ylabel()
    assert "mini" in top.get_title() and "20 pairs" in top.get_title()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert len(legends) == 1
    labels = [t.get_text() for t in legends[0].get_texts()]
    assert len(labels) == len(set(labels))
    assert {"claim supported", "claim not supported", "claim inconclusive", "the defaults"} <= set(
        labels
    )
    order = [u for u, *_ in sorted(UNIVERSES, key=lambda u: u[4])]  # sorted by the difference
    assert [t.get_text() for t in bottom.get_xticklabels()] == [str(u) for u in order]
    rows = [t.get_text() for t in bottom.get_yticklabels()]
    assert rows == ["r_tar = 0.2", "r_tar = 0.4", "perception = grouped"]
    used = {  # the black dots: (column, row)
        (int(x), int(y))
        for line in bottom.get_lines()
        if line.get_color() == "black"
        for x, y in zip(line.get_xdata(), line.get_ydata(), strict=True)
    }
    expected = {
        (order.index(u), rows.index(f"{c} = {v}"))
        for u, _, r_tar, perception, *_ in UNIVERSES
        for c, v in (("r_tar", r_tar), ("perception", perception))
        if v
    }
    assert used == expected
    means = sorted(u[4] for u in UNIVERSES)
    points = [
        (int(x), float(y))
        for line in top.get_lines()
        if line.get_marker() == "o"
        for x, y in zip(*line.get_data(), strict=True)
    ]
    assert len(points) == len(UNIVERSES) + 1  # each universe, and the ring round the defaults
    assert all(y == means[x] for x, y in points)


def test_a_rate_is_drawn_as_a_fraction():
    fig = rr.plot_curve(_study("success"), _frame("success"))
    assert "[fraction]" in fig.axes[0].get_ylabel()


def test_stability_counts_each_verdict_by_kind():
    frame = _frame()
    assert rr.stability(frame) == {"supported": 2, "not supported": 1, "inconclusive": 2}
    assert rr.stability(frame, ["one at a time"]) == {
        "supported": 1,
        "not supported": 1,
        "inconclusive": 1,
    }
    assert rr.stability_text(frame) == (
        "supported in 2 of 5 universes (not supported in 1, inconclusive in 2)"
    )


def test_the_markdown_gives_the_stability_the_universes_in_order_and_the_reasons():
    text = rr.robustness_markdown(_study(), _frame())
    assert "**The claim is supported in 2 of 5 universes" in text
    assert "- the defaults: supported" in text
    assert "- one choice at a time: supported in 1 of 3 universes" in text
    table = [line for line in text.splitlines() if line.startswith("| ") and "universe" not in line]
    numbers = [int(line.split("|")[1]) for line in table[: len(UNIVERSES)]]
    assert numbers == [u for u, *_ in sorted(UNIVERSES, key=lambda u: u[4])]
    assert "| r_tar | `controller.r_tar` | 0.3 | 0.2, 0.4 | why r_tar |" in text
    assert "`choices.yaml`" in text and "![specification curve](robustness.png)" in text
