"""Suites: worlds × seeds × controllers, paired by world and seed, the same on every engine."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from fpfm_cli.analysis.compare import ALL, per_run
from fpfm_cli.experiment.difficulty import NAMES
from fpfm_cli.runs import engines
from fpfm_cli.runs.runner import RunJob
from fpfm_cli.studies.suite import perform, plan


def _short(tmp_path: Path, worlds: int = 3) -> Path:
    """The line family with 20 s runs (short work for the tests)."""
    spec = tmp_path / "short.yaml"
    base = tmp_path / "base.yaml"
    text = Path("experiments/local_minimum_line.yaml").read_text()
    base.write_text(text.replace("duration: 120", "duration: 20"))
    spec.write_text(
        "name: short\nbase: base.yaml\nclaim: local_minimum_line\nseed: 7\n"
        "posts: {count: 1, at: {uniform: [1.0, 1.5]}, radius: {uniform: [0.08, 0.12]}}\n"
        "clutter: {density: 0.3, radius: 0.08, clear: 0.45}\n"
    )
    return spec


def test_suite_pairs_by_world_and_seed(tmp_path: Path) -> None:
    chosen = plan(_short(tmp_path), 3, "fis,fixed", runs=2)
    done = perform(chosen, engines.Inline())
    frame = done.frame
    assert len(frame) == 3 * 2 * 2
    assert set(frame.columns) >= {"world", "controller", "run", "pair", *ALL, *NAMES}
    # each (world, seed) is one pair: both controllers have it
    assert (frame.groupby("pair")["controller"].nunique() == 2).all()
    assert frame["pair"].nunique() == 6
    # each row is its run alone: the same job simulated by itself gives the same measures
    exp = chosen.experiments[1]
    alone = engines.run(engines.Inline(), [RunJob(exp, "fixed", 2, None)])[0]
    row = frame[(frame["world"] == chosen.worlds[1].name) & (frame["controller"] == "fixed")]
    row = row[row["run"] == 2].iloc[0]
    for m in ALL:
        value = per_run(alone, m)
        assert (pd.isna(row[m]) and value is None) or row[m] == pytest.approx(value)
    # descriptors are the world's
    assert row["narrowest_gap"] == chosen.worlds[1].descriptors["narrowest_gap"]
    verdicts = done.verdicts
    assert list(verdicts["difference"]) == ["fis-fixed"]
    assert verdicts["pairs"].iloc[0] == 6
    assert verdicts["claim"].iloc[0] == "escape local minima"
    assert len(done.per_world()) == 3 * 2
    names = [p.name for p in done.write(tmp_path / "out")]
    assert names == ["suite.csv", "suite_compare.csv", "suite_claims.csv"]


def test_suite_same_on_the_pool(tmp_path: Path) -> None:
    chosen = plan(_short(tmp_path), 2, "fis,fixed", runs=1)
    inline = perform(chosen, engines.Inline()).frame
    pooled = perform(chosen, engines.Pool(2)).frame
    pd.testing.assert_frame_equal(inline, pooled)
