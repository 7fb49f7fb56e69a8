"""`fpfm compare`: same seeds for every controller, 20 pairs by default, tidy tables with
intervals, and verdicts that follow the paired rule, not a count of threshold crossings."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import typer
from conftest import MINIMAL
from typer.testing import CliRunner

from fpfm_cli.analysis import compare, stats
from fpfm_cli.cli.study import compare as compare_command
from fpfm_cli.cli.study import sweep as sweep_command
from fpfm_cli.report import compare_report

DIFF = compare.difference_name("fis", "fixed")  # compare.csv's paired differences FIS − fixed


def study_app() -> typer.Typer:
    """A small app mounting `compare` and `sweep` as fpfm_cli.cli.app does."""
    app = typer.Typer(pretty_exceptions_enable=False)
    app.command()(compare_command)
    app.command()(sweep_command)
    return app


@pytest.fixture
def study():
    """Invoke `compare` / `sweep` in-process; returns the Result."""
    app, runner = study_app(), CliRunner()
    return lambda *args: runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def compared(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """MINIMAL compared (default runs) with --jobs 1 and --jobs 2, and run alone with
    `fpfm run` per controller (its YAML's two runs)."""
    import yaml

    from fpfm_cli.cli.app import app

    root = tmp_path_factory.mktemp("compare")
    path = root / "mini.yaml"
    path.write_text(yaml.safe_dump(MINIMAL))
    mounted, runner = study_app(), CliRunner()
    for jobs in ("1", "2"):
        result = runner.invoke(mounted, ["compare", str(path), "--jobs", jobs, "--runs", "20",
                                         "--out", str(root / f"j{jobs}")])  # fmt: skip
        assert result.exit_code == 0, result.output
        (root / f"j{jobs}.out").write_text(result.stdout)
    for kind in ("fis", "fixed"):
        result = runner.invoke(app, ["run", str(path), "--controller", kind, "--jobs", "1",
                                     "--out", str(root / f"run-{kind}")])  # fmt: skip
        assert result.exit_code == 0, result.output
    return {"root": root, "j1": root / "j1/mini", "j2": root / "j2/mini"}


def test_twenty_paired_runs_by_default_in_tidy_tables(compared):
    folder = compared["j1"]
    summary = json.loads((folder / "summary.json").read_text())
    for kind in ("fis", "fixed"):
        runs = [r for r in summary["runs"] if r["controller"] == kind]
        assert [r["run"] for r in runs] == list(range(1, 21)) and MINIMAL["runs"] == 2
    table = pd.read_csv(folder / "compare.csv")
    assert list(table.columns) == list(compare.COLUMNS)
    assert table["controller"].unique().tolist() == ["fis", "fixed", DIFF]
    assert (table.groupby("controller")["measure"].apply(list) == [list(compare.ALL)] * 3).all()
    assert table["n"].isin([0, 20]).all() and (table["experiment"] == "mini").all()  # 0: undefined
    claims = pd.read_csv(folder / compare_report.CLAIMS_FILE)
    assert claims.loc[0, "claim"] == compare.load_claims().generic.text
    assert claims.loc[0, "pairs"] == 20
    assert claims.loc[0, "verdict"] in stats.VERDICTS
    assert (table.loc[table["controller"] == DIFF, "verdict"]
            == claims.loc[0, "verdict"]).all()  # fmt: skip
    for name in ("compare.md", "compare_trajectories.png"):
        assert (folder / name).stat().st_size > 0
    assert (folder.parent / compare_report.OVERVIEW).read_text().count("mini — ") == 2


def test_numbers_equal_an_independent_computation(compared):
    summary = json.loads((compared["j1"] / "summary.json").read_text())
    table = pd.read_csv(compared["j1"] / "compare.csv").set_index(["controller", "measure"])
    worst = {}
    for kind in ("fis", "fixed"):
        runs = sorted((r for r in summary["runs"] if r["controller"] == kind),
                      key=lambda r: r["run"])  # fmt: skip
        worst[kind] = np.array([max(s["stuck_time"] for s in r["robots"]) for r in runs])
        row = table.loc[(kind, "stuck_time")]
        assert row["mean"] == pytest.approx(worst[kind].mean())
        assert row["worst"] == pytest.approx(worst[kind].max())
        assert row["ci_low"] <= row["mean"] <= row["ci_high"]
        closest = [min(s["min_clearance"] for s in r["robots"]) for r in runs]
        assert table.loc[(kind, "min_clearance"), "worst"] == pytest.approx(min(closest))
        collided = sum(any(s["collided"] for s in r["robots"]) for r in runs)
        assert table.loc[(kind, "collision"), "mean"] == pytest.approx(collided / 20)
    diff = table.loc[(DIFF, "stuck_time")]
    assert diff["mean"] == pytest.approx((worst["fis"] - worst["fixed"]).mean())
    gains = ", ".join(f"{k}={v:.4g}" for k, v in summary["fixed_gains"].items())
    assert table.loc[("fixed", "stuck_time"), "gains"].startswith(gains + " (")


def test_markdown_states_gains_intervals_verdict_and_rule(compared):
    text = (compared["j1"] / "compare.md").read_text()
    assert "fixed gains (`fixed`: k_tar=" in text and "the FIS output in free space" in text
    claim = f"FIS lets the robots {compare.load_claims().generic.text}, against fixed gains"
    assert claim in text  # "mini" has no paper claim
    assert "Verdict: **" in text and "runs paired by seed: 20, boundary" in text
    assert "| FIS − fixed gains | t-test p, Holm p | margin | FIS is |" in text
    assert " (decides) |" in text and "## Rule activity" in text
    assert compare_report.RULE in text and "docs/statistics.md" in text
    assert "Stalls (stuck episodes over 5 s), a count shown beside" in text
    assert "Perception and contact: " in text
    assert "](compare_trajectories.png)" in text


def test_console_prints_each_verdict_with_its_deciding_differences(compared):
    printed = (compared["root"] / "j1.out").read_text()
    claims = pd.read_csv(compared["j1"] / compare_report.CLAIMS_FILE)
    frame = pd.read_csv(compared["j1"] / "compare.csv")
    for _, claim in claims.iterrows():
        verdict = f"against fixed gains\nverdict: {claim['verdict']} (look 1: 20 runs paired"
        assert verdict in printed
        for decided in claim["decided_by"].split("; "):
            measure, outcome = decided.split("=")
            row = frame[(frame["controller"] == DIFF) & (frame["measure"] == measure)].iloc[0]
            places = compare.ALL[measure].decimals
            interval = f"[{row['ci_low']:+.{places}f}, {row['ci_high']:+.{places}f}]"
            line = next(
                x for x in printed.splitlines() if x.startswith(f"  {compare.ALL[measure].label}:")
            )
            assert f"{row['mean']:+.{places}f} {interval}" in line and line.endswith(f": {outcome}")


def test_jobs_do_not_change_results(compared):
    for name in ("compare.csv", compare_report.CLAIMS_FILE, "compare.md"):
        assert (compared["j1"] / name).read_bytes() == (compared["j2"] / name).read_bytes()
    one = json.loads((compared["j1"] / "summary.json").read_text())
    two = json.loads((compared["j2"] / "summary.json").read_text())
    assert one["runs"] == two["runs"]


def test_traces_are_byte_identical_to_fpfm_run(compared):
    for kind in ("fis", "fixed"):
        for k in (1, 2):
            ours = compared["j1"] / f"runs/{kind}-seed{k}.csv"
            alone = compared["root"] / f"run-{kind}/mini/runs/{kind}-seed{k}.csv"
            assert ours.read_bytes() == alone.read_bytes()


def test_fixed_gains_option(study, write_yaml, tmp_path):
    result = study("compare", write_yaml(MINIMAL), "--fixed-gains", "0.5, 0.2,0.1", "--jobs", "1",
                   "--runs", "1", "--controllers", "fixed,fis", "--out", tmp_path)  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "mini/summary.json").read_text())
    assert summary["fixed_gains"] == {"k_tar": 0.5, "k_obs": 0.2, "k_form": 0.1}
    assert [r["controller"] for r in summary["runs"]] == ["fixed", "fis"]
    text = (tmp_path / "mini/compare.md").read_text()
    assert "k_tar=0.5, k_obs=0.2, k_form=0.1 (controller.gains))" in text


@pytest.mark.parametrize(("args", "message"), [
    (("--fixed-gains", "0.5,0.2"), "--fixed-gains: expected K_TAR,K_OBS,K_FORM"),
    (("--fixed-gains", "a,b,c"), "--fixed-gains: expected K_TAR,K_OBS,K_FORM"),
    (("--fixed-gains", "-1,0,0"), "--fixed-gains: expected K_TAR,K_OBS,K_FORM"),
    (("--fixed-gains", "nan,0,0"), "--fixed-gains: expected K_TAR,K_OBS,K_FORM"),
    (("--controllers", "fis,pid"), "--controllers: expected fis, fixed, fis_no_target"),
    (("--controllers", "fis,fis"), "--controllers: expected distinct controllers"),
    (("--runs", "0"), "--runs: expected a whole number >= 1"),
])  # fmt: skip
def test_bad_options_are_one_line_and_exit_2(study, write_yaml, tmp_path, args, message):
    result = study("compare", write_yaml(MINIMAL), *args, "--out", tmp_path)
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {message}"), lines
    assert not (tmp_path / "mini").exists()


# --- verdicts on synthetic summaries: known answers ---------------------------------------


def _robot(**given: float) -> dict:
    """One robot's statistics: arrived, never collided, small values unless given."""
    return {
        "success": True,
        "collided": False,
        "stuck_time": 2.0,
        "longest_stuck": 1.0,
        "omega_reversals_per_s": 3.0,
        "dheading_near_obstacles": 0.2,
        "reversals_near_per_m": 50.0,
        "turning_near_per_m": 40.0,
        "avg_E_t": 0.1,
        "avg_E_f": 0.04,
        "min_clearance": 0.1,
        "min_robot_distance": 0.4,
    } | given


def _summary(experiment: str, fis: list[dict], fixed: list[dict]) -> dict:
    """A summary with one single-robot run per entry of each controller (run k ↔ seed k)."""
    runs = [{"controller": c, "label": label, "run": k, "seed": 7, "robots": [robot]}
            for c, label, robots in (("fis", "FIS", fis), ("fixed", "fixed gains", fixed))
            for k, robot in enumerate(robots, start=1)]  # fmt: skip
    return {
        "experiment": experiment,
        "runs": runs,
        "fixed_gains": {"k_tar": 0.45, "k_obs": 0.1, "k_form": 0.1},
    }


def _noise(n: int, seed: int, scale: float) -> np.ndarray:
    """Normal noise rounded to quarters, so that adding a shift of quarters is exact."""
    return np.round(4 * np.random.default_rng(seed).normal(0.0, scale, n)) / 4


def _verdict(summary: dict) -> tuple[str, dict[str, str]]:
    frame = compare.compare_frame(summary)
    diff = frame[frame["controller"] == DIFF].set_index("measure")
    return diff["verdict"].iloc[0], diff["outcome"].to_dict()


def test_identical_controllers_are_the_same_and_the_claim_not_supported():
    stuck = 5.0 + np.abs(_noise(20, 1, 2.0))
    robots = [_robot(stuck_time=s, longest_stuck=s / 2) for s in stuck]
    verdict, outcomes = _verdict(_summary("local_minimum_line", robots, robots))
    assert all(o == "same" for o in outcomes.values())
    assert verdict == "not supported"


def test_a_shifted_copy_supports_the_claim():
    stuck = 5.0 + np.abs(_noise(20, 2, 2.0))
    fixed = [_robot(stuck_time=s + 3.0, longest_stuck=s) for s in stuck]  # 3 s more stuck
    fis = [_robot(stuck_time=s, longest_stuck=s) for s in stuck]
    verdict, outcomes = _verdict(_summary("local_minimum_line", fis, fixed))
    assert outcomes["stuck_time"] == "better" and outcomes["longest_stuck"] == "same"
    assert verdict == "supported"
    verdict, outcomes = _verdict(_summary("local_minimum_line", fixed, fis))  # roles swapped
    assert outcomes["stuck_time"] == "worse" and verdict == "not supported"


def test_noise_without_a_shift_is_inconclusive():
    fis = [_robot(stuck_time=5 + s) for s in np.abs(_noise(20, 3, 4.0))]
    fixed = [_robot(stuck_time=5 + s) for s in np.abs(_noise(20, 4, 4.0))]
    verdict, outcomes = _verdict(_summary("local_minimum_line", fis, fixed))
    assert outcomes["stuck_time"] == "inconclusive" and verdict == "inconclusive"


def test_a_stall_count_alone_decides_nothing():
    """Every fixed-gain run stalls (5.05 s > 5 s) and no FIS run does (4.95 s): the stuck
    episodes differ by 0.1 s, inside the margin, so the claim is not supported."""
    fis = [_robot(longest_stuck=4.95 - e) for e in np.random.default_rng(5).uniform(0, 0.1, 20)]
    fixed = [_robot(longest_stuck=5.05 + e) for e in np.random.default_rng(6).uniform(0, 0.1, 20)]
    summary = _summary("narrow_passage", fis, fixed)
    frame = compare.compare_frame(summary).set_index(["controller", "measure"])
    assert frame.loc[("fis", "stall"), "mean"] == 0 and frame.loc[("fixed", "stall"), "mean"] == 1
    assert frame.loc[(DIFF, "stall"), "outcome"] == "better"
    assert not frame.loc[(DIFF, "stall"), "decides"]
    verdict, outcomes = _verdict(summary)
    assert outcomes["longest_stuck"] == "same" and verdict == "not supported"


def test_pairs_follow_the_run_number_not_the_order_of_the_summary():
    stuck = 5.0 + np.abs(_noise(20, 7, 3.0))
    summary = _summary("local_minimum_sine", [_robot(stuck_time=s) for s in stuck],
                       [_robot(stuck_time=s + 1.5) for s in stuck])  # fmt: skip
    fis, fixed = summary["runs"][:20], summary["runs"][20:]
    shuffled = summary | {"runs": fis[::-1] + fixed[::2] + fixed[1::2]}
    ours = compare.compare_frame(summary)
    assert ours.equals(compare.compare_frame(shuffled))
    diff = ours.set_index(["controller", "measure"]).loc[(DIFF, "stuck_time")]
    assert (diff["mean"], diff["ci_low"], diff["ci_high"]) == (-1.5, -1.5, -1.5)


def test_five_runs_decide_nothing():
    stuck = [5.0, 6.0, 7.0, 8.0, 9.0]
    summary = _summary("local_minimum_line", [_robot(stuck_time=s) for s in stuck],
                       [_robot(stuck_time=s + 10) for s in stuck])  # fmt: skip
    verdict, outcomes = _verdict(summary)
    assert verdict == "inconclusive" and set(outcomes.values()) == {"inconclusive"}
    text = compare_report.verdict_lines(compare.compare_frame(summary), "local_minimum_line")
    assert any(f"Fewer than {stats.MIN_PAIRS} pairs decide nothing (here 5" in line
               for line in text)  # fmt: skip


def test_claims_table_names_the_deciding_measures():
    stuck = 5.0 + np.abs(_noise(20, 8, 2.0))
    robots = [_robot(stuck_time=s) for s in stuck]
    claims = compare.claims_frame(compare.compare_frame(_summary("close_obstacles", robots,
                                                                 robots)))  # fmt: skip
    assert claims.to_dict("records") == [
        {
            "experiment": "close_obstacles",
            "difference": DIFF,
            "claim": compare.claim_of("close_obstacles").text,
            "verdict": "not supported",
            "pairs": 20,
            "look": 1,
            "boundary": pytest.approx(1.959964),
            "decided_by": "success=same; collision=same; stuck_time=same; longest_stuck=same",
            # Holm's levels at one look are alpha / r (ties in the given order)
            "tests": "success: p=1, Holm p=1, level 0.0125, same; collision: p=1, Holm p=1, "
            "level 0.05, same; stuck_time: p=1, Holm p=1, level 0.01667, same; "
            "longest_stuck: p=1, Holm p=1, level 0.025, same",
        }
    ]


def test_run_value_is_the_worst_robot():
    run = {
        "robots": [
            {"stuck_time": 1.0, "min_clearance": 0.2, "dheading_near_obstacles": None},
            {"stuck_time": 3.0, "min_clearance": 0.1, "dheading_near_obstacles": None},
        ]
    }
    assert compare.worst_run_value(run, "stuck_time") == 3.0
    assert compare.worst_run_value(run, "min_clearance") == 0.1
    assert compare.worst_run_value(run, "dheading_near_obstacles") is None


def test_overview_gathers_every_experiment_and_names_old_tables(tmp_path: Path):
    stuck = 5.0 + np.abs(_noise(20, 9, 2.0))
    summary = _summary("local_minimum_line", [_robot(stuck_time=s) for s in stuck],
                       [_robot(stuck_time=s + 3.0) for s in stuck])  # fmt: skip
    (tmp_path / "local_minimum_line").mkdir()
    compare.compare_frame(summary).to_csv(tmp_path / "local_minimum_line/compare.csv",
                                          index=False)  # fmt: skip
    (tmp_path / "old").mkdir()
    (tmp_path / "old/compare.csv").write_text("controller,gains,runs\nfis,FIS-tuned,5\n")
    older = compare.compare_frame(summary)  # before a measure the overview shows
    (tmp_path / "older").mkdir()
    older[older["measure"] != "reversals_near_per_m"].to_csv(tmp_path / "older/compare.csv")
    text = compare_report.overview_text(tmp_path)
    assert "| local_minimum_line — FIS | 1.00 [1.00, 1.00] | 0/20 | 0/20 |" in text
    assert (
        "- **local_minimum_line** — FIS lets the robots escape local minima, against fixed "
        "gains: **supported** (20 pairs; "
    ) in text and "stuck time -3.0 [-3.0, -3.0] s better" in text
    for name in ("old", "older"):
        assert (
            f"- **{name}**: compare.csv predates the measures shown here; rerun "
            f"`fpfm compare {name}`."
        ) in text
