"""Controllers own their settings (docs/controllers.md, "A controller's settings"): the keys
under ``controller:`` are validated by the settings model of each controller that may run,
reach a controller of your own, and are all that summary.json and the settings hash hold."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
from conftest import MINIMAL

from fpfm_cli.experiment import controllers
from fpfm_cli.experiment.loading import expanded, load_experiment, parse_experiment
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.results.folder import hashed_settings, settings_hash
from fpfm_cli.results.summary import summary_record
from fpfm_cli.runtime.errors import FpfmError

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = "examples.my_controller:make"
# settings_hash(expanded(load_experiment("narrow_passage"))): fis and fixed runs must keep it
# whichever controllers a command loads (it changes only with the settings themselves: last
# when d_obs's sets moved to the paper's universe)
NARROW_PASSAGE_HASH = "4208c6d8bb60"


@pytest.fixture(autouse=True)
def in_repo(monkeypatch: pytest.MonkeyPatch) -> None:
    """The repository root is the current directory, where ``examples`` is importable."""
    monkeypatch.chdir(REPO)


def _with(**controller: object) -> dict:
    return copy.deepcopy(MINIMAL) | {"controller": controller}


@pytest.mark.parametrize("kinds", [(), ("fis",), ("fixed",), ("fis", "fixed")])
def test_the_pfm_hash_of_a_bundled_experiment_is_unchanged(kinds) -> None:
    exp = load_experiment("narrow_passage", kinds)
    assert settings_hash(expanded(exp)) == NARROW_PASSAGE_HASH


def test_a_setting_of_your_own_reaches_your_factory() -> None:
    exp = parse_experiment(_with(kind=EXAMPLE, avoid_distance=0.45), "f.yaml")
    built = controllers.build(exp, build_scene(exp), EXAMPLE)
    assert built.reach == 0.45  # Guarded passes the attribute through
    default = parse_experiment(_with(kind=EXAMPLE), "f.yaml")
    assert controllers.build(default, build_scene(default), EXAMPLE).reach == 0.3


def test_a_key_is_valid_where_a_controller_that_runs_reads_it() -> None:
    data = _with(kind="fis", avoid_distance=0.4)
    with pytest.raises(FpfmError) as caught:
        parse_experiment(data, "f.yaml")
    assert caught.value.lines == [
        "f.yaml: controller.avoid_distance: unknown key (expected one of kind, r_tar, r_obs,"
        " k_v, k_omega, epsilon, force_clip, blend, gains, perception, fis)"
    ]
    exp = parse_experiment(data, "f.yaml", ["fis", EXAMPLE])  # fpfm compare names it
    assert controllers.settings_of(exp, EXAMPLE).avoid_distance == 0.4
    # the PFM's keys stay valid whatever the kind: fpfm compare may run fis against any file
    exp = parse_experiment(_with(kind=EXAMPLE, r_obs=0.2), "f.yaml")
    assert controllers.pfm(exp).r_obs == 0.2


@pytest.mark.parametrize(
    ("controller", "line"),
    [
        (
            {"avoid_distanc": 0.4},
            "controller.avoid_distanc: unknown key, did you mean"
            " 'avoid_distance'? (line 3, column 3)",
        ),
        (
            {"avoid_distance": -1},
            "controller.avoid_distance: expected a number > 0, found -1 (line 3, column 19)",
        ),
        ({"r_ob": 0.2}, "controller.r_ob: unknown key, did you mean 'r_obs'? (line 3, column 3)"),
    ],
)
def test_a_bad_setting_is_one_line_with_its_place(write_yaml, controller, line) -> None:
    text = "name: mini\ncontroller:\n" + "".join(f"  {k}: {v}\n" for k, v in controller.items())
    text += f"  kind: {EXAMPLE}\n"
    text += "reference: {path: {type: line, start: [0, 0], end: [2, 0]}}\nduration: 5\n"
    path = write_yaml(text)
    with pytest.raises(FpfmError) as caught:
        load_experiment(path)
    assert caught.value.lines == [f"{path}: {line}"]


def test_summary_and_hash_hold_only_the_settings_of_the_controller_in_force() -> None:
    mine = parse_experiment(_with(kind=EXAMPLE), "f.yaml")
    record = summary_record(mine, "f.yaml", [])
    assert "fis" not in record and "fixed_gains" not in record
    assert record["settings"]["controller"] == {"kind": EXAMPLE, "avoid_distance": 0.3}
    assert hashed_settings(expanded(mine))["controller"] == {"avoid_distance": 0.3}
    # the PFM's settings do not move its hash; its own do
    moved = parse_experiment(
        _with(kind=EXAMPLE, r_obs=0.2, gains={"k_tar": 1, "k_obs": 1, "k_form": 1}), "f.yaml"
    )
    assert settings_hash(expanded(moved)) == settings_hash(expanded(mine))
    own = parse_experiment(_with(kind=EXAMPLE, avoid_distance=0.4), "f.yaml")
    assert settings_hash(expanded(own)) != settings_hash(expanded(mine))
    # --controller of your own on a fis file: the same as its kind
    run = parse_experiment(_with(kind="fis"), "f.yaml", [EXAMPLE])
    assert settings_hash(expanded(run)) == settings_hash(expanded(mine))
    fis = summary_record(parse_experiment(_with(), "f.yaml"), "f.yaml", [])
    assert set(fis["fixed_gains"]) == {"k_tar", "k_obs", "k_form"} and "rules" in fis["fis"]
    assert "r_obs" in fis["settings"]["controller"]


def _make(exp, scene):  # pragma: no cover - never built
    raise AssertionError


def test_settings_as_a_mapping_of_defaults() -> None:
    entry = controllers.ControllerEntry(_make, settings={"gain": 1.5, "mode": "calm"})
    exp = parse_experiment(_with(), "f.yaml")
    assert controllers.settings_of(exp, entry).model_dump() == {"gain": 1.5, "mode": "calm"}
    model = controllers.settings_model(entry)
    assert model(gain=2).gain == 2.0 and model.model_fields["mode"].annotation is str
    with pytest.raises(ValueError, match="settings: expected identifiers other than kind"):
        controllers.ControllerEntry(_make, settings={"kind": 1})
