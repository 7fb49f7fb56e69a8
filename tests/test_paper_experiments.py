"""The paper's four experiments, run for their five seeds: Table 1-2 bands and scenario claims.

The bands live in ``fpfm_cli/data/paper.yaml`` next to the paper's values, written from the
paper and never tuned to pass. A band the simulation does not meet is marked ``xfail`` here
with the measured number, and the closing note and report.md say so.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from fpfm_cli import runner
from fpfm_cli.analysis.metrics import formation_timeline
from fpfm_cli.analysis.reference import load_paper_reference
from fpfm_cli.analysis.tables import band_check, table1, table2
from fpfm_cli.config import load_experiment

MAX_STUCK_S = 5.0  # no robot may be stuck (far from its target, not moving) longer than this
# Bands our simulation misses, with what it measured (5 seeds, default settings). They stay
# failures (strict xfail): if a change moves them into their band, this list must shrink.
KNOWN_MISSES: dict[tuple[str, str], str] = {}


def _run(name: str, out: Path) -> dict:
    exp = load_experiment(name)
    jobs = [runner.RunJob(exp, "fis", k, out / name) for k in range(1, exp.runs + 1)]
    results = runner.execute(jobs, workers=2)
    return runner.summary_record(exp, name, results) | {"out": out / name}


@pytest.fixture(scope="module")
def summaries(tmp_path_factory) -> dict[str, dict]:
    out = tmp_path_factory.mktemp("paper")
    names = ("narrow_passage", "close_obstacles", "local_minimum_line", "local_minimum_sine")
    return {name: _run(name, out) for name in names}


BANDS = load_paper_reference()["experiments"]["narrow_passage"]["bands"]


@pytest.mark.parametrize(
    ("statistic", "robot"),
    [
        pytest.param(s, r, marks=pytest.mark.xfail(reason=KNOWN_MISSES[(s, r)], strict=True))
        if (s, r) in KNOWN_MISSES else (s, r)
        for s, r in zip(BANDS["statistic"], BANDS["robot"], strict=True)
    ],
)  # fmt: skip
def test_narrow_passage_table_bands(summaries, statistic, robot):
    summary = summaries["narrow_passage"]
    checked = band_check(
        [table1(summary), table2(summary)], BANDS, summary["geometry"]["path_length"]
    )
    row = checked[(checked["statistic"] == statistic) & (checked["robot"] == robot)].iloc[0]
    assert row["low"] <= row["computed"] <= row["high"], (
        f"{statistic} {robot}: computed {row['computed']:.4f} outside [{row['low']:.4f}, "
        f"{row['high']:.4f}]"
    )


def _robots(summary: dict) -> pd.DataFrame:
    return pd.DataFrame([r | {"run": run["run"]} for run in summary["runs"] for r in run["robots"]])


@pytest.mark.parametrize(
    "name", ["narrow_passage", "close_obstacles", "local_minimum_line", "local_minimum_sine"]
)
def test_every_robot_passes_without_collision(summaries, name):
    robots = _robots(summaries[name])
    assert not robots["collided"].any()
    assert robots["success"].all()


@pytest.mark.parametrize(
    "name",
    [
        "narrow_passage",
        pytest.param("close_obstacles", marks=pytest.mark.xfail(strict=True, reason=(
            "measured: the robot that goes last waits up to 5.8 s (R3, run 3) for the gap"))),
        "local_minimum_line",
        pytest.param("local_minimum_sine", marks=pytest.mark.xfail(strict=True, reason=(
            "measured: a rear robot waits 5.0-6.4 s behind a post in 4 of 5 runs (per-beam"
            " perception: every reading within r_obs pushes)"))),
    ],
)  # fmt: skip
def test_no_robot_is_stuck_long(summaries, name):
    assert _robots(summaries[name])["longest_stuck"].max() <= MAX_STUCK_S


def _timelines(summary: dict) -> list[dict]:
    from fpfm_cli.analysis.metrics import MetricSettings

    settings = MetricSettings.model_validate(summary["settings"]["metrics"])
    return [
        formation_timeline(
            pd.read_csv(summary["out"] / run["trace"]), summary["geometry"], settings
        )
        for run in summary["runs"]
    ]


@pytest.mark.parametrize(
    "name",
    [
        pytest.param("narrow_passage", marks=pytest.mark.xfail(strict=True, reason=(
            "measured: closest pair 0.383-0.402 m, above 0.4 m in run 5: the start spreads the"
            " robots and the walls hold them apart"))),
        pytest.param("close_obstacles", marks=pytest.mark.xfail(strict=True, reason=(
            "measured: closest pair 0.35-0.415 m, above 0.4 m in run 2: the robots pass the gap"
            " one behind another but Eq. (3) keeps them ~0.38 m apart (tests/test_close_pairs"
            ".py; the paper's Figure 11: ~0.2 m)"))),
    ],
)  # fmt: skip
def test_formation_squeezes_then_is_regained(summaries, name):
    """Sections 5.1-5.2: distances drop well below r_form at the obstacles, then return."""
    r_form = summaries[name]["geometry"]["r_form"]
    for timeline in _timelines(summaries[name]):
        assert timeline["min_pair_distance"] < 0.8 * r_form
        assert timeline["regained_t"] is not None


def test_local_minimum_front_robot_goes_around_and_returns(summaries):
    """Section 5.3, Figure 13: the robot on the centre line detours around the post (its
    tracking error grows well past its steady value) and is back on its slot at the end."""
    summary = summaries["local_minimum_line"]
    for run in summary["runs"]:
        trace = pd.read_csv(summary["out"] / run["trace"])
        front = trace[(trace["robot"] == 1) & (trace["t"] > 20)]
        e_t = ((front.x - front.target_x) ** 2 + (front.y - front.target_y) ** 2) ** 0.5
        assert e_t.max() > 0.2
        assert e_t.iloc[-1] < 0.1
