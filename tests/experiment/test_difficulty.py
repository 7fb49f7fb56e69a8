"""The difficulty descriptors against closed forms and shapely."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point
from shapely.geometry import Polygon as ShapelyPolygon

from fpfm_cli.config.outline import box_polygon
from fpfm_cli.experiment.catalog import resolve_experiment
from fpfm_cli.experiment.difficulty import CELL, CORRIDOR, NEAR, descriptors
from fpfm_cli.experiment.loading import load_experiment, parse_experiment, read_yaml
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.experiment.worlds import generate, load_family


def _with(name: str, obstacles: list[dict], gates: list | None = None) -> dict:
    data = copy.deepcopy(dict(read_yaml(resolve_experiment(name))))
    data["world"] = {"obstacles": obstacles}
    data.pop("metrics", None)
    if gates:
        data["metrics"] = {"gates": gates}
    return data


@pytest.mark.parametrize("width", [0.45, 0.6, 0.8])
def test_passage_gap_is_its_width(width: float) -> None:
    walls = [
        {"type": "box", "center": [2.5, s * (width / 2 + 0.25)], "size": [1.0, 0.5]}
        for s in (1, -1)
    ]
    found = descriptors(parse_experiment(_with("local_minimum_line", walls), "t"))
    assert found["narrowest_gap"] == pytest.approx(width, abs=2 * CELL)
    assert found["gap_ratio"] == pytest.approx(width / 0.21, abs=2 * CELL / 0.21)
    assert found["obstacles_on_path"] == 0
    assert found["path_clearance"] == pytest.approx(width / 2, abs=1e-9)


def test_post_on_the_path_leaves_the_corridor_beside_it() -> None:
    post = [{"type": "circle", "center": [2.5, 0.0], "radius": 0.12}]
    found = descriptors(parse_experiment(_with("local_minimum_line", post), "t"))
    assert found["narrowest_gap"] == pytest.approx(CORRIDOR - 0.12, abs=2 * CELL)
    assert found["obstacles_on_path"] == 1
    assert found["slot_conflicts"] == 1  # the leading robot's track only (rear slots ±0.25 m)
    assert found["path_clearance"] == pytest.approx(-0.12, abs=1e-3)


def test_gate_bounds_the_gap() -> None:
    exp = load_experiment("close_obstacles")
    assert descriptors(exp)["narrowest_gap"] == pytest.approx(0.30, abs=2 * CELL)


@pytest.mark.parametrize("name", ["narrow_passage", "local_minimum_sine"])
def test_free_fraction_and_clearance_against_shapely(name: str) -> None:
    w = generate(load_family(name), 1)[0]
    exp = w.parsed()
    found = descriptors(exp)
    path = LineString(build_scene(exp).path.points)
    shapes = []
    for ob in w.experiment["world"]["obstacles"]:
        if ob["type"] == "circle":
            shapes.append(Point(ob["center"]).buffer(ob["radius"], quad_segs=64))
        else:
            shapes.append(ShapelyPolygon(box_polygon(ob["center"], ob["size"], ob["angle"])))
    union = shapely.unary_union(shapes)
    near = path.buffer(NEAR, quad_segs=64)
    blocked = near.intersection(union.buffer(exp.robot.radius, quad_segs=64))
    assert found["free_fraction"] == pytest.approx(1 - blocked.area / near.area, abs=0.01)
    on_path = sum(path.distance(s) < exp.robot.radius for s in shapes)
    assert found["obstacles_on_path"] == on_path
    inside = path.intersects(union)
    clearance = found["path_clearance"]
    assert (clearance < 0) == inside
    if not inside:
        assert clearance == pytest.approx(path.distance(union), abs=CELL)
    assert np.isfinite(found["narrowest_gap"])
