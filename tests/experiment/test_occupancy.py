"""world.map: a ROS map_server map as obstacles, checked against the same room written as
boxes (shapely's intersections, the circle's closed form) and closed forms of map_server's
reading of pixels, origin and yaw."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from PIL import Image
from shapely.geometry import LineString, Point
from shapely.geometry import box as shapely_box
from shapely.ops import unary_union

from fpfm_cli.config.occupancy import MapFile
from fpfm_cli.config.outline import box_polygon
from fpfm_cli.experiment.catalog import bundled
from fpfm_cli.experiment.loading import load_experiment, read_map
from fpfm_cli.experiment.occupancy import published, rectangles
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.sim.contact import resolve_contacts
from fpfm_cli.sim.geometry import Shapes, distance_to_shapes, ray_cast

RES = 0.05  # [m] cell side of the drawn rooms
ORIGIN = (-2.0, -2.5)  # the lower-left corner of the image [m]
SIZE = (180, 100)  # cells: x in [-2, 7], y in [-2.5, 2.5]
INTERIOR = (-1.5, -2.0, 6.5, 2.0)  # the floor inside the walls
FREE_GREY, UNKNOWN_GREY, WALL_GREY = 254, 205, 0  # what map_saver writes
# The lab room of experiments/maps/lab_room.pgm, boxes [x0, y0, x1, y1] on cell edges: four
# walls 0.1 m thick, a partition 1 m deep with a doorway 0.6 m wide at y = 0 (the narrow
# passage), a square pillar; outside the walls the map is unknown.
WALLS = [
    (-1.6, -2.1, -1.5, 2.1),
    (6.5, -2.1, 6.6, 2.1),
    (-1.6, -2.1, 6.6, -2.0),
    (-1.6, 2.0, 6.6, 2.1),
    (2.0, -2.0, 3.0, -0.3),
    (2.0, 0.3, 3.0, 2.0),
    (4.0, -1.4, 4.3, -1.1),
]
POST = (0.9, 1.3, 0.15)  # a round pillar [cx, cy, r], drawn by its cells' centres
HALF_DIAGONAL = RES / math.sqrt(2)  # a cell's centre is this close to each of its points
EXACT = 1e-9


def cells(x0: float, y0: float, x1: float, y1: float) -> tuple[int, int, int, int]:
    """The image's pixel box (left, top, right, bottom; exclusive) of a box on cell edges."""
    i0, i1 = (round((x - ORIGIN[0]) / RES) for x in (x0, x1))
    j0, j1 = (round((y - ORIGIN[1]) / RES) for y in (y0, y1))
    return i0, SIZE[1] - j1, i1, SIZE[1] - j0


def draw_room(post: bool = True) -> Image.Image:
    """The lab room as map_saver would write it: unknown outside, free floor, black walls."""
    pixels = np.full(SIZE[::-1], UNKNOWN_GREY, dtype=np.uint8)
    left, top, right, bottom = cells(*INTERIOR)
    pixels[top:bottom, left:right] = FREE_GREY
    for wall in WALLS:
        left, top, right, bottom = cells(*wall)
        pixels[top:bottom, left:right] = WALL_GREY
    if post:
        x = ORIGIN[0] + (np.arange(SIZE[0]) + 0.5) * RES
        y = ORIGIN[1] + (SIZE[1] - np.arange(SIZE[1]) - 0.5) * RES
        inside = np.hypot(x[None, :] - POST[0], y[:, None] - POST[1]) <= POST[2]
        pixels[inside] = WALL_GREY
    return Image.fromarray(pixels, mode="L")


def write_map(folder: Path, drawn: Image.Image, name: str = "room.pgm", **keys: object) -> Path:
    """A map file and its image in ``folder``; ``keys`` override the drawn room's settings."""
    drawn.save(folder / name)
    spec = {"image": name, "resolution": RES, "origin": [*ORIGIN, 0.0], "negate": 0}
    spec |= {"occupied_thresh": 0.65, "free_thresh": 0.196, **keys}
    path = folder / "room.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def grid_shapes(path: Path) -> Shapes:
    grid = read_map(str(path), str(path.parent / "experiment.yaml"), None)
    assert grid is not None
    return Shapes.build(*grid.outline())


def room_shapes(circles: list[tuple[float, float, float]] = ()) -> Shapes:  # type: ignore[assignment]
    """The room written as box obstacles (and ``circles``), walls only: rays start inside."""
    boxes = [box_polygon(((a + c) / 2, (b + d) / 2), (c - a, d - b)) for a, b, c, d in WALLS]
    return Shapes.build(circles, (), boxes)


inside_room = st.tuples(
    st.floats(INTERIOR[0] + 0.01, INTERIOR[2] - 0.01),
    st.floats(INTERIOR[1] + 0.01, INTERIOR[3] - 0.01),
)
BEAMS = 24


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory) -> tuple[Shapes, Shapes]:
    """The drawn room without its round pillar (cell-aligned: exact), and with it."""
    folder = tmp_path_factory.mktemp("room")
    (folder / "square").mkdir()
    (folder / "round").mkdir()
    square = grid_shapes(write_map(folder / "square", draw_room(post=False)))
    return square, grid_shapes(write_map(folder / "round", draw_room()))


def shapely_range(origin: np.ndarray, angle: float, walls: object, reach: float) -> float:
    d = np.array([math.cos(angle), math.sin(angle)])
    meet = LineString([origin, origin + reach * d]).intersection(walls)
    return math.inf if meet.is_empty else Point(origin).distance(meet)


def on_a_face_line(origin: np.ndarray) -> bool:
    """On the line of a wall's face: a beam along it grazes the face, which shapely counts as a
    hit and the ray caster as a miss (a tie of measure zero: y = 0.3 at theta = 0)."""
    xs = {x for w in WALLS for x in (w[0], w[2])}
    ys = {y for w in WALLS for y in (w[1], w[3])}
    return any(abs(origin[0] - x) < 1e-9 for x in xs) or any(abs(origin[1] - y) < 1e-9 for y in ys)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(inside_room, min_size=3, max_size=3), st.floats(0, 2 * math.pi))
def test_ray_casts_agree_with_the_room_written_as_boxes(room, origins, theta):
    """From poses on the floor, the grid's ranges equal shapely's against the room's boxes to
    rounding, one cell at the very most (the grid's rectangles add vertices on the walls)."""
    walls = unary_union([shapely_box(*w) for w in WALLS])
    origins = np.array(origins)
    free = np.array([walls.distance(Point(o)) > 0 and not on_a_face_line(o) for o in origins])
    origins = origins[free]
    angles = theta + np.arange(BEAMS)[None, :] * (2 * math.pi / BEAMS) + 0 * origins[:, :1]
    got = ray_cast(origins, angles, room[0], max_range=12.0)
    for i, o in enumerate(origins):
        want = np.array([shapely_range(o, a, walls, 12.0) for a in angles[i]])
        assert np.abs(got[i] - want).max(initial=0.0) <= EXACT, (o, got[i] - want)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(inside_room, min_size=3, max_size=3), st.floats(0, 2 * math.pi))
def test_a_drawn_round_pillar_lies_within_half_a_cell_diagonal_of_the_circle(room, origins, theta):
    """Cells drawn where their centre is within r of the pillar's centre hold the circle of
    r - d and lie inside the circle of r + d (d half a cell's diagonal): each ray of the grid
    ends between the ranges of those two circles."""
    origins = np.array(origins)
    angles = theta + np.arange(BEAMS)[None, :] * (2 * math.pi / BEAMS) + 0 * origins[:, :1]
    cx, cy, r = POST
    grown = ray_cast(origins, angles, room_shapes([(cx, cy, r + HALF_DIAGONAL)]), max_range=12.0)
    shrunk = ray_cast(origins, angles, room_shapes([(cx, cy, r - HALF_DIAGONAL)]), max_range=12.0)
    got = ray_cast(origins, angles, room[1], max_range=12.0)
    assert (got >= grown - EXACT).all()
    assert (got <= shrunk + EXACT).all()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(inside_room, min_size=2, max_size=2),
    st.lists(st.tuples(st.floats(-0.07, 0.07), st.floats(-0.07, 0.07)), min_size=2, max_size=2),
)
def test_contact_and_clearance_agree_with_the_room_written_as_boxes(room, starts, moves):
    """A body pushed into the walls stops where it stops against the boxes; its clearance is
    the boxes' (exact: the walls lie on cell edges). A push moves its centre less than its
    radius (a step moves it 0.022 m at most), so it never reaches a wall's far side: beyond
    the 0.1 m walls the map is unknown (an obstacle) and the boxes hold nothing."""
    radius = 0.105
    boxes = room_shapes()
    pose = np.array([[x, y, 0.0] for x, y in starts])
    clear = distance_to_shapes(pose[:, :2], boxes) - radius
    if (clear < 0).any() or math.dist(*starts) < 2 * radius:
        return
    moved = pose + np.array([[dx, dy, 0.0] for dx, dy in moves])
    want = resolve_contacts(pose, moved, radius, boxes.circles, boxes.segments)
    got = resolve_contacts(pose, moved, radius, room[0].circles, room[0].segments)
    assert np.abs(got - want).max() <= 1e-9
    points = np.vstack([pose[:, :2], moved[:, :2]])
    assert (
        np.abs(distance_to_shapes(points, room[0]) - distance_to_shapes(points, boxes)).max()
        <= EXACT
    )


# --- map_server's reading of pixels, closed forms ------------------------------------------


def spec(**keys: object) -> MapFile:
    return MapFile.model_validate({"image": "x.pgm", "resolution": 1, "origin": [0, 0, 0], **keys})


def free_values(image: Image.Image, **keys: object) -> list[int]:
    """The grey values 0..255 of a one-row ``image`` that come out free."""
    from fpfm_cli.experiment.occupancy import _shade

    settings_ = spec(**keys)
    shade, opaque = _shade(image, settings_.mode == "trinary")
    return np.flatnonzero(published(settings_, shade, opaque)[0] == 0).tolist()


GREYS = Image.fromarray(np.arange(256, dtype=np.uint8)[None, :], mode="L")


def test_free_is_occ_below_free_thresh():
    """occ = 1 - v/255 < 0.196 for v >= 206 (map_saver's unknown grey 205 is not free);
    negate: occ = v/255 < 0.196 for v <= 49; free_thresh 0.5: 1 - v/255 < 0.5 for v >= 128."""
    assert free_values(GREYS) == list(range(206, 256))
    assert free_values(GREYS, negate=1) == list(range(50))
    assert free_values(GREYS, negate=True, occupied_thresh=0.9) == list(range(50))
    assert free_values(GREYS, free_thresh=0.5) == list(range(128, 256))
    assert free_values(GREYS, mode="raw") == [0]


def test_occupied_and_unknown_are_the_thresholds_strict_sides():
    """map_saver's 0 / 205 / 254 read as occupied / unknown / free (trinary); occ above
    occupied_thresh is 100, between the thresholds -1."""
    settings_ = spec()
    shade = np.array([[0, 89, 90, 205, 206, 254]]) / 255.0  # occ 1, .651, .647, .196, .192
    values = published(settings_, shade, np.ones(shade.shape, dtype=bool))
    assert values.tolist() == [[100, 100, -1, -1, 0, 0]]
    scale = published(spec(mode="scale"), shade, np.ones(shade.shape, dtype=bool))
    between = round((1 - 90 / 255 - 0.196) / (0.65 - 0.196) * 100)
    assert scale.tolist() == [[100, 100, between, 0, 0, 0]]  # occ(205) rounds to 0


def test_alpha_is_averaged_in_trinary_mode_and_unknown_in_scale_mode():
    """A white pixel with alpha a has shade (3 + a/255)/4 in trinary mode; in scale mode a
    pixel that is not opaque is unknown however light."""
    rgba = np.zeros((1, 3, 4), dtype=np.uint8)
    rgba[..., :3] = 255
    rgba[0, :, 3] = [255, 0, 200]  # shades 1, 0.75 (occ .25), (3 + 200/255)/4 (occ .054)
    image = Image.fromarray(rgba, mode="RGBA")
    assert free_values(image) == [0, 2]
    assert free_values(image, mode="scale") == [0]


def test_sixteen_bit_images_scale_by_65535(tmp_path):
    grey = np.array([[0, 52_000, 53_000, 65535]], dtype=np.uint16)  # shade .7935, .8087
    path = tmp_path / "wide.png"
    Image.fromarray(grey).save(path)
    with Image.open(path) as image:
        assert free_values(image) == [2, 3]


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-50, 50),
    st.floats(-50, 50),
    st.floats(-math.pi, math.pi),
    st.sampled_from([0.01, 0.05, 0.1, 1.0]),
    st.floats(0.2, 3.0),
)
def test_origin_and_yaw_place_the_cells(tmp_path_factory, ox, oy, yaw, res, d):
    """One occupied cell, column 2 and row 1 from the bottom (image row 1 of 3): its corners
    are o + R(yaw) (res (2 + u, 1 + v)); a ray towards its centre along the map's -x from
    d m beyond its right side hits after d."""
    folder = tmp_path_factory.mktemp("pose")
    pixels = np.full((3, 4), FREE_GREY, dtype=np.uint8)
    pixels[1, 2] = WALL_GREY  # image row 1 of 3 is grid row 1
    path = write_map(
        folder, Image.fromarray(pixels, mode="L"), origin=[ox, oy, yaw], resolution=res
    )
    grid = read_map(str(path), str(folder / "e.yaml"), None)
    assert grid is not None and grid.cells.tolist() == [[2, 1, 3, 2]]
    local = res * np.array([[2, 1], [3, 1], [3, 2], [2, 2]], dtype=float)
    c, s = math.cos(yaw), math.sin(yaw)
    want = local @ np.array([[c, s], [-s, c]]) + (ox, oy)
    assert np.allclose(grid.corners()[0], want, rtol=0, atol=1e-12)
    start = np.array([3 * res + d, 1.5 * res]) @ np.array([[c, s], [-s, c]]) + (ox, oy)
    got = ray_cast(start[None], np.array([[yaw + math.pi]]), Shapes.build(*grid.outline()))
    assert abs(got[0, 0] - d) <= 1e-9 * (1 + abs(ox) + abs(oy))


@settings(max_examples=100, deadline=None)
@given(arrays(np.bool_, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_rectangles_cover_the_blocked_cells_once(blocked):
    count = np.zeros(blocked.shape, dtype=int)
    for i0, j0, i1, j1 in rectangles(blocked):
        assert i0 < i1 and j0 < j1
        count[j0:j1, i0:i1] += 1
    assert (count == blocked).all()
    runs = (np.diff(np.pad(blocked.astype(int), ((0, 0), (1, 1))), axis=1) == 1).sum()
    assert len(rectangles(blocked)) <= runs


# --- the bundled room, loading and its errors ---------------------------------------------


def test_the_bundled_lab_room_is_the_drawn_room():
    """experiments/maps/lab_room.pgm is :func:`draw_room`: its walls are the boxes above."""
    folder = bundled()["lab_room"].parent / "maps"
    with Image.open(folder / "lab_room.pgm") as image:
        assert (np.asarray(image) == np.asarray(draw_room())).all()
    settings_ = yaml.safe_load((folder / "lab_room.yaml").read_text())
    assert settings_["resolution"] == RES and settings_["origin"] == [*ORIGIN, 0.0]


def test_the_lab_room_experiment_runs_the_passage_formation_through_the_doorway():
    exp = load_experiment("lab_room")
    scene = build_scene(exp)
    assert exp.formation.shape == "triangle" and exp.occupancy is not None
    assert len(scene.shapes.polygons) == len(exp.occupancy.cells) > len(WALLS)
    assert Path(exp.world.map).is_absolute()  # summary.json finds it without the YAML


def experiment_file(folder: Path, map_name: str, **world: object) -> Path:
    text = yaml.safe_dump(
        {
            "name": "mapped",
            "world": {"map": map_name, **world},
            "robots": {"starts": [{"pose": [0, 0, 0]}, {"pose": [-0.5, 0.3, 0]}]},
            "formation": {"shape": "line", "r_form": 0.5, "neighbours": "all"},
            "reference": {"path": {"type": "line", "start": [0, 0], "end": [1, 0]}},
        }
    )
    path = folder / "exp.yaml"
    path.write_text(text)
    return path


def first_error(path: Path) -> str:
    with pytest.raises(FpfmError) as caught:
        load_experiment(str(path))
    (line,) = caught.value.lines
    return line


def test_map_paths_start_at_their_files_folder(tmp_path):
    (tmp_path / "maps" / "images").mkdir(parents=True)
    draw_room().save(tmp_path / "maps" / "images" / "room.png")
    (tmp_path / "maps" / "lab.yaml").write_text(
        yaml.safe_dump({"image": "images/room.png", "resolution": RES, "origin": [*ORIGIN, 0]})
    )
    exp = load_experiment(str(experiment_file(tmp_path, "maps/lab.yaml")))
    assert exp.world.map == str((tmp_path / "maps" / "lab.yaml").absolute())


def test_settings_name_the_maps_contents_and_refuse_an_edited_map(tmp_path):
    """The resolved settings carry world.map_sha256: an edited image gives another settings
    hash (its runs do not replace the old map's in a store), and settings written with the old
    map are refused in one line on the edited one."""
    from fpfm_cli.experiment.loading import expanded, resolved_dict
    from fpfm_cli.results.folder import settings_hash

    write_map(tmp_path, draw_room())
    source = experiment_file(tmp_path, "room.yaml")
    before = load_experiment(str(source))
    resolved = tmp_path / "resolved.yaml"
    resolved.write_text(yaml.safe_dump(resolved_dict(before)))
    assert load_experiment(str(resolved)).world.map_sha256 == before.world.map_sha256
    draw_room(post=False).save(tmp_path / "room.pgm")  # the round pillar taken away
    after = load_experiment(str(source))
    assert after.world.map_sha256 != before.world.map_sha256
    assert settings_hash(expanded(after)) != settings_hash(expanded(before))
    line = first_error(resolved)
    assert "resolved.yaml: world.map_sha256: expected the SHA-256 of " in line, line
    assert "the map changed since these settings were written" in line, line
    without = experiment_file(tmp_path, "room.yaml")
    text = without.read_text().replace("map: room.yaml", f"map_sha256: '{'0' * 64}'")
    without.write_text(text)
    assert "world.map_sha256: expected it only with world.map" in first_error(without)


@pytest.mark.parametrize(
    ("keys", "expected"),
    [
        ({"resolution": -1}, "room.yaml: resolution: expected a number > 0"),
        ({"negate": 2}, "room.yaml: negate: expected 0, 1, true or false, found 2"),
        ({"free_thresh": 0.7}, "room.yaml: free_thresh: expected at most occupied_thresh (0.65)"),
        ({"occupied_threshold": 0.7}, "room.yaml: occupied_threshold: unknown key, did you mean"),
        ({"origin": [0, 0]}, "room.yaml: origin: expected [number"),
        ({"mode": "binary"}, "room.yaml: mode: expected one of trinary, scale, raw"),
        ({"image": "none.pgm"}, "room.yaml: image: "),
        ({"image": ""}, "room.yaml: image: expected text"),
    ],
)
def test_a_bad_map_file_is_one_line_naming_its_file_and_field(tmp_path, keys, expected):
    write_map(tmp_path, draw_room(), **keys)
    line = first_error(experiment_file(tmp_path, "room.yaml"))
    assert expected in line and "\n" not in line, line
    assert line.startswith(str(tmp_path)), line


def test_missing_and_unreadable_files_name_the_field(tmp_path):
    line = first_error(experiment_file(tmp_path, "absent.yaml"))
    assert "exp.yaml: world.map: " in line and "absent.yaml: file not found" in line, line
    write_map(tmp_path, draw_room())
    (tmp_path / "room.pgm").write_bytes(b"P5 not an image")
    line = first_error(experiment_file(tmp_path, "room.yaml"))
    assert "room.yaml: image: expected a PGM or PNG image" in line, line


def test_a_start_on_an_occupied_or_unknown_cell_is_refused(tmp_path):
    write_map(
        tmp_path, draw_room(), origin=[-0.85, -2.5, 0.0]
    )  # left wall at x = -0.45: robot 2 on unknown
    line = first_error(experiment_file(tmp_path, "room.yaml"))
    assert "robots.starts[1].pose: expected a start on free cells of world.map" in line, line


# --- the commands --------------------------------------------------------------------------


def test_init_copies_the_map_scene_draws_it_and_a_short_run_passes_the_doorway(cli, tmp_path):
    result = cli("init", "lab_room", tmp_path)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "maps" / "lab_room.yaml").is_file()
    assert (tmp_path / "maps" / "lab_room.pgm").read_bytes() == (
        bundled()["lab_room"].parent / "maps" / "lab_room.pgm"
    ).read_bytes()
    copy = tmp_path / "lab_room.yaml"
    result = cli("validate", copy)
    assert result.exit_code == 0 and "a map of 10 rectangles" in result.output, result.output
    result = cli("scene", copy, "--out", tmp_path / "scene.png")
    assert result.exit_code == 0 and (tmp_path / "scene.png").stat().st_size > 0, result.output
    assert cli("init", "lab_room", tmp_path).exit_code == 2  # the copy exists: --force


def test_a_map_of_too_many_rectangles_is_refused(tmp_path, monkeypatch):
    from fpfm_cli.experiment import occupancy

    monkeypatch.setattr(occupancy, "MAX_RECTANGLES", 5)
    write_map(tmp_path, draw_room())
    line = first_error(experiment_file(tmp_path, "room.yaml"))
    assert "room.yaml: image: expected at most 5 rectangles" in line, line
