"""``fpfm robustness``: the claim's verdict under each free choice of the reconstruction
(:mod:`fpfm_cli.studies.robustness`).

Mounted on the main app by ``fpfm_cli.cli.app``.
"""

# No `from __future__ import annotations`: typer reads every command's annotations at each
# start, and evaluating them from strings re-runs each typer.Option (0.01 s of a start).

from pathlib import Path
from typing import Annotated, Any

import typer

from fpfm_cli.cli.common import FileOrSuiteArg, JobsOpt, OutOpt, SchedulerOpt, SeedOpt
from fpfm_cli.runtime.errors import FpfmError, markup, user_errors


def robustness(
    file: FileOrSuiteArg = None,
    runs: Annotated[
        int | None,
        typer.Option(
            help="seeded runs per controller and universe, paired by seed [default: 20; "
            "--suite: seeds per world, 1]"
        ),
    ] = None,
    joint: Annotated[
        int, typer.Option(help="universes of several choices at once, sampled at random")
    ] = 8,
    joint_seed: Annotated[int, typer.Option(help="seed of the joint sample")] = 0,
    choices: Annotated[
        Path | None,
        typer.Option(help="YAML of the free choices [default: fpfm's, docs/robustness.md]"),
    ] = None,
    jobs: JobsOpt = None,
    out: OutOpt = Path("reports"),
    seed: SeedOpt = None,
    scheduler: SchedulerOpt = None,
    suite: Annotated[
        str | None,
        typer.Option(
            help="SPEC[:N]: run every universe in each of a family's first N worlds (default "
            "50) × --runs seeds instead, into OUT/worlds/NAME/robustness (docs/worlds.md)"
        ),
    ] = None,
) -> None:
    """Run the FIS and the fixed gains in each universe of the reconstruction's free choices
    (one at a time and jointly); write robustness.md/.csv/.png."""
    from fpfm_cli.cli.common import Shown, console, note
    from fpfm_cli.experiment.limits import check_counts
    from fpfm_cli.report.robustness_report import stability_text
    from fpfm_cli.runs.engines import chosen
    from fpfm_cli.runtime.text import counted
    from fpfm_cli.studies.robustness import robustness as robustness_study

    def header(plan: Any) -> None:
        base, kept = plan.base, plan.kept
        name = base.name if plan.suite is None else f"{plan.suite.spec.family.name} worlds"
        worlds = "" if plan.suite is None else f"{counted(plan.worlds, 'world')} × "
        console.print(
            f"[bold]{markup(name)}[/] from {markup(plan.source)}: "
            f"{counted(len(plan.choices), 'free choice')}, "
            f"{counted(len(plan.universes), 'universe')} × {', '.join(plan.controllers)} × "
            f"{worlds}{counted(base.runs, 'seed')} = {counted(plan.runs, 'run')}"
            + (f"; {kept} universes × controllers kept from an earlier run" if kept else "")
        )

    with user_errors():
        check_counts(runs, jobs, seed)
        if file is None and suite is None:
            raise FpfmError("robustness: give an experiment FILE, or --suite SPEC[:N]")
        with chosen(jobs, scheduler, note=note) as engine:
            done = robustness_study(
                file, runs, joint, joint_seed, seed, out, engine, Shown(header), None, choices,
                suite,
            )  # fmt: skip
    console.print(f"the claim is {markup(stability_text(done.frame))}")
    ran = (
        f"{counted(done.ran, 'run')} in {done.seconds:.1f} s" if done.ran else "nothing left to run"
    )
    console.print(f"{ran}; wrote: {markup(', '.join(map(str, done.written)))}")
