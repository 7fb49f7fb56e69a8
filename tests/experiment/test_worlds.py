"""Scenario families: strict specs, seeded worlds, and every world feasible and valid — checked
with shapely, independently of the generator's own geometry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point
from shapely.geometry import Polygon as ShapelyPolygon

from fpfm_cli.config.outline import box_polygon
from fpfm_cli.experiment.difficulty import CORRIDOR
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.experiment.worlds import (
    bundled_families,
    generate,
    load_family,
    parse_draw,
    parse_suite,
    world,
)
from fpfm_cli.runtime.errors import FpfmError

FAMILIES = sorted(bundled_families())
SAMPLE = 4  # worlds of each family checked here (the suite's tests run more)


def _geometry(ob: dict) -> shapely.Geometry:
    if ob["type"] == "circle":
        return Point(ob["center"]).buffer(ob["radius"], quad_segs=64)
    assert ob["type"] == "box"
    return ShapelyPolygon(box_polygon(ob["center"], ob["size"], ob["angle"]))


def test_four_bundled_families() -> None:
    assert FAMILIES == [
        "close_obstacles", "local_minimum_line", "local_minimum_sine", "narrow_passage"
    ]  # fmt: skip


@pytest.mark.parametrize("name", FAMILIES)
def test_worlds_are_valid_and_feasible(name: str) -> None:
    spec = load_family(name)
    margin = spec.family.margin
    for w in generate(spec, SAMPLE):
        exp = w.parsed()  # validates as a user's file
        scene = build_scene(exp)
        obstacles = [_geometry(ob) for ob in w.experiment["world"]["obstacles"]]
        radius = exp.robot.radius
        for (x, y, _), (xy, _) in zip(scene.starts, scene.jitter, strict=True):
            body = Point(x, y).buffer(radius + xy * np.sqrt(2))
            assert not any(body.intersects(o) for o in obstacles), w.name
        path = LineString(scene.path.points)
        clutter = obstacles[w.designed :]
        if spec.family.clutter is not None:
            least = spec.family.clutter.clear - 1e-3  # the stated margin (4-decimal centres)
            assert all(path.distance(o) >= least for o in clutter), w.name
        # feasible: a disk of the body diameter + margin gets from the path's start to its end
        # within the corridor (shapely: the free space's component holding the start)
        half = radius + margin / 2
        corridor = path.buffer(CORRIDOR - half)  # the corridor's edge is a wall too
        free = corridor.difference(shapely.unary_union([o.buffer(half) for o in obstacles]))
        start, end = Point(scene.path.points[0]), Point(scene.path.points[-1])
        parts = getattr(free, "geoms", [free])
        holding = [p for p in parts if p.buffer(1e-6).contains(start)]
        assert holding and holding[0].buffer(1e-6).contains(end), w.name


def test_same_spec_and_seed_same_worlds_whatever_n() -> None:
    spec = load_family("local_minimum_line")
    three = generate(spec, 3)
    again = world(load_family("local_minimum_line"), 2)
    assert three[1].experiment == again.experiment
    assert [w.name for w in three] == [f"local_minimum_line-{k:03d}" for k in (1, 2, 3)]
    assert three[0].experiment != three[1].experiment


def test_pair_family_gates_span_the_gap() -> None:
    spec = load_family("close_obstacles")
    w = generate(spec, 1)[0]
    ((a, b),) = w.experiment["metrics"]["gates"]
    posts = [
        Point(ob["center"]).buffer(ob["radius"]) for ob in w.experiment["world"]["obstacles"][:2]
    ]
    assert np.hypot(b[0] - a[0], b[1] - a[1]) == pytest.approx(w.drawn["pair.gap"], abs=2e-4)
    assert LineString([a, b]).distance(posts[0]) < 2e-4
    assert LineString([a, b]).distance(posts[1]) < 2e-4


def _spec(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "family.yaml"
    path.write_text(text)
    return path


BASE = "name: fam\nbase: local_minimum_line\n"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (BASE + "posts: {count: 1, at: 2.0, radius: 0.1, widht: 3}\n",
         "posts.widht: unknown key"),
        (BASE + "colour: red\n", "colour: unknown key"),
        (BASE + "posts: {count: 1.5, at: 2.0, radius: 0.1}\n", "posts.count: expected whole"),
        (BASE + "posts: {count: 1, at: 2.0, radius: {uniform: [0.2, 0.1]}}\n",
         "posts.radius: expected uniform: [low, high] with low <= high"),
        (BASE + "posts: {count: 1, at: 2.0, radius: {gauss: 1}}\n",
         "posts.radius: expected a number"),
        (BASE + "posts: {count: 1, at: 2.0, radius: -0.1}\n", "posts.radius: expected values > 0"),
        (BASE + "path: {amplitude: 0.3}\n", "path.amplitude: expected a field of a line path"),
        ("name: fam\nbase: no_such_experiment\n", "no_such_experiment: no bundled experiment"),
    ],
)  # fmt: skip
def test_bad_specs_are_one_line_naming_file_and_field(
    tmp_path: Path, text: str, expected: str
) -> None:
    path = _spec(tmp_path, text)
    with pytest.raises(FpfmError) as caught:
        load_family(path)
    lines = caught.value.lines
    assert len(lines) == 1, lines
    assert expected in lines[0]
    if "bundled" not in expected:
        assert lines[0].startswith(str(path)) and "(line " in lines[0]


def test_infeasible_family_is_refused(tmp_path: Path) -> None:
    path = _spec(tmp_path, BASE + "pair: {at: 2.5, radius: 0.3, gap: 0.15}\n")
    with pytest.raises(FpfmError, match=r"no feasible world 1 in 200 draws .*narrowest gap"):
        generate(load_family(path), 1)


def test_draws() -> None:
    rng = np.random.default_rng(0)
    normal = parse_draw({"normal": [0.0, 1.0], "bounds": [-0.5, 0.5]})
    assert all(-0.5 <= normal.sample(rng) <= 0.5 for _ in range(200))
    counts = {parse_draw({"uniform": [1, 3]}, integer=True).count(rng) for _ in range(200)}
    assert counts == {1, 2, 3}
    assert parse_draw({"choice": [0.2, 0.4]}).sample(rng) in (0.2, 0.4)
    assert parse_suite("narrow_passage:12") == ("narrow_passage", 12)
    assert parse_suite("dir/fam.yaml") == ("dir/fam.yaml", None)


def test_a_family_elsewhere_of_a_base_with_its_own_map_generates_worlds_that_run(
    tmp_path: Path,
) -> None:
    import shutil

    from fpfm_cli.experiment.loading import parse_experiment

    shutil.copytree(Path(__file__).parents[2] / "experiments" / "maps", tmp_path / "exp" / "maps")
    shutil.copy(Path(__file__).parents[2] / "experiments" / "lab_room.yaml", tmp_path / "exp")
    (tmp_path / "specs").mkdir()
    spec = tmp_path / "specs" / "lab.yaml"
    spec.write_text("name: lab\nbase: ../exp/lab_room.yaml\nstart: {spread: 0.02}\n")
    (made,) = generate(load_family(spec), 1)
    assert made.experiment["world"]["map"] == str(tmp_path / "exp" / "maps" / "lab_room.yaml")
    exp = parse_experiment(made.experiment, str(tmp_path / "elsewhere" / "w.yaml"))
    assert exp.occupancy is not None


@pytest.mark.parametrize("text", ["", "narrow_passage:0", "narrow_passage:-2", "x:5001"])
def test_a_bad_suite_is_one_line(text: str) -> None:
    with pytest.raises(FpfmError, match=r"expected SPEC\[:N\]"):
        parse_suite(text)
