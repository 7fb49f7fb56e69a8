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


def test_a_suite_sweep_pools_each_cell_over_the_worlds(tmp_path: Path) -> None:
    """Each cell's runs are its worlds' (world, seed) runs: the cell at the family's own
    setting gives, world by world and seed by seed, the world's runs alone."""
    from fpfm_cli.experiment.controllers import pfm
    from fpfm_cli.results.statistics import run_statistics
    from fpfm_cli.studies.sweep import sweep

    spec = _short(tmp_path)
    chosen = plan(spec, 3, "fis", runs=2)
    own = pfm(chosen.experiments[0]).r_obs
    vary = [f"controller.r_obs={own},{own + 0.1}"]
    done = sweep(None, vary, "fis", runs=2, out=tmp_path / "o", engine=engines.Inline(),
                 suite=f"{spec}:3")  # fmt: skip
    folder = tmp_path / "o" / "worlds" / "short" / f"{done.folder.name}"
    assert done.folder == folder and done.folder.name.endswith("-3worlds")
    rows = pd.read_csv(folder / "sweep_runs.csv")
    assert len(rows) == 2 * 3 * 2 and rows["run"].nunique() == 6  # cells × worlds × seeds
    success = done.table[done.table["measure"] == "success"]
    assert list(success["runs"]) == [6, 6]
    mine = rows[rows["controller.r_obs"] == own]
    for exp, world in zip(chosen.experiments, chosen.worlds, strict=True):
        for k in (1, 2):  # the world's own run k, alone, as fpfm sweep tabulates a run
            alone = run_statistics(engines.run(engines.Inline(), [RunJob(exp, "fis", k, None)])[0])
            got = mine[(mine["world"] == world.name) & (mine["run"] % 2 == k % 2)].iloc[0]
            for name in ("stuck_time", "avg_E_t", "success"):
                assert got[name] == pytest.approx(alone[name]), (world.name, k, name)
    assert "3 worlds of the family `short` × 2 seeds each" in (folder / "sweep.md").read_text()
    again = sweep(None, vary, "fis", runs=2, out=tmp_path / "o", engine=engines.Inline(),
                  suite=f"{spec}:3")  # fmt: skip
    assert again.ran == 0 and again.plan.store.kept == 2 * 3  # resumed per world cell


def test_a_suite_robustness_study_decides_its_defaults_as_the_suite_does(
    tmp_path: Path, write_yaml
) -> None:
    from fpfm_cli.analysis.compare import is_difference
    from fpfm_cli.studies import robustness as rb

    spec = _short(tmp_path)
    choices = write_yaml(
        {
            "choices": [{"name": "r_tar", "reason": "free", "vary": ["controller.r_tar=0.2"]}],
            "figure_measure": {"default": "stuck_time"},
        },
        "c.yaml",
    )
    done = rb.robustness(None, runs=1, joint=0, out=tmp_path / "o", engine=engines.Inline(),
                         choices_file=choices, suite=f"{spec}:3")  # fmt: skip
    assert done.folder == tmp_path / "o" / "worlds" / "short" / "robustness"
    assert done.plan.runs == 2 * 2 * 3  # universes × controllers × worlds × 1 seed
    defaults = done.frame[done.frame["universe"] == 0].reset_index(drop=True)
    compared = perform(plan(spec, 3, "fis,fixed", runs=1), engines.Inline()).compared
    expected = compared[is_difference(compared)].reset_index(drop=True)
    for column in ("measure", "n", "outcome", "verdict"):
        assert list(defaults[column]) == list(expected[column]), column
    for a, b in zip(defaults["mean"], expected["mean"], strict=True):
        assert (pd.isna(a) and pd.isna(b)) or a == pytest.approx(b)
    text = (done.folder / "robustness.md").read_text()
    assert "3 pairs (the family's first 3 worlds × 1 seed each" in text


@pytest.mark.parametrize(
    ("command", "words"),
    [
        (["sweep", "narrow_passage", "--suite", "narrow_passage:2", "--vary", "dt=0.1"],
         "drop the experiment FILE"),
        (["sweep", "--vary", "dt=0.1"], "give an experiment FILE, or --suite"),
        (["sweep", "--suite", "narrow_passage:2", "--vary", "controller.kind=fis,fixed"],
         "not with --vary controller.kind"),
        (["robustness"], "give an experiment FILE, or --suite"),
        (["robustness", "narrow_passage", "--suite", "narrow_passage:2"],
         "drop the experiment FILE"),
    ],
)  # fmt: skip
def test_suite_options_are_one_line_when_misused(cli, tmp_path, command, words) -> None:
    result = cli(*command, "--out", tmp_path)
    assert result.exit_code == 2 and words in result.output, result.output
    assert len(result.output.strip().splitlines()) == 1
