"""What every command shares: the consoles, argument types, input checks, loading an
experiment, and a study's progress as a bar (:class:`Shown`).

Each command group (``app``, ``study``, ``fis``, ``media``, ``tune``) builds on this module and
on nothing of the others.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console

from fpfm_cli.runtime.errors import FpfmError, markup, user_errors
from fpfm_cli.runtime.text import counted

if TYPE_CHECKING:
    from rich.progress import Progress
    from rich.table import Table

    from fpfm_cli.config import Experiment

PIPE_CLOSED = 128 + 13  # the exit code once a reader closed the output (128 + SIGPIPE)
# experiment.controllers.CHOICES, spelled here so that --help need not import the registry
# (tests/cli/test_startup_imports.py checks they agree)
CONTROLLER_CHOICES = (
    "fis, fixed, fis_no_target, fis_no_obstacle, fis_no_neighbour or package.module:attr"
)


class ReaderMayLeave(Console):
    """A console whose reader may go away (``fpfm run … | head -1``): from then on it prints
    nothing and the command carries on, its work published; :func:`exit_if_pipe_closed` then
    ends it with :data:`PIPE_CLOSED`. (rich's own reaction exits with 1 at once, inside
    whatever was running, which discarded a run's folder.)"""

    closed = False  # any console's reader left

    def on_broken_pipe(self) -> None:
        self.quiet = True
        ReaderMayLeave.closed = True
        # what is still buffered for the pipe goes nowhere, not to a traceback at exit (a
        # stream without a file descriptor has nothing to flush)
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), self.file.fileno())


def exit_if_pipe_closed(*_: Any, **__: Any) -> None:
    """After a command that finished: exit :data:`PIPE_CLOSED` if a reader left early."""
    if ReaderMayLeave.closed:
        raise typer.Exit(PIPE_CLOSED)


console = ReaderMayLeave(soft_wrap=True)  # a long path stays whole (the terminal wraps it)
err_console = ReaderMayLeave(stderr=True, soft_wrap=True)


def complete_experiment(incomplete: str) -> list[str]:
    """Tab completion of an experiment: the bundled names and the YAML files where the typed
    path points."""
    from fpfm_cli.experiment.catalog import bundled

    folder = Path(incomplete).parent if "/" in incomplete else Path()
    files = [str(p) for p in sorted(folder.glob("*.yaml")) + sorted(folder.glob("*.yml"))]
    return [name for name in [*bundled(), *files] if name.startswith(incomplete)]


FileArg = Annotated[
    str,
    typer.Argument(
        help="experiment YAML, or the name of a bundled one", autocompletion=complete_experiment
    ),
]
FileOrSuiteArg = Annotated[  # give None a default: with --suite there is no FILE
    str | None,
    typer.Argument(
        help="experiment YAML, or the name of a bundled one (or --suite instead)",
        autocompletion=complete_experiment,
        show_default=False,
    ),
]
OutOpt = Annotated[Path, typer.Option("--out", help="output folder")]
JobsOpt = Annotated[int | None, typer.Option("--jobs", "-j", help="worker processes [CPUs]")]


RunsOpt = Annotated[int | None, typer.Option(help="seeded runs per controller [YAML: runs]")]
SeedOpt = Annotated[int | None, typer.Option(help="base seed [YAML: seed]")]
SchedulerOpt = Annotated[
    str | None,
    typer.Option(
        help="run on Dask: tcp://HOST:8786 (a dask scheduler) or local:N (N worker "
        "processes here); default: the local process pool [needs fpfm[cluster]]"
    ),
]


def load_file(file: str, kinds: Sequence[str] = ()) -> tuple[Path, Experiment]:
    """The experiment FILE names (a path, ./experiments/FILE.yaml or a bundled name), checked
    for the controllers ``kinds`` that run (none: its controller.kind)."""
    from fpfm_cli.experiment.catalog import resolve_experiment
    from fpfm_cli.experiment.loading import parse_experiment, read_yaml

    path = resolve_experiment(file)
    return path, parse_experiment(read_yaml(path), str(path), kinds)


def progress_bar() -> Progress:
    """The progress bar of every long command, on stderr: description, bar, %, times."""
    from rich.progress import BarColumn, Progress, TimeElapsedColumn, TimeRemainingColumn

    return Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        "[progress.percentage]{task.percentage:>3.0f}%",
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err_console,
    )


class Shown:
    """A study's progress as every long command shows it: ``header(plan)`` on stdout once the
    study is checked, then a bar over all the runs' steps on stderr while they run (a
    :class:`~fpfm_cli.runs.engines.Progress`)."""

    def __init__(self, header: Callable[[Any], None] | None = None) -> None:
        self.header, self.label, self.done = header, "", 0
        self.bar: Any = None
        self.task: Any = None

    def planned(self, plan: Any) -> None:
        if self.header is not None:
            self.header(plan)

    def started(self, runs: int, workers: int, steps: int) -> None:
        self.label = f"{counted(runs, 'run')} on {counted(workers, 'worker')}"
        self.bar = progress_bar()
        self.bar.start()
        # until the first steps arrive: the first use after an install compiles the kernels
        starting = f"{self.label}: starting (the first use after an install compiles, ~40 s)"
        self.task = self.bar.add_task(starting, total=steps)

    def stepped(self, n: int) -> None:
        if self.bar is not None:
            self.bar.update(self.task, advance=n, description=f"{self.label}: {self.done} done")

    def finished(self, k: int, entry: dict[str, Any]) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(self.task, description=f"{self.label}: {self.done} done")

    def stopped(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def note(text: str) -> None:
    """A remark on stderr (an engine's: ``--jobs`` capped at the CPU count)."""
    err_console.print(text)


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "inf" if math.isinf(value) else f"{value:.{digits}f}"
    return str(value)


def fitted_widths(longest: Sequence[int], shortest: Sequence[int], room: int) -> list[int]:
    """Column widths within ``room`` characters: each column starts at ``longest`` and the one
    with the most to spare loses a character until the total fits or every column is at its
    ``shortest``; if that is still too wide, the columns after the first (the rows' names,
    never cut) fold their cells onto more lines."""
    widths = list(longest)
    for floor in (shortest, [shortest[0], *[1] * (len(widths) - 1)]):
        while sum(widths) > room:
            i = max(range(len(widths)), key=lambda k: widths[k] - floor[k])
            if widths[i] <= floor[i]:
                break
            widths[i] -= 1
    return widths


def fitted_table(
    title: str,
    headings: Sequence[str],
    rows: Sequence[Sequence[str]],
    width: int,
    caption: str | None = None,
) -> Table:
    """A console table ``width`` characters wide whose cells are never cut: a column is as
    wide as its widest cell's longest line at least, headings wrap between their words (every
    text is printed literally, not as rich markup)."""
    from rich.cells import cell_len
    from rich.table import Table

    table = Table(title=markup(title), caption=None if caption is None else markup(caption))
    columns = list(zip(*rows, strict=True)) if rows else [() for _ in headings]
    widest = [max((cell_len(t) for c in col for t in c.splitlines()), default=0) for col in columns]
    word = [max(map(cell_len, h.split()), default=0) for h in headings]
    longest = [max(w, cell_len(h)) for w, h in zip(widest, headings, strict=True)]
    shortest = [max(w, v) for w, v in zip(widest, word, strict=True)]
    room = width - 3 * len(headings) - 1  # a border and two padding characters per column
    widths = fitted_widths(longest, shortest, room)
    narrow = sum(widths) > room  # a console too narrow: the rows' names stay whole
    for i, (heading, w) in enumerate(zip(headings, widths, strict=True)):
        if i == 0 and narrow:
            table.add_column(markup(heading), justify="right", min_width=w, no_wrap=True)
        else:
            table.add_column(markup(heading), justify="right", width=w, overflow="fold")
    for cells in rows:
        table.add_row(*map(markup, cells))
    return table


def print_results(results: list[dict[str, Any]]) -> None:
    """Each run's statistics per robot, one table row each; the abbreviated headings
    explained below it."""
    from fpfm_cli.results.statistics import by_name, console_columns

    columns = console_columns()
    kinds = ", ".join(sorted({r["controller"] for r in results}))
    rows = [
        [str(r["run"]), f"R{rob['robot']}"]
        + [_fmt(rob.get(key), digits) for _, key, digits in columns]
        for r in results
        for rob in r["robots"]
    ]
    statistics = by_name()
    legend = "; ".join(
        f"{h} [{s.unit}]" if h == s.label else f"{h}: {s.heading}"
        for h, s in ((h, statistics[key]) for h, key, _ in columns)
    )
    title = f"{kinds}: per run × robot"
    headings = ("run", "robot", *(c[0] for c in columns))
    console.print(fitted_table(title, headings, rows, console.width, legend), soft_wrap=False)


def compare_suite(
    suite: str,
    controllers: str,
    runs: int,
    seed: int | None,
    jobs: int | None,
    scheduler: str | None,
    by: str,
    out: Path | None,
    root: Path = Path("reports"),
) -> None:
    """``fpfm worlds compare`` (and ``fpfm compare --suite``): the suite ``SPEC[:N]``'s worlds
    × ``runs`` seeds for every controller, in memory; its files in ``out`` (default
    ``root``/worlds/NAME, NAME the family's) and its verdicts on the console."""
    from fpfm_cli.experiment.difficulty import LABELS
    from fpfm_cli.experiment.limits import check_counts
    from fpfm_cli.experiment.worlds import parse_suite
    from fpfm_cli.report.worlds_sheet import difficulty_figure
    from fpfm_cli.runs.engines import chosen
    from fpfm_cli.runtime.files import atomic_savefig
    from fpfm_cli.studies import suite as suites

    def header(plan: Any) -> None:
        console.print(
            f"[bold]{markup(plan.spec.family.name)}[/] from {markup(plan.spec.source)}: "
            f"{counted(len(plan.worlds), 'world')} × {counted(plan.runs, 'seed')} × controllers "
            f"{markup(', '.join(plan.controllers))} (paired by world and seed)"
        )

    with user_errors():
        check_counts(runs, jobs, seed)
        if by not in LABELS:
            raise FpfmError(f"--by: expected one of {', '.join(LABELS)}, found {by!r}")
        name, n = parse_suite(suite)
        with chosen(jobs, scheduler, note=note) as engine:
            shown = Shown(header)
            with err_console.status(f"drawing the worlds of {name}"):
                plan = suites.plan(name, n, controllers, runs, seed)
            shown.planned(plan)
            done = suites.perform(plan, engine, shown)
        folder = out or root / "worlds" / plan.spec.family.name
        written = done.write(folder)
        figure = difficulty_figure(
            done.frame, by, LABELS[by], f"{plan.spec.family.name}: {len(plan.worlds)} worlds"
        )
        written.append(atomic_savefig(figure, folder / "difficulty.png", dpi=110))
    for _, row in done.verdicts.iterrows():
        console.print(
            f"{markup(row['difference'])}: {markup(row['claim'])}: [bold]{row['verdict']}[/]"
            f" over {row['pairs']} (world, seed) pairs ({markup(row['decided_by'])})"
        )
    rates = done.frame.groupby("controller", sort=False)[["success", "stuck_time"]].mean()
    for controller, r in rates.iterrows():
        stuck = "—" if math.isnan(r["stuck_time"]) else f"{r['stuck_time']:.1f} s"
        console.print(
            f"{markup(str(controller))}: success {r['success']:.2f}, stuck time {stuck}"
            " (means over worlds × seeds)"
        )
    console.print(f"wrote: {markup(', '.join(map(str, written)))}")
