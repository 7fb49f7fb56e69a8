"""``fpfm compare`` and ``fpfm sweep``: the FIS against the fixed-gain PFM, and over a grid.

Mounted on the main app by ``fpfm_cli.cli.app``.
"""

# No `from __future__ import annotations`: typer reads every command's annotations at each
# start, and evaluating them from strings re-runs each typer.Option (0.01 s of a start).

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from fpfm_cli.cli.common import (
    CONTROLLER_CHOICES,
    FileOrSuiteArg,
    JobsOpt,
    OutOpt,
    RunsOpt,
    SchedulerOpt,
    SeedOpt,
    Shown,
    compare_suite,
    console,
    err_console,
    fitted_table,
    note,
)
from fpfm_cli.experiment.limits import check_counts
from fpfm_cli.runtime.errors import FpfmError, markup, user_errors
from fpfm_cli.runtime.text import counted

if TYPE_CHECKING:  # the commands import what they use: fpfm --help needs none of these
    import pandas as pd
    from rich.table import Table

    from fpfm_cli.config import Gains

ControllersOpt = Annotated[
    str,
    typer.Option(
        help=f"comma-separated controllers to run on the same seeds: {CONTROLLER_CHOICES} "
        "(the first is the one the claim is about)"
    ),
]


def parse_gains(text: str) -> "Gains":
    """``K_TAR,K_OBS,K_FORM`` → :class:`Gains` (three finite numbers >= 0)."""
    from fpfm_cli.config import Gains

    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) and v >= 0 for v in values):
        raise FpfmError(
            f"--fixed-gains: expected K_TAR,K_OBS,K_FORM (three numbers >= 0), found {text!r}"
        )
    return Gains(k_tar=values[0], k_obs=values[1], k_form=values[2])


def _fmt(value: float, digits: int) -> str:
    return "—" if math.isnan(value) else f"{value:.{digits}f}"


CONSOLE_COLUMNS = (
    "success",
    "collision runs",
    "longest stuck [s]",
    "ω reversals near obstacles [1/m]",
    "min clearance [m]",
)


MEAN_WORST = (("longest_stuck", 1), ("reversals_near_per_m", 1), ("min_clearance", 3))


def compare_console_table(experiment: str, rows: "pd.DataFrame", width: int) -> "Table":
    """``fpfm compare``'s console table of :func:`~fpfm_cli.analysis.compare.compare_table`'s
    rows, ``width`` characters wide: each label and number whole (the headings wrap; a
    mean above its worst run)."""
    cells = [
        [
            r["label"],
            f"{r['successes']}/{r['robot_runs']}",
            f"{r['collision_runs']}/{r['runs']}",
            *(
                f"{_fmt(r[f'{key}_mean'], digits)} /\n{_fmt(r[f'{key}_worst'], digits)}"
                for key, digits in MEAN_WORST
            ),
        ]
        for _, r in rows.iterrows()
    ]
    title = f"{experiment}: mean over runs / worst run (a run's worst robot)"
    return fitted_table(title, ("controller", *CONSOLE_COLUMNS), cells, width)


def compare(
    file: FileOrSuiteArg = None,
    controllers: ControllersOpt = "fis,fixed",
    runs: Annotated[
        int | None,
        typer.Option(
            help="a fixed n: this many runs per controller, paired by seed, one look "
            "(--suite: seeds per world [1])"
        ),
    ] = None,
    block: Annotated[
        int | None,
        typer.Option(help="pairs per look of the sequential design [default: 20]"),
    ] = None,
    max_pairs: Annotated[
        int | None,
        typer.Option(help="the design's cap, a multiple of --block [default: 80]"),
    ] = None,
    jobs: JobsOpt = None,
    out: OutOpt = Path("reports"),
    fixed_gains: Annotated[
        str | None,
        typer.Option(
            help="the baseline's K_TAR,K_OBS,K_FORM [YAML: controller.gains; default: "
            "the FIS's output in free space]"
        ),
    ] = None,
    seed: SeedOpt = None,
    suite: Annotated[
        str | None,
        typer.Option(
            help="SPEC[:N]: compare over a family's first N worlds (default 50) × --runs "
            "seeds instead, in memory, into OUT/worlds/NAME (fpfm worlds compare)"
        ),
    ] = None,
) -> None:
    """Run every controller on the same seeds, block by block of a design fixed before any
    result, until each claim is decided; add them to the folder's traces and store; write
    compare.md/.csv. With --suite, over generated worlds (docs/worlds.md)."""
    if suite is not None or file is None:
        _compare_suite(
            file, suite, controllers, runs, block, max_pairs, jobs, out, fixed_gains, seed
        )
        return
    from fpfm_cli.report.compare_report import console_verdicts
    from fpfm_cli.runs.engines import chosen
    from fpfm_cli.studies.compare import compare as compare_study
    from fpfm_cli.studies.compare import names

    def header(plan: Any) -> None:
        exp, design = plan.experiment, plan.design
        runs = (
            counted(exp.runs, "run")
            if design.is_fixed
            else f"up to {exp.runs} runs in blocks of {design.block}"
        )
        console.print(
            f"[bold]{markup(exp.name)}[/] from {markup(plan.source)}: {exp.n_robots} robots, "
            f"{runs} × {counted(exp.steps, 'step')} × controllers "
            f"{markup(', '.join(plan.controllers))} (same seeds)"
        )

    with user_errors():
        check_counts(runs, jobs, seed)
        kinds = names(controllers)
        gains = None if fixed_gains is None else parse_gains(fixed_gains)
        with chosen(jobs, note=note) as engine:
            done = compare_study(
                file, kinds, runs, seed, gains, out, engine, Shown(header), None, block, max_pairs
            )
    rows, name = done.table, done.plan.experiment.name
    console.print(compare_console_table(name, rows, console.width), soft_wrap=False)
    for _, r in rows[rows["gains"] != ""].iterrows():
        console.print(f"{markup(r['label'])}: {markup(r['gains'])}")
    design = done.design
    console.print(
        f"design: {'fixed n' if design.is_fixed else 'group-sequential'}, blocks of "
        f"{design.block} pairs up to {design.max_pairs}; ran {counted(done.looks, 'look')}"
    )
    for line in console_verdicts(done.frame, name):
        console.print(markup(line))
    console.print(
        f"traces: {markup(done.folder / 'runs')}   "
        f"wrote: {markup(', '.join(map(str, done.written)))}"
    )


def _compare_suite(
    file: str | None,
    suite: str | None,
    controllers: str,
    runs: int | None,
    block: int | None,
    max_pairs: int | None,
    jobs: int | None,
    out: Path,
    fixed_gains: str | None,
    seed: int | None,
) -> None:
    """``fpfm compare --suite``: :func:`.common.compare_suite` into ``out/worlds/NAME``."""
    with user_errors():
        if suite is None:
            raise FpfmError("compare: give an experiment FILE, or --suite SPEC[:N]")
        given = {"FILE": file, "--block": block, "--max-pairs": max_pairs,
                 "--fixed-gains": fixed_gains}  # fmt: skip
        extra = [name for name, value in given.items() if value is not None]
        if extra:
            raise FpfmError(f"--suite: runs no design on one experiment; drop {', '.join(extra)}")
    compare_suite(suite, controllers, 1 if runs is None else runs, seed, jobs, None, "gap_ratio",
                  None, out)  # fmt: skip


def sweep_console_table(experiment: str, table: "pd.DataFrame", metric: str, width: int) -> "Table":
    """``fpfm sweep``'s console table of sweep.csv's rows (``table``), ``width`` characters
    wide: per controller the cells held, the mean success and the mean of ``metric``."""
    from fpfm_cli.report import sweep_report

    first = sweep_report.by_name()[metric]
    success = sweep_report.of_measure(table, "success")
    chosen_rows = sweep_report.of_measure(table, metric)
    cells = []
    for kind in dict.fromkeys(success["controller"]):
        rows = success[success["controller"] == kind]
        mean = chosen_rows.loc[chosen_rows["controller"] == kind, "mean"].mean()
        cells.append(
            [
                rows["label"].iloc[0],
                f"{int(rows['holds'].sum())}/{len(rows)}",
                f"{100 * rows['mean'].mean():.1f}",
                _fmt(mean, first.decimals),
            ]
        )
    headings = ("controller", "cells held", "mean success [%]", f"mean {first.heading}")
    title = f"{experiment}: where the claim holds (all robot-runs arrive, no stall)"
    return fitted_table(title, headings, cells, width)


def sweep(
    vary: Annotated[
        list[str],
        typer.Option(
            help="[LABEL:]PATH[&[-]PATH...]=VALUES, VALUES = a,b,c or START:STOP:COUNT;"
            " e.g. formation.shape=line,wedge or wall_y:world.obstacles[0].center[1]=0.5:0.6:5"
            " (& ties paths to one axis, - negates one; repeat for more axes)"
        ),
    ],
    file: FileOrSuiteArg = None,
    controllers: Annotated[
        str | None,
        typer.Option(
            help="comma-separated controllers to run on the same seeds [default: fis,fixed;"
            " with --vary controller.kind=...: each cell's own]"
        ),
    ] = None,
    metric: Annotated[
        list[str] | None,
        typer.Option(
            help="a per-run statistic to map and tabulate, e.g. avg_E_f (repeatable)"
            " [default: success, stuck_time]"
        ),
    ] = None,
    runs: RunsOpt = None,
    jobs: JobsOpt = None,
    out: OutOpt = Path("reports"),
    seed: SeedOpt = None,
    scheduler: SchedulerOpt = None,
    suite: Annotated[
        str | None,
        typer.Option(
            help="SPEC[:N]: run every cell in each of a family's first N worlds (default 50) × "
            "--runs seeds (default 1) instead, into OUT/worlds/NAME (docs/worlds.md)"
        ),
    ] = None,
) -> None:
    """Run the grid of --vary values × seeds × controllers; write sweep_runs.csv, sweep.csv,
    sweep.md and heat maps."""
    from fpfm_cli.report import sweep_report
    from fpfm_cli.runs.engines import chosen
    from fpfm_cli.studies import sweep as grid

    def steps(plan: Any) -> str:
        """The runs' steps: world 1's, or the range over the suite's worlds."""
        if plan.suite is None:
            return f"{plan.base.steps:,}"
        low, high = (f(e.steps for e in plan.suite.experiments) for f in (min, max))
        return f"{low:,}" if low == high else f"{low:,}–{high:,}"

    def header(plan: Any) -> None:
        base, kinds, count = plan.base, plan.controllers, sweep_report.counted
        n_cells, kept = plan.cells_by_controller * plan.worlds, plan.store.kept
        worlds = "" if plan.suite is None else f"{count(plan.worlds, 'world')} × "
        name = base.name if plan.suite is None else f"{plan.suite.spec.family.name} worlds"
        console.print(
            f"[bold]{markup(name)}[/] from {markup(plan.source)}: "
            f"{count(len(plan.cells), 'cell')} × {worlds}{count(base.runs, 'run')} × "
            + ("each cell's controller" if kinds is None else count(len(kinds), "controller"))
            + f" = {count(n_cells * base.runs, 'run')} of {steps(plan)} steps"
            + (
                f"; {kept} of {n_cells} cells × controllers kept from an earlier run of this sweep"
                if kept
                else ""
            )
        )

    with user_errors():
        check_counts(runs, jobs, seed)
        if file is None and suite is None:
            raise FpfmError("sweep: give an experiment FILE, or --suite SPEC[:N]")
        with chosen(jobs, scheduler, note=note) as engine:
            done = grid.sweep(
                file,
                vary,
                controllers,
                metric or grid.DEFAULT_METRICS,
                runs,
                seed,
                out,
                engine,
                Shown(header),
                suite=suite,
            )
    if done.report_warning is not None:
        err_console.print(
            f"warning: {markup(done.folder.parent / 'report.md')} predates this sweep (not "
            f"rebuilt: {markup(done.report_warning)}); run fpfm report once that is fixed"
        )
    worlds = done.plan.suite
    name = done.plan.base.name if worlds is None else f"{worlds.spec.family.name} worlds"
    table = sweep_console_table(name, done.table, done.plan.metrics[0], console.width)
    console.print(table, soft_wrap=False)
    ran = (
        f"{sweep_report.counted(done.ran, 'run')} in {done.seconds:.1f} s"
        if done.ran
        else "nothing left to run"
    )
    console.print(f"{ran}; wrote: {markup(', '.join(map(str, done.written)))}")
