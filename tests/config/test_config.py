"""Experiment YAML: defaults, and one clear line per problem for every kind of bad input."""

from __future__ import annotations

import copy
import json

import pytest
import yaml
from conftest import MINIMAL

from fpfm_cli.experiment.loading import load_experiment
from fpfm_cli.runtime.errors import FpfmError


def with_(path: str, value):
    """MINIMAL with the dotted ``path`` set to ``value``."""
    data = copy.deepcopy(MINIMAL)
    node = data
    keys = path.split(".")
    for k in keys[:-1]:
        node = node.setdefault(k, {}) if not k.isdigit() else node[int(k)]
    if keys[-1].isdigit():
        node[int(keys[-1])] = value
    else:
        node[keys[-1]] = value
    return data


def test_defaults_are_the_documented_ones(write_yaml):
    exp = load_experiment(write_yaml(MINIMAL))
    assert (exp.dt, exp.runs, exp.n_robots, exp.steps) == (0.1, 2, 3, 50)
    assert (exp.robot.v_max, exp.robot.omega_max, exp.robot.radius) == (0.22, 2.84, 0.105)
    assert exp.robot.wheel_separation == 0.160
    assert (exp.lidar.beams, exp.lidar.range_min, exp.lidar.range_max) == (360, 0.12, 3.5)
    assert (exp.lidar.noise, exp.lidar.sigma) == ("gaussian", 0.01)
    assert (exp.comms.delay, exp.comms.drop) == (0.0, 0.0)
    assert exp.controller.kind == "fis" and len(exp.fis.rules) == 12


def test_odometry_is_off_unless_given_and_then_the_burgers(write_yaml):
    exp = load_experiment(write_yaml(MINIMAL))
    assert exp.odometry is None and exp.metrics.pose == "truth"
    on = load_experiment(write_yaml(with_("odometry", {}) | {"metrics": {"pose": "estimate"}}))
    assert on.odometry is not None and on.metrics.pose == "estimate"
    o = on.odometry
    assert (o.ticks_per_rev, o.wheel_radius) == (4096, 0.033)
    assert (o.gyro_noise, o.gyro_bias) == (0.01, 0.01)  # deg/s/√Hz, deg/s


def test_duration_defaults_to_path_time_plus_20_s(write_yaml):
    data = copy.deepcopy(MINIMAL)
    del data["duration"]
    assert load_experiment(write_yaml(data)).duration == 40.0  # 2 m at 0.1 m/s + 20 s


BROKEN = [
    (with_("dt", -0.1), "dt", "a number > 0"),
    (with_("dt", 0), "dt", "a number > 0"),
    (with_("duration", 0), "duration", "a number > 0"),
    (with_("runs", "five"), "runs", "a whole number"),
    (with_("lidar", {"range_min": 4.0}), "lidar", "range_min (4.0) must be smaller"),
    (with_("lidar", {"range_max": -1}), "lidar.range_max", "a number > 0"),
    (with_("world.obstacles.0.radius", -0.1), "world.obstacles[0].radius", "a number > 0"),
    (
        with_("world.obstacles.0", {"type": "blob"}),
        "world.obstacles[0]",
        "expected a 'type' key, one of circle, wall, box, polygon, found 'blob'",
    ),
    (with_("world.obstacles.0", {"center": [1, 1]}), "world.obstacles[0]", "a 'type' key"),
    (with_("reference.speed", "fast"), "reference.speed", "number"),
    (with_("colour", "red"), "colour", "unknown key"),
    (
        with_("robots", {"count": 3, "starts": [{"pose": [0, 0]}] * 3}),
        "robots.starts[0].pose",
        "found too few items",
    ),
    (
        with_("controller.fis", {"inputs": {"d_obs": {"universe": [0.5, 0.1], "sets": {}}}}),
        "controller.fis.inputs.d_obs",
        "",
    ),
    (with_("comms.drop", 1.5), "comms.drop", "a number >= 0 and < 1"),
    (with_("runs", True), "runs", "a whole number"),
    (
        with_("reference.path", {"type": "waypoints", "points": [[0, 0], [0, 0]]}),
        "reference.path",
        "must not all coincide",
    ),
    (with_("lidar", {"rate": 4.0}), "lidar.rate", "whole number of dt"),
    (with_("comms", {"delay": 0.04}), "comms.delay", "whole number of dt"),
    (with_("duration", 0.01), "duration", "at least one step"),
    (with_("odometry", {"ticks_per_rev": 0.5}), "odometry.ticks_per_rev", "a whole number >= 1"),
    (with_("odometry", {"gyro_bias": -1}), "odometry.gyro_bias", "a number >= 0"),
    (with_("odometry", {"gyro": 1}), "odometry.gyro", "did you mean"),
    (with_("metrics", {"pose": True}), "metrics.pose", "one of truth, estimate"),
    (with_("metrics", {"pose": "estimate"}), "metrics", "needs an odometry: section"),
]


@pytest.mark.parametrize(("data", "where", "what"), BROKEN, ids=[b[1] for b in BROKEN])
def test_each_problem_names_file_field_and_expectation(write_yaml, data, where, what):
    path = write_yaml(data)
    with pytest.raises(FpfmError) as info:
        load_experiment(path)
    line = next(x for x in info.value.lines if where in x)
    assert line.startswith(f"{path}: {where}")
    assert what in line


def test_robot_starting_inside_an_obstacle(write_yaml):
    data = with_("robots", {"starts": [{"pose": [0, 0, 0]}, {"pose": [1.5, 0.05, 0]},
                                       {"pose": [0, 1, 0]}]})  # fmt: skip
    with pytest.raises(FpfmError) as info:
        load_experiment(write_yaml(data))
    assert "robots.starts[1].pose" in str(info.value)
    assert "overlapping world.obstacles[0]" in str(info.value)


def test_robots_overlapping_each_other(write_yaml):
    data = with_("robots", {"starts": [{"pose": [0, 0, 0]}, {"pose": [0.1, 0, 0]},
                                       {"pose": [0, 1, 0]}]})  # fmt: skip
    with pytest.raises(FpfmError, match=r"starts\[1\].pose: expected robots to start apart"):
        load_experiment(write_yaml(data))


@pytest.mark.parametrize(
    ("text", "expected"),
    [("", "file is empty"), ("name: [unclosed", "not valid YAML: line"),
     ("- a\n- b\n", "a mapping of settings"), ("\x00\x01", "not valid YAML")],
)  # fmt: skip
def test_unreadable_files(write_yaml, text, expected):
    with pytest.raises(FpfmError, match=expected):
        load_experiment(write_yaml(text))


def test_missing_file(tmp_path):
    with pytest.raises(FpfmError, match="file not found"):
        load_experiment(tmp_path / "nope.yaml")


def test_validate_ok_line(cli, write_yaml):
    result = cli("validate", write_yaml(MINIMAL))
    assert result.exit_code == 0, result.output
    assert "OK" in result.output and "3 robots, 1 obstacles, 50 steps" in result.output


def test_validate_errors_exit_2_without_traceback(cli, write_yaml):
    result = cli("validate", write_yaml(with_("dt", -1)))
    assert result.exit_code == 2
    assert "Traceback" not in result.output
    assert result.output.count("error:") == 1


def test_resolved_writes_out_the_derived_fis_and_gains_and_round_trips(cli, write_yaml):
    from fpfm_cli.config.fis import spec_to_dict
    from fpfm_cli.experiment.controllers import fixed_gains

    result = cli("validate", write_yaml(MINIMAL), "--resolved")
    assert result.exit_code == 0, result.output
    resolved = yaml.safe_load(result.output)
    first = load_experiment(write_yaml(MINIMAL))
    assert resolved["lidar"]["beams"] == 360
    assert resolved["controller"]["fis"] == spec_to_dict(first.fis)  # not null
    assert resolved["controller"]["gains"] == fixed_gains(first).model_dump()  # not a name
    assert result.output.startswith("# controller.fis: derived from formation.r_form")
    again = load_experiment(write_yaml(resolved, "again.yaml"))
    assert again.fis == first.fis and fixed_gains(again) == fixed_gains(first)
    as_json = json.loads(cli("validate", write_yaml(MINIMAL), "--resolved", "--json").output)
    assert as_json == resolved
    assert "# controller.gains: the FIS's output in free space" in result.output
    # gains the YAML gives are not called derived
    given = {**MINIMAL, "controller": {"gains": {"k_tar": 0.5, "k_obs": 0.5, "k_form": 0.5}}}
    output = cli("validate", write_yaml(given, "given.yaml"), "--resolved").output
    assert (
        "controller.fis: derived" in output and "controller.gains:" not in output.split("\nname")[0]
    )


def test_a_fis_override_survives_resolving(cli, write_yaml):
    override = {
        "inputs": {
            "d_obs": {
                "universe": [0.1, 0.5],
                "sets": {
                    "Danger": {"mf": "trapmf", "params": [0.1, 0.1, 0.15, 0.25]},
                    "Caution": {"mf": "trimf", "params": [0.15, 0.275, 0.4]},
                    "Safety": {"mf": "trapmf", "params": [0.3, 0.45, 0.5, 0.5]},
                },
            }
        }
    }
    data = MINIMAL | {"controller": {"fis": override}}
    resolved = yaml.safe_load(cli("validate", write_yaml(data), "--resolved").output)
    assert resolved["controller"]["fis"]["inputs"]["d_obs"] == override["inputs"]["d_obs"]
    again = load_experiment(write_yaml(resolved, "again.yaml"))
    assert again.fis == load_experiment(write_yaml(data)).fis


def test_every_bundled_experiment_validates(cli):
    from fpfm_cli.experiment.catalog import bundled

    names = list(bundled())
    assert "narrow_passage" in names
    result = cli("validate", *names)
    assert result.exit_code == 0, result.output
    assert result.output.count("OK") == len(names)


def test_resolved_of_a_controller_of_your_own_prints_its_settings(cli, write_yaml) -> None:
    path = write_yaml(
        {
            "name": "mine",
            "duration": 5.0,
            "reference": {"path": {"type": "line", "start": [0, 0], "end": [2, 0]}, "speed": 0.1},
            "controller": {"kind": "examples.my_controller:make"},
        }
    )
    result = cli("validate", path, "--resolved")
    assert result.exit_code == 0, result.output  # a KeyError traceback before
    controller = yaml.safe_load(result.stdout)["controller"]
    assert controller == {"kind": "examples.my_controller:make", "avoid_distance": 0.3}
