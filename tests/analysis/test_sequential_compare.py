"""fpfm compare's design (analysis.compare.decide on design.Design): its type I error at the
null by simulation, Holm's step-down at a look against a hand computation, and compare end to
end at a tiny size: a claim decided at the first look stops, an undecided one runs the next
block, a rerun reuses the stored runs, a changed design is refused."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import MINIMAL
from scipy import stats as sps

from fpfm_cli.analysis import compare, design
from fpfm_cli.analysis.compare import Claim, decide
from fpfm_cli.analysis.design import Design
from fpfm_cli.experiment.controllers import CONTROLLERS, ControllerEntry
from fpfm_cli.runs.engines import Inline
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.studies.compare import compare as compare_study
from fpfm_cli.studies.compare import design_of


def test_the_designs_type_i_error_at_the_null_is_at_most_alpha() -> None:
    # three deciding measures, no true difference: a verdict resting on a rejection (better or
    # worse on some measure at some look) is a type I error of the family
    claim, chosen = Claim("x", ("success", "stuck_time", "avg_E_t")), Design(20, 80)
    rng, sims, errors = np.random.default_rng(23), 2000, 0
    for _ in range(sims):
        values = [{k: dict(enumerate(rng.normal(size=80), start=1)) for k in claim.measures}
                  for _ in range(2)]  # fmt: skip
        looks = decide(claim, values[0], values[1], chosen).looks
        errors += any(t.outcome in ("better", "worse") for look in looks
                      for t in look.tests.values())  # fmt: skip
    rate = errors / sims
    # at most alpha, up to the simulation's error (one-sided 99 %: 2.33 standard errors)
    assert rate <= chosen.alpha + 2.33 * math.sqrt(chosen.alpha * (1 - chosen.alpha) / sims)
    assert rate > 0.01  # and not a design that never rejects


def test_holm_at_a_fixed_look_is_holms_step_down() -> None:
    # one look: the step's level is exactly alpha / (m - j + 1); p sorted 0.005, 0.01, 0.03,
    # 0.04 against 0.0125, 0.01667, 0.025: the first two rejected, then it stops
    p = [0.01, 0.04, 0.03, 0.005]
    fixed = Design.fixed(20)
    levels = design.holm_levels(p, fixed, 1)
    np.testing.assert_allclose(levels, [0.05 / 3, 0.05 / 1, 0.05 / 2, 0.05 / 4])
    assert design.holm_rejected(p, levels).tolist() == [True, False, False, True]
    # the same as rejecting where Holm's adjusted p <= alpha (adjusted 0.03, 0.06, 0.06, 0.02)
    assert (design.holm(p) <= 0.05).tolist() == [True, False, False, True]


def test_holm_at_a_later_look_uses_the_boundaries_spent_at_alpha_over_r() -> None:
    chosen = Design(20, 80)
    levels = design.holm_levels([0.001, 0.2], chosen, 2)
    bounds = design.spending_boundaries(4, 0.025)  # the smallest p of two: alpha / 2
    assert levels[0] == pytest.approx(2 * sps.norm.sf(bounds[1]))
    assert levels[1] == pytest.approx(chosen.level(2))


def test_a_decided_claim_keeps_its_look_and_the_frame_says_which() -> None:
    claim = Claim("x", ("success", "stuck_time"))
    rng = np.random.default_rng(4)
    better = {k: dict(enumerate(rng.normal(-3.0, 1.0, 80), start=1)) for k in claim.measures}
    worse = {k: dict(enumerate(rng.normal(0.0, 1.0, 80), start=1)) for k in claim.measures}
    # success higher is better: the subject's higher stuck time is worse there
    decision = decide(claim, worse, better, Design(20, 80))
    assert decision.verdict == "not supported" and decision.final.k == 1
    assert decision.final.tests["success"].outcome == "better"
    assert decision.final.tests["stuck_time"].outcome == "worse"


def test_design_options() -> None:
    assert design_of(None, None, None) == Design(20, 80)
    assert design_of(30, None, None) == Design(30, 30) and Design(30, 30).is_fixed
    # --block alone: the whole blocks nearest the default cap of 80, never refused
    assert design_of(None, 30, None) == Design(30, 90)
    assert design_of(None, 25, None) == Design(25, 75) and design_of(None, 100, None).looks == 1
    for args in ((20, 10, None), (None, 20, 50), (None, 0, None)):
        with pytest.raises(FpfmError):
            design_of(*args)


# --- end to end, tiny ---------------------------------------------------------------------


TWIN = ControllerEntry(CONTROLLERS["fixed"].factory, label="fixed twin",
                       diagnostics=CONTROLLERS["fixed"].diagnostics,
                       name="test_sequential_compare:TWIN")  # fmt: skip


def _twins(tmp_path: Path) -> tuple[Path, list]:
    """MINIMAL's YAML and two identical controllers (fixed gains under two names): every
    paired difference is 0, so enough pairs make the claim "not supported" (the same)."""
    path = tmp_path / "mini.yaml"
    path.write_text(yaml.safe_dump(MINIMAL | {"duration": 2.0}))
    return path, ["fixed", TWIN]


def test_compare_stops_at_the_first_look_that_decides(tmp_path: Path) -> None:
    path, kinds = _twins(tmp_path)
    done = compare_study(path, kinds, out=tmp_path, engine=Inline(), block=10, max_pairs=20)
    assert done.looks == 1
    summary = json.loads((done.folder / "summary.json").read_text())
    assert sorted({r["run"] for r in summary["runs"]}) == list(range(1, 11))  # no second block
    claims = pd.read_csv(done.folder / "compare_claims.csv")
    assert claims.loc[0, "verdict"] == "not supported" and claims.loc[0, "look"] == 1
    assert claims.loc[0, "pairs"] == 10
    stored = json.loads((done.folder / "design.json").read_text())
    assert [v["block"] for v in stored.values()] == [10]
    text = (done.folder / "compare.md").read_text()
    assert "`--block 10 --max-pairs 20`" in text and "Stopped against fixed twin: look 1" in text


def test_compare_continues_an_undecided_claim_and_a_rerun_reuses_its_runs(tmp_path: Path):
    path, kinds = _twins(tmp_path)
    # 5 pairs are fewer than stats.MIN_PAIRS: look 1 cannot decide, look 2 (10 pairs) does
    done = compare_study(path, kinds, out=tmp_path, engine=Inline(), block=5, max_pairs=10)
    assert done.looks == 2
    frame = pd.read_csv(done.folder / "compare.csv")
    diff = frame[frame["controller"] == "fixed-test_sequential_compare:TWIN"]
    assert (diff["look"] == 2).all() and (diff.loc[diff["decides"], "n"] == 10).all()
    assert set(diff["verdict"]) == {"not supported"}
    traces = {p.name: p.stat().st_mtime_ns for p in (done.folder / "runs").iterdir()}
    again = compare_study(path, kinds, out=tmp_path, engine=Inline(), block=5, max_pairs=10)
    assert again.published.entries == []  # nothing simulated again
    assert {p.name: p.stat().st_mtime_ns for p in (again.folder / "runs").iterdir()} == traces
    with pytest.raises(FpfmError, match=r"design\.json.*--block 5 --max-pairs 10"):
        compare_study(path, kinds, out=tmp_path, engine=Inline(), block=10, max_pairs=20)


def test_claims_data_gives_every_measure_a_margin_and_a_reason() -> None:
    claims = compare.load_claims()
    assert set(claims.margins) == set(compare.ALL) == set(claims.reasons)
    assert all(m > 0 for m in claims.margins.values())
    assert compare.claim_of("close_obstacles").measures == (
        "success", "stuck_time", "longest_stuck", "collision")  # fmt: skip
    assert compare.claim_of("anything") == claims.generic


def test_report_and_compare_show_the_rule_activity_of_folder_activity(tmp_path: Path) -> None:
    from fpfm_cli.analysis.rule_activity import folder_activity
    from fpfm_cli.report.paper_report import build_report
    from fpfm_cli.report.rule_activity_table import rule_activity_table

    path = tmp_path / "mini.yaml"
    path.write_text(yaml.safe_dump(MINIMAL | {"duration": 2.0}))
    done = compare_study(path, ["fis", "fixed"], runs=2, out=tmp_path, engine=Inline())
    build_report(done.folder)
    found = folder_activity(done.folder)
    for name in ("compare.md", "report.md"):
        text = (done.folder / name).read_text()
        assert "## Rule activity" in text
        for controller in ("fis", "fixed"):
            assert rule_activity_table(found.spec, found.of(controller)) in text
