"""`fpfm animate`: streamed GIF/MP4 replays, checked by decoding them again."""

from __future__ import annotations

import copy
import itertools
import json
import math

import numpy as np
import pytest
from conftest import MINIMAL

from fpfm_cli.report import animate
from fpfm_cli.results.trace import file_sha256
from fpfm_cli.studies.replay import Step

Image = pytest.importorskip("PIL.Image")


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """MINIMAL run with both controllers (runs 1, 2)."""
    import yaml
    from typer.testing import CliRunner

    from fpfm_cli.cli.app import app

    root = tmp_path_factory.mktemp("animate")
    (root / "mini.yaml").write_text(yaml.safe_dump(MINIMAL))
    result = CliRunner().invoke(app, ["compare", str(root / "mini.yaml"), "--out", str(root)])
    assert result.exit_code == 0, result.output
    return root / "mini"


def _gif_frames(path):
    with Image.open(path) as im:
        for k in range(im.n_frames):
            im.seek(k)
            yield np.asarray(im.convert("RGB"))


def test_gif_decodes_to_the_drawn_frames_in_the_web_palette(results, cli, tmp_path):
    out = tmp_path / "run.gif"
    result = cli("animate", results, "--run", "2", "--every", "3", "--out", out)
    assert result.exit_code == 0, result.output
    steps = int(MINIMAL["duration"] / 0.1) + 1
    decoded = list(_gif_frames(out))
    assert len(decoded) == math.ceil(steps / 3)
    # the same frames drawn again, quantised as the writer does: the GIF must hold exactly them
    from fpfm_cli.studies.folder_run import find_run
    from fpfm_cli.studies.replay import trace_steps

    stored = find_run(str(results), "fis", 2)
    geometry = stored.summary["geometry"]
    opts = animate.Options(every=3)
    width, height, columns = animate.frame_layout(geometry, 1, opts.width)
    panel = animate.Panel(stored.label, trace_steps(stored.trace_path, 3))
    drawn = animate.frames([panel], geometry, opts, (width, height), columns)
    for frame, gif in zip(drawn, decoded, strict=True):
        web = Image.fromarray(frame).convert("P", palette=Image.Palette.WEB,
                                             dither=Image.Dither.NONE).convert("RGB")  # fmt: skip
        np.testing.assert_array_equal(np.asarray(web), gif)
    assert decoded[0].shape == (height, width, 3)


def test_mp4_has_every_frame(results, cli, tmp_path):
    ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "run.mp4"
    result = cli("animate", results, "--controller", "fixed", "--every", "5", "--out", out)
    assert result.exit_code == 0, result.output
    reader = ffmpeg.read_frames(str(out))
    meta = reader.__next__()
    frames = sum(1 for _ in reader)
    assert frames == math.ceil(51 / 5)
    assert meta["size"][0] == 720


def test_frames_are_drawn_as_the_steps_arrive(results):
    """A replay pulls only the steps of the frames it has drawn: nothing is buffered."""
    pulled = 0

    def endless():
        nonlocal pulled
        pose = np.zeros((3, 3))
        for k in itertools.count():
            pulled += 1
            yield Step(0.1 * k, pose + np.array([0.01 * k, 0, 0]), pose[:, :2], np.zeros(3, bool))

    from fpfm_cli.studies.folder_run import find_run

    geometry = find_run(str(results)).summary["geometry"]
    opts = animate.Options(every=10, width=320)
    size = animate.frame_layout(geometry, 1, opts.width)
    frames = animate.frames([animate.Panel("x", endless())], geometry, opts, size[:2], size[2])
    for _ in range(4):
        next(frames)
    assert pulled == 31  # steps 0, 10, 20, 30


def _red_pixels(frame):
    return int(((frame[..., 0] > 230) & (frame[..., 1] < 40) & (frame[..., 2] < 40)).sum())


def test_contacts_are_marked_red(results):
    from fpfm_cli.studies.folder_run import find_run

    geometry = find_run(str(results)).summary["geometry"]
    opts = animate.Options(every=1, width=320)
    size = animate.frame_layout(geometry, 1, opts.width)
    pose = np.array([[0.5, 0.0, 0.0], [1.0, 0.3, 0.0], [1.0, -0.3, 0.0]])

    def draw(collided):
        step = Step(0.0, pose, pose[:, :2], np.array(collided))
        return next(animate.frames([animate.Panel("x", [step])], geometry, opts, size[:2],
                                   size[2]))  # fmt: skip

    legend = _red_pixels(draw([False, False, False]))  # the legend's contact ×
    assert legend < 40
    assert _red_pixels(draw([False, True, False])) > legend + 20


def test_beams_forces_and_a_second_controller(results, cli, tmp_path):
    sizes = {}
    for name, extra in (("one", []), ("both", ["--vs", "fixed", "--show", "beams,forces"])):
        out = tmp_path / f"{name}.gif"
        result = cli("animate", results, "--every", "10", "--width", "400", "--out", out, *extra)
        assert result.exit_code == 0, result.output
        with Image.open(out) as im:
            assert im.n_frames == 6
            sizes[name] = im.size
    assert sizes["one"][0] == sizes["both"][0] == 400
    assert sizes["both"][1] > 1.8 * sizes["one"][1] - 40  # two panels stacked


def test_forces_need_a_trace_the_simulation_reproduces(results, cli, tmp_path):
    folder = tmp_path / "edited"
    import shutil

    shutil.copytree(results, folder)
    trace = folder / "runs/fis-seed1.csv"
    lines = trace.read_text().splitlines()
    fields = lines[20].split(",")
    fields[2] = str(float(fields[2]) + 0.01)  # x of one robot at one step
    lines[20] = ",".join(fields)
    trace.write_text("\n".join(lines) + "\n")
    result = cli("animate", folder, "--show", "forces", "--out", tmp_path / "x.gif")
    assert result.exit_code == 2 and "changed after it was written" in result.output
    # as another fpfm would have written it: its checksum recorded, the simulation differs
    summary = json.loads((folder / "summary.json").read_text())
    (entry,) = (e for e in summary["runs"] if e["trace"] == "runs/fis-seed1.csv")
    entry["trace_check"]["sha256"] = file_sha256(trace)
    (folder / "summary.json").write_text(json.dumps(summary))
    result = cli("animate", folder, "--show", "forces", "--out", tmp_path / "x.gif")
    assert result.exit_code == 2
    assert "another trace at t = 0.6 s" in result.output
    assert not (tmp_path / "x.gif").exists()


@pytest.mark.parametrize(("args", "expected"), [
    (["--out", "x.png"], "--out: expected a .gif or .mp4 file"),
    (["--show", "lasers"], "--show: expected a comma-separated subset of beams, forces"),
    (["--fps", "0"], "--fps: expected a number from 0.1 to 100"),
    (["--vs", "nope"], "--vs: expected one of fis, fixed, found 'nope'"),
])  # fmt: skip
def test_bad_options_are_one_line(results, cli, tmp_path, args, expected):
    result = cli("animate", results, *[str(tmp_path / a) if a.endswith(".png") else a
                                       for a in args])  # fmt: skip
    assert result.exit_code == 2
    (line,) = result.output.strip().splitlines()
    assert expected in line


def test_a_scored_recording_replays(results, cli, tmp_path):
    """Traces of `fpfm score` (no simulation behind them) replay like simulated ones."""
    pytest.importorskip("rosbags")
    exp = copy.deepcopy(MINIMAL)
    assert cli("export", results, "--out", tmp_path / "bags").exit_code == 0
    import yaml

    (tmp_path / "mini.yaml").write_text(yaml.safe_dump(exp))
    assert cli("score", tmp_path / "bags/mini-fis-seed1", "--experiment", tmp_path / "mini.yaml",
               "--out", tmp_path).exit_code == 0  # fmt: skip
    result = cli("animate", tmp_path / "mini-bag", "--every", "10", "--out", tmp_path / "b.gif")
    assert result.exit_code == 0, result.output
    for command in (["animate", "--show", "beams", "--out", tmp_path / "x.gif"], ["export"]):
        result = cli(command[0], tmp_path / "mini-bag", *command[1:])  # nothing to simulate
        assert result.exit_code == 2
        (line,) = result.output.strip().splitlines()
        assert "is a recording scored from" in line and "not a simulated run" in line


@pytest.fixture
def own_copy(results, tmp_path):
    """A copy of the results folder (``OUT/mini``) and its experiment file, to add runs to."""
    import shutil

    import yaml

    folder = tmp_path / "out/mini"
    shutil.copytree(results, folder)
    (tmp_path / "mini.yaml").write_text(yaml.safe_dump(MINIMAL))
    return folder


def test_the_default_replay_survives_the_next_run(own_copy, cli, tmp_path):
    import pandas as pd

    store = pd.read_parquet(own_copy / "store/results.parquet")  # the hash the store names
    (settings, seed), *others = store[["settings", "seed"]].drop_duplicates().itertuples(False)
    assert not others
    group = f"{settings}-seed{seed}"
    result = cli("animate", own_copy, "--vs", "fixed", "--every", "10", "--width", "320")
    assert result.exit_code == 0, result.output
    made = own_copy / "animations" / group / "fis-vs-fixed-seed1.gif"
    assert made.is_file() and f"wrote {made}" in result.output.replace("\n", "")
    before = made.read_bytes()
    run = cli("run", tmp_path / "mini.yaml", "--runs", "1", "--jobs", "1", "--out", own_copy.parent)
    assert run.exit_code == 0, run.output
    assert made.read_bytes() == before  # carried over by the publication, not deleted


def test_writers_inside_a_results_folder_hold_its_lock(own_copy, cli, tmp_path):
    from fpfm_cli.results.transaction import FolderLock

    lock = FolderLock(own_copy)
    lock.acquire()  # another fpfm command writing the folder
    try:
        busy = cli("animate", own_copy, "--every", "10", "--width", "320")
        assert busy.exit_code == 2
        (line,) = busy.output.strip().splitlines()
        assert f"{own_copy}: in use by another fpfm process" in line
        assert not (own_copy / "animations").exists()
        outside = cli("animate", own_copy, "--every", "10", "--width", "320",
                      "--out", tmp_path / "elsewhere.gif")  # fmt: skip
        assert outside.exit_code == 0, outside.output  # reading needs no lock
    finally:
        lock.release()


@pytest.mark.parametrize("place", ["x.gif", "runs/x.gif", "store/x.gif", "earlier/x.gif"])
def test_a_replay_where_the_next_run_deletes_it_is_refused(own_copy, cli, place):
    result = cli("animate", own_copy, "--out", own_copy / place)
    assert result.exit_code == 2
    (line,) = result.output.strip().splitlines()
    assert "where the next fpfm run or compare deletes it" in line
    assert not (own_copy / place).exists()


def test_a_bag_inside_the_results_folder_is_a_kept_sub_folder_or_refused(own_copy, cli):
    pytest.importorskip("rosbags")
    result = cli("export", own_copy, "--out", own_copy / "runs")
    assert result.exit_code == 2
    assert "where the next fpfm run or compare deletes it" in result.output
    assert cli("export", own_copy, "--out", own_copy).exit_code == 0  # own_copy/mini-fis-seed1/
    assert (own_copy / "mini-fis-seed1/metadata.yaml").is_file()
