"""``fpfm compare`` and ``fpfm sweep``: the FIS against the fixed-gain PFM, and over a grid.

Mounted on the main app by ``fpfm_cli.cli.app``.
"""

# No `from __future__ import annotations`: typer reads every command's annotations at each
# start, and evaluating them from strings re-runs each typer.Option (0.01 s of a start).

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from fpfm_cli.cli.common import (
    FileArg,
    JobsOpt,
    OutOpt,
    RunsOpt,
    SchedulerOpt,
    SeedOpt,
    check_counts,
    console,
    err_console,
    execute,
    load_file,
)
from fpfm_cli.runtime.errors import FpfmError, markup, user_errors

if TYPE_CHECKING:  # the commands import what they use: fpfm --help needs none of these
    import pandas as pd
    from rich.table import Table

    from fpfm_cli.config import Experiment, Gains

ControllersOpt = Annotated[
    str,
    typer.Option(
        help="comma-separated controllers to run on the same seeds: fis, fixed, "
        "package.module:attr (the first is the one the claim is about)"
    ),
]


def parse_controllers(text: str) -> list[str]:
    """``fis,fixed`` → ["fis", "fixed"]: each registered or importable, distinct, at least one;
    each as the name its runs are stored under (:func:`.controllers.name_of`)."""
    from fpfm_cli.experiment.controllers import name_of, resolve

    given = [k.strip() for k in text.split(",")]
    for kind in given:
        resolve(kind, "--controllers")
    kinds = [name_of(kind) for kind in given]
    if len(set(kinds)) < len(kinds):
        raise FpfmError(f"--controllers: expected distinct controllers, found {text!r}")
    return kinds


def check_compared(kinds: list[str], kept: list[dict[str, Any]], folder: Path) -> None:
    """:class:`FpfmError` unless ``fpfm compare`` will hold two controllers: those of
    ``--controllers`` with those of the kept runs of the same settings and seed."""
    others = {run["controller"] for run in kept} - set(kinds)
    if len(kinds) < 2 and not others:
        raise FpfmError(
            f"--controllers: expected at least 2 controllers to compare, found {kinds[0]!r} and "
            f"no other controller's runs of these settings and seed in {folder} "
            f"(one controller alone: fpfm run --controller {kinds[0]})"
        )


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


def _overridden(
    exp: "Experiment", runs: int | None, seed: int | None, gains: "Gains | None" = None
) -> "Experiment":
    """The experiment with --runs, --seed and --fixed-gains applied (as `fpfm run` does)."""
    updates: dict[str, Any] = {k: v for k, v in (("runs", runs), ("seed", seed)) if v is not None}
    if gains is not None:
        updates["controller"] = exp.controller.model_copy(update={"gains": gains})
    return exp.model_copy(update=updates)


def _fmt(value: float, digits: int) -> str:
    return "—" if math.isnan(value) else f"{value:.{digits}f}"


CONSOLE_COLUMNS = (
    "success",
    "collision runs",
    "longest stuck [s]",
    "ω reversals [1/s]",
    "min clearance [m]",
)


def compare_console_table(experiment: str, rows: "pd.DataFrame") -> "Table":
    """``fpfm compare``'s console table of :func:`~fpfm_cli.analysis.compare.compare_table`'s
    rows: each controller's label whole (never cut), the numbers wrapped to fit."""
    from rich.cells import cell_len
    from rich.table import Table

    table = Table(title=markup(f"{experiment}: mean over runs / worst run (a run's worst robot)"))
    longest = max((cell_len(label) for label in rows["label"]), default=0)
    table.add_column("controller", justify="right", no_wrap=True, min_width=longest)
    for col in CONSOLE_COLUMNS:
        table.add_column(markup(col), justify="right", overflow="fold")
    for _, r in rows.iterrows():
        table.add_row(
            markup(r["label"]),
            f"{r['successes']}/{r['robot_runs']}",
            f"{r['collision_runs']}/{r['runs']}",
            f"{_fmt(r['longest_stuck_mean'], 1)} / {_fmt(r['longest_stuck_worst'], 1)}",
            f"{_fmt(r['omega_reversals_per_s_mean'], 3)} / "
            f"{_fmt(r['omega_reversals_per_s_worst'], 3)}",
            f"{_fmt(r['min_clearance_mean'], 3)} / {_fmt(r['min_clearance_worst'], 3)}",
        )
    return table


def compare(
    file: FileArg,
    controllers: ControllersOpt = "fis,fixed",
    runs: Annotated[int, typer.Option(help="seeded runs per controller, paired by seed")] = 20,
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
) -> None:
    """Run every controller on the same seeds; add them to the folder's traces and store;
    write compare.md/.csv."""
    from fpfm_cli.analysis.compare import compare_table
    from fpfm_cli.experiment.limits import check_command
    from fpfm_cli.report.compare_report import OVERVIEW, write_compare, write_overview
    from fpfm_cli.results import store
    from fpfm_cli.results.folder import load_summary
    from fpfm_cli.results.transaction import SHARED_WAIT, locked, transaction
    from fpfm_cli.runs import runner

    with user_errors():
        check_counts(runs, jobs, seed)
        kinds = parse_controllers(controllers)
        gains = None if fixed_gains is None else parse_gains(fixed_gains)
        path, exp = load_file(file, kinds)
        exp = _overridden(exp, runs, seed, gains)
        check_command(f"--runs {exp.runs} × {len(kinds)} controllers", exp, exp.runs * len(kinds))
        console.print(
            f"[bold]{markup(exp.name)}[/] from {markup(path)}: {exp.n_robots} robots, "
            f"{exp.runs} runs × {exp.steps} steps × controllers {', '.join(kinds)} "
            "(same seeds)"
        )
        out_dir = out / exp.name
        with transaction(out_dir) as staging:
            kept = store.carry_over(out_dir, staging, exp)
            check_compared(kinds, kept, out_dir)
            job_list = [
                runner.RunJob(exp, kind, k, staging)
                for kind in kinds
                for k in range(1, exp.runs + 1)
            ]
            results = execute(job_list, jobs)
            store.record(out_dir, staging, exp, str(path), kept, results, "compare", kinds)
            names = [p.name for p in write_compare(staging)]
        summary = out_dir / "summary.json"
        with locked(out / OVERVIEW, wait=SHARED_WAIT):
            written = [summary, *(out_dir / name for name in names), write_overview(out)]
    rows = compare_table(load_summary(summary))
    console.print(compare_console_table(exp.name, rows))
    for _, r in rows[rows["gains"] != ""].iterrows():
        console.print(f"{markup(r['label'])}: {markup(r['gains'])}")
    console.print(
        f"traces: {markup(out_dir / 'runs')}   wrote: {markup(', '.join(map(str, written)))}"
    )


def run_jobs(
    job_list: list, jobs: int | None, scheduler: str | None, on_done: Any = None
) -> list[dict[str, Any]]:
    """The jobs on the local process pool (``--jobs``), or on Dask with ``--scheduler``; none
    (every cell kept): nothing starts."""
    if not job_list:
        return []
    if scheduler is None:
        return execute(job_list, jobs, on_done=on_done)
    from fpfm_cli.runs import dask_engine as cluster

    with cluster.connect(scheduler, warm=job_list[0]) as client:
        return cluster.execute(client, job_list, on_done=on_done)


def sweep(
    file: FileArg,
    vary: Annotated[
        list[str],
        typer.Option(
            help="[LABEL:]PATH[&[-]PATH...]=VALUES, VALUES = a,b,c or START:STOP:COUNT;"
            " e.g. formation.shape=line,wedge or wall_y:world.obstacles[0].center[1]=0.5:0.6:5"
            " (& ties paths to one axis, - negates one; repeat for more axes)"
        ),
    ],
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
) -> None:
    """Run the grid of --vary values × seeds × controllers; write sweep_runs.csv, sweep.csv,
    sweep.md and heat maps."""
    from rich.table import Table

    from fpfm_cli.experiment.catalog import resolve_experiment
    from fpfm_cli.experiment.limits import check_command, check_grid, run_seconds
    from fpfm_cli.experiment.loading import expanded, parse_experiment, read_yaml
    from fpfm_cli.report import sweep_report
    from fpfm_cli.results import store as results_store
    from fpfm_cli.results.transaction import Staged, locked, recover
    from fpfm_cli.runtime.errors import Interrupted
    from fpfm_cli.studies import sweep as grid

    with user_errors():
        check_counts(runs, jobs, seed)
        if scheduler is not None:
            from fpfm_cli.runs.dask_engine import parse_scheduler

            parse_scheduler(scheduler)
        metrics = grid.parse_metrics(metric or ["success", "stuck_time"])
        axes = [grid.parse_vary(v) for v in vary]
        path = resolve_experiment(file)
        raw = read_yaml(path) | {k: v for k, v in (("runs", runs), ("seed", seed)) if v is not None}
        axes_kind = sweep_report.kind_axis(axes)
        if axes_kind and controllers is not None:
            raise FpfmError(
                "--controllers: not with --vary controller.kind=... (each cell runs its "
                "own controller.kind)"
            )
        kinds = None if axes_kind else parse_controllers(controllers or "fis,fixed")
        base = parse_experiment(raw, str(path), kinds or ())
        axes = grid.check_axes(axes, expanded(base))
        check_grid(" ".join(f"--vary {a.argument!r}" for a in axes), [len(a.values) for a in axes])
        cells = grid.build_cells(raw, axes, str(path), kinds or ())
        per_cell = 1 if kinds is None else len(kinds)
        n_cells = len(cells) * per_cell
        cell_seconds = sum(run_seconds(c.experiment) * c.experiment.runs for c in cells)
        check_command(
            f"{n_cells} cells × {base.runs} runs",
            base,
            n_cells * base.runs,
            seconds=cell_seconds * per_cell,
        )
        folder = out / base.name / grid.folder_name(base, axes, kinds)
        with locked(out / base.name):
            recover(folder)
            try:  # before any run: a folder that cannot be made fails now, not after the runs
                (folder / "cells").mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise FpfmError(
                    f"{folder}: cannot create the sweep's folder ({exc.strerror})"
                ) from None
            store = grid.CellStore(folder / "cells", cells, kinds)
            job_list = store.pending_jobs()
            count = sweep_report.counted
            console.print(
                f"[bold]{markup(base.name)}[/] from {markup(path)}: {count(len(cells), 'cell')} × "
                f"{count(base.runs, 'run')} × "
                + ("each cell's controller" if kinds is None else count(len(kinds), "controller"))
                + f" = {count(n_cells * base.runs, 'run')} of {base.steps} steps"
                + (
                    f"; {store.kept} of {n_cells} cells × controllers kept from an earlier run of "
                    "this sweep"
                    if store.kept
                    else ""
                )
            )
            start = time.perf_counter()
            try:
                run_jobs(job_list, jobs, scheduler, on_done=store.on_done)
            except Interrupted as exc:
                exc.done, exc.total, exc.unit = store.kept, n_cells, "cells × controllers"
                exc.kept = f"those kept in {folder / 'cells'}; run the same sweep to resume"
                raise
            wall = time.perf_counter() - start
            staged = Staged(folder)
            try:
                staged.path.mkdir(parents=True)
                written, table = sweep_report.write_sweep(
                    staged.path, base, str(path), axes, cells, store.runs(), metrics
                )
                staged.publish()
            finally:
                recover(folder)
            parquet = results_store.append_runs(
                out / base.name,
                [(cell.experiment, entries) for cell, _, entries in store.runs()],
                "sweep",
                str(path),
                sweep=folder.name,
            )
            written = [*(folder / p.name for p in written), parquet.parent]
            report_md = out / base.name / "report.md"
            if report_md.exists():  # rebuilt from the store, as fpfm report would
                from fpfm_cli.report.paper_report import build_report

                try:
                    build_report(out / base.name)
                    written.append(report_md)
                except FpfmError as exc:  # the sweep's results stand; the old report is kept
                    err_console.print(
                        f"warning: {markup(report_md)} predates this sweep (not rebuilt: "
                        f"{markup(str(exc))}); run fpfm report once that is fixed"
                    )
    summary = Table(title=f"{base.name}: where the claim holds (all robot-runs arrive, no stall)")
    first = sweep_report.STATISTICS[metrics[0]]
    for col in ("controller", "cells held", "mean success [%]", f"mean {first.heading}"):
        summary.add_column(col, justify="right")
    success = sweep_report.of_measure(table, "success")
    chosen = sweep_report.of_measure(table, metrics[0])
    for kind in dict.fromkeys(success["controller"]):
        rows = success[success["controller"] == kind]
        summary.add_row(
            rows["label"].iloc[0],
            f"{int(rows['holds'].sum())}/{len(rows)}",
            f"{100 * rows['mean'].mean():.1f}",
            _fmt(chosen.loc[chosen["controller"] == kind, "mean"].mean(), first.decimals),
        )
    console.print(summary)
    ran = (
        f"{sweep_report.counted(len(job_list), 'run')} in {wall:.1f} s"
        if job_list
        else "nothing left to run"
    )
    console.print(f"{ran}; wrote: {markup(', '.join(map(str, written)))}")
