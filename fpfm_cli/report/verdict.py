"""report.md's verdict: what each controller did (arrivals, contacts, stalls, E_f regained)."""

from __future__ import annotations

from typing import Any

import pandas as pd

from fpfm_cli.analysis import tables
from fpfm_cli.analysis.paper_values import load_paper_reference
from fpfm_cli.report.inputs import Results
from fpfm_cli.report.markdown import markdown_table


def _extreme(found: list[tuple[float | None, str]], pick: Any, unit: str, decimals: int = 4) -> str:
    """The ``pick`` (min or max) of (value, where) pairs as "value unit (where)"; "—" if none."""
    defined = [(value, where) for value, where in found if value is not None]
    if not defined:
        return "—"
    value, where = pick(defined, key=lambda item: item[0])
    return f"{value:.{decimals}f} {unit} ({where})"


def _mean(values: list[float | None], unit: str, decimals: int, none: str = "—") -> str:
    defined = [v for v in values if v is not None]
    return f"{sum(defined) / len(defined):.{decimals}f} {unit}" if defined else none


def _regained(timeline: dict[str, Any]) -> str:
    if timeline["regained_t"] is None:
        return "not regained"
    if timeline["regained_t"] == timeline["min_pair_t"]:
        return "never lost"
    return f"{timeline['regained_t']:.1f} s"


def _verdict(exp: Results, controller: str) -> dict[str, str]:
    """The scenario facts of one controller over its runs: safety, formation, progress."""
    runs = tables.controller_runs(exp.summary, controller)
    robots = [(run["run"], stats) for run in runs for stats in run["robots"]]
    timelines = {run["run"]: exp.timelines[controller, run["run"]] for run in runs}
    located = [(f"run {r}, R{s['robot']}", s) for r, s in robots]
    ids = sorted({s["robot"] for _, s in robots})
    collided_runs = sum(any(s["collided"] for s in run["robots"]) for run in runs)
    arrivals = [s["arrival_time"] for _, s in robots if s["arrival_time"] is not None]
    longest = max(s["longest_stuck"] for _, s in robots)
    paper = load_paper_reference()["figure_values"].get(exp.summary["experiment"], {})
    gated = [s["passed_gates"] for _, s in robots if s.get("passed_gates") is not None]
    pair_minima = [tl["min_pair_distance"] for tl in timelines.values()]
    facts = {
        "runs with a contact": f"{collided_runs} of {len(runs)}",
        "robot-runs with a contact (steps)": f"{sum(s['collided'] for _, s in robots)} of "
        f"{len(robots)} ({sum(s['collision_steps'] for _, s in robots)})",
        "min body clearance": _extreme([(s["min_clearance"], w) for w, s in located], min, "m"),
        "min pairwise distance": _extreme(
            [
                (
                    tl["min_pair_distance"],
                    f"run {r}, {tl['min_pair']} at t = {tl['min_pair_t']:.1f} s",
                )
                for r, tl in timelines.items()
                if tl["min_pair_t"] is not None
            ],
            min,
            "m",
        )
        + (
            f"; mean over runs {_mean(pair_minima, 'm', 3)}; paper {paper['min_pair_distance']} m"
            if "min_pair_distance" in paper
            else ""
        ),
        "formation regained after the closest approach": "; ".join(
            f"run {r}: {_regained(tl)}" for r, tl in timelines.items()
        ),
        "time in formation (mean over runs)": _mean(
            [
                None if tl["fraction_in_formation"] is None else 100 * tl["fraction_in_formation"]
                for tl in timelines.values()
            ],
            "%",
            2,
        ),
        "longest stuck episode": "none"
        if longest == 0
        else _extreme([(s["longest_stuck"], w) for w, s in located], max, "s", 1),
        "passed through the gates (metrics.gates)": f"{sum(gated)} of {len(gated)} robot-runs"
        if gated
        else None,
        "success (arrived, no contact, through the gates)": ", ".join(
            f"R{i} {sum(s['success'] for _, s in robots if s['robot'] == i)}/{len(runs)}"
            for i in ids
        ),
        "arrival time (min–max)": f"{min(arrivals):.1f}–{max(arrivals):.1f} s"
        if arrivals
        else "never",
        "ω reversals (mean over robot-runs)": _mean(
            [s["omega_reversals_per_s"] for _, s in robots], "/s", 3
        ),
        "mean |Δθ| per step near obstacles": _mean(
            [s["dheading_near_obstacles"] for _, s in robots],
            "rad",
            4,
            none="never near an obstacle",
        ),
    }
    return {key: value for key, value in facts.items() if value is not None}


def verdict_section(exp: Results) -> list[str]:
    frame = pd.DataFrame({f"`{c}`": _verdict(exp, c) for c in tables.controllers(exp.summary)})
    return [
        "## Scenario verdict",
        "",
        "All controllers, all runs. Formation is regained at the first time after the "
        "closest approach of two robots from which every robot's E_f stays below "
        f'{exp.settings.regain_tolerance} m to the end of the run ("never lost": below it '
        "from the closest approach on).",
        "",
        markdown_table(frame),
    ]
