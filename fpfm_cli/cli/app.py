"""The ``fpfm`` command line: run, report, compare, sweep, validate, scan, scene, schema, fis,
list, init (and the groups mounted from their own modules)."""

# No `from __future__ import annotations`: typer reads every command's annotations at each
# start, and evaluating them from strings re-runs each typer.Option (0.01 s of a start).

import json
import math
import os
import shutil
import textwrap
from collections.abc import Iterable
from pathlib import Path
from typing import Annotated, Any

import typer
from typer.core import TyperGroup

from fpfm_cli.cli import media as media_cli
from fpfm_cli.cli.common import (
    CONTROLLER_CHOICES,
    FileArg,
    JobsOpt,
    OutOpt,
    Shown,
    console,
    exit_if_pipe_closed,
    load_file,
    note,
    print_results,
)
from fpfm_cli.cli.fis import fis_app
from fpfm_cli.cli.robustness import robustness
from fpfm_cli.cli.ros2 import ros2_app
from fpfm_cli.cli.study import compare, sweep
from fpfm_cli.cli.tune import tune
from fpfm_cli.cli.worlds import worlds_app
from fpfm_cli.experiment.limits import check_counts
from fpfm_cli.runtime.errors import FpfmError, markup, user_errors

# The kernels never call BLAS; OpenBLAS's pool of one thread per core, started when numpy is
# first imported, would only lengthen each start (~0.02 s, 0.1 s of CPU) and oversubscribe the
# cores under a process pool. Before any numpy import; a user's setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _wrap(text: str, width: int, indent: str = "") -> str:
    """``text`` wrapped at ``width`` columns breaking at spaces only (an option such as
    --no-noise, a path or an example is never split), its paragraphs kept; a paragraph
    opened by a ``\\b`` line stays as written, as click's own wrapper keeps it."""
    paragraphs = []
    for block in textwrap.dedent(text.expandtabs()).strip("\n").split("\n\n"):
        lines = block.splitlines()
        if lines and lines[0].strip() == "\b":
            paragraphs.append("\n".join(indent + line for line in lines[1:]))
            continue
        lead = indent + " " * (len(lines[0]) - len(lines[0].lstrip())) if lines else indent
        paragraphs.append(
            textwrap.fill(
                " ".join(line.strip() for line in lines),
                width,
                initial_indent=lead,
                subsequent_indent=lead,
                break_on_hyphens=False,
                break_long_words=False,
            )
        )
    return "\n\n".join(paragraphs)


_ClickFormatter: Any = typer.Context.formatter_class  # click's, as typer ships it


class HelpFormatter(_ClickFormatter):
    """click's help layout, its text wrapped by :func:`_wrap` (click's wrapper breaks at
    hyphens and inside long words and takes no setting for it)."""

    def write_text(self, text: str) -> None:
        self.write(_wrap(text, self.width, " " * self.current_indent) + "\n")

    def write_dl(
        self, rows: Iterable[tuple[str, str]], col_max: int = 30, col_spacing: int = 2
    ) -> None:
        rows = list(rows)
        first_col = min(max((len(term) for term, _ in rows), default=0), col_max) + col_spacing
        indent = " " * self.current_indent
        for term, text in rows:
            self.write(indent + term)
            if not text:
                self.write("\n")
                continue
            if len(term) <= first_col - col_spacing:
                self.write(" " * (first_col - len(term)))
            else:
                self.write("\n" + " " * (first_col + self.current_indent))
            lines = _wrap(text, max(self.width - first_col - 2, 10)).splitlines() or [""]
            self.write(lines[0] + "\n")
            for line in lines[1:]:
                self.write(" " * (first_col + self.current_indent) + line + "\n")


class HelpContext(typer.Context):
    """A context whose help is written by :class:`HelpFormatter` (click's documented
    ``formatter_class``)."""

    formatter_class = HelpFormatter


def _plain_help(command: Any) -> Any:
    """``command`` and its subcommands write their help with :class:`HelpFormatter`."""
    command.context_class = HelpContext
    for sub in getattr(command, "commands", {}).values():
        _plain_help(sub)
    return command


class Commands(TyperGroup):
    """A command group whose list shows each command's first sentence whole (wrapped at the
    terminal's width, at most 80 columns), not cut to fit one line."""

    context_class = HelpContext

    def get_command(self, ctx: Any, name: str) -> Any:
        command = super().get_command(ctx, name)
        return None if command is None else _plain_help(command)

    def format_commands(self, ctx: Any, formatter: Any) -> None:
        rows = [
            (name, command.get_short_help_str(limit=1_000))
            for name in self.list_commands(ctx)
            if (command := self.get_command(ctx, name)) is not None and not command.hidden
        ]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


app = typer.Typer(
    cls=Commands,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # click's plain help: wrapped at <= 80 columns, [..] shown as written
)


def _print_version(value: bool) -> None:
    if value:
        from fpfm_cli import __version__

        typer.echo(f"fpfm {__version__}")
        raise typer.Exit()


@app.callback(result_callback=exit_if_pipe_closed)
def main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="Print fpfm's version."
        ),
    ] = False,
) -> None:
    """Fuzzy-tuned potential-field formation control of TurtleBot3 robots (Elkilany et al.,
    Robotics 2020, 9(1), 10).

    An experiment is a YAML file (fpfm schema lists its keys, fpfm list the bundled ones);
    fpfm COMMAND --help shows a command's options, fpfm --install-completion adds tab
    completion to your shell."""


@app.command()
def run(
    file: FileArg,
    runs: Annotated[int | None, typer.Option(help="number of seeded runs [YAML: runs]")] = None,
    seed: Annotated[int | None, typer.Option(help="base seed [YAML: seed]")] = None,
    controller: Annotated[
        str | None,
        typer.Option(help=f"{CONTROLLER_CHOICES} [YAML: controller.kind]"),
    ] = None,
    jobs: JobsOpt = None,
    out: OutOpt = Path("reports"),
) -> None:
    """Simulate the experiment's seeded runs; add them to the folder's traces and store."""
    from fpfm_cli.runs.engines import chosen
    from fpfm_cli.runtime.text import counted
    from fpfm_cli.studies.run import run as run_study

    def header(plan: Any) -> None:
        exp = plan.experiment
        console.print(
            f"[bold]{markup(exp.name)}[/] from {markup(plan.source)}: {exp.n_robots} robots, "
            f"{counted(exp.runs, 'run')} × {counted(exp.steps, 'step')}, controller "
            f"{markup(plan.controllers[0])}"
        )

    with user_errors():
        check_counts(runs, jobs, seed)
        with chosen(jobs, note=note) as engine:
            done = run_study(file, controller, runs, seed, out, engine, Shown(header))
    out_dir = done.folder
    print_results(done.entries)
    console.print(
        f"traces: {markup(out_dir / 'runs')}   summary: {markup(out_dir / 'summary.json')}   "
        f"store: {markup(out_dir / 'store')}"
    )
    console.print(f"next: fpfm report {markup(out_dir)}")


@app.command()
def validate(
    files: Annotated[list[str], typer.Argument(help="experiment YAML files or names")],
    resolved: Annotated[
        bool, typer.Option(help="print the experiment with defaults filled")
    ] = False,
    as_json: Annotated[
        bool, typer.Option("--json", help="with --resolved: JSON, not YAML")
    ] = False,
) -> None:
    """Check experiment files; print one OK line each, or one line per problem (exit 2)."""
    import yaml

    from fpfm_cli.experiment.loading import expanded, resolved_dict

    failed: list[str] = []
    for file in files:
        try:
            path, exp = load_file(file)
        except FpfmError as exc:
            failed += exc.lines
            continue
        if resolved:
            given = resolved_dict(exp)["controller"]
            data = expanded(exp)  # the derived FIS and gains written out
            text = json.dumps(data, indent=2) if as_json else yaml.safe_dump(data, sort_keys=False)
            notes = [
                *(["controller.fis: derived from formation.r_form and controller.r_tar"
                   " (d_obs's sets from controller.r_obs under d_obs_sets: scaled)"]
                  if "fis" in given and given["fis"] is None else []),
                *(["controller.gains: the FIS's output in free space"]
                  if given.get("gains") == "fis_free_space" else []),
            ]  # fmt: skip
            if not as_json and notes:  # written out as in force: editing r_form moves nothing
                text = "".join(f"# {n}, written out as in force\n" for n in notes) + text
            typer.echo(text)
        else:
            typer.echo(
                f"OK {path}: {exp.name}: {exp.n_robots} robots, "
                f"{len(exp.world.obstacles)} obstacles"
                + (f", a map of {len(exp.occupancy.cells)} rectangles" if exp.occupancy else "")
                + f", {exp.steps} steps of {exp.dt} s, "
                f"{exp.runs} runs"
            )
    if failed:
        for line in failed:
            typer.echo(f"error: {line}", err=True)
        raise typer.Exit(2)


def _parse_pose(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise FpfmError(
            f"--pose: expected X,Y,THETA (three numbers, metres and radians), found {text!r}"
        )
    return values[0], values[1], values[2]


@app.command()
def scan(
    file: FileArg,
    pose: Annotated[str, typer.Option(help="X,Y,THETA of the scanning robot [m, m, rad]")],
    robot: Annotated[int, typer.Option(help="which robot stands at POSE (1-based)")] = 1,
    alone: Annotated[bool, typer.Option(help="leave the other robots out")] = False,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="noise-free ranges")] = False,
    seed: Annotated[int, typer.Option(help="noise seed")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="JSON: angles and ranges")] = False,
) -> None:
    """Print the LiDAR scan a robot at POSE would get at t = 0 (others at their starts)."""
    import numpy as np

    from fpfm_cli.experiment.scene import build_scene, lidar_model

    with user_errors():
        check_counts(None, None, seed)
        xyz = _parse_pose(pose)
        _, exp = load_file(file)
        if not 1 <= robot <= exp.n_robots:
            raise FpfmError(f"--robot: expected 1..{exp.n_robots}, found {robot}")
        scene = build_scene(exp)
        poses = np.array([xyz]) if alone else scene.starts.copy()
        poses[0 if alone else robot - 1] = xyz
        lid = exp.lidar
        model = lidar_model(exp)
        noisy = not no_noise and lid.noisy
        rng = np.random.default_rng(seed) if noisy else None
        ranges = model.scan(poses, scene.shapes, exp.robot.radius, rng, noisy=noisy)
        ranges = ranges[0 if alone else robot - 1]
    angles = np.degrees(model.angles)
    if as_json:
        enc = [r if math.isfinite(r) else ("inf" if r > 0 else "-inf") for r in ranges.tolist()]
        typer.echo(
            json.dumps(
                {
                    "pose": list(xyz),
                    "angles_deg": angles.tolist(),
                    "ranges": enc,
                    "range_min": lid.range_min,
                    "range_max": lid.range_max,
                }
            )
        )
        return
    finite = np.isfinite(ranges)
    typer.echo(
        f"pose {xyz}, {len(ranges)} beams: {int(finite.sum())} hits, "
        f"{int((ranges == np.inf).sum())} +inf (no hit), {int((ranges == -np.inf).sum())} "
        f"-inf (closer than range_min {lid.range_min} m)"
    )
    if finite.any():
        k = int(np.argmin(np.where(finite, ranges, np.inf)))
        typer.echo(f"nearest: {ranges[k]:.4f} m at {angles[k]:.0f}°")
    for a, r in zip(angles, ranges, strict=True):
        typer.echo(f"{a:6.1f}  {r:.4f}" if math.isfinite(r) else f"{a:6.1f}  {r}")


@app.command()
def scene(
    file: FileArg,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="image to write (.png, .svg, .pdf) [NAME-scene.png]"),
    ] = None,
) -> None:
    """Draw the world, start poses, reference path and formation slots (nothing runs)."""
    from fpfm_cli.experiment.scene import build_scene, geometry_record
    from fpfm_cli.report.scene_plot import plot_scene
    from fpfm_cli.runtime.files import atomic_savefig

    with user_errors():
        path, exp = load_file(file)
        target = out or Path(f"{exp.name}-scene.png")
        built = build_scene(exp)
        figure = plot_scene(
            geometry_record(exp, built),
            built.starts,
            built.targets(0.0),
            built.targets(built.reference_end_time),
            f"{exp.name}: {exp.n_robots} robots, formation {exp.formation.shape}",
            exp.metrics.gates,
        )
        atomic_savefig(figure, target, dpi=120)
    console.print(f"wrote {markup(target)} ({markup(path)})")


@app.command()
def schema(
    key: Annotated[
        str | None,
        typer.Argument(help="a key (controller.r_obs) or a section (world.obstacles) [all]"),
    ] = None,
) -> None:
    """Print the experiment YAML's keys: type, default, units and meaning of each."""
    from fpfm_cli.experiment import schema_doc

    with user_errors():
        found = schema_doc.lookup(key) if key is not None else schema_doc.every_key()
        if not found:
            hint = schema_doc.similar_path(str(key))
            guess = f"did you mean {hint!r}? " if hint else ""
            raise FpfmError(
                f"{key}: no such key in an experiment file ({guess}fpfm schema lists all)"
            )
    width = min(shutil.get_terminal_size().columns, 100) - 2
    typer.echo("\n\n".join(schema_doc.entry_text(k, width) for k in found))


def _is_results(folder: Path) -> bool:
    """An experiment folder: runs with traces (summary.json) or a results store."""
    return (folder / "summary.json").exists() or (folder / "store" / "results.parquet").exists()


def _check_report_work(folder: Path) -> None:
    """Refuse a folder whose report would exceed the budget (experiment.limits.check_report)."""
    from fpfm_cli.experiment.limits import check_report
    from fpfm_cli.results.folder import load_summary

    if (folder / "summary.json").is_file():
        geometry = load_summary(folder / "summary.json")["geometry"]
        steps = geometry["duration"] / geometry["dt"]
        check_report(str(folder / "summary.json"), geometry["n_robots"], steps)


def _report_dirs(targets: list[str], root: Path) -> list[Path]:
    if not targets:
        dirs = sorted(p for p in root.glob("*/") if _is_results(p))
        if not dirs:
            raise FpfmError(
                f"{root}: no experiment folders with summary.json or a results store "
                "(run `fpfm run` first)"
            )
        return dirs
    out = []
    for t in targets:
        p = Path(t)
        if _is_results(p):
            out.append(p)
            continue
        name = p.name.removesuffix(".yaml")
        if _is_results(root / name):
            out.append(root / name)
            continue
        raise FpfmError(
            f"{t}: expected an experiment folder with summary.json or a results store, or a "
            f"name under {root}/"
        )
    return out


@app.command()
def report(
    targets: Annotated[
        list[str] | None, typer.Argument(help="experiment names or folders [all under --reports]")
    ] = None,
    reports: Annotated[Path, typer.Option(help="the reports folder")] = Path("reports"),
) -> None:
    """Tables 1–2, figures and report.md from the traces (never reruns)."""
    from fpfm_cli.report.paper_report import build_report, write_index
    from fpfm_cli.results.transaction import SHARED_WAIT, locked, transaction

    with user_errors():
        dirs = _report_dirs(targets or [], reports)
        for d in dirs:  # each estimated before any is drawn
            _check_report_work(d)
        for d in dirs:
            with transaction(d, keep=True, option="--reports") as staging:  # whole or not
                written = build_report(staging)
            console.print(f"{markup(d)}: wrote {', '.join(markup(p.name) for p in written)}")
        for root in sorted({d.parent for d in dirs}):
            with locked(root / "index.md", wait=SHARED_WAIT, option="--reports"):
                index = write_index(root)
            console.print(f"index: {markup(index)}")


@app.command("list")
def list_experiments() -> None:
    """The bundled experiments, with their paper section and figures."""
    from rich.table import Table

    from fpfm_cli.experiment.catalog import bundled, paper_text
    from fpfm_cli.experiment.loading import read_yaml

    table = Table(title="bundled experiments (fpfm run NAME)")
    for col in ("name", "paper", "description"):
        table.add_column(col)
    for name, path in bundled().items():
        data = read_yaml(path)
        ref = paper_text(data.get("paper", {}))
        table.add_row(markup(name), markup(ref), markup(data.get("description", "")))
    console.print(table)


@app.command()
def init(
    name: Annotated[str, typer.Argument(help="bundled experiment to copy")],
    directory: Annotated[Path, typer.Argument(help="where to put it")] = Path("."),
    force: Annotated[bool, typer.Option(help="overwrite an existing file")] = False,
) -> None:
    """Copy a bundled experiment (and the map it names) into DIRECTORY to edit it."""
    from fpfm_cli.experiment.catalog import bundled, resolve_experiment
    from fpfm_cli.experiment.loading import map_files
    from fpfm_cli.runtime.files import replacing

    with user_errors():
        key = Path(name).name.removesuffix(".yaml")
        source = bundled().get(key) if name == key else None
        source = source or resolve_experiment(name)
        copies = [(source, directory / f"{key}.yaml")]
        copies += [(source.parent / f, directory / f) for f in map_files(source)]
        for _, dest in copies:
            if os.path.lexists(dest) and not force:  # a dangling link too: never followed
                raise FpfmError(f"{dest}: already exists (use --force to overwrite)")
        for origin, dest in copies:
            with replacing(dest) as temporary:  # replaces a link itself
                shutil.copyfile(origin, temporary)
    console.print(f"wrote {markup(copies[0][1])}; edit it, then: fpfm run {markup(copies[0][1])}")


app.command()(compare)
app.command()(sweep)
app.command()(robustness)
app.command()(tune)
app.add_typer(fis_app, name="fis", cls=Commands)
app.add_typer(worlds_app, name="worlds", cls=Commands)
app.command()(media_cli.animate)
app.command()(media_cli.export)
app.command()(media_cli.score)
app.add_typer(ros2_app, name="ros2", cls=Commands)
