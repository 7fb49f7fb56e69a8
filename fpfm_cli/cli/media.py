"""``fpfm animate``, ``fpfm export`` and ``fpfm score``: see a run, share it, score a recording.

Mounted on the main app by ``fpfm_cli.cli.app``; the heavy or optional imports (matplotlib, the
``video`` and ``ros`` extras) happen inside the commands.
"""

# No `from __future__ import annotations`: typer reads every command's annotations at each
# start, and evaluating them from strings re-runs each typer.Option (0.01 s of a start).

from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from pathlib import Path
from typing import Annotated

import typer

from fpfm_cli.cli.common import console, load_file, print_results, progress_bar
from fpfm_cli.runtime.errors import FpfmError, user_errors
from fpfm_cli.runtime.optional import require

RunArg = Annotated[
    str, typer.Argument(help="a results folder (with summary.json) or one of its trace CSVs")
]
ControllerOpt = Annotated[
    str | None, typer.Option(help="which controller's run [the analysed one: fis if present]")
]
RunOpt = Annotated[int | None, typer.Option("--run", help="which run [the first]")]


@contextmanager
def _progress(label: str, total: int) -> Iterator[Callable[[int], None]]:
    """The commands' progress bar (:func:`~fpfm_cli.cli.common.progress_bar`); yields
    ``advance(n)``."""
    with progress_bar() as bar:
        task = bar.add_task(label, total=total)
        yield lambda n: bar.update(task, advance=n)


ANIMATIONS = "animations"  # RUN_FOLDER/animations/<hash>-seed<S>/: fpfm animate's default


def _results_root(folder: Path) -> Path:
    """The experiment folder a stored run's folder is (``earlier/<group>/`` lies inside one)."""
    from fpfm_cli.results.folder import EARLIER

    return folder.parent.parent if folder.parent.name == EARLIER else folder


def _inside(root: Path, path: Path, is_folder: bool = False) -> bool:
    """Whether ``path`` lies inside the results folder ``root`` (its writer then holds
    ``root``'s lock); :class:`FpfmError` for a place that the next ``fpfm run`` or ``compare``
    deletes (a file of ``root`` itself, anything in runs/, store/, earlier/: only the other
    sub-folders are carried over)."""
    from fpfm_cli.results.transaction import REPLACED

    try:
        inside = path.resolve().relative_to(root.resolve()).parts
    except ValueError:
        return False
    if len(inside) < (1 if is_folder else 2) or inside[0] in REPLACED:
        raise FpfmError(
            f"--out: {path} lies in {root}, where the next fpfm run or compare deletes it; "
            "expected a sub-folder of its own (like animations/) or a path outside"
        )
    return True


def _lock_if(inside: bool, root: Path) -> AbstractContextManager[object]:
    """``root``'s lock (:func:`.transaction.locked`) if ``inside``, else nothing."""
    from fpfm_cli.results.transaction import locked

    return locked(root) if inside else nullcontext()


SHOWABLE = ("beams", "forces")


def _parse_show(text: str | None) -> set[str]:
    shown = {part.strip() for part in (text or "").split(",") if part.strip()}
    if not shown <= set(SHOWABLE):
        raise FpfmError(
            f"--show: expected a comma-separated subset of beams, forces, found {text!r}"
        )
    return shown


def animate(
    target: RunArg,
    controller: ControllerOpt = None,
    run: RunOpt = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="FILE.gif or FILE.mp4 [RUN_FOLDER/animations/HASH-seedS/, named like the run's"
            " trace]",
        ),
    ] = None,
    fps: Annotated[float, typer.Option(help="frames per second of the video")] = 10.0,
    speed: Annotated[
        float | None, typer.Option(help="× real time [4, or faster so that it lasts <= 30 s]")
    ] = None,
    every: Annotated[
        int | None, typer.Option(help="draw every k-th step (overrides --speed)")
    ] = None,
    show: Annotated[
        str | None,
        typer.Option(
            help="beams,forces: the LiDAR beams and the three weighted "
            "forces of Eq. (4) (simulates the run again)"
        ),
    ] = None,
    vs: Annotated[
        str | None,
        typer.Option("--vs", help="a second controller of the same folder and run, drawn beside"),
    ] = None,
    width: Annotated[int, typer.Option(help="frame width [px]")] = 720,
) -> None:
    """Replay a run as a GIF or MP4: obstacles, reference path, bodies, headings, targets,
    trails, contacts; streamed frame by frame."""
    import math

    from fpfm_cli.experiment.limits import check_animation, check_video_options
    from fpfm_cli.studies.folder_run import find_run

    with user_errors():
        shown = _parse_show(show)
        check_video_options(fps, speed, width)
        if every is not None and every < 1:
            raise FpfmError(f"--every: expected a whole number >= 1, found {every}")
        from fpfm_cli.experiment.controllers import file_stem
        from fpfm_cli.results.folder import group_name, summary_settings

        stored = find_run(target, controller, run)
        runs = [stored] + (
            []
            if vs is None
            else [find_run(str(stored.folder), vs, int(stored.entry["run"]), "--vs")]
        )
        root = _results_root(stored.folder)
        if out is None:
            kinds = "-vs-".join(file_stem(r.entry["controller"]) for r in runs)
            group = group_name(summary_settings(stored.summary))
            out = root / ANIMATIONS / group / f"{kinds}-seed{stored.entry['run']}.gif"
        inside = _inside(root, out)
        from fpfm_cli.report.animate import (
            Options,
            Panel,
            auto_every,
            check_output,
            frame_layout,
            write_animation,
        )
        from fpfm_cli.studies.replay import simulated_steps, trace_steps

        require("PIL", "video")
        if check_output(out).suffix.lower() == ".mp4":
            require("imageio_ffmpeg", "video")

        for r in runs:
            r.check_trace()
            if shown:
                r.check_simulated()
        dt = stored.dt  # a plain replay reads the summary and the trace: no controller code
        step_count = _trace_steps(stored.trace_path, stored.n_robots)
        k = min(every or auto_every(step_count * dt, dt, fps, speed), max(1, step_count))
        opts = Options(
            fps=fps, every=k, width=width, beams="beams" in shown, forces="forces" in shown
        )
        panels = [
            Panel(r.label, simulated_steps(r) if shown else trace_steps(r.trace_path, r.n_robots))
            for r in runs
        ]
        frames = math.ceil(step_count / k)
        size = frame_layout(stored.summary["geometry"], len(runs), width)
        check_animation(str(out), frames, size[:2], out.suffix.lower())
        label = f"{' vs '.join(r.label for r in runs)}: {frames} frames"
        with _lock_if(inside, root), _progress(label, frames) as advance:
            write_animation(panels, stored.summary["geometry"], out, opts, lambda: advance(1))
    console.print(
        f"wrote {out} ({frames} frames, every {k} steps = "
        f"{k * dt * fps:g}× real time at {fps:g} fps)"
    )


def _trace_steps(path: Path, n_robots: int) -> int:
    """The number of steps in a trace CSV (its rows, read without keeping them)."""
    with path.open() as fh:
        return max(0, sum(1 for _ in fh) - 1) // n_robots


def export(
    target: RunArg,
    fmt: Annotated[str, typer.Option("--format", help="mcap (a ROS 2 bag)")] = "mcap",
    controller: ControllerOpt = None,
    run: RunOpt = None,
    out: Annotated[Path, typer.Option("--out", help="folder for the bag")] = Path("bags"),
    bag_version: Annotated[
        int,
        typer.Option(help="rosbag2 metadata version: 8 (Iron and later) or 9 (Jazzy and later)"),
    ] = 8,
) -> None:
    """Write a stored run as a ROS 2 bag (scans, odometry, cmd_vel, tf, targets, gains,
    obstacles), re-simulating it to recover the scans; exit 2 if the re-simulation differs."""
    from fpfm_cli.ros.export import bag_name, export_run
    from fpfm_cli.studies.folder_run import find_run

    with user_errors():
        if fmt != "mcap":
            raise FpfmError(f"--format: expected mcap, found {fmt!r}")
        require("rosbags.rosbag2", "ros")  # before the progress bar: one line if missing
        stored = find_run(target, controller, run)
        stored.check_simulated()
        steps = stored.experiment.steps + 1
        root = _results_root(stored.folder)
        inside = _inside(root, out / bag_name(stored), is_folder=True)
        with (
            _lock_if(inside, root),
            _progress(f"{stored.label}: simulating again, writing the bag", steps) as advance,
        ):
            bag = export_run(stored, out, bag_version, on_steps=advance)
    console.print(f"wrote {bag} (re-simulated trace identical to {stored.trace_path})")
    console.print(f"view: open {bag} in Foxglove; play: ros2 bag play {bag}")


def score(
    bag: Annotated[
        Path, typer.Argument(help="a rosbag2 folder, .mcap or .db3 file, or ROS 1 .bag")
    ],
    experiment: Annotated[
        str, typer.Option(help="the experiment the robots ran: a YAML or a bundled name")
    ],
    odom: Annotated[
        str | None,
        typer.Option(
            help="comma-separated odometry topics, robot 1 first [/tb3_0/odom,/tb3_1/odom,...]"
        ),
    ] = None,
    topics: Annotated[
        Path | None,
        typer.Option(
            help="YAML: robots: [{odom: TOPIC, frame_offset: [x, y, theta]}, ...], t0: SECONDS"
        ),
    ] = None,
    t0: Annotated[
        float | None, typer.Option(help="bag time [s] of t = 0 [first time all robots report]")
    ] = None,
    label: Annotated[str, typer.Option(help="the run's controller name in the results")] = "bag",
    run: Annotated[int, typer.Option("--run", help="the run number in the results")] = 1,
    out: Annotated[Path, typer.Option("--out", help="reports folder")] = Path("reports"),
) -> None:
    """Score a recording of N robots' /odom against an experiment: the same trace, statistics,
    summary.json, Tables 1-2, figures and report.md as a simulated run, in
    OUT/<experiment>-<label>/."""
    from fpfm_cli.report.paper_report import build_report
    from fpfm_cli.ros.score import RobotTopics, TopicMap, bag_time, score_bag

    with user_errors():
        if odom is not None and topics is not None:
            raise FpfmError("--odom, --topics: expected one of them, found both")
        path, exp = load_file(experiment)
        if topics is not None:
            mapping = TopicMap.from_yaml(topics)
        elif odom is not None:
            mapping = TopicMap([RobotTopics(t.strip()) for t in odom.split(",")])
        else:
            mapping = TopicMap.default(exp.n_robots)
        if t0 is not None:
            mapping = TopicMap(mapping.robots, bag_time(t0, "--t0"))
        from fpfm_cli.results.transaction import SHARED_WAIT, transaction

        folder = out / f"{exp.name}-{label}"
        # the folder's other runs kept, this one added with its report: whole or not at all
        with transaction(folder, wait=SHARED_WAIT, keep=True) as staging:
            _, entry, robots = score_bag(bag, exp, str(path), mapping, staging, label, run)
            written = build_report(staging)
        summary = folder / "summary.json"
    for r in robots:
        console.print(
            f"{r.topic}: {r.samples} messages, largest gap {r.largest_gap:.3f} s, "
            f"odom frame placed by {r.frame_source}"
        )
    print_results([entry])
    console.print(f"trace: {folder / entry['trace']}   summary: {summary}")
    console.print(f"{folder}: wrote {', '.join(p.name for p in written)}")
