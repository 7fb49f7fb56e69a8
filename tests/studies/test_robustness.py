"""`fpfm robustness`: the bundled free choices validate for every paper experiment (alone and
jointly), the joint sample, the choices file's errors, a tiny study end to end (its default
universe against `fpfm compare` on the same seeds), and resuming after an interruption."""

from __future__ import annotations

import copy
import math
import signal
from pathlib import Path

import pandas as pd
import pytest
import yaml
from conftest import MINIMAL

from fpfm_cli.analysis.compare import ALL, is_difference
from fpfm_cli.experiment.catalog import PAPER_EXPERIMENTS
from fpfm_cli.runtime.errors import FpfmError, Interrupted
from fpfm_cli.studies import robustness as rb
from fpfm_cli.studies import sweep

TINY = {
    "choices": [
        {"name": "r_tar", "reason": "r_tar is free", "vary": ["controller.r_tar=0.2"]},
        {"name": "delay", "reason": "no delay given", "vary": ["comms.delay=0.2"]},
    ],
    "figure_measure": {"default": "stuck_time"},
}


@pytest.mark.parametrize("name", PAPER_EXPERIMENTS)
def test_every_bundled_choice_validates_alone_and_jointly(name):
    _, data = rb.read_choices()
    plan = rb.plan(name, runs=2)
    assert [c.name for c in plan.choices] == [entry["name"] for entry in data["choices"]]
    assert all(c.reason and c.alternatives for c in plan.choices)
    assert plan.measure in ALL
    alone = sum(len(c.alternatives) for c in plan.choices)
    kinds = [u.kind for u in plan.universes]
    assert kinds == [rb.DEFAULTS] + [rb.ONE_AT_A_TIME] * alone + [rb.JOINT] * rb.DEFAULT_JOINT
    assert len({u.cell.settings for u in plan.universes}) == len(plan.universes)
    raw = yaml.safe_load(Path(plan.source).read_text())
    for k in (0, -1):  # every choice at once, at its first and at its last alternative
        axes = [axis for c in plan.choices for axis in c.alternatives[k].axes]
        (cell,) = sweep.build_cells(raw, axes, plan.source, rb.CONTROLLERS)
        assert cell.experiment.name == name


def _choice(name: str, count: int) -> rb.Choice:
    alternatives = tuple(rb.Alternative(name, str(k), ()) for k in range(count))
    return rb.Choice(name, "why", (name,), "d", alternatives)


def test_the_joint_sample_is_seeded_distinct_and_of_two_choices_or_more():
    found = [_choice("a", 2), _choice("b", 1), _choice("c", 3), _choice("d", 1)]
    first = rb.joint_sample(found, 10, seed=3)
    assert first == rb.joint_sample(found, 10, seed=3) != rb.joint_sample(found, 10, seed=4)
    assert len(first) == 10 and len(set(first)) == 10
    assert all(len(combo) >= 2 and len({a.choice for a in combo}) == len(combo) for combo in first)
    # 3·2·4·2 = 48 combinations, of which 1 + 7 set fewer than two choices
    every = rb.joint_sample(found, 100, seed=3)
    assert len(every) == len(set(every)) == 48 - 1 - 7


@pytest.mark.parametrize(("entry", "message"), [
    ({"name": "x", "reason": "y", "vary": ["controller.r_tarr=0.2"]},
     "controller.r_tarr: not a setting"),
    ({"name": "x", "reason": "", "vary": ["controller.r_tar=0.2"]}, "reason: expected why"),
    ({"name": "x", "reason": "y", "vary": "controller.r_tar=0.2"}, "vary: expected a list"),
    ({"name": "x", "reason": "y", "vary": ["controller.k_v=1,2", "controller.k_omega=1"]},
     "as many values in each argument"),
    ({"name": "x", "reason": "y", "vary": ["formation.r_form=0.4"], "labels": ["a", "b"]},
     "labels as values"),
])  # fmt: skip
def test_a_bad_choice_is_one_line_naming_the_file_and_the_choice(write_yaml, entry, message):
    path = write_yaml({"choices": [entry], "figure_measure": {"default": "success"}}, "c.yaml")
    with pytest.raises(FpfmError) as err:
        rb.plan(write_yaml(MINIMAL), runs=2, choices_file=path)
    (line,) = err.value.lines
    assert line.startswith(f"{path}: choices[0] (x): ") and message in line


def test_a_path_in_two_choices_and_a_bad_measure_are_refused(write_yaml):
    twice = copy.deepcopy(TINY)
    twice["choices"][1]["vary"] = ["controller.r_tar=0.4"]
    with pytest.raises(FpfmError, match=r"controller.r_tar is also set by 'r_tar'"):
        rb.plan(write_yaml(MINIMAL), runs=2, choices_file=write_yaml(twice, "c.yaml"))
    measure = TINY | {"figure_measure": {"default": "speed"}}
    with pytest.raises(FpfmError, match=r"figure_measure: expected one of success, "):
        rb.plan(write_yaml(MINIMAL), runs=2, choices_file=write_yaml(measure, "m.yaml"))


def test_an_alternative_equal_to_the_experiments_setting_is_its_default(write_yaml):
    choices = TINY | {"choices": [TINY["choices"][0] | {"vary": ["controller.r_tar=0.3,0.2"]}]}
    plan = rb.plan(write_yaml(MINIMAL), runs=2, joint=0, choices_file=write_yaml(choices, "c.yaml"))
    (choice,) = plan.choices
    assert choice.default == "0.3" and [a.label for a in choice.alternatives] == ["0.2"]
    assert [u.text for u in plan.universes] == ["defaults", "r_tar = 0.2"]


def _study(cli, exp: Path, choices: Path, out: Path):
    return cli("robustness", exp, "--runs", "2", "--joint", "1", "--choices", choices,
               "--jobs", "1", "--out", out)  # fmt: skip


def test_a_tiny_study_end_to_end_and_its_defaults_against_fpfm_compare(cli, write_yaml, tmp_path):
    exp, choices = write_yaml(MINIMAL), write_yaml(TINY, "c.yaml")
    result = _study(cli, exp, choices, tmp_path / "o")
    assert result.exit_code == 0, result.output
    assert "2 free choices, 4 universes × fis, fixed × 2 seeds = 16 runs" in result.output
    folder = tmp_path / "o" / "mini" / "robustness"
    assert {p.name for p in folder.iterdir()} == {
        "cells", "robustness.csv", "robustness.md", "robustness.png"
    }  # fmt: skip
    assert len(list((folder / "cells").glob("*.json"))) == 4 * 2
    frame = pd.read_csv(folder / "robustness.csv", keep_default_na=False)
    texts = ["defaults", "r_tar = 0.2", "delay = 0.2", "r_tar = 0.2; delay = 0.2"]
    assert list(frame.drop_duplicates("universe")["universe_text"]) == texts
    assert len(frame) == 4 * len(ALL) and set(frame["measure"]) == set(ALL)
    assert "the claim is supported in 0 of 4 universes" in result.output.replace("\n", " ")
    # the default universe is `fpfm compare` of the same experiment on the same seeds
    compared = cli("compare", exp, "--runs", "2", "--jobs", "1", "--out", tmp_path / "c")
    assert compared.exit_code == 0, compared.output
    csv = pd.read_csv(tmp_path / "c" / "mini" / "compare.csv")
    expected = csv[is_difference(csv)].reset_index(drop=True)
    got = pd.read_csv(folder / "robustness.csv")
    got = got[got["universe"] == 0].reset_index(drop=True)
    for column in ("measure", "n", "outcome", "decides", "verdict"):
        assert list(got[column]) == list(expected[column]), column
    # compare keeps trace files, whose statistics are of their 12-digit numbers; the study's
    # runs stay in memory at full precision (results/trace.py): equal to about 1e-12
    for column in ("mean", "ci_low", "ci_high", "p_value"):
        for a, b in zip(got[column], expected[column], strict=True):
            assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-9), column
    assert "![specification curve](robustness.png)" in (folder / "robustness.md").read_text()


def test_an_interrupted_study_resumes_with_the_cells_it_kept(
    cli, write_yaml, tmp_path, monkeypatch
):
    from fpfm_cli.runs import runner

    exp, choices = write_yaml(MINIMAL), write_yaml(TINY, "c.yaml")
    batch, calls, ran = runner.simulate_batch, [], []

    def cut(jobs, report=None):  # Ctrl-C after two universes × controllers
        calls.append(len(jobs))
        if len(calls) > 2:
            raise Interrupted(signal.SIGINT)
        return batch(jobs, report)

    monkeypatch.setattr(runner, "simulate_batch", cut)
    stopped = _study(cli, exp, choices, tmp_path / "o")
    assert stopped.exit_code == 130
    assert "interrupted: 2 of 8 cells × controllers finished; those kept in" in stopped.output
    assert "run the same robustness study to resume" in stopped.output
    folder = tmp_path / "o" / "mini" / "robustness"
    assert len(list((folder / "cells").glob("*.json"))) == 2
    assert not (folder / "robustness.csv").exists()

    def counted(jobs, report=None):
        ran.extend(jobs)
        return batch(jobs, report)

    monkeypatch.setattr(runner, "simulate_batch", counted)
    resumed = _study(cli, exp, choices, tmp_path / "o")
    assert resumed.exit_code == 0, resumed.output
    assert "2 universes × controllers kept from an earlier run" in resumed.output
    assert len(ran) == 6 * 2  # the other six universes × controllers, two seeds each
    fresh = _study(cli, exp, choices, tmp_path / "p")  # uninterrupted: the same file
    assert fresh.exit_code == 0
    assert (folder / "robustness.csv").read_bytes() == (
        tmp_path / "p" / "mini" / "robustness" / "robustness.csv"
    ).read_bytes()


def test_from_python_the_same_files_as_the_command(cli, write_yaml, tmp_path):
    from fpfm_cli import api

    exp, choices = write_yaml(MINIMAL), write_yaml(TINY, "c.yaml")
    assert _study(cli, exp, choices, tmp_path / "cli").exit_code == 0
    done = api.robustness(
        exp, runs=2, joint=1, choices_file=choices, out=tmp_path / "py", engine=api.Inline()
    )
    assert done.ran == 16 and list(done.verdicts["universe"]) == [0, 1, 2, 3]
    for name in ("robustness.csv", "robustness.md"):
        cli_file = tmp_path / "cli" / "mini" / "robustness" / name
        assert (done.folder / name).read_bytes() == cli_file.read_bytes(), name


def test_a_negative_joint_count_is_one_line(cli, write_yaml):
    result = cli("robustness", write_yaml(MINIMAL), "--joint", "-1")
    assert result.exit_code == 2
    assert result.output.strip() == "error: --joint: expected a whole number >= 0, found -1"


def test_the_d_obs_placement_is_a_setting_of_vary():
    raw = copy.deepcopy(MINIMAL)
    base = sweep.parse_experiment(copy.deepcopy(raw), "mini")
    axes = sweep.check_axes(
        [sweep.parse_vary("controller.fis.d_obs_sets=paper_universe,scaled")],
        sweep.setting_view(base),
    )
    paper, scaled = sweep.build_cells(raw, axes, "mini")
    assert paper.settings == sweep.settings_hash(base)  # the default: the same settings
    danger = paper.experiment.fis.inputs["d_obs"].sets["Danger"]
    assert danger.params == [0.1, 0.1, 0.2, 0.3]  # docs/reconstruction.md: thirds of 0.1-0.5
    assert scaled.experiment.fis.inputs["d_obs"].sets["Danger"].params != danger.params


def test_an_optional_section_is_switched_on_with_its_defaults():
    raw = copy.deepcopy(MINIMAL)
    base = sweep.parse_experiment(copy.deepcopy(raw), "mini")
    assert base.odometry is None and sweep.setting_view(base)["odometry"] is False
    axes = sweep.check_axes([sweep.parse_vary("odometry=false,true")], sweep.setting_view(base))
    off, on = sweep.build_cells(raw, axes, "mini")
    assert off.settings == sweep.settings_hash(base) and off.experiment.odometry is None
    assert on.experiment.odometry == type(on.experiment.odometry)()  # every default
    assert "odometry:" in sweep.cell_yaml(on) and on.settings != off.settings
    off_key = sweep.parse_vary("odometry.gyro_bias=0.01,0.02")
    with pytest.raises(
        FpfmError, match=r"odometry is off in this experiment: give `odometry: \{\}`"
    ):
        sweep.check_axes([off_key], sweep.setting_view(base))
