"""``fpfm ros2``: live ROS 2 (the ``ros2`` extra): fpfm's simulator serving topics, fpfm's
controller driving robots."""

# No `from __future__ import annotations`: typer reads every command's annotations at each
# start, and evaluating them from strings re-runs each typer.Option (0.01 s of a start).

from pathlib import Path
from typing import Annotated

import typer

from fpfm_cli.cli.common import (
    CONTROLLER_CHOICES,
    FileArg,
    SeedOpt,
    console,
    err_console,
    load_file,
    print_results,
)
from fpfm_cli.runtime.errors import markup, user_errors

ros2_app = typer.Typer(
    help="Live ROS 2: serve the simulator on topics, drive robots with a controller",
    no_args_is_help=True,
)


def _note(line: str) -> None:
    err_console.print(markup(line), highlight=False)


@ros2_app.command()
def sim(
    file: FileArg,
    lockstep: Annotated[
        bool,
        typer.Option(
            "--lockstep/--realtime",
            help="step when every robot's command arrived, or every dt of wall time holding "
            "the last command",
        ),
    ] = True,
    out: Annotated[Path, typer.Option("--out", help="reports folder")] = Path("reports"),
    seed: SeedOpt = None,
    run: Annotated[int, typer.Option("--run", help="the run number (its noise streams)")] = 1,
    label: Annotated[str, typer.Option(help="the run's controller name in the results")] = "ros2",
) -> None:
    """Serve one run of an experiment on ROS 2 (/tb3_i/scan, /tb3_i/odom, /clock,
    /obstacles; commands from /tb3_i/cmd_vel) and write it to OUT/<experiment>-<label>/."""
    from fpfm_cli.ros.live import domain_note, rclpy

    with user_errors():
        rclpy()
        path, exp = load_file(file)
        if seed is not None:
            from fpfm_cli.studies.run import overridden

            exp = overridden(exp, None, seed)
        from fpfm_cli.ros.live_sim import serve

        mode = "lockstep" if lockstep else "realtime"

        def ready() -> None:
            _note(f"serving {exp.name} run {run} ({mode}, {domain_note()}); waiting for commands")

        served = serve(exp, str(path), not lockstep, out, label, run, _note, ready)
    print_results([served.entry])
    lat = served.latency
    if lat.get("commands"):
        console.print(
            f"command latency: median {lat['median_ms']:.2f} ms, 95th percentile "
            f"{lat['p95_ms']:.2f} ms, max {lat['max_ms']:.2f} ms over {lat['commands']} "
            f"commands; {lat['overruns']} late steps"
        )
    console.print(f"{markup(served.folder)}: trace {served.entry['trace']}, summary.json, store")


@ros2_app.command()
def control(
    file: FileArg,
    controller: Annotated[
        str | None,
        typer.Option(help=f"{CONTROLLER_CHOICES} [YAML: controller.kind]"),
    ] = None,
    robots: Annotated[
        str | None, typer.Option(help="the robots to drive, e.g. tb3_0,tb3_2 [all]")
    ] = None,
    topics: Annotated[
        Path | None,
        typer.Option(help="YAML: robots: [{odom: TOPIC, frame_offset: [x, y, theta]}, ...]"),
    ] = None,
    use_sim_time: Annotated[
        bool | None,
        typer.Option(
            "--use-sim-time/--wall-time",
            help="step on the odometry stamps (/clock) or every dt [sim time if /clock is "
            "published]",
        ),
    ] = None,
) -> None:
    """Drive the robots with the experiment's controller: subscribe /tb3_i/odom and
    /tb3_i/scan, publish /tb3_i/cmd_vel, /tb3_i/gains and /tb3_i/fis_inputs every dt until the
    experiment ends. Zero velocity on stale inputs, errors, Ctrl-C and at the end."""
    from fpfm_cli.ros.live import domain_note, rclpy

    with user_errors():
        rclpy()
        path, exp = load_file(file, () if controller is None else (controller,))
        from fpfm_cli.experiment.scene import build_scene
        from fpfm_cli.ros.live_control import Robots
        from fpfm_cli.ros.live_control import control as drive

        team = Robots.of(exp, build_scene(exp), topics, robots)
        names = ", ".join(team.topics[i].name for i in team.driven)
        kind = controller or exp.controller.kind
        _note(f"driving {names} of {markup(path)} with {kind} ({domain_note()})")
        drive(exp, kind, team, use_sim_time, _note)
    console.print(f"done: {exp.steps} steps of dt = {exp.dt:g} s; robots stopped")
