"""What every command shares: the consoles, argument types, input checks, loading an
experiment, and running jobs under a progress bar.

Each command group (``cli``, ``study_cli``, ``fis_cli``, ``media_cli``) builds on this module
and on nothing of the others.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console

from fpfm_cli.runtime.errors import FpfmError

if TYPE_CHECKING:
    from rich.progress import Progress

    from fpfm_cli.config import Experiment
    from fpfm_cli.runs.runner import RunJob

console = Console(soft_wrap=True)  # a long path stays whole (the terminal wraps it)
err_console = Console(stderr=True, soft_wrap=True)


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


def positive(name: str, value: int | None) -> None:
    """``name`` must be a whole number >= 1 (or not given)."""
    if value is not None and value < 1:
        raise FpfmError(f"{name}: expected a whole number >= 1, found {value}")


def check_counts(runs: int | None, jobs: int | None, seed: int | None) -> None:
    """--runs and --jobs >= 1, --seed >= 0 (each when given)."""
    positive("--runs", runs)
    positive("--jobs", jobs)
    if seed is not None and seed < 0:
        raise FpfmError(f"--seed: expected a whole number >= 0, found {seed}")


def workers_for(jobs: int | None, job_list: list[RunJob]) -> int:
    """--jobs (default: the CPUs, or 1 for work of at most ``runner.IN_PROCESS_STEPS`` steps,
    which a pool would slow down), capped at the CPU count (with a note) and the job count."""
    from fpfm_cli.runs import runner

    steps = sum(job.experiment.steps + 1 for job in job_list)
    if jobs is None and steps <= runner.IN_PROCESS_STEPS:
        return 1
    cpus = runner.cpu_count()
    if jobs is not None and jobs > cpus:
        err_console.print(f"note: --jobs {jobs} capped at {cpus} (the CPU count)")
    return max(1, min(jobs or cpus, cpus, len(job_list)))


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


def execute(job_list: list[RunJob], jobs: int | None, on_done: Any = None) -> list[dict[str, Any]]:
    """Run the jobs with a progress bar over all their steps; ``on_done(k, result)``."""
    from fpfm_cli.runs import runner

    total = sum(job.experiment.steps + 1 for job in job_list)
    workers = workers_for(jobs, job_list)
    with progress_bar() as bar:
        label = f"{len(job_list)} runs on {workers} worker{'s' if workers > 1 else ''}"
        # until the first steps arrive: the first use after an install compiles the kernels
        task = bar.add_task(f"{label}: starting (first use compiles, ~30 s)", total=total)
        finished = 0

        def done(k: int, result: dict[str, Any]) -> None:
            nonlocal finished
            finished += 1
            bar.update(task, description=f"{label}: {finished} done")
            if on_done is not None:
                on_done(k, result)

        def on_steps(n: int) -> None:
            bar.update(task, advance=n, description=f"{label}: {finished} done")

        return runner.execute(job_list, workers, on_done=done, on_steps=on_steps)


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "inf" if math.isinf(value) else f"{value:.{digits}f}"
    return str(value)


RESULT_COLUMNS = (
    ("max E_t", "max_E_t", 3), ("avg E_t", "avg_E_t", 3), ("avg E_f", "avg_E_f", 3),
    ("acc_t %", "accuracy_t", 2), ("clr", "min_clearance", 3), ("stuck s", "stuck_time", 1),
    ("contact", "collision_steps", 0),
)  # fmt: skip


def print_results(results: list[dict[str, Any]]) -> None:
    """Each run's statistics per robot, one table row each."""
    from rich.table import Table

    kinds = ", ".join(sorted({r["controller"] for r in results}))
    table = Table(
        title=f"{kinds}: per run × robot (metres, seconds; contact: steps"
        " in which the body touched an obstacle or another robot)"
    )
    for name in ("run", "robot", *(c[0] for c in RESULT_COLUMNS)):
        table.add_column(name, justify="right", no_wrap=True)
    for r in results:
        for rob in r["robots"]:
            cells = [str(r["run"]), f"R{rob['robot']}"]
            cells += [_fmt(rob[key], digits) for _, key, digits in RESULT_COLUMNS]
            table.add_row(*cells)
    console.print(table)
